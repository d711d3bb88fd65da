//! What a demanding user broke: sizes refused or bounded before allocation,
//! work and output bounded, unstable contact laws refused, FIRE at any stiffness, and the
//! small lies of messages and exit codes. Each test fails on the build before the fix.

use crate::common::{bin, fixture, stderr};
use std::path::{Path, PathBuf};
use std::process::Output;

/// `softshear run` of the minimal fixture with `--set` overrides into `out`.
fn run(sets: &[&str], out: &Path) -> Output {
    let mut c = bin();
    c.arg("run").arg(fixture("good/minimal.toml"));
    for s in sets {
        c.args(["--set", s]);
    }
    c.arg("--out").arg(out).output().unwrap()
}

/// Refused with exit 1, one line containing `needle`, and nothing written in `out`.
fn assert_refused(o: &Output, needle: &str, out: &Path) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(1), "{needle}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{needle}: not one line: {err}");
    assert!(err.contains(needle), "{err:?} lacks {needle:?}");
    assert!(!out.join("config.toml").exists() && !out.join("run.lock").exists(), "{needle}");
}

fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn a_dilute_box_runs_instead_of_allocating_a_cell_grid_without_bound() {
    // phi = 1e-9 at N = 1000 asked for a 798 GB cell grid (exit 134, a stale run.lock).
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("dilute");
    let o = run(&["system.n=1000", "system.phi=1e-9"], &out);
    assert!(o.status.success(), "{}", stderr(&o));
    // A gas: no contacts, and the run says so.
    assert_eq!(summary(&out)["steady_state"]["z"]["mean"], 0.0);
    assert!(!out.join("run.lock").exists());
}

