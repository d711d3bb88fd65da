//! Determinism contract: the same config and seed give the same bits with any thread count,
//! and a run stopped at a checkpoint and resumed ends exactly as an uninterrupted one.

use crate::common;

use crate::common::{contents, small_config};
use softshear::run::{self, Control, Outcome, Summary};
use std::path::Path;
use std::sync::atomic::AtomicBool;

use crate::common::shear as go;

fn summary(dir: &Path) -> Summary {
    run::read_json(&dir.join(run::SUMMARY)).unwrap()
}

fn bytes(dir: &Path, f: &str) -> Vec<u8> {
    std::fs::read(dir.join(f)).unwrap()
}

#[test]
fn thread_count_does_not_change_bits() {
    // N = 4096 is above the parallel threshold, so two threads really split the force loop.
    let tmp = tempfile::tempdir().unwrap();
    let mut cfg = small_config(4096, 0.645, 1e-3, 0.04);
    cfg.fire.force_tol = 1e-5;
    let mut dirs = Vec::new();
    for threads in [1, 2] {
        cfg.run.threads = threads;
        let d = tmp.path().join(format!("t{threads}"));
        assert!(matches!(go(&cfg, &d, None), Outcome::Completed(_)));
        dirs.push(d);
    }
    let (a, b) = (summary(&dirs[0]), summary(&dirs[1]));
    assert_eq!(a.performance.threads, 1);
    assert_eq!(b.performance.threads, 2);
    assert_eq!(a.steady_state, b.steady_state);
    assert_eq!(a.preparation.fire, b.preparation.fire);
    assert_eq!(bytes(&dirs[0], run::FINAL), bytes(&dirs[1], run::FINAL));
    assert_eq!(bytes(&dirs[0], run::SERIES), bytes(&dirs[1], run::SERIES));
}

#[test]
fn halted_and_resumed_run_matches_uninterrupted_bits() {
    let tmp = tempfile::tempdir().unwrap();
    let mut cfg = small_config(500, 0.645, 1e-3, 0.6);
    cfg.output.trajectory_every = 0.1;
    let whole = tmp.path().join("whole");
    assert!(matches!(go(&cfg, &whole, None), Outcome::Completed(_)));
    let parts = tmp.path().join("parts");
    // Stop twice, at steps that are not multiples of the chunk, the series or the sample
    // interval, then finish; a rerun of a finished directory does nothing.
    assert!(matches!(go(&cfg, &parts, Some(1234)), Outcome::Interrupted { step: 1234 }));
    assert!(parts.join(run::CHECKPOINT).exists());
    assert!(!parts.join(run::SUMMARY).exists());
    assert!(matches!(go(&cfg, &parts, Some(3001)), Outcome::Interrupted { step: 3001 }));
    assert!(matches!(go(&cfg, &parts, None), Outcome::Completed(_)));
    assert!(matches!(go(&cfg, &parts, None), Outcome::AlreadyDone));
    assert!(!parts.join(run::CHECKPOINT).exists());
    let (a, b) = (summary(&whole), summary(&parts));
    assert_eq!(a.steady_state, b.steady_state);
    for f in [run::FINAL, run::SERIES, run::TRAJECTORY] {
        assert_eq!(bytes(&whole, f), bytes(&parts, f), "{f} differs");
    }
}

#[test]
fn resume_refuses_a_changed_config() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = small_config(200, 0.64, 1e-3, 0.3);
    let d = tmp.path().join("r");
    assert!(matches!(go(&cfg, &d, Some(100)), Outcome::Interrupted { .. }));
    let mut other = cfg.clone();
    other.shear.rate = 2e-3;
    let stop = AtomicBool::new(false);
    let mut progress = |_p: run::Progress| {};
    let mut ctl = Control { stop: &stop, progress: &mut progress, halt_after_steps: None };
    let e = run::run_shear(&other, &d, &mut ctl).err().expect("must refuse");
    assert!(e.to_string().contains("different config"), "{e}");
    // Thread count is not physics: resuming with another one is fine.
    let mut threads = cfg.clone();
    threads.run.threads = 2;
    assert!(matches!(go(&threads, &d, None), Outcome::Completed(_)));
}

