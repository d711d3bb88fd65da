//! Polydisperse mixtures and volume masses (docs/model.md §1.1): the packing has the
//! requested phi from its own radii, FIRE relaxes it to a force balance checked by brute
//! force, a run gives the same bits whole on one thread and resumed on two, the species
//! columns split the sizes, and unequal masses collide as two-body mechanics says.

use crate::common;

use glam::DVec3;
use softshear::contact::SpringDashpot;
use softshear::forces::{self, ForceField, Scratch};
use softshear::integrate::{Dynamics, ShearIntegrator};
use softshear::minimize::Watch;
use softshear::neighbor::NeighborList;
use softshear::sizes::{Distribution, Masses};
use softshear::space::LeesEdwardsBox;
use softshear::state::State;
use std::f64::consts::PI;
use std::sync::atomic::AtomicBool;

fn polydisperse(dist: Distribution, delta: f64) -> softshear::config::Config {
    let mut c = common::small_config(400, 0.70, 1e-3, 0.05);
    c.system.sizes = dist;
    c.system.polydispersity = delta;
    c.system.seed = 4;
    c.fire.force_tol = 1e-10;
    c.output.series_every = 1e-3;
    c
}

#[test]
fn a_polydisperse_packing_has_its_phi_and_relaxes_to_a_force_balance() {
    for (dist, delta) in [(Distribution::Uniform, 0.2), (Distribution::Lognormal, 0.3)] {
        let cfg = polydisperse(dist, delta);
        cfg.validate().unwrap();
        let stop = AtomicBool::new(false);
        let mut report = |_: u64, _: f64| {};
        let watch = Watch { stop: &stop, report: &mut report };
        let (s, _, prep) = softshear::prepare::start(&cfg, watch).unwrap();
        assert!((prep.phi - 0.70).abs() < 1e-12, "{dist:?}: phi {}", prep.phi);
        let d: Vec<f64> = s.radius.iter().map(|r| 2.0 * r).collect();
        let mean = d.iter().sum::<f64>() / d.len() as f64;
        let sd = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / d.len() as f64).sqrt();
        // 400 draws: delta within 15 % of the target, the mean within 0.05.
        assert!((sd / mean / delta - 1.0).abs() < 0.15, "{dist:?}: delta {}", sd / mean);
        assert!((mean - 1.0).abs() < 0.05, "{dist:?}: mean {mean}");
        // Brute force over every pair: the relaxed forces balance to the tolerance, and the
        // packing above jamming has contacts between particles of every size.
        let (fmax, _, _) = common::brute_force(&s, |xi| xi);
        let contacts = common::brute_contacts(&s);
        assert!(fmax < 1e-9, "{dist:?}: max |F| {fmax}");
        assert!(contacts.len() > 2 * s.len(), "{dist:?}: {} contacts", contacts.len());
    }
}

#[test]
fn a_polydisperse_run_with_volume_masses_has_the_same_bits_on_one_and_two_threads() {
    let tmp = tempfile::tempdir().unwrap();
    let mut cfg = polydisperse(Distribution::Lognormal, 0.2);
    cfg.system.masses = Masses::Volume;
    // The lightest particles, a fraction of the mean mass, overdamp the dashpot: the
    // step must shrink with it, and the config check says so.
    assert!(cfg.validate().unwrap_err().to_string().contains("lower shear.max_dt"));
    cfg.shear.max_dt = 0.02;
    let whole = common::whole_equals_resumed_on_two_threads(&cfg, tmp.path());
    // The config names the mixture it ran; the XYZ species split the sizes at mid-range.
    let toml = std::fs::read_to_string(whole.join("config.toml")).unwrap();
    assert!(toml.contains("sizes = \"lognormal\"") && toml.contains("masses = \"volume\""));
    let s = softshear::io::xyz::read(&whole.join("final.xyz")).unwrap();
    let split = s.species_split();
    let text = std::fs::read_to_string(whole.join("final.xyz")).unwrap();
    for (line, r) in text.lines().skip(2).zip(s.wrapped_by_id().iter().map(|row| row.3)) {
        let large = line.starts_with("He L");
        assert_eq!(large, 2.0 * r >= split, "{line}");
    }
    assert!(text.lines().skip(2).any(|l| l.starts_with("H S")));
    assert!(text.lines().skip(2).any(|l| l.starts_with("He L")));
}

