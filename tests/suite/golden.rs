//! Golden runs: every protocol, frictionless and frictional, on one block and on several,
//! hashed file by file (timings stripped, `common::contents`) against the hashes the build of
//! commit 5f594a4 wrote (the build of `results/lowrate`'s bits, checked against a committed
//! task of that campaign by rerunning it). A change in any output bit of any protocol fails
//! here, so engine refactors that promise the same bits are held to it.
//!
//! To print the hashes of the current build (after a change that is meant to change the bits,
//! with the reason in the commit): `GOLDEN_PRINT=1 cargo test --release --test suite --
//! golden:: --nocapture`.

use crate::common;

use crate::common::{contents, small_config};
use softshear::config::Config;
use softshear::minimize::FireVariant;
use softshear::run::{self, Control, Outcome};
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// FNV-1a over every (file name, content) pair.
fn hash(files: &[(String, String)]) -> String {
    let mut h = 0xcbf29ce484222325u64;
    for (name, text) in files {
        for b in name.bytes().chain([0u8]).chain(text.bytes()).chain([0u8]) {
            h = (h ^ b as u64).wrapping_mul(0x100000001b3);
        }
    }
    format!("{h:016x}")
}

fn frictional(mut c: Config) -> Config {
    c.contact.friction = 0.5;
    c
}

/// A config small enough for seconds, with AQS and jamming protocols of a few steps.
fn base(n: usize) -> Config {
    let mut c = small_config(n, 0.66, 1e-3, 0.02);
    c.fire.force_tol = 1e-6;
    common::quick_aqs(&mut c);
    common::quick_jamming(&mut c);
    c
}

/// Run `protocol` of `cfg` in `dir` to completion.
fn run_one(protocol: &str, cfg: &Config, dir: &Path) {
    let stop = AtomicBool::new(false);
    let mut noop = |_p: run::Progress| {};
    let mut ctl = Control { stop: &stop, progress: &mut noop, halt_after_steps: None };
    let done = match protocol {
        "shear" => matches!(common::shear(cfg, dir, None), Outcome::Completed(_)),
        "aqs" => matches!(run::aqs::run_aqs(cfg, dir, &mut ctl).unwrap(), Outcome::Completed(_)),
        "jamming" => matches!(
            run::jamming::run_jamming_point(cfg, dir, &mut ctl).unwrap(),
            Outcome::Completed(_)
        ),
        other => panic!("no protocol {other}"),
    };
    assert!(done, "{protocol} did not complete");
}

/// (name, protocol, config, hash of build 5f594a4).
fn cases() -> Vec<(&'static str, &'static str, Config, &'static str)> {
    let small = base(256);
    let mut lbfgs = small.clone();
    lbfgs.jamming.step_minimizer = Some(FireVariant::Lbfgs);
    // Above the parallel threshold, on two threads: the block loop with cross pairs.
    let mut blocks = small_config(4096, 0.66, 1e-3, 0.004);
    blocks.fire.force_tol = 1e-6;
    blocks.run.threads = 2;
    let mut drag = small.clone();
    drag.drag.coefficient = 0.3;
    drag.contact.clip_attractive = true;
    vec![
        ("shear", "shear", small.clone(), "547a203ca3a6eb3d"),
        ("shear_friction", "shear", frictional(small.clone()), "950e949c01cbd74a"),
        ("shear_drag_clip", "shear", drag, "cbd6914e11986265"),
        ("shear_blocks", "shear", blocks.clone(), "267a65dc94de6bb7"),
        ("shear_blocks_friction", "shear", frictional(blocks), "e2871c11b1a7e2be"),
        ("aqs", "aqs", small.clone(), "69d25afde17eb594"),
        ("aqs_friction", "aqs", frictional(small.clone()), "4dd5b777ac595ad4"),
        ("jamming", "jamming", small.clone(), "7620a48fe91d078b"),
        ("jamming_lbfgs", "jamming", lbfgs, "c5ce23fbecf9693f"),
        ("jamming_friction", "jamming", frictional(small), "08dfa0e5e3607118"),
    ]
}

#[test]
fn every_protocol_gives_the_golden_bits() {
    let tmp = tempfile::tempdir().unwrap();
    let print = std::env::var_os("GOLDEN_PRINT").is_some();
    let mut wrong = Vec::new();
    for (name, protocol, cfg, want) in cases() {
        let dir = tmp.path().join(name);
        run_one(protocol, &cfg, &dir);
        let files = contents(&dir);
        assert!(!files.is_empty(), "{name} wrote nothing");
        let got = hash(&files);
        if print {
            println!("(\"{name}\", \"{protocol}\", ..., \"{got}\"),");
        }
        if got != want {
            wrong.push(format!("{name}: {got}, golden {want}"));
        }
    }
    assert!(print || wrong.is_empty(), "outputs changed: {}", wrong.join("; "));
}
