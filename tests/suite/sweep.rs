//! Sweeps: stable task tables, the local executor with kill-and-resume, the collected tables,
//! and the generated Slurm scripts.

use crate::common::fixture;
use softshear::sweep::{self, collect, slurm, SweepProgress};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

#[test]
fn task_table_is_stable_under_reordering_and_names_are_unique() {
    let a = sweep::plan(&fixture("sweeps/tiny.toml")).unwrap();
    let b = sweep::plan(&fixture("sweeps/tiny_reordered.toml")).unwrap();
    assert_eq!(a.tasks, b.tasks);
    assert_eq!(a.tasks.len(), 8);
    let mut names: Vec<_> = a.tasks.iter().map(|t| t.name.clone()).collect();
    names.sort();
    names.dedup();
    assert_eq!(names.len(), 8);
    assert_eq!(a.tasks[0].name, "rate=0.003_phi=0.6_seed=1");
    assert_eq!(a.tasks[0].config.system.n, 64);
    assert_eq!(a.tasks[7].config.shear.rate, 1e-2);
}

#[test]
fn extra_grids_add_points_in_the_main_grids_order() {
    let tmp = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(fixture("sweeps/tiny.toml")).unwrap();
    let with = |extra: &str| {
        let p = tmp.path().join("s.toml");
        std::fs::write(&p, format!("{base}\n{extra}")).unwrap();
        sweep::plan(&p)
    };
    let main = with("").unwrap();
    // One more phi at the slow rate only; the seeds come from [grid]. A repeated point
    // (0.60 at 3e-3) is one task.
    let t = with("[[extra]]\n\"shear.rate\" = [3e-3]\n\"system.phi\" = [0.63, 0.60]\n").unwrap();
    assert_eq!(t.tasks.len(), main.tasks.len() + 2);
    let names: Vec<&str> = t.tasks.iter().map(|x| x.name.as_str()).collect();
    assert_eq!(
        &names[..6],
        [
            "rate=0.003_phi=0.6_seed=1",
            "rate=0.003_phi=0.6_seed=2",
            "rate=0.003_phi=0.63_seed=1",
            "rate=0.003_phi=0.63_seed=2",
            "rate=0.003_phi=0.66_seed=1",
            "rate=0.003_phi=0.66_seed=2",
        ]
    );
    assert_eq!(t.tasks[2].config.system.phi, 0.63);
    assert_eq!(t.tasks[2].config.shear.rate, 3e-3);
    // The main grid's tasks are the same tasks, in the same order, with or without extras.
    let kept: Vec<_> = t.tasks.iter().filter(|x| x.config.system.phi != 0.63).collect();
    assert!(kept.iter().zip(&main.tasks).all(|(a, b)| a.name == b.name && a.config == b.config));
    assert!(t.tasks.iter().enumerate().all(|(k, x)| x.id == k));
    // An extra grid may only add points over the main grid's keys.
    let e = with("[[extra]]\n\"contact.friction\" = [0.1]\n").unwrap_err().to_string();
    assert!(e.contains("extra[0].\"contact.friction\"") && e.contains("[grid]"), "{e}");
}

fn read(dir: &Path, f: &str) -> Vec<u8> {
    std::fs::read(dir.join("collect").join(f)).unwrap()
}