#[test]
fn a_busy_directory_and_a_foreign_checkpoint_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = small_config(100, 0.64, 1e-3, 0.3);
    let d = tmp.path().join("r");
    assert!(matches!(go(&cfg, &d, Some(50)), Outcome::Interrupted { .. }));
    let stop = AtomicBool::new(false);
    let mut progress = |_p: run::Progress| {};
    let mut ctl = Control { stop: &stop, progress: &mut progress, halt_after_steps: None };
    // Another live process holds the directory.
    let mut other = std::process::Command::new("sleep").arg("30").spawn().unwrap();
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap();
    std::fs::write(d.join("run.lock"), format!("{} {}", host.trim(), other.id())).unwrap();
    let e = run::run_shear(&cfg, &d, &mut ctl).err().expect("must refuse a busy directory");
    assert!(e.to_string().contains("in use by process"), "{e}");
    other.kill().unwrap();
    other.wait().unwrap();
    // A lock left by a dead process is taken over; a checkpoint of another layout is refused.
    let ck = d.join(run::CHECKPOINT);
    let text = std::fs::read_to_string(&ck).unwrap();
    let key = format!("\"format\":{}", run::CHECKPOINT_FORMAT);
    assert!(text.contains(&key));
    std::fs::write(&ck, text.replace(&key, "\"format\":1")).unwrap();
    let e = run::run_shear(&cfg, &d, &mut ctl).err().expect("must refuse a foreign layout");
    assert!(e.to_string().contains("layout"), "{e}");
    std::fs::write(&ck, text).unwrap();
    assert!(matches!(go(&cfg, &d, None), Outcome::Completed(_)));
    assert!(!d.join("run.lock").exists(), "the lock is released at the end");
}

#[test]
fn force_loop_gives_the_same_bits_in_any_number_of_blocks() {
    use softshear::contact::SpringDashpot;
    use softshear::forces::{self, ForceField, PairSums, Scratch};
    use softshear::neighbor::NeighborList;
    use softshear::rng::Stream;
    // A dense, sheared, moving packing: damped forces with the affine dashpot term, observed.
    // N = 2000 is 8 chunks of 256 rows, so up to 8 blocks with cross pairs between them.
    let mut s = softshear::prepare::random_packing(2000, 0.70, 9);
    s.space.strain = 0.37;
    let mut rng = Stream::new(4);
    for v in s.vel.iter_mut() {
        *v = glam::DVec3::new(rng.symmetric(), rng.symmetric(), rng.symmetric()) * 0.01;
    }
    let nl = NeighborList::new(&mut s, 0.3).unwrap();
    let law = SpringDashpot { dashpot_affine: true, ..Default::default() };
    for damped in [false, true] {
        let field =
            ForceField { law, shear_rate: 1e-2, damped, drag: 0.0, dt: 0.0, dilation_rate: 0.0 };
        let mut one = s.clone();
        let mut sc1 = Scratch::default();
        let p1 = forces::compute_in_blocks::<true>(&mut one, &nl, &field, &mut sc1, 1);
        assert!(p1.contacts > 10000, "too few contacts to test: {}", p1.contacts);
        // The virial-only evaluation (pressure-controlled FIRE) must match the full one.
        let mut v = s.clone();
        let virial = forces::compute_virial(&mut v, &nl, &field, &mut Scratch::default());
        assert_eq!(virial.to_bits(), p1.virial_el.to_bits());
        assert_eq!(one.force, v.force);
        for blocks in [2, 3, 8] {
            let mut b = s.clone();
            let mut sc = Scratch::default();
            let p = forces::compute_in_blocks::<true>(&mut b, &nl, &field, &mut sc, blocks);
            assert_eq!(p1, p, "{blocks} blocks");
            assert_eq!(one.force, b.force, "{blocks} blocks");
            assert_eq!((&sc1.s, &sc1.z), (&sc.s, &sc.z), "{blocks} blocks");
            forces::compute_in_blocks::<false>(&mut b, &nl, &field, &mut sc, blocks);
            assert_eq!(one.force, b.force, "{blocks} blocks, not observed");
        }
        // The series' observation: every pair sum of the full one but the per-particle s2, z2.
        for blocks in [1, 2, 3, 8] {
            let mut b = s.clone();
            let p = forces::compute_sums_in_blocks(
                &mut b,
                &nl,
                &field,
                &mut Scratch::default(),
                blocks,
            );
            assert_eq!(p, PairSums { s2: 0.0, z2: 0, ..p1 }, "{blocks} blocks, sums");
            assert_eq!(one.force, b.force, "{blocks} blocks, sums");
        }
    }
}

