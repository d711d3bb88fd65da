//! Pressure-controlled FIRE (enthalpy minimisation, docs/model.md §4.3 (a)) and the jamming-point
//! protocol on a small system.

use crate::common;

use softshear::contact::SpringDashpot;
use softshear::minimize::{self, FireParams, PressureTarget};
use softshear::neighbor::NeighborList;
use softshear::prepare::random_packing;

/// max_i |F_i| and the elastic pressure of the harmonic law (k = 1), by brute force.
fn brute_force(s: &softshear::state::State) -> (f64, f64) {
    let (fmax, pressure, _) = common::brute_force(s, |xi| xi);
    (fmax, pressure)
}

fn relax(s: &mut softshear::state::State, nl: &mut NeighborList, p_t: f64) -> f64 {
    let target = PressureTarget { pressure: p_t, tolerance: 1e-3, box_scale: 1.0 };
    let params = FireParams { max_iter: 3_000_000, ..Default::default() };
    minimize::fire_at_pressure(s, nl, &SpringDashpot::default(), &params, &target)
        .unwrap_or_else(|e| panic!("P_t = {p_t}: {e}"));
    let (fmax, pressure) = brute_force(s);
    assert!(fmax < 1e-9, "max|F| = {fmax} for P_t = {p_t}");
    assert!((pressure - p_t).abs() < 1e-3 * p_t, "P = {pressure} for P_t = {p_t}");
    s.phi()
}

#[test]
fn pressure_fire_reaches_target_from_random_starts() {
    for p_t in [1e-3, 1e-5] {
        let mut s = random_packing(256, 0.64, 3);
        let mut nl = NeighborList::new(&mut s, 0.3).unwrap();
        let phi = relax(&mut s, &mut nl, p_t);
        assert!((0.62..0.68).contains(&phi), "phi = {phi} at P_t = {p_t}");
    }
}

#[test]
fn phi_falls_as_the_same_packing_is_decompressed() {
    // Independent random starts land in different basins (phi_J scatters by ~0.003 at this
    // size), so monotonicity is checked along one packing: 1e-3 -> 1e-4 -> 1e-5.
    let mut s = random_packing(256, 0.66, 4);
    let mut nl = NeighborList::new(&mut s, 0.3).unwrap();
    let phis: Vec<f64> = [1e-3, 1e-4, 1e-5].iter().map(|&p| relax(&mut s, &mut nl, p)).collect();
    assert!(phis[0] > phis[1] && phis[1] > phis[2], "phi(P) = {phis:?}");
}

/// The AQS step's affine shear by `gamma` (docs/model.md §4.2).
fn shear(s: &mut softshear::state::State, nl: &mut NeighborList, gamma: f64) {
    let y0 = 0.5 * s.space.l;
    for p in s.pos.iter_mut() {
        p.x += gamma * (p.y - y0);
    }
    s.space.strain += gamma;
    nl.update(s).unwrap();
}

/// L-BFGS (docs/model.md §5.3) against FIRE on the same minimum: a FIRE minimum, then a small
/// affine shear (1e-6, well inside the elastic branch at this pressure), relaxed by each.
/// Both must meet the tolerances and land on the same configuration, at fixed volume and
/// under pressure control.
#[test]
fn lbfgs_and_fire_relax_a_small_shear_step_to_the_same_minimum() {
    use minimize::FireVariant;
    let law = SpringDashpot::default();
    let target = PressureTarget { pressure: 1e-3, tolerance: 1e-3, box_scale: 1.0 };
    for seed in [5, 6, 7] {
        let mut s = random_packing(128, 0.66, seed);
        let mut nl = NeighborList::new(&mut s, 0.3).unwrap();
        minimize::fire_at_pressure(&mut s, &mut nl, &law, &FireParams::default(), &target).unwrap();
        for pressure in [None, Some(target)] {
            let mut ends = Vec::new();
            for variant in [FireVariant::Fire, FireVariant::Lbfgs] {
                let (mut s, mut nl) = (s.clone(), nl.clone());
                shear(&mut s, &mut nl, 1e-6);
                let params = FireParams { variant, ..Default::default() };
                let r = match pressure {
                    None => minimize::fire(&mut s, &mut nl, &law, &params),
                    Some(t) => minimize::fire_at_pressure(&mut s, &mut nl, &law, &params, &t),
                }
                .unwrap_or_else(|e| panic!("{variant:?}: {e}"));
                assert!(r.fmax < 1e-9, "{variant:?}: max|F| = {}", r.fmax);
                if let Some(t) = pressure {
                    assert!(
                        (r.pressure - t.pressure).abs() < 1e-3 * t.pressure,
                        "{variant:?}: P = {}",
                        r.pressure
                    );
                }
                let mut by_id: Vec<_> = s.id.iter().zip(&s.pos).map(|(i, p)| (*i, *p)).collect();
                by_id.sort_by_key(|x| x.0);
                ends.push((s.space.l, r.energy, r.iterations, by_id));
            }
            let (fire, lbfgs) = (&ends[0], &ends[1]);
            // max|F| < 1e-9 against contact stiffnesses ~ 1 and the softest modes: a few 1e-7.
            let worst = fire.3.iter().zip(&lbfgs.3).map(|(a, b)| {
                let d = a.1 - b.1;
                // Through the boundary, positions may differ by a box vector.
                let l = fire.0;
                (d - (d / l).round() * l).length()
            });
            let worst = worst.fold(0.0f64, f64::max);
            assert!(worst < 1e-6, "{pressure:?}: positions differ by {worst}");
            assert!(
                (fire.0 - lbfgs.0).abs() < 1e-9 * fire.0,
                "{pressure:?}: L {} vs {}",
                fire.0,
                lbfgs.0
            );
            assert!(
                (fire.1 - lbfgs.1).abs() < 1e-6 * fire.1,
                "{pressure:?}: U {} vs {}",
                fire.1,
                lbfgs.1
            );
        }
    }
}

