//! Disks in the plane (`system.dimension = 2`, docs/model.md §16): the packing, the stress
//! normalisation per area, the rattler rule d + 1 = 3, the 2D cell grid, the plane kept
//! exactly (every z component zero, with friction too), the files, and the jamming range of
//! the 2D mixture.

use crate::common;

use crate::common::{brute_contacts, small_config};
use glam::DVec3;
use softshear::config::Config;
use softshear::contact::SpringDashpot;
use softshear::forces::{self, ForceField, Scratch};
use softshear::minimize;
use softshear::neighbor::NeighborList;
use softshear::observe::{z_without_rattlers, Observables};
use softshear::prepare::random_packing_of;
use softshear::sizes::Sizes;
use softshear::space::LeesEdwardsBox;
use softshear::state::State;

fn config_2d(n: usize, phi: f64, rate: f64, strain: f64) -> Config {
    let mut c = small_config(n, phi, rate, strain);
    c.system.dimension = 2;
    c
}

#[test]
fn a_2d_packing_lies_in_the_plane_at_its_area_fraction() {
    let (n, phi) = (1000, 0.84);
    let s = random_packing_of(&Sizes::paper_2d(), n, phi, 3);
    assert!(s.space.is_planar());
    assert!(s.pos.iter().all(|p| p.z == 0.0 && p.x >= 0.0 && p.y >= 0.0));
    // physics spec §16: L = sqrt(N pi (1 + 1.96) / (8 phi)) in units of d.
    let l = (n as f64 * std::f64::consts::PI * (1.0 + 1.96) / (8.0 * phi)).sqrt();
    assert!((s.space.l / l - 1.0).abs() < 1e-14, "{} vs {l}", s.space.l);
    assert!((s.phi() - phi).abs() < 1e-12);
    assert_eq!(s.space.volume(), s.space.l * s.space.l);
}

/// An n x n square lattice of equal disks (radius 1/2) at spacing a < 1, in its square box.
fn square_lattice(n: usize, a: f64) -> State {
    let mut pos = Vec::new();
    for i in 0..n {
        for j in 0..n {
            pos.push(DVec3::new((i as f64 + 0.5) * a, (j as f64 + 0.5) * a, 0.0));
        }
    }
    let mut s = State::new(LeesEdwardsBox::of_dimension(n as f64 * a, 2), pos);
    s.radius.iter_mut().for_each(|r| *r = 0.5);
    s
}

#[test]
fn the_square_lattice_has_the_analytic_pressure_per_area_and_four_contacts() {
    // Each disk touches 4 neighbours with overlap xi = 1 - a, force k xi: 2N contacts with
    // f . r = k xi a over the area N a^2, so P = (1 / 2A) sum f . r = k xi / a; sigma = 0.
    let (n, a) = (8, 0.98);
    let mut s = square_lattice(n, a);
    let nl = NeighborList::new(&mut s, 0.3).unwrap();
    let law = SpringDashpot::default();
    let mut per = Scratch::default();
    let sums = forces::compute::<true>(&mut s, &nl, &ForceField::undamped(law), &mut per);
    let o = Observables::from_sums(&s, &sums, 0.5);
    let xi = 1.0 - a;
    assert!((o.pressure_el / (law.stiffness * xi / a) - 1.0).abs() < 1e-12, "{}", o.pressure_el);
    assert!(o.sigma_el.abs() < 1e-15, "{}", o.sigma_el);
    assert_eq!(sums.contacts, 4 * (n * n) as u64);
    assert!(s.force.iter().all(|f| f.length() < 1e-14), "the lattice is balanced");
    // The mean of sigma_i is sigma (the area normalisation of §16).
    let sigma_i = Observables::sigma_i(&s, &per);
    let mean = sigma_i.iter().sum::<f64>() / sigma_i.len() as f64;
    assert!((mean - o.sigma_el).abs() < 1e-15);
    assert_eq!(z_without_rattlers(&s, &nl, &law), (4.0, 0));
    // Shrink one disk out of contact: its four neighbours keep 3 contacts, enough for a disk
    // (d + 1 = 3), so only the shrunk one is a rattler; spheres would need 4 and cascade.
    s.radius[27] = 0.2;
    let nl = NeighborList::new(&mut s, 0.3).unwrap();
    let (z, rattlers) = z_without_rattlers(&s, &nl, &law);
    assert_eq!(rattlers, 1);
    let kept = (n * n - 1) as f64;
    assert!((z - (4.0 * kept - 4.0) / kept).abs() < 1e-12, "{z}");
}