#[test]
fn the_frictional_loop_gives_the_same_bits_in_any_number_of_blocks() {
    use softshear::contact::SpringDashpot;
    use softshear::forces::{self, ForceField, PairSums, Scratch};
    use softshear::neighbor::NeighborList;
    use softshear::rng::Stream;
    // As above with friction: the later blocks evaluate their cross pairs themselves, reading
    // each one's stored history, so a first evaluation stores one for the second to read.
    let mut s = softshear::prepare::random_packing(2000, 0.70, 9);
    s.space.strain = 0.37;
    let mut rng = Stream::new(5);
    let mut jiggle = |v: &mut [glam::DVec3], scale: f64| {
        for v in v.iter_mut() {
            *v = glam::DVec3::new(rng.symmetric(), rng.symmetric(), rng.symmetric()) * scale;
        }
    };
    jiggle(&mut s.vel, 0.01);
    let nl = NeighborList::new(&mut s, 0.3).unwrap();
    let law = SpringDashpot { friction: 0.5, ..Default::default() };
    let field =
        ForceField { law, shear_rate: 1e-2, damped: true, drag: 0.0, dt: 0.1, dilation_rate: 0.0 };
    forces::compute_in_blocks::<false>(&mut s, &nl, &field, &mut Scratch::default(), 1);
    jiggle(&mut s.omega, 0.05);
    assert!(s.history.len() > 5000, "too few stored contacts: {}", s.history.len());
    let mut one = s.clone();
    let mut sc1 = Scratch::default();
    let p1 = forces::compute_in_blocks::<true>(&mut one, &nl, &field, &mut sc1, 1);
    assert!(p1.sliding > 0, "no contact slides");
    for blocks in [2, 3, 8] {
        let mut b = s.clone();
        let mut sc = Scratch::default();
        let p = forces::compute_in_blocks::<true>(&mut b, &nl, &field, &mut sc, blocks);
        assert_eq!(p1, p, "{blocks} blocks");
        assert_eq!((&one.force, &one.torque), (&b.force, &b.torque), "{blocks} blocks");
        assert_eq!(one.history, b.history, "{blocks} blocks");
        assert_eq!((&sc1.s, &sc1.z), (&sc.s, &sc.z), "{blocks} blocks");
        let mut c = s.clone();
        let p =
            forces::compute_sums_in_blocks(&mut c, &nl, &field, &mut Scratch::default(), blocks);
        assert_eq!(p, PairSums { s2: 0.0, z2: 0, ..p1 }, "{blocks} blocks, sums");
        assert_eq!((&one.force, &one.history), (&c.force, &c.history), "{blocks} blocks, sums");
    }
}

