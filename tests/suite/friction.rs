//! Tangential friction (docs/model.md §2.2) against the analytic oblique collision of two
//! solid spheres, energy accounting, and the history across list rebuilds and the
//! Lees-Edwards boundary.
//!
//! Oblique collision (Walton 1993; Schäfer, Dippel & Wolf 1996; Luding 2008): for equal masses
//! m and solid spheres (R^2 / I = 5 / (2m) for any R), an impulse J changes the normal relative
//! velocity by 2J/m and the contact points' tangential relative velocity by 7J/m. So
//! - sliding throughout (Coulomb: J_t = mu J_n): v_t' = v_t - 3.5 mu (1 + e) v_n;
//! - sticking throughout, undamped, with k_t = 2/7 k: the tangential mode has the normal
//!   mode's period, and v_t' = -v_t exactly (possible while v_t / v_n <= 3.5 mu).

use crate::common;

use glam::DVec3;
use softshear::config::Config;
use softshear::contact::{damping_for_restitution, SpringDashpot};
use softshear::forces::{self, ForceField, Scratch};
use softshear::friction::inertia;
use softshear::integrate::{Dynamics, ShearIntegrator};
use softshear::neighbor::NeighborList;
use softshear::space::LeesEdwardsBox;
use softshear::state::State;

const MASS: f64 = 0.5;

/// A frictional law: k = 1, k_t = 2/7, normal damping `eta`, no tangential damping.
fn law(mu: f64, eta: f64) -> SpringDashpot {
    SpringDashpot {
        damping: eta,
        friction: mu,
        tangential_stiffness: Some(2.0 / 7.0),
        tangential_damping: Some(0.0),
        ..Default::default()
    }
}

/// Normal and tangential (along y, in the tangent plane) relative velocity of the contact
/// points of particles 0 and 1, for their normal now (from 1 to 0).
fn contact_velocity(s: &State) -> (f64, f64) {
    let n = s.space.min_image(s.pos[0] - s.pos[1]).normalize();
    let t = (DVec3::Y - n * n.y).normalize();
    let w = s.vel[0] - s.vel[1];
    let (r0, r1) = (s.radius[0], s.radius[1]);
    let (w0, w1) =
        if s.omega.is_empty() { (DVec3::ZERO, DVec3::ZERO) } else { (s.omega[0], s.omega[1]) };
    let vc = w - (w0 * r0 + w1 * r1).cross(n);
    (vc.dot(n), vc.dot(t))
}

fn energy(s: &State, law: &SpringDashpot) -> f64 {
    let kin: f64 = s.vel.iter().map(|u| 0.5 * MASS * u.length_squared()).sum();
    let rot: f64 = s
        .omega
        .iter()
        .zip(&s.radius)
        .map(|(w, &r)| 0.5 * inertia(MASS, r) * w.length_squared())
        .sum();
    let d = s.space.min_image(s.pos[0] - s.pos[1]);
    let xi = (s.radius[0] + s.radius[1] - d.length()).max(0.0);
    let kt = law.tangential().map_or(0.0, |t| t.stiffness);
    kin + rot + law.energy(xi) + s.history.energy(kt)
}

