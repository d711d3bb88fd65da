//! The command line as a user meets it: good and bad configs, overrides, signals and resume.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_softshear"))
}

fn fixture(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests").join(p)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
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
    // Stiff contacts (k = 400, so omega dt ~ 4 at dt = 0.1) from an unrelaxed overlapping
    // start: velocity Verlet is unstable and overlaps explode within a few steps.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("boom");
    let o = bin()
        .arg("run")
        .arg(fixture("good/minimal.toml"))
        .args(["--set", "system.relax=false", "--set", "contact.stiffness=400"])
        .args(["--set", "contact.damping=0", "--set", "output.sample_every=1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("simulation failed at step"), "{err}");
    assert!(out.join("checkpoint.json").exists(), "the last checkpoint must survive");
    assert!(!out.join("summary.json").exists());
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