/// Every ensemble row of `c` recomputed here from its tasks' `summary.json`: the mean and the
/// standard error over seeds (variance with n - 1, over n) of sigma_el, z, chi_sigma and
/// chi_z, the measured phi, and a bootstrap interval that holds the mean.
fn recompute_ensemble(dir: &Path, c: &collect::Collected) {
    let table = sweep::load(dir).unwrap();
    for row in &c.ensemble {
        let members: Vec<serde_json::Value> = table
            .tasks
            .iter()
            .filter(|t| t.config.system.phi == row.phi && t.config.shear.rate == row.rate)
            .map(|t| {
                let f = sweep::task_dir(dir, t).join("summary.json");
                serde_json::from_slice(&std::fs::read(f).unwrap()).unwrap()
            })
            .collect();
        assert_eq!(members.len(), row.samples, "{}", row.point);
        let n = members.len() as f64;
        let stats = [
            ("sigma_el", row.sigma_el),
            ("z", row.z),
            ("chi_sigma", row.chi_sigma),
            ("chi_z", row.chi_z),
        ];
        for (key, got) in stats {
            let x: Vec<f64> =
                members.iter().map(|m| m["steady_state"][key]["mean"].as_f64().unwrap()).collect();
            let mean = x.iter().sum::<f64>() / n;
            let se = (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
            assert!((got.mean - mean).abs() <= 1e-12 * mean.abs(), "{key}: {got:?} vs {mean}");
            assert!((got.se - se).abs() <= 1e-9 * se, "{key}: {got:?} vs se {se}");
            assert!(got.ci_lo <= got.mean && got.mean <= got.ci_hi, "{key}: {got:?}");
        }
        let phi = members.iter().map(|m| m["preparation"]["phi"].as_f64().unwrap()).sum::<f64>();
        assert!((row.phi_measured - phi / n).abs() < 1e-12, "{}", row.phi_measured);
    }
}

#[test]
fn local_sweep_killed_and_resumed_collects_identical_tables() {
    let tmp = tempfile::tempdir().unwrap();
    let (whole, parts) = (tmp.path().join("whole"), tmp.path().join("parts"));
    let none = AtomicBool::new(false);
    for d in [&whole, &parts] {
        sweep::create(&fixture("sweeps/tiny.toml"), d).unwrap();
    }
    let p = sweep::run_local(&whole, 2, &none, &|_| {}).unwrap();
    assert_eq!((p.done, p.failed), (8, 0));
    // Stop as soon as three tasks are done: running ones checkpoint, the rest never start.
    let stop = AtomicBool::new(false);
    let p = sweep::run_local(&parts, 2, &stop, &|p: SweepProgress| {
        if p.done >= 3 {
            stop.store(true, Ordering::SeqCst);
        }
    })
    .unwrap();
    assert!(p.done >= 3 && p.done < 8, "{p:?}");
    let p = sweep::run_local(&parts, 2, &none, &|_| {}).unwrap();
    assert_eq!((p.done, p.failed), (8, 0));
    let (a, b) = (collect::collect(&whole).unwrap(), collect::collect(&parts).unwrap());
    assert_eq!(a, b);
    for f in ["ensemble.csv", "pdf.csv", "widom.csv", "ensemble.json"] {
        assert_eq!(read(&whole, f), read(&parts, f), "{f}");
    }
    recompute_ensemble(&whole, &a);
    // A task kept without its series (as a campaign commits one no figure draws) stays in
    // the ensemble and the Widom points and leaves P(sigma).
    let t0 = &sweep::load(&parts).unwrap().tasks[0];
    let d0 = sweep::task_dir(&parts, t0);
    for f in ["timeseries.csv", "timeseries.csv.gz"] {
        let _ = std::fs::remove_file(d0.join(f));
    }
    let c = collect::collect(&parts).unwrap();
    assert_eq!((&c.ensemble, &c.widom), (&a.ensemble, &a.widom));
    assert_eq!(c.without_series, std::slice::from_ref(&t0.name));
    assert_ne!(read(&parts, "pdf.csv"), read(&whole, "pdf.csv"));
    // 2 phi x 2 rates, 2 samples each; a Widom point per rate and observable.
    assert_eq!(a.ensemble.len(), 4);
    assert!(a.ensemble.iter().all(|r| r.samples == 2));
    assert_eq!(a.widom.len(), 4);
    // Denser packings are more stressed at the same rate.
    let at = |phi: f64, rate: f64| {
        a.ensemble.iter().find(|r| r.phi == phi && r.rate == rate).unwrap().sigma_el.mean
    };
    assert!(at(0.66, 1e-2) > at(0.60, 1e-2));
    // The figures against phi: one per observable, none for xi (no task sampled it).
    let figs = tmp.path().join("figures");
    let drawn = sweep::figures::draw(&a, &figs).unwrap();
    let stems: Vec<_> = drawn.iter().map(|p| p.file_name().unwrap().to_owned()).collect();
    assert_eq!(stems, ["sigma", "chi_sigma", "z", "chi_z"]);
    for s in &stems {
        let svg = std::fs::read_to_string(figs.join(s).with_extension("svg")).unwrap();
        // One legend entry per curve (the two rates, in the paper's notation).
        assert!(svg.contains("γ\u{307} = 3e-3") && svg.contains("γ\u{307} = 10⁻²"), "{s:?}");
        assert!(std::fs::metadata(figs.join(s).with_extension("png")).unwrap().len() > 1000);
    }
    // Re-planning an extended sweep keeps the finished tasks.
    let t = sweep::create(&fixture("sweeps/tiny.toml"), &whole).unwrap();
    assert!(t.tasks.iter().all(|x| sweep::state_of(&whole, x) == sweep::TaskState::Done));
}

#[test]
fn a_curves_bootstrap_does_not_move_when_another_curve_changes() {
    // Regression: every point and curve drew its resamples from one stream in the sorted
    // order, so the tasks of one rate moved the intervals (and a borderline interior verdict)
    // of another. Four seeds and three phi, so that the resamples matter (with two seeds the
    // 95 % interval is the two values whatever the stream).
    let tmp = tempfile::tempdir().unwrap();
    let (plan, dir) = (tmp.path().join("s.toml"), tmp.path().join("s"));
    let text = std::fs::read_to_string(fixture("sweeps/tiny.toml")).unwrap();
    let text = text
        .replace("[0.60, 0.66]", "[0.60, 0.63, 0.66]")
        .replace("count = 2", "count = 4")
        .replace("\"shear.strain\" = 0.3", "\"shear.strain\" = 0.2")
        .replace("[0.1, 0.3]", "[0.05, 0.2]");
    std::fs::write(&plan, text).unwrap();
    let t = sweep::create(&plan, &dir).unwrap();
    assert_eq!(t.tasks.len(), 24);
    assert_eq!(sweep::run_local(&dir, 2, &AtomicBool::new(false), &|_| {}).unwrap().done, 24);
    let all = collect::collect(&dir).unwrap();
    // The rate whose first point sorts first: with it gone the other's stream would start afresh.
    let first = all.ensemble[0].rate;
    for x in t.tasks.iter().filter(|x| x.config.shear.rate == first) {
        std::fs::remove_file(sweep::task_dir(&dir, x).join("summary.json")).unwrap();
    }
    let rest = collect::collect(&dir).unwrap();
    let other = |r: f64| r != first;
    let kept: Vec<_> = all.ensemble.iter().filter(|r| other(r.rate)).cloned().collect();
    assert_eq!(rest.ensemble, kept);
    let kept: Vec<_> = all.widom.iter().filter(|w| other(w.rate)).cloned().collect();
    assert_eq!((rest.widom.len(), &rest.widom), (2, &kept));
}

#[test]
fn sbatch_scripts_match_the_snapshot() {
    let table = sweep::plan(&fixture("sweeps/tiny.toml")).unwrap();
    let o = slurm::SlurmOptions {
        max_array: 5,
        throttle: 3,
        time: "02:00:00".into(),
        partition: Some("short".into()),
        mem: "1G".into(),
        exe: "/opt/softshear/bin/softshear".into(),
    };
    let s = slurm::scripts(Path::new("/scratch/sweep"), &table, &o);
    assert_eq!(s.len(), 2, "8 tasks in arrays of at most 5");
    let text = s.iter().map(|(n, t)| format!("==> {n}\n{t}")).collect::<String>();
    let snap = fixture("snapshots/sbatch.txt");
    if std::env::var_os("UPDATE_SNAPSHOTS").is_some()
        && std::fs::read_to_string(&snap).ok().as_deref() != Some(text.as_str())
    {
        // Updating is never a pass: the new snapshot is written and the test fails once, so a
        // changed script shows up as a diff to review, not as a green run.
        std::fs::write(&snap, &text).unwrap();
        panic!("snapshot {} rewritten; review the diff and rerun", snap.display());
    }
    // Independently of the snapshot: each array's element range, throttle and requeue.
    assert!(s[0].1.contains("--array=0-4%3") && s[1].1.contains("--array=0-2%3"), "{text}");
    assert!(s.iter().all(|(_, t)| t.contains("--requeue") && t.contains("run-task")), "{text}");
    assert_eq!(
        text,
        std::fs::read_to_string(&snap).unwrap(),
        "rerun with UPDATE_SNAPSHOTS=1 after a deliberate change"
    );
}

#[test]
fn a_task_held_by_another_process_is_skipped_not_failed() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    let table = sweep::create(&fixture("sweeps/tiny.toml"), &dir).unwrap();
    let t = &table.tasks[0];
    let td = sweep::task_dir(&dir, t);
    std::fs::create_dir_all(&td).unwrap();
    let mut other = std::process::Command::new("sleep").arg("30").spawn().unwrap();
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap();
    std::fs::write(td.join("run.lock"), format!("{} {}", host.trim(), other.id())).unwrap();
    let stop = AtomicBool::new(false);
    let r = sweep::run_task(&dir, t, &stop, false).unwrap();
    assert!(matches!(r, softshear::run::Outcome::Interrupted { .. }));
    assert_eq!(sweep::state_of(&dir, t), sweep::TaskState::Pending, "no error recorded");
    other.kill().unwrap();
    other.wait().unwrap();
    // Once the holder is gone the task runs.
    assert!(matches!(
        sweep::run_task(&dir, t, &stop, false).unwrap(),
        softshear::run::Outcome::Completed(_)
    ));
}