#[test]
fn a_2d_shear_run_stays_in_the_plane_with_and_without_friction() {
    for mu in [0.0, 0.5] {
        let tmp = tempfile::tempdir().unwrap();
        let mut cfg = config_2d(256, 0.86, 1e-2, 0.05);
        cfg.contact.friction = mu;
        cfg.output.correlation_every = 0.01;
        cfg.validate().unwrap();
        common::shear(&cfg, tmp.path(), None);
        let text = std::fs::read_to_string(tmp.path().join("final.xyz")).unwrap();
        assert!(text.lines().nth(1).unwrap().contains("pbc=\"T T F\""));
        let s = softshear::io::xyz::parse(&text).unwrap();
        assert!(s.space.is_planar(), "a 2D file reads back as 2D");
        assert!(s.pos.iter().chain(&s.vel).all(|v| v.z == 0.0), "mu = {mu}: left the plane");
        if mu > 0.0 {
            assert!(s.omega.iter().all(|w| w.x == 0.0 && w.y == 0.0), "disks spin about z only");
            assert!(s.omega.iter().any(|w| w.z != 0.0));
        }
        let summary: serde_json::Value =
            serde_json::from_slice(&std::fs::read(tmp.path().join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["config"]["system"]["dimension"], 2);
        // The velocity correlations sample the plane (docs/model.md §16).
        assert!(summary["velocity_correlation"]["samples"].as_u64().unwrap() >= 4);
        assert!(tmp.path().join("velocity_correlation.csv").exists());
        let z = summary["steady_state"]["z"]["mean"].as_f64().unwrap();
        // Above the 2D jamming point: more than the isostatic 2d = 4 contacts (rattlers in).
        assert!(z > 3.5 && z < 5.5, "mu = {mu}: <z> = {z}");
    }
}

#[test]
fn the_2d_force_loop_has_the_same_bits_in_any_number_of_blocks() {
    for mu in [0.0, 0.5] {
        // (Random overlaps, unrelaxed: the bits, not the physics, are under test.)
        let mut s = random_packing_of(&Sizes::paper_2d(), 6000, 0.86, 4);
        let nl = NeighborList::new(&mut s, 0.3).unwrap();
        let law = SpringDashpot { friction: mu, ..SpringDashpot::default() };
        let field =
            ForceField { shear_rate: 1e-3, damped: true, dt: 0.1, ..ForceField::undamped(law) };
        let mut results = Vec::new();
        for blocks in [1, 3] {
            let mut t = s.clone();
            let mut per = Scratch::default();
            let sums = forces::compute_in_blocks::<true>(&mut t, &nl, &field, &mut per, blocks);
            results.push((t.force, t.torque, sums));
        }
        assert_eq!(results[0], results[1], "mu = {mu}");
        assert!(results[0].0.iter().all(|f| f.z == 0.0));
        // ... and they are the brute-force forces of the same contacts.
        assert_eq!(brute_contacts(&s).len() as u64 * 2, results[0].2.contacts);
    }
}

#[test]
fn the_2d_mixture_jams_between_phi_080_and_088() {
    // O'Hern et al. 2003: phi_J ≈ 0.84 for this mixture of disks. Relaxed at 0.80 the packing
    // carries no pressure; at 0.88 it is jammed, with more than 2d = 4 contacts per disk
    // without rattlers (isostatic at J).
    let law = SpringDashpot::default();
    let mut fire = Config::default().fire;
    fire.force_tol = 1e-10;
    let relaxed = |phi: f64| {
        let mut s = random_packing_of(&Sizes::paper_2d(), 400, phi, 11);
        let mut nl = NeighborList::new(&mut s, 0.3).unwrap();
        minimize::fire(&mut s, &mut nl, &law, &fire).unwrap();
        let mut per = Scratch::default();
        let sums = forces::compute::<true>(&mut s, &nl, &ForceField::undamped(law), &mut per);
        let p = Observables::from_sums(&s, &sums, 0.5).pressure_el;
        (p, z_without_rattlers(&s, &nl, &law).0)
    };
    let (p_low, _) = relaxed(0.80);
    let (p_high, z_high) = relaxed(0.88);
    assert!(p_low < 1e-8, "P(0.80) = {p_low}");
    assert!(p_high > 1e-3, "P(0.88) = {p_high}");
    assert!(z_high > 4.0 && z_high < 5.5, "z_nr(0.88) = {z_high}");
}

#[test]
fn a_2d_config_keeps_its_key_and_a_3d_one_stays_without_it() {
    // A 3D config serialises as before (its run identity unchanged); a 2D one names itself.
    let three = toml::to_string(&Config::default()).unwrap();
    assert!(!three.contains("dimension"), "{three}");
    let two = toml::to_string(&config_2d(64, 0.8, 1e-3, 0.1)).unwrap();
    assert!(two.contains("dimension = 2"));
    let back: Config = toml::from_str(&two).unwrap();
    assert_eq!(back.system.dimension, 2);
}

#[test]
fn a_2d_checkpoint_box_round_trips_and_a_3d_one_keeps_its_bytes() {
    let b3 = LeesEdwardsBox::new(5.0);
    let j3 = serde_json::to_string(&b3).unwrap();
    assert!(!j3.contains("dimension"), "{j3}");
    let old: LeesEdwardsBox = serde_json::from_str(r#"{"l":5.0,"strain":0.25}"#).unwrap();
    assert_eq!(old.dimension, 3);
    let b2 = LeesEdwardsBox::of_dimension(5.0, 2);
    let back: LeesEdwardsBox = serde_json::from_str(&serde_json::to_string(&b2).unwrap()).unwrap();
    assert_eq!(back, b2);
}