#[test]
fn an_odd_polydisperse_packing_round_trips_through_xyz() {
    // A continuous mixture may have any N; its files must read back as a start, radii exact.
    let sizes = softshear::sizes::Sizes {
        distribution: Distribution::Uniform,
        delta: 0.2,
        ..softshear::sizes::Sizes::paper()
    };
    let s = softshear::prepare::random_packing_of(&sizes, 5, 0.3, 2);
    let back = softshear::io::xyz::parse(&softshear::io::xyz::frame(&s, None)).unwrap();
    assert_eq!(back.radius, s.radius);
    assert_eq!(back.space.l, s.space.l);
}

#[test]
fn the_paper_mixture_config_does_not_name_the_new_keys() {
    // A config of the paper's mixture serialises as before, so its hash and its directory's
    // identity do not change (the campaign's rule, docs/model.md §1.1).
    let c = softshear::config::Config::default();
    let toml = toml::to_string(&c).unwrap();
    for key in ["sizes", "size_ratio", "small_fraction", "polydispersity", "masses"] {
        assert!(!toml.contains(key), "{key} in\n{toml}");
    }
}

/// A head-on collision of two spheres of radii 0.5 and 0.7 with volume masses: momentum is
/// conserved, and the restitution is the linear spring-dashpot's for the pair's reduced mass
/// mu = m1 m2 / (m1 + m2): e = exp(-pi zeta / sqrt(1 - zeta^2)), zeta = eta / (2 sqrt(mu k))
/// (docs/model.md §2.1).
#[test]
fn unequal_masses_collide_with_the_reduced_mass_restitution_and_conserve_momentum() {
    let mut s = State::new(
        LeesEdwardsBox::new(10.0),
        vec![DVec3::new(4.0, 5.0, 5.0), DVec3::new(5.2, 5.0, 5.0)],
    );
    s.mass = softshear::sizes::masses(Masses::Volume, 0.5, &s.radius, 3);
    let (m1, m2) = (s.mass[0], s.mass[1]);
    assert!((m2 / m1 - 1.4f64.powi(3)).abs() < 1e-12);
    let v0 = 1e-2;
    // Zero total momentum: u1 = v0 m2 / (m1 + m2), u2 = -v0 m1 / (m1 + m2).
    s.vel[0] = DVec3::new(v0 * m2 / (m1 + m2), 0.0, 0.0);
    s.vel[1] = DVec3::new(-v0 * m1 / (m1 + m2), 0.0, 0.0);
    let eta = 0.2;
    let law = SpringDashpot { damping: eta, ..SpringDashpot::default() };
    let mut nl = NeighborList::new(&mut s, 0.3).unwrap();
    let field =
        ForceField { law, shear_rate: 0.0, damped: true, drag: 0.0, dt: 0.0, dilation_rate: 0.0 };
    // `mass` is ignored for a state with its own masses: a wrong value here would be used
    // by a path that ignored them.
    let integ = ShearIntegrator { dt: 1e-3, rate: 0.0, mass: 123.0, dynamics: Dynamics::Paper };
    let mut per = Scratch::default();
    forces::compute::<false>(&mut s, &nl, &field, &mut per);
    let mut touched = false;
    for _ in 0..100_000 {
        integ.first_half(&mut s, &mut nl, 0.0);
        nl.update(&mut s).unwrap();
        forces::compute::<false>(&mut s, &nl, &field, &mut per);
        integ.second_half(&mut s);
        let xi = 1.2 - s.space.min_image(s.pos[0] - s.pos[1]).length();
        touched |= xi > 0.0;
        if touched && xi < 0.0 {
            break;
        }
    }
    assert!(touched);
    let p = s.vel[0] * m1 + s.vel[1] * m2;
    assert!(p.length() < 1e-15, "momentum {p}");
    let mu = m1 * m2 / (m1 + m2);
    let zeta = eta / (2.0 * (mu * 1.0f64).sqrt());
    let e_expected = (-PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
    let e = -(s.vel[0] - s.vel[1]).x / v0;
    assert!((e / e_expected - 1.0).abs() < 0.01, "e = {e}, expected {e_expected}");
    // Equal masses (the mean, 0.5) would give a different e: the test tells them apart.
    let zeta_eq = eta / (2.0 * 0.25f64.sqrt());
    let e_eq = (-PI * zeta_eq / (1.0 - zeta_eq * zeta_eq).sqrt()).exp();
    assert!((e_eq / e_expected - 1.0).abs() > 0.05);
}