#[test]
fn the_fused_kick_and_step_is_the_two_half_steps_bit_for_bit() {
    use softshear::contact::SpringDashpot;
    use softshear::forces::{self, ForceField, Scratch};
    use softshear::integrate::{Dynamics, ShearIntegrator};
    use softshear::neighbor::NeighborList;
    use softshear::rng::Stream;
    // The shear loop defers an unobserved step's second half kick into the next step's first
    // pass; that must change nothing, in either equation of motion, serial or in blocks.
    for n in [1000, 5000] {
        let mut s = softshear::prepare::random_packing(n, 0.66, 5);
        let mut rng = Stream::new(8);
        for v in s.vel.iter_mut() {
            *v = glam::DVec3::new(rng.symmetric(), rng.symmetric(), rng.symmetric()) * 0.01;
        }
        let nl = NeighborList::new(&mut s, 0.3).unwrap();
        let field = ForceField {
            law: SpringDashpot::default(),
            shear_rate: 1e-3,
            damped: true,
            drag: 0.0,
            dt: 0.0,
            dilation_rate: 0.0,
        };
        forces::compute::<false>(&mut s, &nl, &field, &mut Scratch::default());
        for dynamics in [Dynamics::Paper, Dynamics::Sllod] {
            let integ = ShearIntegrator { dt: 0.1, rate: 1e-3, mass: 0.5, dynamics };
            let (mut a, mut nl_a) = (s.clone(), nl.clone());
            integ.second_half(&mut a);
            integ.first_half(&mut a, &mut nl_a, 0.0);
            let (mut b, mut nl_b) = (s.clone(), nl.clone());
            integ.second_and_first_half(&mut b, &mut nl_b, 0.0);
            assert_eq!(a.vel, b.vel, "N = {n}, {dynamics:?}");
            assert_eq!(a.pos, b.pos, "N = {n}, {dynamics:?}");
            assert_eq!(nl_a, nl_b, "N = {n}, {dynamics:?}");
            assert_eq!(a.space.strain.to_bits(), b.space.strain.to_bits());
        }
    }
}

#[test]
fn aqs_jamming_and_resume_give_the_same_bits_on_1_2_and_3_threads() {
    // Issue 16.9: N = 4096 is where the force loop, the list build and the integrator split
    // into blocks, so these runs take the threaded paths.
    let tmp = tempfile::tempdir().unwrap();
    let stop = AtomicBool::new(false);
    let mut noop = |_p: run::Progress| {};
    // Far above jamming (phi 0.7, P_t 1e-2) FIRE converges in a few hundred iterations.
    let mut cfg = small_config(4096, 0.70, 1e-3, 0.03);
    cfg.fire.force_tol = 1e-5;
    common::quick_aqs(&mut cfg);
    common::quick_jamming(&mut cfg);
    let mut runs: Vec<[Vec<(String, String)>; 3]> = Vec::new();
    for threads in [1, 2, 3] {
        cfg.run.threads = threads;
        let base = tmp.path().join(format!("t{threads}"));
        let mut ctl = Control { stop: &stop, progress: &mut noop, halt_after_steps: None };
        assert!(matches!(
            run::aqs::run_aqs(&cfg, &base.join("aqs"), &mut ctl).unwrap(),
            Outcome::Completed(_)
        ));
        let j = run::jamming::run_jamming_point(&cfg, &base.join("jam"), &mut ctl).unwrap();
        assert!(matches!(j, Outcome::Completed(_)));
        // A shear run stopped on `threads` threads and resumed on the next count.
        let shear = base.join("shear");
        assert!(matches!(go(&cfg, &shear, Some(120)), Outcome::Interrupted { .. }));
        let mut resumed = cfg.clone();
        resumed.run.threads = threads % 3 + 1;
        assert!(matches!(go(&resumed, &shear, None), Outcome::Completed(_)));
        runs.push([contents(&base.join("aqs")), contents(&base.join("jam")), contents(&shear)]);
    }
    for (k, r) in runs.iter().enumerate().skip(1) {
        for (what, (a, b)) in ["aqs", "jamming", "shear"].iter().zip(runs[0].iter().zip(r)) {
            assert_eq!(a.len(), b.len(), "{what}: files differ");
            for (x, y) in a.iter().zip(b) {
                assert!(x == y, "{what}: {} differs on {} threads", x.0, k + 1);
            }
        }
    }
}
