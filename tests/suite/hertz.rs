//! Hertzian contacts (docs/model.md §2.4) in the protocols: the force is the gradient of the
//! energy (undamped MD conserves it), pressure-controlled FIRE reaches its target by a
//! brute-force recomputation of the Hertzian forces, AQS steps converge, the jamming protocol
//! runs, and friction on top of Hertz has the same bits on one and two threads.
//! The head-on collisions are in `tests/suite/two_body.rs`.

use crate::common;

use glam::DVec3;
use softshear::config::Config;
use softshear::contact::{Law, SpringDashpot};
use softshear::forces::{self, ForceField, Scratch};
use softshear::integrate::{Dynamics, ShearIntegrator};
use softshear::minimize::{self, FireParams, PressureTarget};
use softshear::neighbor::NeighborList;
use softshear::observe::Observables;
use softshear::prepare::random_packing;
use softshear::rng::Stream;
use softshear::state::State;

fn hertz() -> SpringDashpot {
    SpringDashpot { law: Law::Hertz, ..Default::default() }
}

/// max_i |F_i| and the elastic pressure of the Hertzian law (k = 1), by brute force.
fn brute_force(s: &State) -> (f64, f64) {
    let (fmax, pressure, _) = common::brute_force(s, |xi| xi * xi.sqrt());
    (fmax, pressure)
}

#[test]
fn hertzian_energy_is_conserved_without_damping() {
    // An overlapping random packing at phi = 0.7 with random velocities, eta = 0, no shear:
    // E = K + (2/5) sum xi^(5/2) stays put only if the force is its gradient. A force or an
    // energy off by a constant factor (1/2 for 2/5, say) moves E by the energy exchanged,
    // about 10 % of E here.
    let mut s = random_packing(400, 0.7, 3);
    let mut rng = Stream::new(4);
    for u in s.vel.iter_mut() {
        *u = DVec3::new(rng.symmetric(), rng.symmetric(), rng.symmetric()) * 0.05;
    }
    let mut nl = NeighborList::new(&mut s, 0.3).unwrap();
    let law = SpringDashpot { damping: 0.0, ..hertz() };
    let field =
        ForceField { law, shear_rate: 0.0, damped: true, drag: 0.0, dt: 0.0, dilation_rate: 0.0 };
    let integ = ShearIntegrator { dt: 0.01, rate: 0.0, mass: 0.5, dynamics: Dynamics::Paper };
    let mut per = Scratch::default();
    forces::compute::<false>(&mut s, &nl, &field, &mut per);
    let (mut energies, mut potentials) = (Vec::new(), Vec::new());
    for _ in 0..20000 {
        integ.first_half(&mut s, &mut nl, 0.0);
        nl.update(&mut s).unwrap();
        let sums = forces::compute::<true>(&mut s, &nl, &field, &mut per);
        integ.second_half(&mut s);
        let u = Observables::from_sums(&s, &sums, 0.5).energy * s.len() as f64;
        let k: f64 = s.vel.iter().map(|v| 0.25 * v.length_squared()).sum();
        energies.push(k + u);
        potentials.push(u);
    }
    let e0 = energies[0];
    let worst = energies.iter().map(|e| (e - e0).abs()).fold(0.0, f64::max);
    let exchanged = potentials.iter().fold(0.0f64, |a, &u| a.max(u))
        - potentials.iter().fold(f64::INFINITY, |a, &u| a.min(u));
    assert!(exchanged > 0.05 * e0, "potential energy moved by {exchanged:e} of {e0:e}");
    assert!(worst < 1e-4 * e0, "energy drift {worst:e} of {e0:e}");
}

