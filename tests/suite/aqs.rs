//! Athermal quasistatic shear: every step converged, each state a local energy minimum, stress
//! drops recorded, and checkpoint/resume exact.

use crate::common;

use glam::DVec3;
use softshear::config::Config;
use softshear::contact::SpringDashpot;
use softshear::forces::{self, ForceField, Scratch};
use softshear::neighbor::NeighborList;
use softshear::observe::Observables;
use softshear::rng::Stream;
use softshear::run::aqs::{run_aqs, AqsSummary};
use softshear::run::{self, Control, Outcome};
use std::path::Path;
use std::sync::atomic::AtomicBool;

fn cfg() -> Config {
    let mut c = Config::default();
    c.system.n = 128;
    c.system.phi = 0.66;
    c.aqs.strain_step = 1e-3;
    c.aqs.strain = 0.3;
    c.aqs.window = [0.1, 0.3];
    c
}

fn go(c: &Config, dir: &Path, halt: Option<u64>) -> Outcome<AqsSummary> {
    let stop = AtomicBool::new(false);
    let mut progress = |_p: run::Progress| {};
    let mut ctl = Control { stop: &stop, progress: &mut progress, halt_after_steps: halt };
    run_aqs(c, dir, &mut ctl).unwrap()
}

fn energy(s: &mut softshear::state::State) -> f64 {
    let nl = NeighborList::new(s, 0.3).unwrap();
    let field = ForceField::undamped(SpringDashpot::default());
    let sums = forces::compute::<true>(s, &nl, &field, &mut Scratch::default());
    Observables::from_sums(s, &sums, 1.0).energy
}

#[test]
fn aqs_steps_converge_to_local_minima_and_record_drops() {
    let tmp = tempfile::tempdir().unwrap();
    let c = cfg();
    let s = match go(&c, tmp.path(), None) {
        Outcome::Completed(s) => s,
        _ => panic!("not completed"),
    };
    let text = std::fs::read_to_string(tmp.path().join("aqs.csv")).unwrap();
    let rows: Vec<Vec<f64>> =
        text.lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), 301, "step 0 and 300 AQS steps");
    for r in &rows {
        assert!(r[8] < 1e-9, "step {} not converged: fmax {}", r[0], r[8]);
    }
    // The stress is the strain derivative of the energy along the minimised path,
    // dU/dgamma = V sigma_xy (docs/model.md §4.2), checked per step by the trapezoid rule:
    // an independent test of the sign and scale of sigma on the AQS path, and an energy
    // detector of plastic events (steps that release energy) that does not use the drop rule.
    let volume_per_particle =
        std::f64::consts::PI / 6.0 * (1.0 + 1.4f64.powi(3)) / 2.0 / c.system.phi;
    let mut elastic = 0;
    let mut events = Vec::new();
    for w in rows.windows(2) {
        let de = w[1][4] - w[0][4];
        let predicted = volume_per_particle * 0.5 * (w[0][2] + w[1][2]) * (w[1][1] - w[0][1]);
        let released = predicted - de;
        if released.abs() < 0.02 * predicted.abs() + 1e-9 {
            elastic += 1;
        } else if released > 1e-7 {
            events.push((w[1][1], w[0][2] - w[1][2]));
        }
    }
    assert!(elastic >= rows.len() * 3 / 4, "only {elastic} of {} steps elastic", rows.len() - 1);
    assert!(events.len() >= 5, "plastic events by energy: {events:?}");
    // Every event in which the stress fell is a recorded drop of that size at that strain.
    let drops_csv = std::fs::read_to_string(tmp.path().join("drops.csv")).unwrap();
    let drops: Vec<(f64, f64)> = drops_csv
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|v| v.parse().unwrap()).collect();
            (v[0], v[1])
        })
        .collect();
    assert_eq!(drops.len(), s.drops.count);
    let falling: Vec<_> = events.iter().filter(|e| e.1 > 0.0).collect();
    assert!(falling.len() >= 5);
    for (strain, size) in falling {
        let hit = drops.iter().find(|d| (d.0 - strain).abs() < 1e-9);
        assert!(
            hit.is_some_and(|d| (d.1 - size).abs() <= 1e-9 * size.abs().max(1e-12)),
            "event at strain {strain} (drop {size:e}) missing from drops.csv"
        );
    }
    // Past gamma = 0.1 the packing flows plastically: a positive yield stress, two standard
    // errors clear of zero.
    assert!(s.sigma_y.mean > 2.0 * s.sigma_y.se && s.friction > 0.0, "{:?}", s.sigma_y);
    // The final state is a local minimum: random small displacements raise the energy.
    let mut state = softshear::io::xyz::read(&tmp.path().join("final.xyz")).unwrap();
    let e0 = energy(&mut state);
    let mut rng = Stream::new(3);
    for _ in 0..5 {
        let mut probe = state.clone();
        for p in probe.pos.iter_mut() {
            *p += DVec3::new(rng.symmetric(), rng.symmetric(), rng.symmetric()) * 1e-5;
        }
        assert!(energy(&mut probe) > e0);
    }
    // The last row's max|F|, pressure and stress, recomputed by brute force over all pairs of
    // the final state (harmonic, k = 1): independent of the neighbour list, the force loop and
    // the minimiser's report.
    let (fmax, pressure, sigma) = common::brute_force(&state, |xi| xi);
    let last = rows.last().unwrap();
    assert!(fmax < 1e-9, "brute-force max|F| = {fmax:e} at the end");
    assert!((pressure - last[3]).abs() < 1e-9 * pressure, "P {pressure} against {}", last[3]);
    assert!((sigma - last[2]).abs() < 1e-9 * pressure, "sigma {sigma} against {}", last[2]);
}

#[test]
fn aqs_resume_is_exact() {
    let tmp = tempfile::tempdir().unwrap();
    let c = cfg();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    assert!(matches!(go(&c, &a, None), Outcome::Completed(_)));
    assert!(matches!(go(&c, &b, Some(33)), Outcome::Interrupted { .. }));
    assert!(matches!(go(&c, &b, None), Outcome::Completed(_)));
    for f in ["aqs.csv", "drops.csv", "final.xyz"] {
        assert_eq!(std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap(), "{f}");
    }
}

#[test]
fn fire_never_hands_back_a_non_finite_state_as_relaxed() {
    let params = softshear::minimize::FireParams { max_iter: 20_000, ..Default::default() };
    let relax = |law: SpringDashpot, nan_particle: Option<usize>| {
        let mut state = softshear::prepare::random_packing(128, 0.64, 1);
        let mut nl = NeighborList::new(&mut state, 0.3).unwrap();
        if let Some(i) = nan_particle {
            state.pos[i].y = f64::NAN;
        }
        softshear::minimize::fire(&mut state, &mut nl, &law, &params)
    };
    // A NaN coordinate has no contacts, so the others would relax around it.
    let err = relax(SpringDashpot::default(), Some(7)).expect_err("NaN position accepted");
    assert!(err.to_string().contains("particle 7"), "{err}");
    // NaN forces everywhere (a NaN stiffness): the force maximum must not skip them.
    let nan_law = SpringDashpot { stiffness: f64::NAN, ..Default::default() };
    let r = relax(nan_law, None);
    assert!(r.is_err(), "NaN forces reported as converged: {r:?}");
}
