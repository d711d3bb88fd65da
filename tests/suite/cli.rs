//! The command line as a user meets it: good and bad configs, overrides, signals and resume.

use crate::common::{bin, fixture, stderr};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// `softshear run` of the minimal fixture with `extra` arguments into `out`.
fn run_minimal(extra: &[&str], out: &Path) -> Output {
    bin()
        .arg("run")
        .arg(fixture("good/minimal.toml"))
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

/// `o` exited with status 1 and one line on stderr, which is returned.
fn one_line_error(o: &Output) -> String {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    err
}

/// `o` failed with one config-error line on stderr containing `needle`, and wrote no `out`.
fn assert_refused(o: &Output, what: &str, needle: &str, out: &Path) {
    let err = stderr(o);
    assert!(!o.status.success(), "{what} was accepted");
    assert_eq!(err.trim_end().lines().count(), 1, "{what}: not one line:\n{err}");
    assert!(err.starts_with("error: config error:"), "{what}: {err}");
    assert!(err.contains(needle), "{what}: {err:?} lacks {needle:?}");
    assert!(!out.exists(), "{what}: output written");
}

/// (fixture, text the one-line error must contain)
const BAD: &[(&str, &str)] = &[
    ("bad/unknown_key.toml", "system.partcles"),
    ("bad/odd_n.toml", "system.n = 101"),
    ("bad/phi_too_high.toml", "system.phi = 0.8: must be in (0, 0.74)"),
    ("bad/phi_zero.toml", "system.phi = 0: must be in (0, 0.74)"),
    ("bad/negative_rate.toml", "shear.rate = -0.001: must be > 0"),
    ("bad/zero_rate.toml", "shear.rate = 0: must be > 0"),
    ("bad/window_past_strain.toml", "shear.window = [1, 5]"),
    ("bad/box_too_small.toml", "smaller than twice the neighbour-list cutoff"),
    ("bad/wrong_type.toml", "shear.rate"),
    ("bad/aqs_strain_inf.toml", "aqs.strain = inf: must be finite"),
    ("bad/force_tol_inf.toml", "fire.force_tol = inf: must be finite and > 0"),
    ("bad/window_without_samples.toml", "output.sample_every = 100"),
    ("bad/aqs_window_without_steps.toml", "aqs.window = [0, 0.000000001]"),
    ("bad/unknown_law.toml", "contact.law: unknown variant `hooker`, expected `hooke` or `hertz`"),
    (
        "bad/negative_polydispersity.toml",
        "system.polydispersity = -0.1: must be in [0, 0.500] for sizes = \"lognormal\"",
    ),
    ("bad/unknown_sizes.toml", "system.sizes: unknown variant `gaussian`, expected one of"),
    (
        "bad/ratio_for_uniform.toml",
        "system.size_ratio = 1.2: must be left out for sizes = \"uniform\"",
    ),
    ("bad/small_fraction_above_one.toml", "system.small_fraction = 1.5: must be in (0, 1]"),
    ("bad/negative_pressure.toml", "shear.pressure = -0.001: must be > 0"),
    ("bad/dimension_four.toml", "system.dimension = 4: must be 2 (disks) or 3 (spheres)"),
    ("bad/phi_too_high_2d.toml", "system.phi = 0.95: must be in (0, 0.906) for disks"),
    ("bad/barostat_too_heavy.toml", "shear.barostat_mass = 1000000: the box period would be"),
];

#[test]
fn bad_configs_fail_with_one_line_and_write_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    for (file, needle) in BAD {
        let out = tmp.path().join("out");
        let o = bin().arg("run").arg(fixture(file)).arg("--out").arg(&out).output().unwrap();
        assert_refused(&o, file, needle, &out);
    }
}