#[test]
fn a_replanned_sweep_with_a_changed_config_reruns_the_changed_tasks() {
    // Regression: changing a [set] value and planning again reused the old
    // results, and collect returned the old tables.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    let none = AtomicBool::new(false);
    let short = tmp.path().join("short.toml");
    let text = std::fs::read_to_string(fixture("sweeps/tiny.toml")).unwrap();
    std::fs::write(
        &short,
        text.replace("\"system.seed\" = { from = 1, count = 2 }", "\"system.seed\" = [1]"),
    )
    .unwrap();
    let t = sweep::create(&short, &dir).unwrap();
    assert!(t.stale.is_empty() && t.tasks.iter().all(|x| x.hash.len() == 16));
    assert_eq!(sweep::run_local(&dir, 2, &none, &|_| {}).unwrap().done, 4);
    let before = collect::collect(&dir).unwrap();
    // Re-planning the same sweep keeps everything.
    assert!(sweep::create(&short, &dir).unwrap().stale.is_empty());
    // A changed [set] value: every task's old run is moved aside and runs again.
    std::fs::write(
        &short,
        std::fs::read_to_string(&short)
            .unwrap()
            .replace("\"shear.strain\" = 0.3", "\"shear.strain\" = 0.25")
            .replace("[0.1, 0.3]", "[0.1, 0.25]"),
    )
    .unwrap();
    let t = sweep::create(&short, &dir).unwrap();
    assert_eq!(t.stale.len(), 4, "{:?}", t.stale);
    assert!(t.tasks.iter().all(|x| sweep::state_of(&dir, x) == sweep::TaskState::Pending));
    assert!(t.stale.iter().all(|p| Path::new(p).join("summary.json").exists()), "kept aside");
    assert_eq!(sweep::run_local(&dir, 2, &none, &|_| {}).unwrap().done, 4);
    let after = collect::collect(&dir).unwrap();
    assert_ne!(before.ensemble, after.ensemble);
    let s: serde_json::Value = serde_json::from_slice(
        &std::fs::read(sweep::task_dir(&dir, &t.tasks[0]).join("summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(s["config"]["shear"]["strain"], 0.25);
}

#[test]
fn collect_skips_and_reports_a_task_without_statistics() {
    // Regression: one summary with null statistics broke the whole collect.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    let none = AtomicBool::new(false);
    let t = sweep::create(&fixture("sweeps/tiny.toml"), &dir).unwrap();
    sweep::run_local(&dir, 2, &none, &|_| {}).unwrap();
    let p = sweep::task_dir(&dir, &t.tasks[0]).join("summary.json");
    let text = std::fs::read_to_string(&p).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["steady_state"]["chi_sigma"]["mean"] = serde_json::Value::Null;
    std::fs::write(&p, serde_json::to_string(&v).unwrap()).unwrap();
    let c = collect::collect(&dir).unwrap();
    assert_eq!(c.skipped.len(), 1, "{:?}", c.skipped);
    assert_eq!(c.skipped[0].0, t.tasks[0].name);
    assert_eq!(c.ensemble.iter().map(|r| r.samples).sum::<usize>(), 7);
}

#[test]
fn failed_tasks_can_be_started_afresh() {
    // Issue 16.4: a task that fails while resuming (here a checkpoint of another layout) kept
    // failing; `sweep run --restart-failed` moves it aside and runs it from the start.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    let none = AtomicBool::new(false);
    let t = sweep::create(&fixture("sweeps/tiny.toml"), &dir).unwrap();
    let d = sweep::task_dir(&dir, &t.tasks[0]);
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("checkpoint.json"), r#"{"format": 1}"#).unwrap();
    let p = sweep::run_local(&dir, 2, &none, &|_| {}).unwrap();
    assert_eq!((p.done, p.failed), (7, 1));
    assert_eq!(sweep::run_local(&dir, 2, &none, &|_| {}).unwrap().failed, 1, "fails again");
    let moved = sweep::restart_failed(&dir).unwrap();
    assert_eq!(moved.len(), 1);
    assert!(Path::new(&moved[0]).join("error.txt").exists(), "kept for inspection");
    let p = sweep::run_local(&dir, 2, &none, &|_| {}).unwrap();
    assert_eq!((p.done, p.failed), (8, 0));
}

#[test]
fn a_preempted_slurm_task_requeues_itself_and_resumes_exactly() {
    // The requeue path of the generated array script, run by bash as Slurm would (the array
    // variables set, `scontrol` a stub that records its arguments): TERM to the script, as
    // Slurm sends it before the time limit or on preemption, reaches the task, which
    // checkpoints and exits 75; the script requeues exactly its element; the next start
    // finishes the task with the bits of an uninterrupted run.
    let tmp = tempfile::tempdir().unwrap();
    let plan = tmp.path().join("long.toml");
    std::fs::write(
        &plan,
        "[set]\n\"system.n\" = 256\n\"system.phi\" = 0.64\n\"shear.rate\" = 1e-4\n\
         \"shear.strain\" = 0.6\n\"shear.window\" = [0.2, 0.6]\n\"output.series_every\" = 1e-3\n\
         \"output.checkpoint_interval\" = 1e6\n[grid]\n\"system.seed\" = [1, 2]\n",
    )
    .unwrap();
    let (slurmed, whole) = (tmp.path().join("slurmed"), tmp.path().join("whole"));
    let t = sweep::create(&plan, &slurmed).unwrap();
    sweep::create(&plan, &whole).unwrap();
    let exe = env!("CARGO_BIN_EXE_softshear");
    let o = slurm::SlurmOptions { exe: exe.into(), ..Default::default() };
    let scripts = slurm::write_scripts(&slurmed, &o).unwrap();
    let stub = tmp.path().join("bin");
    std::fs::create_dir_all(&stub).unwrap();
    let log = tmp.path().join("scontrol.log");
    let scontrol = stub.join("scontrol");
    std::fs::write(&scontrol, format!("#!/bin/sh\necho \"$@\" >> '{}'\n", log.display())).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&scontrol, std::fs::Permissions::from_mode(0o755)).unwrap();
    let path = format!("{}:{}", stub.display(), std::env::var("PATH").unwrap());
    let start = || {
        std::process::Command::new("bash")
            .arg(&scripts[0])
            .env("PATH", &path)
            .env("SLURM_ARRAY_TASK_ID", "1")
            .env("SLURM_ARRAY_JOB_ID", "4242")
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap()
    };
    let task = sweep::task_dir(&slurmed, &t.tasks[1]);
    let mut first = start();
    // Preempt once the shear loop is writing its series.
    let series = task.join("timeseries.csv");
    let t0 = std::time::Instant::now();
    while std::fs::read_to_string(&series).map_or(0, |s| s.lines().count()) < 3 {
        assert!(t0.elapsed().as_secs() < 120, "the task never started");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let kill = std::process::Command::new("kill")
        .args(["-TERM", &first.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    assert_eq!(first.wait().unwrap().code(), Some(75), "checkpointed and asked for a requeue");
    assert!(task.join("checkpoint.json").exists() && !task.join("summary.json").exists());
    assert_eq!(std::fs::read_to_string(&log).unwrap(), "requeue 4242_1\n");
    // The requeued start resumes and finishes; the log gains nothing.
    assert_eq!(start().wait().unwrap().code(), Some(0));
    assert_eq!(std::fs::read_to_string(&log).unwrap().lines().count(), 1);
    let none = AtomicBool::new(false);
    sweep::run_task(&whole, &t.tasks[1], &none, false).unwrap();
    let reference = sweep::task_dir(&whole, &t.tasks[1]);
    for f in ["timeseries.csv", "final.xyz"] {
        assert_eq!(
            std::fs::read(task.join(f)).unwrap(),
            std::fs::read(reference.join(f)).unwrap(),
            "{f} differs from the uninterrupted run"
        );
    }
}

#[test]
fn a_key_added_with_its_default_keeps_the_identity_of_earlier_runs() {
    // The hash of the low-rate campaign's first task as the build of commit 3298c77 wrote it
    // (`sweep plan results/lowrate/sweep_input.toml`), before `neighbor.margin` existed.
    let input = Path::new(env!("CARGO_MANIFEST_DIR")).join("results/lowrate/sweep_input.toml");
    let t = sweep::plan(&input).unwrap();
    assert_eq!(t.tasks[0].name, "rate=1e-6_phi=0.62_seed=1");
    assert_eq!(t.tasks[0].hash, "b433113a7be818b1");
    // A key away from its default is part of the identity.
    let mut other = t.tasks[0].config.clone();
    other.shear.strain = 2.0;
    assert_ne!(
        softshear::run::physics_hash(softshear::run::Protocol::Shear, &other),
        t.tasks[0].hash
    );
}

/// A live process other than this one, and the `run.lock` text that names it.
fn foreign_holder() -> (std::process::Child, String) {
    let other = std::process::Command::new("sleep").arg("30").spawn().unwrap();
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap();
    let text = format!("{} {}", host.trim(), other.id());
    (other, text)
}

#[test]
fn planning_is_refused_while_an_executor_or_a_changed_task_is_running() {
    // Regression: re-planning beside a live `sweep run` moved its running
    // task aside, and the executor went on with the old configs, which collect then mixed
    // with the new ones.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    let plan = tmp.path().join("plan.toml");
    let text = std::fs::read_to_string(fixture("sweeps/tiny.toml")).unwrap();
    std::fs::write(&plan, &text).unwrap();
    let table = sweep::create(&plan, &dir).unwrap();
    let t = &table.tasks[0];
    let td = sweep::task_dir(&dir, t);
    std::fs::create_dir_all(&td).unwrap();
    std::fs::write(td.join("config.toml"), t.config.to_toml()).unwrap();
    let changed = text.replace("\"shear.strain\" = 0.3", "\"shear.strain\" = 0.25");
    std::fs::write(&plan, changed.replace("[0.1, 0.3]", "[0.1, 0.25]")).unwrap();

    // An executor of the sweep is alive: refused, naming it, and nothing moved.
    let (mut exec, holder) = foreign_holder();
    let lock = dir.join(format!("executor.{}.lock", exec.id()));
    std::fs::write(&lock, &holder).unwrap();
    let e = sweep::create(&plan, &dir).unwrap_err().to_string();
    assert!(e.contains(&format!("process {}", exec.id())) && e.contains("executor"), "{e}");
    assert!(td.join("config.toml").exists(), "the running task was moved aside");
    exec.kill().unwrap();
    exec.wait().unwrap();

    // The executor is gone but a run-task (a Slurm element) runs the changed task: refused.
    let (mut task, holder) = foreign_holder();
    std::fs::write(td.join("run.lock"), &holder).unwrap();
    let e = sweep::create(&plan, &dir).unwrap_err().to_string();
    assert!(e.contains(&format!("process {}", task.id())), "{e}");
    assert!(td.join("config.toml").exists() && !lock.exists(), "stale executor lock kept");
    task.kill().unwrap();
    task.wait().unwrap();

    // Nobody runs it: the plan moves the old run aside.
    let t2 = sweep::create(&plan, &dir).unwrap();
    assert_eq!(t2.stale.len(), 1, "{:?}", t2.stale);
    assert!(!td.exists());
}

#[test]
fn an_executor_holds_its_lock_only_while_it_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    sweep::create(&fixture("sweeps/tiny.toml"), &dir).unwrap();
    let stop = AtomicBool::new(true);
    let lock = dir.join(format!("executor.{}.lock", std::process::id()));
    let seen = std::sync::atomic::AtomicBool::new(false);
    sweep::run_local(&dir, 1, &stop, &|_| seen.store(lock.exists(), Ordering::SeqCst)).unwrap();
    assert!(seen.load(Ordering::SeqCst), "no executor lock while running");
    assert!(!lock.exists(), "the executor lock outlived the executor");
}

#[test]
fn a_sweep_over_friction_keeps_each_coefficients_distribution_apart() {
    // collect keyed pdf.csv by (phi, rate) alone, so the P(sigma) of two friction coefficients
    // shared one key, and the ensemble rows had the coefficient only inside `point`.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    let plan = tmp.path().join("mu.toml");
    let text = std::fs::read_to_string(fixture("sweeps/tiny.toml")).unwrap();
    let grid = text.find("[grid]").unwrap();
    let sweep = format!(
        "{}[grid]\n\"system.phi\" = [0.66]\n\"shear.rate\" = [1e-2]\n\
         \"contact.friction\" = [0.0, 0.5]\n\"system.seed\" = [1]\n",
        &text[..grid]
    );
    std::fs::write(&plan, sweep).unwrap();
    sweep::create(&plan, &dir).unwrap();
    let none = AtomicBool::new(false);
    assert_eq!(sweep::run_local(&dir, 2, &none, &|_| {}).unwrap().done, 2);
    collect::collect(&dir).unwrap();
    let table = |f: &str| {
        let mut r = csv::Reader::from_path(dir.join("collect").join(f)).unwrap();
        let h: Vec<String> = r.headers().unwrap().iter().map(str::to_string).collect();
        let rows: Vec<Vec<String>> =
            r.records().map(|x| x.unwrap().iter().map(str::to_string).collect()).collect();
        (h, rows)
    };
    let col = |h: &[String], name: &str| h.iter().position(|c| c == name).unwrap();
    let (h, rows) = table("pdf.csv");
    let (mu, density, phi) = (col(&h, "contact.friction"), col(&h, "density"), col(&h, "phi"));
    let mut by_mu: std::collections::BTreeMap<String, Vec<f64>> = Default::default();
    for r in &rows {
        assert_eq!(r[phi].parse::<f64>().unwrap(), 0.66);
        by_mu.entry(r[mu].clone()).or_default().push(r[density].parse().unwrap());
    }
    assert_eq!(by_mu.len(), 2, "{:?}", by_mu.keys());
    let d: Vec<&Vec<f64>> = by_mu.values().collect();
    assert_ne!(d[0], d[1], "the two coefficients' distributions are the same rows");
    let (h, rows) = table("ensemble.csv");
    let (mu, measured) = (col(&h, "contact.friction"), col(&h, "phi_measured"));
    let mut mus: Vec<f64> = rows.iter().map(|r| r[mu].parse().unwrap()).collect();
    mus.sort_by(f64::total_cmp);
    assert_eq!(mus, vec![0.0, 0.5]);
    for r in &rows {
        let m: f64 = r[measured].parse().unwrap();
        assert!((m - 0.66).abs() < 1e-9, "measured phi {m}");
    }
    let (h, rows) = table("widom.csv");
    assert!(!h.iter().any(|c| c == "system.phi"), "phi is along the curve, not a column");
    let mu = col(&h, "contact.friction");
    let mut mus: Vec<&str> = rows.iter().map(|r| r[mu].as_str()).collect();
    mus.dedup();
    assert_eq!(mus.len(), 2, "one curve per coefficient: {mus:?}");
}