/// Particles 0 (R = 0.5) and 1 (R = 0.7) approach along x at normal speed v_n with
/// tangential relative speed psi v_n along y, from a small gap, until well after contact.
/// Returns (before, after) contact velocities and the energy after each step.
fn collide(law: SpringDashpot, psi: f64) -> ((f64, f64), (f64, f64), Vec<f64>, State) {
    // Slow enough that the normal turns by about 1e-4 rad during the contact (the analytic
    // results hold for a fixed normal).
    let vn = 1e-4;
    let dt = 2e-3;
    let mut s = State::new(
        LeesEdwardsBox::new(10.0),
        vec![DVec3::new(4.0, 5.0, 5.0), DVec3::new(5.2 + 2e-5, 5.0, 5.0)],
    );
    s.vel[0] = DVec3::new(0.5 * vn, 0.5 * psi * vn, 0.0);
    s.vel[1] = DVec3::new(-0.5 * vn, -0.5 * psi * vn, 0.0);
    let mut nl = NeighborList::new(&mut s, 0.3).unwrap();
    let field =
        ForceField { law, shear_rate: 0.0, damped: true, drag: 0.0, dt, dilation_rate: 0.0 };
    let integ = ShearIntegrator { dt, rate: 0.0, mass: MASS, dynamics: Dynamics::Paper };
    let mut per = Scratch::default();
    forces::compute::<false>(&mut s, &nl, &field, &mut per);
    let before = contact_velocity(&s);
    let mut energies = vec![energy(&s, &law)];
    let mut touched = false;
    for _ in 0..20_000 {
        integ.first_half(&mut s, &mut nl, 0.0);
        nl.update(&mut s).unwrap();
        forces::compute::<false>(&mut s, &nl, &field, &mut per);
        integ.second_half(&mut s);
        energies.push(energy(&s, &law));
        let d = s.space.min_image(s.pos[0] - s.pos[1]).length();
        let apart = d >= s.radius[0] + s.radius[1];
        touched |= !apart;
        if touched && apart {
            break;
        }
    }
    assert!(touched && s.history.keys.is_empty(), "the pair must collide and separate");
    (before, contact_velocity(&s), energies, s)
}

#[test]
fn sticking_collision_reverses_the_tangential_velocity() {
    let mu = 0.5;
    for psi in [0.4, 1.0] {
        // psi <= 3.5 mu = 1.75: the contact sticks throughout.
        let ((vn0, vt0), (vn1, vt1), e, _) = collide(law(mu, 0.0), psi);
        assert!((vt1 / vt0 + 1.0).abs() < 5e-3, "psi {psi}: v_t'/v_t = {}", vt1 / vt0);
        assert!((vn1 / vn0 + 1.0).abs() < 5e-3, "psi {psi}: e = {}", -vn1 / vn0);
        // Nothing dissipates: the energy (tangential spring included) is kept.
        let drift = e.iter().map(|x| (x / e[0] - 1.0).abs()).fold(0.0, f64::max);
        assert!(drift < 1e-3, "psi {psi}: energy drifts by {drift:e}");
    }
}

#[test]
fn sliding_collision_loses_the_coulomb_impulse() {
    let mu = 0.2;
    for psi in [3.0, 6.0] {
        // psi >= 7 mu = 1.4 with margin: the contact slides throughout.
        let ((vn0, vt0), (vn1, vt1), e, _) = collide(law(mu, 0.0), psi);
        let restitution = -vn1 / vn0;
        assert!((restitution - 1.0).abs() < 5e-3);
        let expected = vt0 - 3.5 * mu * (1.0 + restitution) * vn0.abs();
        assert!((vt1 / expected - 1.0).abs() < 5e-3, "psi {psi}: {vt1:e} against {expected:e}");
        // The slider only takes energy: the sliding loss, to integration error.
        let loss = 1.0 - e.last().unwrap() / e[0];
        assert!(loss > 0.01, "psi {psi}: loss {loss:e}");
        let worst_gain = e.windows(2).map(|w| w[1] / w[0] - 1.0).fold(f64::MIN, f64::max);
        assert!(worst_gain < 1e-4, "psi {psi}: a step gains {worst_gain:e}");
    }
    // With a dashpot (e = 0.5, attraction clipped so that |F_n| = F_n), the measured e enters.
    let damped =
        SpringDashpot { clip_attractive: true, ..law(mu, damping_for_restitution(0.5, 1.0, MASS)) };
    let ((vn0, vt0), (vn1, vt1), _, _) = collide(damped, 5.0);
    let restitution = -vn1 / vn0;
    assert!(restitution > 0.3 && restitution < 0.7, "e = {restitution}");
    let expected = vt0 - 3.5 * mu * (1.0 + restitution) * vn0.abs();
    assert!((vt1 / expected - 1.0).abs() < 5e-3, "{vt1:e} against {expected:e}");
}