/// An init file from a finished minimal run, passed through `edit`.
fn init_file(tmp: &Path, name: &str, edit: &dyn Fn(Vec<String>) -> Vec<String>) -> PathBuf {
    let good = tmp.join("good");
    if !good.join("final.xyz").exists() {
        let o = run(&[], &good);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let text = std::fs::read_to_string(good.join("final.xyz")).unwrap();
    let lines = edit(text.lines().map(str::to_string).collect());
    let f = tmp.join(format!("{name}.xyz"));
    std::fs::write(&f, lines.join("\n") + "\n").unwrap();
    f
}

#[test]
fn init_files_with_impossible_sizes_or_counts_are_refused_or_bounded() {
    let tmp = tempfile::tempdir().unwrap();
    let set_init = |f: &Path| format!("system.init_file=\"{}\"", f.display());
    // A header claiming 1e12 particles: refused before the arrays are allocated.
    let f = init_file(tmp.path(), "huge", &|mut l| {
        l[0] = "1000000000000".into();
        l
    });
    let out = tmp.path().join("o_huge");
    assert_refused(&run(&[&set_init(&f)], &out), "system.n = 1000000000000", &out);
    // A header count below the particle lines: refused, not silently truncated.
    let f = init_file(tmp.path(), "short", &|mut l| {
        let n: usize = l[0].trim().parse().unwrap();
        l[0] = (n - 2).to_string();
        l
    });
    let out = tmp.path().join("o_short");
    assert_refused(&run(&[&set_init(&f)], &out), "more particle lines follow", &out);
    // A Lattice of 1e6 d around 100 particles: the grid is bounded and the run finishes.
    let f = init_file(tmp.path(), "wide", &|mut l| {
        let mut parts: Vec<String> = l[1].split('"').map(str::to_string).collect();
        parts[1] = "1000000 0 0 0 1000000 0 0 0 1000000".into();
        l[1] = parts.join("\"");
        l
    });
    let text = std::fs::read_to_string(&f).unwrap();
    assert!(text.lines().nth(1).unwrap().starts_with("Lattice=\"1000000 0 0 0"), "edit failed");
    let out = tmp.path().join("o_wide");
    let o = run(&[&set_init(&f)], &out);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn a_flow_curve_without_rates_or_with_repeated_rates_is_refused_up_front() {
    // Empty: a panic after the AQS stage had run; repeated: an HB fit with n = 0.25 +- 8e5.
    let tmp = tempfile::tempdir().unwrap();
    for rates in ["[]", "[1e-2,1e-2]"] {
        let out = tmp.path().join("fc");
        let o = bin()
            .arg("flow-curve")
            .arg(fixture("good/minimal.toml"))
            .args(["--set", &format!("flow_curve.rates={rates}"), "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert_refused(&o, "flow_curve.rates = [", &out);
        assert!(stderr(&o).contains("a non-empty list of distinct rates"), "{}", stderr(&o));
    }
}

#[test]
fn fire_converges_at_a_stiffness_of_ten() {
    // The fixed dt_max = 0.4 sat past the velocity-Verlet bound at k = 10: FIRE ran to its
    // cap. In contact-time units it converges as at k = 1 (well inside 200k iterations).
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("k10");
    let o = run(&["contact.stiffness=10", "fire.max_iter=200000"], &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let it = summary(&out)["preparation"]["fire"]["iterations"].as_u64().unwrap();
    assert!(it < 200_000, "{it} iterations");
}

#[test]
fn work_and_output_without_bound_are_refused_and_the_bounds_can_be_raised() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    let cases: &[(&[&str], &str)] = &[
        (&["shear.rate=1e-300"], "steps, more than run.max_steps = 1e10"),
        (&["shear.strain=1e300", "shear.window=[0.1,0.2]"], "shear.strain = 1e300: asks for"),
        (&["shear.rate=1e300"], "shear.rate = 1e300: must be in (0, 10]"),
        (&["output.series_every=1e-12"], "more than run.max_output_gib = 10"),
        (&["output.trajectory_every=1e-9"], "GiB of output"),
        // The minimal run is 200 steps: a lower bound refuses it.
        (&["run.max_steps=100"], "shear.strain = 0.2: asks for 2.000e2 steps"),
        (&["run.max_steps=0"], "run.max_steps = 0: must be >= 1"),
    ];
    for (sets, needle) in cases {
        assert_refused(&run(sets, &out), needle, &out);
    }
    // Raised, the same output is allowed.
    let o = run(
        &[
            "output.series_every=1e-12",
            "run.max_output_gib=1e4",
            "shear.strain=0.01",
            "shear.window=[0,0.01]",
            "output.sample_every=1",
        ],
        &out,
    );
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn an_unstable_tangential_or_normal_law_is_refused() {
    // tangential_damping = 1e6 ran to sigma_el = +681, sigma_dis = -681 with exit 0.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    let cases: &[(&[&str], &str)] = &[
        (
            &["contact.friction=0.5", "contact.tangential_damping=1e6"],
            "contact.tangential_damping = 1000000",
        ),
        (
            &["contact.friction=0.5", "contact.tangential_stiffness=1e6"],
            "contact.tangential_stiffness = 1000000",
        ),
        (&["contact.stiffness=1e4"], "contact.stiffness = 10000"),
        (&["contact.damping=100"], "contact.damping = 100"),
    ];
    for (sets, needle) in cases {
        assert_refused(&run(sets, &out), needle, &out);
        assert!(stderr(&run(sets, &out)).contains("stability bound"));
    }
    // The defaults with friction, at the paper's step, pass.
    let o = run(&["contact.friction=0.5"], &out);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn threads_zero_means_the_cores_slurm_gives_the_process() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("slurm");
    let o = bin()
        .env("SLURM_CPUS_PER_TASK", "1")
        .arg("run")
        .arg(fixture("good/minimal.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(summary(&out)["performance"]["threads"], 1);
    let out = tmp.path().join("all");
    let o = bin().arg("run").arg(fixture("good/minimal.toml")).arg("--out").arg(&out).output();
    assert!(o.unwrap().status.success());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    assert_eq!(summary(&out)["performance"]["threads"], cores as u64);
}

#[test]
fn messages_say_what_happened() {
    let tmp = tempfile::tempdir().unwrap();
    // ising --h nan printed a 309-digit peak.
    let o = bin().args(["ising", "--h", "nan", "--out"]).arg(tmp.path().join("i")).output();
    let o = o.unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--h NaN: each field must be finite and > 0"), "{}", stderr(&o));
    assert!(!tmp.path().join("i").exists());
}