#[test]
fn lbfgs_reaches_the_target_pressure_from_random_starts() {
    let target = PressureTarget { pressure: 1e-5, tolerance: 1e-3, box_scale: 1.0 };
    let params = FireParams { variant: minimize::FireVariant::Lbfgs, ..Default::default() };
    let mut s = random_packing(256, 0.64, 3);
    let mut nl = NeighborList::new(&mut s, 0.3).unwrap();
    let r =
        minimize::fire_at_pressure(&mut s, &mut nl, &SpringDashpot::default(), &params, &target)
            .unwrap();
    let (fmax, pressure) = brute_force(&s);
    assert!(fmax < 1e-9 && (pressure - 1e-5).abs() < 1e-8, "{r:?}: {fmax}, {pressure}");
    assert!((0.62..0.66).contains(&s.phi()), "phi = {}", s.phi());
}

mod jamming {
    use softshear::config::Config;
    use softshear::run::jamming::{run_jamming_point, run_jamming_samples, JammingSummary};
    use softshear::run::{Control, Outcome};
    use std::path::Path;
    use std::sync::atomic::AtomicBool;

    /// A shortened protocol: N particles from a random start at phi = 0.64, two samples,
    /// sheared to `strain` and averaged over gamma >= `average_from`.
    fn cfg(n: usize, strain: f64, average_from: f64) -> Config {
        let mut cfg = Config::default();
        cfg.system.n = n;
        cfg.system.phi = 0.64;
        cfg.jamming.samples = 2;
        cfg.jamming.strain = strain;
        cfg.jamming.average_from = average_from;
        cfg
    }

    fn go(cfg: &Config, dir: &Path, halt: Option<u64>) -> Outcome<JammingSummary> {
        go_counting(cfg, dir, halt).0
    }

    /// [`go`], also returning the last progress report as (AQS steps done, total).
    fn go_counting(
        cfg: &Config,
        dir: &Path,
        halt: Option<u64>,
    ) -> (Outcome<JammingSummary>, (u64, u64)) {
        let stop = AtomicBool::new(false);
        let mut last = (0, 0);
        let mut progress = |p: softshear::run::Progress| last = (p.step, p.total_steps);
        let mut ctl = Control { stop: &stop, progress: &mut progress, halt_after_steps: halt };
        let out = run_jamming_point(cfg, dir, &mut ctl).unwrap();
        (out, last)
    }