#[test]
fn no_friction_is_the_frictionless_model() {
    // mu = 0: no tangential force, no rotation state, the tangential velocity kept.
    let frictionless = SpringDashpot { damping: 0.0, ..Default::default() };
    let (_, _, _, s) = collide(frictionless, 2.0);
    // (Only the turning of the normal during the contact moves it, by about 1e-4.)
    assert!((s.vel[0].y / 1e-4 - 1.0).abs() < 1e-3 && s.vel[0].y == -s.vel[1].y);
    assert!(s.omega.is_empty() && s.history.is_empty());
    assert!(SpringDashpot::default().tangential().is_none());
}

/// Two spheres meeting obliquely at height y0 under shear, with a soft normal spring
/// (k = 0.01: a contact of about 16 t0) and a thin skin that forces a list rebuild every few
/// dozen steps; returns the tangential history of every step in contact, the force on
/// particle 0 at the last of them, and the number of list builds.
fn sheared_pair(y0: f64) -> (Vec<DVec3>, DVec3, u64) {
    let l = 6.0;
    let dir = DVec3::new(0.3, 1.1, 0.2).normalize();
    let p0 = DVec3::new(2.0, y0, 3.0);
    let mut s = State::new(LeesEdwardsBox::new(l), vec![p0, p0 + dir * (1.2 + 1e-4)]);
    for p in s.pos.iter_mut() {
        *p = s.space.wrap(*p);
    }
    let vn = 1e-3;
    s.vel[0] = dir * (0.5 * vn) + DVec3::new(0.0, 0.0, 2e-4);
    s.vel[1] = -dir * (0.5 * vn);
    let rate = 1e-3;
    let dt = 0.01;
    let law = SpringDashpot {
        stiffness: 0.01,
        damping: 0.0,
        friction: 0.3,
        tangential_stiffness: Some(0.01 * 2.0 / 7.0),
        tangential_damping: Some(0.0),
        ..Default::default()
    };
    let mut nl = NeighborList::new(&mut s, 0.005).unwrap();
    let field =
        ForceField { law, shear_rate: rate, damped: true, drag: 0.0, dt, dilation_rate: 0.0 };
    let integ = ShearIntegrator { dt, rate, mass: MASS, dynamics: Dynamics::Paper };
    let mut per = Scratch::default();
    forces::compute::<false>(&mut s, &nl, &field, &mut per);
    let mut history = Vec::new();
    let mut last_force = DVec3::ZERO;
    for _ in 0..5000 {
        integ.first_half(&mut s, &mut nl, 0.0);
        nl.update(&mut s).unwrap();
        forces::compute::<false>(&mut s, &nl, &field, &mut per);
        integ.second_half(&mut s);
        if let Some(&xi) = s.history.xi.first() {
            history.push(xi);
            last_force = s.force[s.id.iter().position(|&i| i == 0).unwrap()];
        } else if !history.is_empty() {
            break;
        }
    }
    (history, last_force, nl.builds)
}

#[test]
fn history_survives_rebuilds_and_the_lees_edwards_boundary() {
    // The same pair in the middle of the box and straddling y = 0 (one member near y = L, its
    // partner's image across): Lees-Edwards is translation invariant, so the tangential
    // history and forces agree to rounding, through many list rebuilds.
    let (middle, f_mid, builds_mid) = sheared_pair(2.4);
    let (across, f_across, builds_across) = sheared_pair(5.4);
    assert!(middle.len() > 1000, "contact steps: {}", middle.len());
    assert_eq!(middle.len(), across.len());
    assert!(builds_mid > 5 && builds_across > 5, "{builds_mid} {builds_across}");
    let scale = middle.iter().map(|x| x.length()).fold(0.0, f64::max);
    assert!(scale > 1e-4, "the history must grow: {scale:e}");
    for (k, (a, b)) in middle.iter().zip(&across).enumerate() {
        assert!((*a - *b).length() < 1e-8 * scale, "step {k}: {a} vs {b}");
    }
    assert!((f_mid - f_across).length() < 1e-8 * f_mid.length(), "{f_mid} vs {f_across}");
}

fn frictional(n: usize, phi: f64) -> Config {
    let mut c = common::small_config(n, phi, 1e-2, 0.2);
    c.contact.friction = 0.3;
    c.output.series_every = 0.01;
    Config::from_toml(&c.to_toml(), &[]).unwrap()
}