#[test]
fn a_misspelt_isa_variable_is_refused_and_baseline_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let o = bin()
        .env("SOFTSHEAR_ISA", "basline")
        .arg("run")
        .arg(fixture("good/minimal.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = one_line_error(&o);
    assert!(
        err.contains("SOFTSHEAR_ISA=basline: allowed values are auto, baseline, v3 and v4"),
        "{err}"
    );
    assert!(!out.exists());
    let o = bin().env("SOFTSHEAR_ISA", "baseline").arg("ising").arg("--out").arg(&out).output();
    assert!(o.unwrap().status.success());
    // v4 runs where the CPU has it and is refused, naming what is allowed here, where not.
    let v4 = tmp.path().join("v4");
    let o = bin().env("SOFTSHEAR_ISA", "v4").arg("ising").arg("--out").arg(&v4).output().unwrap();
    if softshear::isa::v4_available() {
        assert!(o.status.success());
    } else {
        let err = one_line_error(&o);
        assert!(err.contains("SOFTSHEAR_ISA=v4: this CPU lacks x86-64-v4"), "{err}");
        assert!(err.contains("allowed here: auto, baseline"), "{err}");
        assert!(!v4.exists());
    }
}

#[test]
fn bad_override_is_rejected_like_a_bad_file() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let o = bin()
        .args(["run"])
        .arg(fixture("good/minimal.toml"))
        .args(["--set", "shear.rate=-1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(stderr(&o).contains("shear.rate = -1: must be > 0"), "{}", stderr(&o));
    assert!(!out.exists());
    let o = bin()
        .args(["run"])
        .arg(fixture("good/minimal.toml"))
        .args(["--set", "shear.speed=1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(stderr(&o).contains("shear.speed"), "{}", stderr(&o));
}

#[test]
fn good_config_runs_and_records_config_seed_and_version() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let o = bin()
        .args(["run"])
        .arg(fixture("good/minimal.toml"))
        .args(["--set", "system.seed=7", "--set", "output.trajectory_every=0.1"])
        .args(["--set", "output.series_every=0.01", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["seed"], 7);
    assert_eq!(s["config"]["system"]["seed"], 7);
    assert_eq!(s["softshear_version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(s["schedule"]["dt"], 0.1);
    assert!(s["steady_state"]["sigma_el"]["mean"].as_f64().unwrap().is_finite());
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(header.starts_with("strain,sigma_el,sigma_dis,sigma_kin,pressure_el"));
    // Strain 0.2 in series steps of 0.01: 21 rows (strain 0 included) plus the header.
    assert_eq!(csv.lines().count(), 22);
    let last: Vec<f64> =
        csv.lines().last().unwrap().split(',').map(|v| v.parse().unwrap()).collect();
    assert_eq!(last.len(), 10);
    assert!((last[0] - 0.2).abs() < 1e-9);
    // The final configuration is a valid start for another run.
    let again = tmp.path().join("again");
    let o = bin()
        .args(["run"])
        .arg(fixture("good/minimal.toml"))
        .arg("--set")
        .arg(format!("system.init_file=\"{}\"", out.join("final.xyz").display()))
        .args(["--out"])
        .arg(&again)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let traj = std::fs::read_to_string(out.join("trajectory.xyz")).unwrap();
    assert_eq!(traj.matches("Lattice=").count(), 3, "frames at strain 0, 0.1, 0.2");
}

#[test]
fn sigterm_checkpoints_and_rerun_resumes_to_the_same_result() {
    let tmp = tempfile::tempdir().unwrap();
    let args = [
        "--set",
        "system.n=500",
        "--set",
        "shear.strain=4",
        "--set",
        "shear.window=[1,4]",
        "--set",
        "shear.max_strain_step=1e-4",
        "--set",
        "shear.rate=1e-3",
    ];
    let whole = tmp.path().join("whole");
    let o = bin()
        .arg("run")
        .arg(fixture("good/minimal.toml"))
        .args(args)
        .arg("--out")
        .arg(&whole)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));

    let parts = tmp.path().join("parts");
    let child = bin()
        .arg("run")
        .arg(fixture("good/minimal.toml"))
        .args(args)
        .arg("--out")
        .arg(&parts)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The first checkpoint is written once the packing is relaxed; stop the run then.
    let ck = parts.join("checkpoint.json");
    let t = std::time::Instant::now();
    while !ck.exists() {
        assert!(t.elapsed().as_secs() < 60, "no checkpoint appeared");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let ok = Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap();
    assert!(ok.success());
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(75), "{}", stderr(&o));
    assert!(stderr(&o).contains("rerun the same command to resume"));
    assert!(ck.exists());
    assert!(!parts.join("summary.json").exists());
    let o = bin()
        .arg("run")
        .arg(fixture("good/minimal.toml"))
        .args(args)
        .arg("--out")
        .arg(&parts)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let read = |d: &Path| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(d.join("summary.json")).unwrap()).unwrap()
    };
    assert_eq!(read(&whole)["steady_state"], read(&parts)["steady_state"]);
    for f in ["final.xyz", "timeseries.csv"] {
        assert_eq!(
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(parts.join(f)).unwrap(),
            "{f}"
        );
    }
}

#[test]
fn help_explains_every_option() {
    let o = bin().args(["run", "--help"]).output().unwrap();
    let h = String::from_utf8_lossy(&o.stdout);
    for opt in ["--set", "--out", "--threads", "CONFIG"] {
        assert!(h.contains(opt), "run --help lacks {opt}");
    }
    assert!(!h.contains("halt-after-steps"));
}

#[test]
fn exploding_run_stops_with_one_line_and_keeps_its_checkpoint() {
    // Stiff undamped contacts (k = 90: one pair's omega dt = 1.9 passes the stability check,
    // a particle's many contacts do not) from an unrelaxed overlapping start: overlaps explode
    // within a few steps, and the message points at the start.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("boom");
    let o = bin()
        .arg("run")
        .arg(fixture("good/minimal.toml"))
        .args(["--set", "system.relax=false", "--set", "contact.stiffness=90"])
        .args(["--set", "contact.damping=0", "--set", "output.sample_every=1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = one_line_error(&o);
    assert!(err.contains("simulation failed at step"), "{err}");
    assert!(err.contains("look first at the start"), "{err}");
    assert!(out.join("checkpoint.json").exists(), "the last checkpoint must survive");
    assert!(!out.join("summary.json").exists());
}

/// A jamming run stopped inside a sample says where its checkpoint is. Regression: the message
/// looked for `checkpoint.json` only, so a run whose samples had checkpointed
/// (`samples/NNN.ckpt.json`) said "interrupted before the first checkpoint; nothing to resume".
#[test]
fn a_jamming_run_stopped_in_a_sample_names_its_checkpoint() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("jam");
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/jamming.toml");
    let o = bin()
        .arg("jamming-point")
        .arg(&config)
        .args(["--set", "system.n=64", "--set", "jamming.samples=1", "--set"])
        .args(["jamming.strain=0.01", "--set", "jamming.average_from=0", "--threads", "1"])
        .args(["--halt-after-steps", "1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(75), "{}", stderr(&o));
    assert!(out.join("samples/000.ckpt.json").exists());
    let err = stderr(&o);
    assert!(err.contains("interrupted; checkpoint in"), "{err}");
    assert!(!err.contains("nothing to resume"), "{err}");
}

#[test]
fn jamming_samples_outside_the_run_fail_with_one_line_and_write_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/jamming.toml");
    let o = bin()
        .arg("jamming-point")
        .arg(&config)
        .args(["--samples", "59-60", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let needle = "samples: 59-60 is outside 0-59 (jamming.samples = 60)";
    assert_refused(&o, "--samples 59-60", needle, &out);
}

#[test]
fn reproduce_for_slurm_writes_each_stage_as_one_command() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("rep");
    let o = bin()
        .args(["reproduce", "--preset", "tiny", "--slurm", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    // The stage configs are complete configs that the stage commands accept.
    for stage in ["aqs", "jamming"] {
        let f = out.join(format!("{stage}.toml"));
        softshear::config::Config::load(&f, &[]).unwrap_or_else(|e| panic!("{stage}.toml: {e}"));
    }
    let jam = softshear::config::Config::load(&out.join("jamming.toml"), &[]).unwrap();
    let array = format!("--array=0-{} examples/slurm/jamming.sbatch", jam.jamming.samples - 1);
    assert!(text.contains(&array), "{text}");
    assert!(text.contains("softshear sweep slurm"), "{text}");
}

#[test]
fn a_directory_of_one_protocol_refuses_another() {
    // Regression: `run x.toml; aqs x.toml` used to answer "already complete".
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("x");
    let run = |cmd: &str| {
        bin()
            .arg(cmd)
            .arg(fixture("good/minimal.toml"))
            .args(["--set", "aqs.strain=0.002", "--set", "aqs.window=[0.0005,0.002]", "--out"])
            .arg(&out)
            .output()
            .unwrap()
    };
    let o = run("run");
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run("aqs");
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("holds the output of `softshear run`, not `softshear aqs`"), "{err}");
    assert!(!out.join("aqs.csv").exists());
    // And the reverse, on a directory an AQS run has only started.
    let out2 = tmp.path().join("y");
    let o = bin()
        .arg("aqs")
        .arg(fixture("good/minimal.toml"))
        .args(["--set", "aqs.strain=0.5", "--set", "aqs.window=[0.1,0.5]"])
        .args(["--halt-after-steps", "2", "--out"])
        .arg(&out2)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(75), "{}", stderr(&o));
    let o = bin()
        .arg("run")
        .arg(fixture("good/minimal.toml"))
        .arg("--out")
        .arg(&out2)
        .output()
        .unwrap();
    assert!(stderr(&o).contains("of `softshear aqs`, not `softshear run`"), "{}", stderr(&o));
    assert!(!out2.join("timeseries.csv").exists());
}

#[test]
fn a_signal_during_fire_stops_the_run_with_exit_75() {
    // Regression: INT and TERM were ignored while FIRE relaxed the start. A
    // tolerance FIRE cannot reach keeps it relaxing until the signal.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("fire");
    for sig in ["-INT", "-TERM"] {
        let child = bin()
            .arg("run")
            .arg(fixture("good/minimal.toml"))
            .args([
                "--set",
                "system.n=2000",
                "--set",
                "system.phi=0.7",
                "--set",
                "fire.force_tol=1e-300",
            ])
            .arg("--out")
            .arg(&out)
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(1500));
        assert!(Command::new("kill")
            .args([sig, &child.id().to_string()])
            .status()
            .unwrap()
            .success());
        let t = std::time::Instant::now();
        let o = child.wait_with_output().unwrap();
        assert!(t.elapsed().as_secs_f64() < 5.0, "{sig}: took {:?} to stop", t.elapsed());
        assert_eq!(o.status.code(), Some(75), "{sig}: {}", stderr(&o));
        // Nothing was prepared, so nothing is recorded: the directory takes any config next,
        // and the message does not claim a checkpoint (it said "checkpoint in DIR").
        assert!(!out.join("config.toml").exists() && !out.join("run.lock").exists(), "{sig}");
        assert!(!out.join("checkpoint.json").exists(), "{sig}");
        let err = stderr(&o);
        assert!(err.contains("interrupted before the first checkpoint"), "{sig}: {err}");
    }
}

#[test]
fn a_series_shorter_than_its_checkpoint_is_refused_not_padded() {
    // Regression: resuming after the series was cut padded it with NUL bytes.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("cut");
    let run = |extra: &[&str]| run_minimal(extra, &out);
    let o = run(&["--halt-after-steps", "100"]);
    assert_eq!(o.status.code(), Some(75), "{}", stderr(&o));
    let series = out.join("timeseries.csv");
    std::fs::OpenOptions::new().write(true).open(&series).unwrap().set_len(10).unwrap();
    let o = run(&[]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(err.contains("fewer than the") && err.contains("timeseries.csv"), "{err}");
    assert!(!std::fs::read(&series).unwrap().contains(&0u8), "NUL bytes written");
    std::fs::remove_file(&series).unwrap();
    let o = run(&[]);
    assert_eq!(o.status.code(), Some(1), "a deleted series too: {}", stderr(&o));
}

#[test]
fn bad_init_files_and_sizes_fail_with_one_line_before_anything_runs() {
    // Regression: a single particle, a negative radius (then minutes in FIRE), a NaN
    // coordinate, and a system too large for memory (an abort with a stale lock).
    let tmp = tempfile::tempdir().unwrap();
    let good = tmp.path().join("good");
    let o = bin()
        .arg("run")
        .arg(fixture("good/minimal.toml"))
        .arg("--out")
        .arg(&good)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(good.join("final.xyz")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let edit = |k: usize, f: &dyn Fn(&str) -> String| {
        let mut v: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
        v[k] = f(&v[k]);
        v.join("\n") + "\n"
    };
    let field = |l: &str, c: usize, to: &str| {
        let mut f: Vec<&str> = l.split_whitespace().collect();
        f[c] = to;
        f.join(" ")
    };
    let single = {
        let mut v: Vec<String> = lines[..3].iter().map(|l| l.to_string()).collect();
        v[0] = "1".to_string();
        v.join("\n") + "\n"
    };
    let cases = [
        ("single", single, "1 particles; at least 2 are needed"),
        // Columns: species type x y z radius ux uy uz.
        ("radius", edit(5, &|l| field(l, 5, "-0.5")), "radius -0.5 must be finite and > 0"),
        ("nan", edit(5, &|l| field(l, 2, "NaN")), "not finite"),
    ];
    for (name, body, needle) in cases {
        let f = tmp.path().join(format!("{name}.xyz"));
        std::fs::write(&f, body).unwrap();
        let out = tmp.path().join(format!("out_{name}"));
        let o = bin()
            .arg("run")
            .arg(fixture("good/minimal.toml"))
            .args(["--set", &format!("system.init_file=\"{}\"", f.display()), "--out"])
            .arg(&out)
            .output()
            .unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{name}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{name}: {err}");
        assert!(err.contains(needle), "{name}: {err}");
        assert!(!out.join("config.toml").exists() && !out.join("run.lock").exists(), "{name}");
    }
    // A 3D configuration given to a 2D run is refused, naming both (docs/model.md §16).
    let out = tmp.path().join("out_2d");
    let o = bin()
        .arg("run")
        .arg(fixture("good/minimal.toml"))
        .args(["--set", &format!("system.init_file=\"{}\"", good.join("final.xyz").display())])
        .args(["--set", "system.dimension=2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("a 3D configuration (pbc), but system.dimension = 2"), "{err}");
    assert!(!out.join("config.toml").exists() && !out.join("run.lock").exists());
    let out = tmp.path().join("huge");
    let o = bin()
        .arg("run")
        .arg(fixture("good/minimal.toml"))
        .args(["--set", "system.n=60000000", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("system.n = 60000000: needs about"), "{err}");
    assert!(!out.exists());
}

#[test]
fn file_errors_name_the_file_once() {
    // Regression: the OS error was printed twice, and a TOML syntax error did not
    // name its file.
    let tmp = tempfile::tempdir().unwrap();
    let o = bin().arg("run").arg(tmp.path().join("missing.toml")).output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    assert!(err.contains("missing.toml"), "{err}");
    let bad = tmp.path().join("syntax.toml");
    std::fs::write(&bad, "[system\nn = 10\n").unwrap();
    let o = bin().arg("run").arg(&bad).arg("--out").arg(tmp.path().join("o")).output().unwrap();
    let err = stderr(&o);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("syntax.toml") && err.contains("line 1"), "{err}");
    // Every positional argument of the sweep commands is explained.
    for sub in ["plan", "run", "slurm", "status", "collect"] {
        let o = bin().args(["sweep", sub, "--help"]).output().unwrap();
        let help = String::from_utf8_lossy(&o.stdout);
        assert!(
            help.contains("The sweep directory") || help.contains("The sweep file"),
            "{sub}: {help}"
        );
    }
}

#[test]
fn temporaries_of_killed_writers_are_cleaned_up_on_resume() {
    // Regression: checkpoint.json.<pid>.tmp files of killed runs stayed behind.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("litter");
    let run = |extra: &[&str]| run_minimal(extra, &out);
    assert_eq!(run(&["--halt-after-steps", "100"]).status.code(), Some(75));
    // A writer that died mid-write (no such pid), and one that is alive (this test).
    let dead = out.join("checkpoint.json.4194304.tmp");
    let alive = out.join(format!("checkpoint.json.{}.tmp", std::process::id()));
    std::fs::write(&dead, "half").unwrap();
    std::fs::write(&alive, "half").unwrap();
    let o = run(&[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!dead.exists(), "the dead writer's temporary stayed");
    assert!(alive.exists(), "a live process's temporary was removed");
}

#[test]
fn ising_command_writes_the_reference_peaks() {
    // The `ising` command end to end against the table of docs/model.md §7.
    let tmp = tempfile::tempdir().unwrap();
    let o =
        bin().args(["ising", "--h", "1e-4,1e-2,0.2", "--out"]).arg(tmp.path()).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    #[derive(serde::Deserialize)]
    struct Peak {
        h: f64,
        beta_max: f64,
        chi_max: f64,
    }
    let peaks: Vec<Peak> = softshear::io::read_rows(&tmp.path().join("ising_peaks.csv")).unwrap();
    let table = [(1e-4, 0.16658, 154.6), (1e-2, 0.16473, 7.121), (0.2, 0.15246, 0.9172)];
    assert_eq!(peaks.len(), 3);
    for (p, (h, b, c)) in peaks.iter().zip(table) {
        assert_eq!(p.h, h);
        assert!((p.beta_max - b).abs() < 1e-4, "h = {h}: beta {}", p.beta_max);
        assert!((p.chi_max - c).abs() < 5e-3 * c, "h = {h}: chi {}", p.chi_max);
    }
    let rows = std::fs::read_to_string(tmp.path().join("ising.csv")).unwrap().lines().count();
    assert_eq!(rows, 1 + 3 * 3501, "header and the beta scan per field");
}

#[test]
fn every_config_rule_refuses_with_one_line_naming_its_field() {
    // Issue 16.10: one override per rule of Config::validate, each refused before anything
    // is written, with the field and the allowed range in one line.
    let rules: &[(&str, &str)] = &[
        ("system.n=0", "system.n = 0: must be an even number >= 2"),
        ("system.mass=0", "system.mass = 0: must be > 0"),
        ("contact.stiffness=-1", "contact.stiffness = -1: must be > 0"),
        ("contact.damping=-0.5", "contact.damping = -0.5: must be >= 0"),
        ("shear.strain=0", "shear.strain = 0: must be > 0"),
        ("shear.max_dt=0.6", "shear.max_dt = 0.6: must be in (0, 0.5] t0"),
        ("shear.max_strain_step=0.1", "shear.max_strain_step = 0.1: must be in (0, 1e-2]"),
        ("neighbor.skin=3", "neighbor.skin = 3: must be in (0, 2] d"),
        ("neighbor.margin=0.5", "neighbor.margin = 0.5: must be in [0, neighbor.skin] d"),
        ("contact.restitution=1", "contact.restitution = 1: must be in [0, 1)"),
        ("drag.coefficient=-1", "drag.coefficient = -1: must be >= 0"),
        ("drag.coefficient=6", "drag.coefficient = 6: must be < m / dt = 5 (the explicit"),
        ("fire.force_tol=0", "fire.force_tol = 0: must be finite and > 0"),
        (
            "fire.dt_start=0.5",
            "fire.dt_start = 0.5 (dt_max 0.4): must be 0 < dt_start <= dt_max <= 1",
        ),
        ("fire.max_iter=0", "fire.max_iter = 0: must be >= 1"),
        ("output.sample_every=0", "output.sample_every = 0: must be >= 1 step"),
        ("output.series_every=0", "output.series_every = 0: must be > 0 (strain)"),
        ("output.trajectory_every=-1", "output.trajectory_every = -1: must be >= 0"),
        ("output.trajectory_format=pdb", "output.trajectory_format: unknown variant `pdb`"),
        ("output.correlation_every=-1", "output.correlation_every = -1: must be >= 0 (strain"),
        ("output.checkpoint_interval=0", "output.checkpoint_interval = 0: must be > 0 s"),
        ("aqs.strain_step=0", "aqs.strain_step = 0: must be in (0, 0.1]"),
        ("aqs.window=[0.5,0.2]", "aqs.window = [0.5, 0.2]"),
        ("jamming.pressure=0", "jamming.pressure = 0: must be > 0 (k/d)"),
        ("jamming.pressure_tol=1", "jamming.pressure_tol = 1: must be in (0, 1)"),
        ("jamming.strain_step=0.5", "jamming.strain_step = 0.5: must be in (0, 0.1]"),
        ("jamming.average_from=2", "jamming.average_from = 2: must be in [0, jamming.strain = 1]"),
        ("jamming.samples=0", "jamming.samples = 0: must be >= 1"),
        ("jamming.box_scale=0", "jamming.box_scale = 0: must be > 0 (1: c = sqrt(V))"),
        ("flow_curve.rates=[1e-3,-1]", "flow_curve.rates = -1: must be a list of rates > 0"),
        ("jamming.strain=inf", "jamming.strain = inf: must be finite"),
    ];
    let tmp = tempfile::tempdir().unwrap();
    for (set, needle) in rules {
        let out = tmp.path().join("out");
        let o = bin()
            .arg("run")
            .arg(fixture("good/minimal.toml"))
            .args(["--set", set, "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{set}");
        assert_refused(&o, set, needle, &out);
    }
}

#[test]
fn flow_curve_command_tabulates_each_rate_from_its_own_run() {
    // The flow-curve command end to end on a small system: one shear run per rate, AQS, and
    // a table whose rows are those runs' own means (and sigma/rate, sigma/rate^2 from them).
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("flow");
    let o = bin()
        .arg("flow-curve")
        .arg(fixture("good/minimal.toml"))
        .args(["--set", "system.phi=0.66", "--set", "flow_curve.rates=[1e-2,3e-3]"])
        .args(["--set", "aqs.strain=0.02", "--set", "aqs.window=[0.005,0.02]"])
        .args(["--set", "aqs.strain_step=1e-3", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    #[derive(serde::Deserialize)]
    struct Row {
        rate: f64,
        sigma_el: f64,
        sigma_over_rate: f64,
        sigma_over_rate2: f64,
    }
    let rows: Vec<Row> = softshear::io::read_rows(&out.join("flow_curve.csv")).unwrap();
    assert_eq!(rows.iter().map(|r| r.rate).collect::<Vec<_>>(), vec![3e-3, 1e-2]);
    for r in &rows {
        let s: serde_json::Value = serde_json::from_slice(
            &std::fs::read(out.join(format!("rate_{:e}", r.rate)).join("summary.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(s["config"]["shear"]["rate"].as_f64().unwrap(), r.rate);
        assert_eq!(s["steady_state"]["sigma_el"]["mean"].as_f64().unwrap(), r.sigma_el);
        assert!((r.sigma_over_rate - r.sigma_el / r.rate).abs() <= 1e-12 * r.sigma_over_rate);
        assert!(
            (r.sigma_over_rate2 - r.sigma_el / (r.rate * r.rate)).abs()
                <= 1e-12 * r.sigma_over_rate2
        );
    }
    // Above jamming the stress grows with the rate; the AQS stage ran and is recorded (its
    // 0.02 of strain is too short for a steady state, so only its presence is checked).
    assert!(rows[1].sigma_el > rows[0].sigma_el);
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert!(s["sigma_y_aqs"]["mean"].as_f64().unwrap().is_finite());
    assert!(out.join("aqs").join("aqs.csv").exists());
}

#[test]
fn plot_redraws_a_reproduction_from_its_files() {
    // `reproduce` (tiny preset) then `plot` on its directory with the figures and the report
    // deleted: both come back, and the plot prints the scorecard's verdicts.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r");
    let o = bin()
        .args(["reproduce", "--preset", "tiny", "--jobs", "1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let before = std::fs::read_to_string(out.join("report.md")).unwrap();
    std::fs::remove_dir_all(out.join("figures")).unwrap();
    std::fs::remove_file(out.join("report.md")).unwrap();
    std::fs::remove_file(out.join("report.html")).unwrap();
    let o = bin().arg("plot").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("claim: ") && stdout.contains("report: "), "{stdout}");
    assert_eq!(std::fs::read_to_string(out.join("report.md")).unwrap(), before);
    assert!(out.join("report.html").exists() && out.join("figures/fig3_widom.png").exists());
}

/// Plan the sweep `text` (a sweep file's contents) into `dir/sweep`.
fn plan_sweep(dir: &Path, text: &str) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let file = dir.join("sweep.toml");
    std::fs::write(&file, text).unwrap();
    let sweep = dir.join("sweep");
    let o = bin().args(["sweep", "plan"]).arg(&file).arg("--out").arg(&sweep).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    sweep
}

#[test]
fn sweep_run_exits_75_when_interrupted_and_1_when_a_task_fails() {
    let tmp = tempfile::tempdir().unwrap();
    // Tasks that relax until a signal: a tolerance FIRE cannot reach.
    let forever =
        "[set]\n\"system.n\" = 2000\n\"system.phi\" = 0.7\n\"fire.force_tol\" = 1e-300\n\n\
                   [grid]\n\"system.seed\" = { from = 1, count = 2 }\n";
    let sweep = plan_sweep(&tmp.path().join("forever"), forever);
    let child = bin()
        .args(["sweep", "run", "--jobs", "1"])
        .arg(&sweep)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(2000));
    let kill = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(kill.success());
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(75), "{}", stderr(&o));
    // Tasks whose FIRE gives up after one iteration fail; the sweep says so with exit 1.
    let failing =
        "[set]\n\"system.n\" = 64\n\"fire.force_tol\" = 1e-300\n\"fire.max_iter\" = 1\n\n\
                   [grid]\n\"system.seed\" = { from = 1, count = 2 }\n";
    let sweep = plan_sweep(&tmp.path().join("failing"), failing);
    let o = bin().args(["sweep", "run", "--jobs", "1"]).arg(&sweep).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(said.contains("0/2 tasks done, 2 failed"), "{said}");
}

#[test]
fn reproduce_refuses_an_output_that_is_a_file_with_exit_1() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("not_a_dir");
    std::fs::write(&out, "a file").unwrap();
    let o = bin().args(["reproduce", "--preset", "tiny", "--out"]).arg(&out).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    one_line_error(&o);
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "a file", "the file was overwritten");
}
