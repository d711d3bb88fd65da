//! The x86-64-v3 path of the hot loops and the v4 one of the laws in lanes (`softshear::isa`,
//! docs/model.md §3.8) give the portable path's bits: every protocol run on every path the CPU
//! has, in one process, every output compared. (Its own test binary: the path is a
//! process-wide choice.)

mod common;

use common::{contents, small_config};
use softshear::isa::{self, Isa};
use softshear::run::{self, Control, Outcome};
use std::sync::atomic::AtomicBool;

#[test]
fn the_wider_paths_give_the_portable_bits_in_every_protocol() {
    if !isa::v3_available() {
        eprintln!("this CPU has no x86-64-v3: only the portable path exists, nothing to compare");
        assert_eq!(isa::select(Isa::V3), Isa::Baseline);
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let stop = AtomicBool::new(false);
    let mut noop = |_p: run::Progress| {};
    // A damped shear run (the force loop at every level, the integrator), the same with
    // friction (the law in lanes, v4's loop, and the history), then AQS and the jamming
    // protocol with FIRE and with L-BFGS steps (the virial and energy levels).
    let mut cfg = small_config(500, 0.66, 1e-3, 0.02);
    cfg.fire.force_tol = 1e-6;
    common::quick_aqs(&mut cfg);
    common::quick_jamming(&mut cfg);
    let mut lbfgs = cfg.clone();
    lbfgs.jamming.step_minimizer = Some(softshear::minimize::FireVariant::Lbfgs);
    let mut frictional = cfg.clone();
    frictional.contact.friction = 0.5;
    let mut paths = vec![Isa::Baseline, Isa::V3];
    if isa::v4_available() {
        paths.push(Isa::V4);
    } else {
        eprintln!("this CPU has no x86-64-v4: the v4 path is not compared");
        assert_eq!(isa::select(Isa::V4), Isa::V3);
    }
    let mut runs = Vec::new();
    for want in paths.iter().copied() {
        assert_eq!(isa::select(want), want);
        let base = tmp.path().join(format!("{want:?}"));
        let mut ctl = Control { stop: &stop, progress: &mut noop, halt_after_steps: None };
        assert!(matches!(common::shear(&cfg, &base.join("shear"), None), Outcome::Completed(_)));
        let friction = common::shear(&frictional, &base.join("friction"), None);
        assert!(matches!(friction, Outcome::Completed(_)));
        let aqs = run::aqs::run_aqs(&cfg, &base.join("aqs"), &mut ctl).unwrap();
        assert!(matches!(aqs, Outcome::Completed(_)));
        for (name, c) in [("jam", &cfg), ("jam_lbfgs", &lbfgs)] {
            let j = run::jamming::run_jamming_point(c, &base.join(name), &mut ctl).unwrap();
            assert!(matches!(j, Outcome::Completed(_)));
        }
        runs.push(contents(&base));
    }
    assert!(runs[0].len() >= 13, "{} files", runs[0].len());
    for (run, path) in runs.iter().zip(&paths).skip(1) {
        assert_eq!(runs[0].len(), run.len());
        for (a, b) in runs[0].iter().zip(run) {
            assert_eq!(a.0, b.0);
            assert!(a.1 == b.1, "{} differs between the portable and the {path:?} path", a.0);
        }
    }
}