#[test]
fn a_frictional_run_resumes_with_the_same_bits_on_any_thread_count() {
    let tmp = tempfile::tempdir().unwrap();
    // At the smallest N that the loop cuts into blocks: below it two threads run one block,
    // and "any thread count" would hold trivially.
    let n = softshear::parallel::PARALLEL_MIN_PARTICLES;
    // Stopped mid-run on one thread, resumed on two.
    let whole = common::whole_equals_resumed_on_two_threads(&frictional(n, 0.66), tmp.path());
    let series = std::fs::read_to_string(whole.join("timeseries.csv")).unwrap();
    assert!(series.lines().next().unwrap().ends_with(",max_overlap,sliding"));
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(whole.join("summary.json")).unwrap()).unwrap();
    let sliding = summary["sliding_fraction"].as_f64().unwrap();
    assert!(sliding > 0.0 && sliding < 1.0, "sliding fraction {sliding}");
    // The final configuration carries the angular velocities, and reads back with them.
    let fin = softshear::io::xyz::read(&whole.join("final.xyz")).unwrap();
    assert_eq!(fin.omega.len(), n);
    assert!(fin.omega.iter().any(|w| w.length() > 0.0));
}

#[test]
fn friction_keys_resolve_record_and_refuse_what_they_cannot_run() {
    let cfg = frictional(100, 0.6);
    let t = cfg.contact.tangential().unwrap();
    assert_eq!((t.stiffness, t.damping, t.friction), (2.0 / 7.0, 0.5, 0.3));
    let text = cfg.to_toml();
    assert!(text.contains("tangential_stiffness = 0.2857142857142857"), "{text}");
    // Frictionless configs are written as before, without the new keys.
    assert!(!Config::default().to_toml().contains("friction"));
    let err = |sets: &[&str]| {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Config::from_toml("", &sets).unwrap_err().to_string()
    };
    assert!(err(&["contact.friction=-1"]).contains("contact.friction = -1: must be >= 0"));
    assert!(err(&["contact.tangential_stiffness=0.3"]).contains(
        "contact.tangential_stiffness = 0.3: must be given only with contact.friction > 0"
    ));
    assert!(err(&["contact.friction=0.1", "contact.tangential_damping=-2"])
        .contains("contact.tangential_damping = -2: must be >= 0"));
    let tmp = tempfile::tempdir().unwrap();
    let mut fire2 = cfg.clone();
    fire2.fire.variant = softshear::minimize::FireVariant::Fire2;
    let e = aqs_sigma(&fire2, &tmp.path().join("aqs")).unwrap_err();
    assert!(e.contains("fire.variant = fire2 with contact.friction > 0: not supported"), "{e}");
    // L-BFGS needs an energy to search along, which a frictional packing does not have.
    let mut lbfgs = cfg.clone();
    lbfgs.fire.variant = softshear::minimize::FireVariant::Lbfgs;
    let e = aqs_sigma(&lbfgs, &tmp.path().join("aqs_lbfgs")).unwrap_err();
    assert!(e.contains("fire.variant = lbfgs with contact.friction > 0: not supported"), "{e}");
    assert!(err(&["contact.friction=0.1", "fire.variant=\"lbfgs\""])
        .contains("fire.variant = lbfgs: must be fire with contact.friction > 0"));
    assert!(err(&["contact.friction=0.1", "jamming.step_minimizer=\"lbfgs\""])
        .contains("jamming.step_minimizer = lbfgs: must be fire with contact.friction > 0"));
}

/// sigma_el after each step of an AQS run of `cfg` in `dir`.
fn aqs_sigma(cfg: &Config, dir: &std::path::Path) -> Result<Vec<f64>, String> {
    let stop = std::sync::atomic::AtomicBool::new(false);
    let mut quiet = |_: softshear::run::Progress| {};
    let mut ctl =
        softshear::run::Control { stop: &stop, progress: &mut quiet, halt_after_steps: None };
    softshear::run::aqs::run_aqs(cfg, dir, &mut ctl).map_err(|e| e.to_string())?;
    #[derive(serde::Deserialize)]
    struct Row {
        sigma_el: f64,
    }
    let rows: Vec<Row> = softshear::io::read_rows(&dir.join("aqs.csv")).unwrap();
    Ok(rows.iter().map(|r| r.sigma_el).collect())
}