    #[test]
    fn jamming_point_small_system_lands_near_paper_and_above_isotropic() {
        // N = 256, two samples, shortened protocol (gamma to 0.1, average over gamma >= 0.05;
        // the paper shears to 1 and averages from 0.5). Paper: phi_J = 0.6461 at larger N.
        let cfg = cfg(256, 0.1, 0.05);
        let tmp = tempfile::tempdir().unwrap();
        let s = match go(&cfg, tmp.path(), None) {
            Outcome::Completed(s) => s,
            _ => panic!("not completed"),
        };
        // results/jamming_n256 (the full protocol, 20 samples): phi_J = 0.6433 +- 0.0002, its
        // samples spread by 0.001 (seeds 1 and 2: 0.6429, 0.6445). Two samples of the
        // shortened protocol stay within 0.003 of it.
        let (n256, tol) = (0.6433, 0.003);
        assert!((s.phi_j.mean - n256).abs() < tol, "phi_J = {:?}", s.phi_j);
        assert!(
            s.phi_j.mean > s.phi_isotropic.mean,
            "sheared {:?} must exceed isotropic {:?}",
            s.phi_j,
            s.phi_isotropic
        );
        for smp in &s.samples {
            // Isostatic contact network without rattlers: z_nr ~ 2d = 6 (docs/model.md §10: 6.0-6.15).
            assert!((6.0..=6.15).contains(&smp.z_nr_final), "z_nr = {}", smp.z_nr_final);
        }
        let table = std::fs::read_to_string(tmp.path().join("phi_gamma.csv")).unwrap();
        assert_eq!(table.lines().count(), 1 + 2 * 101, "header + 2 samples x 101 states");
        // A rerun finds the finished run and does nothing.
        assert!(matches!(go(&cfg, tmp.path(), None), Outcome::AlreadyDone));
    }

    #[test]
    fn an_interrupted_sample_resumes_from_its_checkpoint_with_the_same_bits() {
        let cfg = cfg(128, 0.02, 0.01);
        let straight = tempfile::tempdir().unwrap();
        assert!(matches!(go(&cfg, straight.path(), None), Outcome::Completed(_)));
        let broken = tempfile::tempdir().unwrap();
        let (out, (done, total)) = go_counting(&cfg, broken.path(), Some(10));
        assert!(matches!(out, Outcome::Interrupted { .. }));
        // Progress counts AQS steps over both samples (20 each at gamma 0.02, step 1e-3).
        assert_eq!((done, total), (20, 40));
        for k in 0..2 {
            let ck = broken.path().join(format!("samples/{k:03}.ckpt.json"));
            assert!(ck.exists(), "sample {k} left no checkpoint");
            assert!(!broken.path().join(format!("samples/{k:03}.json")).exists());
        }
        let (out, (done, total)) = go_counting(&cfg, broken.path(), None);
        assert!(matches!(out, Outcome::Completed(_)));
        assert_eq!((done, total), (40, 40), "a resumed run counts the checkpointed steps");
        assert!(!broken.path().join("samples/000.ckpt.json").exists(), "checkpoint kept");
        let table = |d: &Path| std::fs::read(d.join("phi_gamma.csv")).unwrap();
        assert_eq!(table(straight.path()), table(broken.path()));
    }

    #[test]
    fn lbfgs_steps_resume_with_the_same_bits_and_keep_the_isotropic_start() {
        let mut cfg = cfg(128, 0.02, 0.01);
        let fire = tempfile::tempdir().unwrap();
        assert!(matches!(go(&cfg, fire.path(), Some(1)), Outcome::Interrupted { .. }));
        cfg.jamming.step_minimizer = Some(softshear::minimize::FireVariant::Lbfgs);
        let straight = tempfile::tempdir().unwrap();
        let s = match go(&cfg, straight.path(), None) {
            Outcome::Completed(s) => s,
            _ => panic!("not completed"),
        };
        assert!((0.62..0.67).contains(&s.phi_j.mean), "phi_J = {:?}", s.phi_j);
        let broken = tempfile::tempdir().unwrap();
        assert!(matches!(go(&cfg, broken.path(), Some(7)), Outcome::Interrupted { .. }));
        assert!(matches!(go(&cfg, broken.path(), None), Outcome::Completed(_)));
        let table = |d: &Path| std::fs::read(d.join("phi_gamma.csv")).unwrap();
        assert_eq!(table(straight.path()), table(broken.path()));
        // The isotropic start is FIRE's (fire.variant) whatever the steps use: its state is
        // the first row of each sample's table.
        let first = |d: &Path| std::fs::read_to_string(d.join("samples/000.ckpt.json")).unwrap();
        let start_phi = |text: String| -> f64 {
            let v: serde_json::Value = serde_json::from_str(&text).unwrap();
            v["rows"][0]["phi"].as_f64().unwrap()
        };
        let lbfgs = tempfile::tempdir().unwrap();
        assert!(matches!(go(&cfg, lbfgs.path(), Some(1)), Outcome::Interrupted { .. }));
        assert_eq!(start_phi(first(fire.path())), start_phi(first(lbfgs.path())));
        // The key is written only when given, so configs without it read and write as before.
        assert!(!Config::default().to_toml().contains("step_minimizer"));
        assert!(cfg.to_toml().contains("step_minimizer = \"lbfgs\""));
    }

