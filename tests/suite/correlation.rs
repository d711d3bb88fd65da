//! Velocity correlations of a shear run (docs/model.md §6.6): the accumulated functions equal
//! a brute-force recomputation from the trajectory frames of the same steps, resume keeps
//! them exact, and a run that does not ask for them writes nothing new.

use crate::common::small_config;
use glam::DVec3;
use softshear::config::Config;
use softshear::correlation::{BIN, TUBE};
use softshear::io::xyz;
use softshear::run::{self, Outcome, Summary};
use softshear::state::State;
use std::path::Path;
use std::sync::atomic::AtomicBool;

use crate::common::shear as go;

fn config() -> Config {
    let mut c = small_config(256, 0.64, 1e-2, 0.2);
    c.shear.window = [0.1, 0.2];
    c.shear.max_strain_step = 1e-3;
    c.output.correlation_every = 0.01;
    c
}

/// Minimum image by search over the neighbouring images of the sheared lattice (independent
/// of the production rule).
fn min_image(s: &State, d: DVec3) -> DVec3 {
    let (l, off) = (s.space.l, s.space.offset());
    let mut best = d;
    for ny in -2..=2 {
        for nx in -2..=2 {
            for nz in -2..=2 {
                let c =
                    d - DVec3::new(nx as f64 * l + ny as f64 * off, ny as f64 * l, nz as f64 * l);
                if c.length_squared() < best.length_squared() {
                    best = c;
                }
            }
        }
    }
    best
}

fn csv(path: &Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect()
}

#[test]
fn the_correlations_equal_a_recomputation_from_the_trajectory() {
    let tmp = tempfile::tempdir().unwrap();
    let mut c = config();
    c.output.trajectory_every = c.output.correlation_every;
    assert!(matches!(go(&c, tmp.path(), None), Outcome::Completed(_)));
    let text = std::fs::read_to_string(tmp.path().join(run::TRAJECTORY)).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let n = c.system.n;
    let frames: Vec<State> = lines
        .chunks(n + 2)
        .map(|f| xyz::parse(&f.join("\n")).unwrap())
        .filter(|s| s.space.strain > 0.1 + 1e-9 && s.space.strain <= 0.2 + 1e-9)
        .collect();
    assert_eq!(frames.len(), 10, "samples at strains 0.11 ... 0.20");
    let bins = (0.5 * frames[0].space.l / BIN).ceil() as usize;
    let (mut full, mut full_n) = (vec![0.0; bins], vec![0u64; bins]);
    let (mut tr, mut tr_n) = (vec![0.0; bins], vec![0u64; bins]);
    let (mut u2, mut uy2, mut probes) = (0.0, 0.0, 0.0);
    for s in &frames {
        let r_max = 0.5 * s.space.l;
        for i in 0..n {
            u2 += s.vel[i].length_squared();
            uy2 += s.vel[i].y * s.vel[i].y;
            probes += 1.0;
            for j in (0..n).filter(|&j| j != i) {
                let d = min_image(s, s.pos[i] - s.pos[j]);
                if d.length() < r_max {
                    let b = (d.length() / BIN) as usize;
                    full[b] += s.vel[i].dot(s.vel[j]);
                    full_n[b] += 1;
                }
                if d.y.abs() < TUBE && d.z.abs() < TUBE && d.x.abs() < r_max {
                    let b = (d.x.abs() / BIN) as usize;
                    tr[b] += s.vel[i].y * s.vel[j].y;
                    tr_n[b] += 1;
                }
            }
        }
    }
    let rows = csv(&tmp.path().join("velocity_correlation.csv"));
    assert_eq!(rows.len(), bins);
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * (a.abs() + b.abs()) + 1e-12;
    for (b, r) in rows.iter().enumerate() {
        assert_eq!((r[3] as u64, r[4] as u64), (full_n[b], tr_n[b]), "pair counts, bin {b}");
        if full_n[b] > 0 {
            assert!(close(r[1], full[b] / full_n[b] as f64 / (u2 / probes)), "C bin {b}");
        }
        if tr_n[b] > 0 {
            assert!(close(r[2], tr[b] / tr_n[b] as f64 / (uy2 / probes)), "C_perp bin {b}");
        }
    }
    // Neighbours at contact move together more than particles half a box apart.
    let near: f64 = rows.iter().filter(|r| r[0] < 1.5 && r[3] > 0.0).map(|r| r[1]).sum::<f64>();
    let far: f64 =
        rows.iter().filter(|r| r[0] > 3.0 && r[3] > 0.0).map(|r| r[1].abs()).sum::<f64>();
    assert!(near > 0.0 && near / 5.0 > far / rows.iter().filter(|r| r[0] > 3.0).count() as f64);
    let s: Summary = run::read_json(&tmp.path().join(run::SUMMARY)).unwrap();
    assert_eq!(s.velocity_correlation.unwrap().samples, 10);
}

#[test]
fn a_resumed_run_accumulates_the_same_correlations() {
    let tmp = tempfile::tempdir().unwrap();
    let (whole, part) = (tmp.path().join("whole"), tmp.path().join("part"));
    let c = config();
    go(&c, &whole, None);
    // Halted inside the window, between correlation samples.
    assert!(matches!(go(&c, &part, Some(150)), Outcome::Interrupted { .. }));
    assert!(matches!(go(&c, &part, None), Outcome::Completed(_)));
    let f = "velocity_correlation.csv";
    assert_eq!(std::fs::read(whole.join(f)).unwrap(), std::fs::read(part.join(f)).unwrap());
    // Without the key, no file and no summary field: today's outputs.
    let plain = tmp.path().join("plain");
    let mut c = config();
    c.output.correlation_every = 0.0;
    go(&c, &plain, None);
    assert!(!plain.join(f).exists());
    let text = std::fs::read_to_string(plain.join(run::SUMMARY)).unwrap();
    assert!(!text.contains("velocity_correlation"));
}

#[test]
fn a_sweep_collects_xi_with_its_error_over_seeds() {
    use softshear::sweep::{self, collect};
    let tmp = tempfile::tempdir().unwrap();
    let plan = tmp.path().join("xi.toml");
    std::fs::write(
        &plan,
        "[set]\n\"system.n\" = 256\n\"system.phi\" = 0.64\n\"shear.rate\" = 1e-2\n\
         \"shear.strain\" = 0.3\n\"shear.window\" = [0.1, 0.3]\n\"shear.max_strain_step\" = 1e-3\n\
         \"output.correlation_every\" = 0.01\n[grid]\n\"system.seed\" = [1, 2, 3]\n",
    )
    .unwrap();
    let dir = tmp.path().join("s");
    let t = sweep::create(&plan, &dir).unwrap();
    let none = AtomicBool::new(false);
    assert_eq!(sweep::run_local(&dir, 2, &none, &|_| {}).unwrap().failed, 0);
    let c = collect::collect(&dir).unwrap();
    let xi: Vec<f64> = t
        .tasks
        .iter()
        .map(|t| {
            let s: Summary = run::read_json(&sweep::task_dir(&dir, t).join(run::SUMMARY)).unwrap();
            s.velocity_correlation.unwrap().xi
        })
        .filter(|x| x.is_finite())
        .collect();
    assert!(!xi.is_empty(), "no task found a length");
    let row = c.ensemble[0].xi.expect("an xi column");
    assert!((row.mean - xi.iter().sum::<f64>() / xi.len() as f64).abs() < 1e-12);
    let header = std::fs::read_to_string(dir.join("collect/ensemble.csv")).unwrap();
    assert!(header.lines().next().unwrap().contains(",xi,xi_se,xi_lo,xi_hi,phi_measured"));
}