#[test]
fn frictional_aqs_is_stiffer_and_vanishing_friction_is_frictionless() {
    // AQS from the same frictionless-relaxed start (N = 256, phi = 0.66), elastic steps: the
    // sticking tangential springs resist the non-affine relaxation, so the stress grows
    // faster with friction; mu -> 0 gives back the frictionless response.
    let mut cfg = common::small_config(256, 0.66, 1e-2, 0.2);
    cfg.aqs.strain_step = 1e-4;
    cfg.aqs.strain = 5e-4;
    cfg.aqs.window = [0.0, 5e-4];
    let tmp = tempfile::tempdir().unwrap();
    let run = |mu: f64, name: &str| {
        let mut c = cfg.clone();
        c.contact.friction = mu;
        let c = Config::from_toml(&c.to_toml(), &[]).unwrap();
        aqs_sigma(&c, &tmp.path().join(name)).unwrap()
    };
    let (none, tiny, rough) = (run(0.0, "0"), run(1e-12, "tiny"), run(1.0, "rough"));
    assert_eq!(none.len(), 6);
    let rise = |s: &[f64]| s[5] - s[0];
    assert_eq!(none[0], rough[0], "the same start");
    assert!(rise(&rough) > 1.2 * rise(&none), "{} vs {}", rise(&rough), rise(&none));
    for (a, b) in none.iter().zip(&tiny) {
        assert!((a - b).abs() < 1e-6 * a.abs(), "{a:e} vs {b:e}");
    }
}

#[test]
fn friction_lowers_the_isotropic_packing_fraction_at_a_given_pressure() {
    // The jamming protocol's isotropic compression (pressure-controlled FIRE with friction
    // from the same random start): frictional packings hold the pressure at a lower phi
    // (phi_J(mu) decreases with mu).
    let mut cfg = common::small_config(128, 0.6, 1e-2, 0.2);
    cfg.fire.force_tol = 1e-6;
    common::quick_jamming(&mut cfg);
    let tmp = tempfile::tempdir().unwrap();
    let phi = |mu: f64| {
        let mut c = cfg.clone();
        c.contact.friction = mu;
        let c = Config::from_toml(&c.to_toml(), &[]).unwrap();
        let stop = std::sync::atomic::AtomicBool::new(false);
        let mut quiet = |_: softshear::run::Progress| {};
        let mut ctl =
            softshear::run::Control { stop: &stop, progress: &mut quiet, halt_after_steps: None };
        let dir = tmp.path().join(format!("mu{mu}"));
        let out = softshear::run::jamming::run_jamming_point(&c, &dir, &mut ctl).unwrap();
        let softshear::run::Outcome::Completed(s) = out else { panic!("not completed") };
        s.samples[0].phi_isotropic
    };
    let (smooth, rough) = (phi(0.0), phi(1.0));
    assert!(rough < smooth - 0.01, "phi {rough} with mu = 1 against {smooth} without");
}