#[test]
fn pressure_fire_with_hertz_reaches_its_target_by_brute_force() {
    for (p_t, seed) in [(1e-3, 3), (1e-5, 5)] {
        let mut s = random_packing(256, 0.64, seed);
        let mut nl = NeighborList::new(&mut s, 0.3).unwrap();
        let target = PressureTarget { pressure: p_t, tolerance: 1e-3, box_scale: 1.0 };
        let params = FireParams { max_iter: 3_000_000, ..Default::default() };
        minimize::fire_at_pressure(&mut s, &mut nl, &hertz(), &params, &target).unwrap();
        let (fmax, pressure) = brute_force(&s);
        assert!(fmax < 1e-9, "max|F| = {fmax} for P_t = {p_t}");
        assert!((pressure - p_t).abs() < 1e-3 * p_t, "P = {pressure} for P_t = {p_t}");
        // Above jamming phi - phi_J ∝ P^(2/3) for Hertz (results/hertz/pressure_scaling.json:
        // P = 0.38 (phi - phi_J)^1.55): at 1e-3 about 0.022 above phi_J ~ 0.644, at 1e-5
        // 0.0014; a harmonic force (P = 0.45 (phi - phi_J)^1.04) would sit at 0.646 for both.
        let phi = s.phi();
        let expect = if p_t > 1e-4 { 0.658..0.675 } else { 0.635..0.650 };
        assert!(expect.contains(&phi), "phi = {phi} at P_t = {p_t}");
    }
}

#[test]
fn hertzian_aqs_steps_converge_and_the_jamming_protocol_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let mut c = common::small_config(128, 0.66, 1e-3, 0.1);
    c.contact.law = Law::Hertz;
    common::quick_aqs(&mut c);
    let stop = std::sync::atomic::AtomicBool::new(false);
    let mut progress = |_p: softshear::run::Progress| {};
    let mut ctl =
        softshear::run::Control { stop: &stop, progress: &mut progress, halt_after_steps: None };
    let dir = tmp.path().join("aqs");
    softshear::run::aqs::run_aqs(&c, &dir, &mut ctl).unwrap();
    let table = std::fs::read_to_string(dir.join("aqs.csv")).unwrap();
    let head: Vec<&str> = table.lines().next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let (fm, p) = (col("fmax"), col("pressure_el"));
    let rows: Vec<Vec<f64>> =
        table.lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), 5, "gamma = 0 and four steps");
    for r in &rows {
        assert!(r[fm] < c.fire.force_tol, "max|F| = {} after a step", r[fm]);
        // Hertz at phi = 0.66: P ~ 4.7e-4 (results/hertz), ten times below the harmonic 4.8e-3.
        assert!((1e-4..2e-3).contains(&r[p]), "P = {}", r[p]);
    }
    // The recorded config names the law, and reads back as it.
    let written = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    assert!(written.contains("law = \"hertz\""));
    let mut j = c.clone();
    common::quick_jamming(&mut j);
    let dir = tmp.path().join("jamming");
    let out = softshear::run::jamming::run_jamming_point(&j, &dir, &mut ctl).unwrap();
    let s = match out {
        softshear::run::Outcome::Completed(s) => s,
        _ => panic!("not completed"),
    };
    // P_t = 1e-2 is far above jamming: for Hertz phi - phi_J = (1e-2 / 0.38)^(2/3) = 0.09.
    assert!((0.70..0.78).contains(&s.phi_j.mean), "phi = {:?}", s.phi_j);
}

#[test]
fn friction_on_hertz_resumes_with_the_same_bits_on_any_thread_count() {
    let tmp = tempfile::tempdir().unwrap();
    let n = softshear::parallel::PARALLEL_MIN_PARTICLES;
    let mut c = common::small_config(n, 0.66, 1e-2, 0.2);
    c.contact.friction = 0.3;
    c.contact.law = Law::Hertz;
    c.output.series_every = 0.01;
    // As a user writes it: the law, no dashpot.
    let mut table: toml::Table = c.to_toml().parse().unwrap();
    table["contact"].as_table_mut().unwrap().remove("damping");
    let cfg = Config::from_toml(&table.to_string(), &[]).unwrap();
    let whole = common::whole_equals_resumed_on_two_threads(&cfg, tmp.path());
    // Neither damping nor restitution given: the Hertzian e = 0, eta = sqrt(6) sqrt(m k / 2)
    // (docs/model.md §2.4).
    let eta = cfg.contact.damping;
    let want = softshear::contact::HERTZ_CRITICAL_ALPHA * (0.5 * cfg.system.mass).sqrt();
    assert!((eta - want).abs() < 1e-12, "eta = {eta}, want {want}");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(whole.join("summary.json")).unwrap()).unwrap();
    let sliding = summary["sliding_fraction"].as_f64().unwrap();
    assert!(sliding > 0.0 && sliding < 1.0, "sliding fraction {sliding}");
}