    #[test]
    fn a_stop_before_a_sample_begins_leaves_it_unstarted() {
        // A stop (Ctrl-C) must not start further samples' initial minimisations, which for
        // N = 1000 take a minute each and would delay the exit by the whole pending list.
        let cfg = cfg(128, 0.02, 0.01);
        let tmp = tempfile::tempdir().unwrap();
        let stop = AtomicBool::new(true);
        let mut progress = |_p: softshear::run::Progress| {};
        let mut ctl = Control { stop: &stop, progress: &mut progress, halt_after_steps: None };
        let out = run_jamming_point(&cfg, tmp.path(), &mut ctl).unwrap();
        assert!(matches!(out, Outcome::Interrupted { .. }));
        let started = std::fs::read_dir(tmp.path().join("samples")).unwrap().count();
        assert_eq!(started, 0, "samples began after the stop");
    }

    fn go_samples(
        cfg: &Config,
        dir: &Path,
        which: std::ops::Range<usize>,
    ) -> Outcome<JammingSummary> {
        let stop = AtomicBool::new(false);
        let mut progress = |_p: softshear::run::Progress| {};
        let mut ctl = Control { stop: &stop, progress: &mut progress, halt_after_steps: None };
        run_jamming_samples(cfg, dir, &mut ctl, which).unwrap()
    }

    #[test]
    fn samples_split_over_processes_give_the_unsplit_result() {
        // What the elements of a Slurm array do: each computes its own samples in one --out,
        // and the one that completes the last writes the table and the summary.
        let cfg = cfg(128, 0.02, 0.01);
        let whole = tempfile::tempdir().unwrap();
        let Outcome::Completed(all) = go(&cfg, whole.path(), None) else { panic!("not completed") };
        let split = tempfile::tempdir().unwrap();
        let first = go_samples(&cfg, split.path(), 1..2);
        assert!(matches!(first, Outcome::Partial { done: 1, total: 2 }));
        assert!(!split.path().join("summary.json").exists(), "summary before every sample");
        let Outcome::Completed(parts) = go_samples(&cfg, split.path(), 0..1) else {
            panic!("the last sample did not complete the run")
        };
        let table = |d: &Path| std::fs::read(d.join("phi_gamma.csv")).unwrap();
        assert_eq!(table(whole.path()), table(split.path()));
        assert_eq!(all.phi_j, parts.phi_j);
        assert_eq!(parts.samples.len(), 2);
        assert!(matches!(go_samples(&cfg, split.path(), 0..2), Outcome::AlreadyDone));
    }

    #[test]
    fn a_sample_locked_by_a_live_process_is_left_to_it() {
        let cfg = cfg(128, 0.02, 0.01);
        let tmp = tempfile::tempdir().unwrap();
        let samples = tmp.path().join("samples");
        std::fs::create_dir_all(&samples).unwrap();
        // pid 1 (init) on this host is alive for as long as the test runs.
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap();
        std::fs::write(samples.join("001.lock"), format!("{} 1", host.trim())).unwrap();
        let out = go(&cfg, tmp.path(), None);
        assert!(matches!(out, Outcome::Partial { done: 1, total: 2 }));
        assert!(samples.join("000.json").exists());
        assert!(!samples.join("001.json").exists() && !samples.join("001.ckpt.json").exists());
        std::fs::remove_file(samples.join("001.lock")).unwrap();
        assert!(matches!(go(&cfg, tmp.path(), None), Outcome::Completed(_)));
    }

    #[test]
    fn samples_outside_the_run_are_refused_before_anything_is_written() {
        let cfg = cfg(128, 0.02, 0.01);
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("out");
        let stop = AtomicBool::new(false);
        let mut progress = |_p: softshear::run::Progress| {};
        let mut ctl = Control { stop: &stop, progress: &mut progress, halt_after_steps: None };
        let Err(err) = run_jamming_samples(&cfg, &dir, &mut ctl, 1..3) else {
            panic!("samples 1-2 of 2 accepted")
        };
        let err = err.to_string();
        assert!(err.contains("samples: 1-2 is outside 0-1 (jamming.samples = 2)"), "{err}");
        assert!(!dir.exists());
    }
}