#[test]
fn a_stop_inside_a_frictional_jamming_step_rolls_back_and_resumes_the_same_bits() {
    // A frictional AQS step under pressure control is minutes of FIRE at N = 1000, so a signal
    // is honoured inside it: the step is abandoned and the run put back where it began.
    let mut cfg = common::small_config(128, 0.6, 1e-2, 0.2);
    cfg.fire.force_tol = 1e-6;
    common::quick_jamming(&mut cfg);
    cfg.contact.friction = 0.5;
    let cfg = Config::from_toml(&cfg.to_toml(), &[]).unwrap();
    let go = std::sync::atomic::AtomicBool::new(false);
    let (mut run, _) = softshear::run::jamming::start_sample(&cfg, 1, &go).unwrap();
    let mut whole = run.clone();
    let mut rows = Vec::new();
    whole
        .advance(2, &mut |r| {
            rows.push(*r);
            Ok(())
        })
        .unwrap();

    let stop = std::sync::atomic::AtomicBool::new(true);
    let before = serde_json::to_string(&run).unwrap();
    let out = run.advance_or_stop(2, Some(&stop), &mut |_| panic!("no step finishes"));
    assert!(matches!(out, Err(softshear::error::Error::Interrupted { step: 0 })), "{out:?}");
    // (Compared as text, not with assert_eq!, which would print both states.)
    assert!(serde_json::to_string(&run).unwrap() == before, "not rolled back");

    let mut resumed = Vec::new();
    run.advance_or_stop(2, Some(&go), &mut |r| {
        resumed.push(*r);
        Ok(())
    })
    .unwrap();
    let bits = |rs: &[softshear::protocol::aqs::AqsRow]| -> Vec<u64> {
        rs.iter().flat_map(|r| r.values().map(f64::to_bits)).collect()
    };
    assert_eq!(rows.len(), 2);
    assert_eq!(bits(&rows), bits(&resumed));
    assert!(serde_json::to_string(&run).unwrap() == serde_json::to_string(&whole).unwrap());
}

/// Rattlers (docs/model.md §6.3): three spheres touching in a triangle, two contacts each,
/// are all rattlers without friction (fewer than d + 1 = 4 contacts) and none with friction,
/// where two contacts can hold a sphere.
#[test]
fn a_triangle_of_touching_spheres_rattles_only_without_friction() {
    use glam::DVec3;
    use softshear::observe::z_without_rattlers;
    use softshear::space::LeesEdwardsBox;
    use softshear::state::State;
    // Radii 0.5, 0.7, 0.5 (ids 0, 1, 2); every pair overlaps by 0.05.
    let c = DVec3::splat(5.0);
    let y = (1.15f64 * 1.15 - 0.475 * 0.475).sqrt();
    let pos = vec![c, c + DVec3::new(0.475, y, 0.0), c + DVec3::new(0.95, 0.0, 0.0)];
    let mut s = State::new(LeesEdwardsBox::new(10.0), pos);
    let nl = softshear::neighbor::NeighborList::new(&mut s, 0.3).unwrap();
    let mut law = softshear::contact::SpringDashpot::default();
    assert_eq!(z_without_rattlers(&s, &nl, &law).1, 3);
    law.friction = 0.5;
    assert_eq!(z_without_rattlers(&s, &nl, &law), (2.0, 0));
}

#[test]
fn an_interrupted_frictional_aqs_run_resumes_with_the_same_bits() {
    // The contact history (tangential springs sheared by each affine step) is in the
    // checkpoint: a run stopped after 3 of 8 steps and resumed writes the same files.
    let mut cfg = common::small_config(128, 0.66, 1e-2, 0.2);
    cfg.contact.friction = 0.5;
    cfg.aqs.strain_step = 1e-4;
    cfg.aqs.strain = 8e-4;
    cfg.aqs.window = [0.0, 8e-4];
    let cfg = Config::from_toml(&cfg.to_toml(), &[]).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let go = |dir: &std::path::Path, halt: Option<u64>| {
        let stop = std::sync::atomic::AtomicBool::new(false);
        let mut quiet = |_: softshear::run::Progress| {};
        let mut ctl =
            softshear::run::Control { stop: &stop, progress: &mut quiet, halt_after_steps: halt };
        softshear::run::aqs::run_aqs(&cfg, dir, &mut ctl).unwrap()
    };
    let (a, b) = (tmp.path().join("whole"), tmp.path().join("split"));
    assert!(matches!(go(&a, None), softshear::run::Outcome::Completed(_)));
    assert!(matches!(go(&b, Some(3)), softshear::run::Outcome::Interrupted { .. }));
    assert!(b.join("checkpoint.json").exists());
    assert!(matches!(go(&b, None), softshear::run::Outcome::Completed(_)));
    for f in ["aqs.csv", "final.xyz"] {
        assert_eq!(std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap(), "{f}");
    }
}
