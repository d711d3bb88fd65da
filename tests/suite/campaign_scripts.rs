//! `scripts/run_ids.sh`, the loop both campaign workers run (results/README.md): `run-task`
//! answers a task whose `run.lock` another live process holds with exit 75, as it answers an
//! interrupt, so the loop must skip such a task and stop only when `scripts/resolution.sh stop`
//! has made its flag file. (Before session 39 it stopped at any 75, and the first time the two
//! workers met one of them stopped.)

use std::path::Path;
use std::process::Command;

/// Run `run_ids.sh` over ids 1, 2, 3 with a stand-in for the binary that exits 75 on id 2;
/// returns the exit status and the ids the stand-in was called with.
fn run_ids(dir: &Path, flag: bool) -> (Option<i32>, Vec<String>) {
    let log = dir.join("called");
    let fake = dir.join("softshear");
    std::fs::write(
        &fake,
        format!(
            "#!/bin/bash\necho \"$4\" >> {}\n[ \"$4\" = 2 ] && exit 75\nexit 0\n",
            log.display()
        ),
    )
    .unwrap();
    Command::new("chmod").arg("+x").arg(&fake).status().unwrap();
    let stop = dir.join("stopping");
    if flag {
        std::fs::write(&stop, "").unwrap();
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/run_ids.sh");
    let out = Command::new("bash")
        .arg(script)
        .args([dir.to_str().unwrap(), "1", "2", "3"])
        .env("SOFTSHEAR", &fake)
        .env("CAMPAIGN_STOP", &stop)
        .output()
        .unwrap();
    let called = std::fs::read_to_string(&log).unwrap();
    (out.status.code(), called.lines().map(String::from).collect())
}

#[test]
fn a_task_the_other_worker_holds_is_skipped() {
    let tmp = tempfile::tempdir().unwrap();
    let (code, called) = run_ids(tmp.path(), false);
    assert_eq!(code, Some(0));
    assert_eq!(called, ["1", "2", "3"]);
}

#[test]
fn a_stop_ends_the_loop_at_the_interrupted_task() {
    let tmp = tempfile::tempdir().unwrap();
    let (code, called) = run_ids(tmp.path(), true);
    assert_eq!(code, Some(75));
    assert_eq!(called, ["1", "2"]);
}

/// `campaign.py splice FILE NAME < TEXT`, which `resolution.sh report` uses to write the
/// campaign's tables into the README.
fn splice(file: &Path, name: &str, text: &str) -> (Option<i32>, String) {
    use std::io::Write;
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/campaign.py");
    let mut child = Command::new("python3")
        .arg(script)
        .args(["splice", file.to_str().unwrap(), name])
        .stdin(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(text.as_bytes()).unwrap();
    let out = child.wait_with_output().unwrap();
    (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn splice_replaces_only_what_lies_between_the_markers() {
    let tmp = tempfile::tempdir().unwrap();
    let f = tmp.path().join("README.md");
    let before = "intro\n<!-- t:begin -->\nold 1\nold 2\n<!-- t:end -->\nafter\n";
    std::fs::write(&f, before).unwrap();
    assert_eq!(splice(&f, "t", "new table\n\n").0, Some(0));
    assert_eq!(
        std::fs::read_to_string(&f).unwrap(),
        "intro\n<!-- t:begin -->\nnew table\n<!-- t:end -->\nafter\n"
    );
}

#[test]
fn splice_refuses_a_file_without_its_markers_and_leaves_it_alone() {
    let tmp = tempfile::tempdir().unwrap();
    let f = tmp.path().join("README.md");
    // the end marker before the begin one, and a name that is not there at all
    let before = "<!-- t:end -->\nx\n<!-- t:begin -->\n";
    std::fs::write(&f, before).unwrap();
    for name in ["t", "other"] {
        let (code, err) = splice(&f, name, "new\n");
        assert_eq!(code, Some(1), "{name}");
        assert!(err.contains(&format!("<!-- {name}:begin -->")), "{err}");
        assert_eq!(std::fs::read_to_string(&f).unwrap(), before);
    }
}

/// `campaign.py ARGS...` from the repository; returns the exit status.
fn campaign(args: &[&Path]) -> Option<i32> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/campaign.py");
    Command::new("python3").arg(script).args(args).status().unwrap().code()
}

fn gunzip(p: &Path) -> Vec<u8> {
    use std::io::Read;
    let mut out = Vec::new();
    flate2::read::GzDecoder::new(std::fs::File::open(p).unwrap()).read_to_end(&mut out).unwrap();
    out
}

/// `resolution.sh sync` commits the AQS samples with `campaign.py sync WORK/aqs RESULTS
/// --checkpoints`: a sample whose directory results/ does not have yet (session 42: the first
/// sync of a new seed failed in the gzip writer and left the workers stopped) gets its
/// checkpoint and partial series, `restore` gives back the same bytes, and once the sample has
/// finished the whole series replaces them.
#[test]
fn aqs_sync_commits_a_new_sample_and_restore_gives_it_back() {
    let tmp = tempfile::tempdir().unwrap();
    let (work, results, back) =
        (tmp.path().join("aqs"), tmp.path().join("results"), tmp.path().join("back"));
    let s = work.join("seed=9");
    std::fs::create_dir_all(&s).unwrap();
    std::fs::write(s.join("config.toml"), "[system]\nseed = 9\n").unwrap();
    std::fs::write(s.join("checkpoint.json"), "{\"step\": 7}").unwrap();
    std::fs::write(s.join("aqs.csv"), "step,strain\n1,5e-5\n").unwrap();
    let sync = |w: &Path| campaign(&[Path::new("sync"), w, &results, Path::new("--checkpoints")]);
    assert_eq!(sync(&work), Some(0));
    let r = results.join("seed=9");
    assert_eq!(gunzip(&r.join("checkpoint.json.gz")), b"{\"step\": 7}");
    assert_eq!(gunzip(&r.join("aqs.partial.csv.gz")), b"step,strain\n1,5e-5\n");
    assert_eq!(campaign(&[Path::new("restore"), &results, &back]), Some(0));
    for f in ["config.toml", "checkpoint.json", "aqs.csv"] {
        assert_eq!(
            std::fs::read(back.join("seed=9").join(f)).unwrap(),
            std::fs::read(s.join(f)).unwrap(),
            "{f}"
        );
    }
    // finished: the run removes its checkpoint and writes its summary
    std::fs::remove_file(s.join("checkpoint.json")).unwrap();
    std::fs::write(s.join("aqs.csv"), "step,strain\n1,5e-5\n2,1e-4\n").unwrap();
    std::fs::write(s.join("summary.json"), "{}").unwrap();
    assert_eq!(sync(&work), Some(0));
    assert_eq!(gunzip(&r.join("aqs.csv.gz")), b"step,strain\n1,5e-5\n2,1e-4\n");
    assert!(!r.join("checkpoint.json.gz").exists() && !r.join("aqs.partial.csv.gz").exists());
}

/// `campaign.py summary REPORT` on a headline with two finite-size rows: one through three N
/// with a left-out smaller one (listed in its place by N), one through two N whose exponent
/// has no error (serde writes the NaN as null). Each becomes a table row with its samples, the
/// left-out N and its reason, and the report's words for the height, the slope and the
/// position (`SizeRow::text`).
#[test]
fn the_summary_tables_the_finite_size_rows() {
    let tmp = tempfile::tempdir().unwrap();
    let peak = |n: f64, samples: u32, phi: f64, chi: f64| {
        format!(
            r#"{{"n": {n}, "samples": {samples}, "phi_peak": {phi}, "phi_union": [0.63, 0.65],
                "chi_peak": {chi}, "chi_union": [1.0, 200.0]}}"#
        )
    };
    let headline = format!(
        r#"{{"peaks": [], "scorecard": [], "finite_size": [
            {{"observable": "chi_sigma", "curve": "shear.rate=0.00001", "rate": 1e-5,
              "peaks": [{}, {}, {}], "height": "grows", "height_exponent": [0.631, 0.094],
              "position": 0, "left_out": [[250.0, "maximum on the grid's edge"]],
              "text": {{"height": "grows with N", "exponent": "0.63 ± 0.09",
                       "position": "stays within the intervals"}}}},
            {{"observable": "chi_z", "curve": "shear.rate=0.0001", "rate": 1e-4,
              "peaks": [{}, {}], "height": "stays", "height_exponent": [0.08, null],
              "position": 1, "text": {{"height": "independent of N within the intervals",
              "exponent": "0.08 (two N)", "position": "moves up"}}}}]}}"#,
        peak(500.0, 3, 0.6392, 61.5),
        peak(1000.0, 2, 0.6396, 105.7),
        peak(2000.0, 2, 0.6407, 146.6),
        peak(500.0, 3, 0.6337, 45.3),
        peak(1000.0, 2, 0.6299, 42.4),
    );
    std::fs::write(tmp.path().join("headline.json"), headline).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/campaign.py");
    let out = Command::new("python3").arg(script).arg("summary").arg(tmp.path()).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    let rows: Vec<&str> = text.lines().filter(|l| l.starts_with("| 1e-")).collect();
    assert_eq!(
        rows,
        [
            "| 1e-5 | χ_σ | 250: left out (maximum on the grid's edge); 500 (3): 0.6392, 61.5; \
             1000 (2): 0.6396, 105.7; 2000 (2): 0.6407, 146.6 | grows with N | 0.63 ± 0.09 | \
             stays within the intervals |",
            "| 1e-4 | χ_z | 500 (3): 0.6337, 45.3; 1000 (2): 0.6299, 42.4 | independent of N \
             within the intervals | 0.08 (two N) | moves up |",
        ]
    );
}

/// `campaign.py status SWEEP` estimates the shear time left: each unfinished task at the median
/// `shear_wall_s` of the finished tasks of its curve (name without phi and seed), else of the
/// whole sweep. Here curve a has 3600 and 7200 s finished (median 7200) and one task left; curve
/// b none finished, so its two left count the sweep's median (7200): 6 core-hours in all.
#[test]
fn status_estimates_the_core_hours_left_per_curve() {
    let tmp = tempfile::tempdir().unwrap();
    let sweep = tmp.path();
    let names = [
        "rate=1e-4_n=500_phi=0.63_seed=1",
        "rate=1e-4_n=500_phi=0.64_seed=1",
        "rate=1e-4_n=500_phi=0.63_seed=2",
        "rate=1e-5_n=500_phi=0.63_seed=1",
        "rate=1e-5_n=500_phi=0.64_seed=1",
    ];
    let tasks: Vec<String> = names
        .iter()
        .enumerate()
        .map(|(id, n)| format!(r#"{{"id": {id}, "name": "{n}"}}"#))
        .collect();
    std::fs::write(sweep.join("tasks.json"), format!(r#"{{"tasks": [{}]}}"#, tasks.join(",")))
        .unwrap();
    for (n, wall) in [(names[0], 3600.0), (names[1], 7200.0)] {
        let d = sweep.join("tasks").join(n);
        std::fs::create_dir_all(&d).unwrap();
        let summary = format!(r#"{{"performance": {{"shear_wall_s": {wall}}}}}"#);
        std::fs::write(d.join("summary.json"), summary).unwrap();
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/campaign.py");
    let out = Command::new("python3").arg(script).arg("status").arg(sweep).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains(
            "2 finished, 0 checkpointed, 3 pending; about 6.0 core-hours of shearing left"
        ),
        "{text}"
    );
}

/// `scripts/background.sh CMD` on the work directory `w`, the results `res` and the queue
/// `queue`, with the test's build standing in as the binary of commit `test`.
fn background(cmd: &str, w: &Path, res: &Path, queue: &Path) -> std::process::Output {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/background.sh");
    let out = Command::new("bash")
        .arg(script)
        .arg(cmd)
        .env("BACKGROUND", w)
        .env("BACKGROUND_RESULTS", res)
        .env("BACKGROUND_QUEUE", queue)
        .output()
        .unwrap();
    assert!(out.status.success(), "{cmd}: {}", String::from_utf8_lossy(&out.stderr));
    out
}

/// Wait (at most two minutes) until `path` exists.
fn wait_for(path: &Path) -> bool {
    for _ in 0..1200 {
        if path.exists() {
            return true;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    false
}

/// The background queue (`scripts/background.sh`, which runs #30's and #31's long jamming
/// points over sessions): its runs go one after the other in the queue's order; `sync` copies
/// the finished samples into results/; on a fresh host (no work directory) `start` rebuilds the
/// run from them and its binary must reproduce the first committed sample, else the run is not
/// resumed and nothing is left behind.
#[test]
fn the_background_queue_chains_syncs_and_checks_a_restore() {
    let tmp = tempfile::tempdir().unwrap();
    let (w, res, queue) = (tmp.path().join("w"), tmp.path().join("res"), tmp.path().join("q"));
    let tiny = "examples/jamming.toml --set system.n=64 --set jamming.strain=0.01 \
                --set jamming.average_from=0.005 --threads 2";
    std::fs::write(
        &queue,
        format!("# two runs\na {tiny} --set jamming.samples=2\nb/c {tiny} --set system.seed=5 --set jamming.samples=1\n"),
    )
    .unwrap();
    std::fs::create_dir_all(w.join("bin/test")).unwrap();
    std::fs::copy(env!("CARGO_BIN_EXE_softshear"), w.join("bin/test/softshear")).unwrap();
    for name in ["a", "b/c"] {
        std::fs::create_dir_all(res.join(name)).unwrap();
        std::fs::write(res.join(name).join("COMMIT"), "test\n").unwrap();
    }
    background("start", &w, &res, &queue);
    assert!(wait_for(&w.join("b/c/summary.json")), "the queue did not reach its second run");
    assert!(w.join("a/summary.json").exists());
    let log = std::fs::read_to_string(w.join("queue.log")).unwrap();
    let order: Vec<&str> = log.lines().filter(|l| l.ends_with(": start")).collect();
    assert_eq!(order.len(), 2, "{log}");
    assert!(order[0].contains(" a: ") && order[1].contains(" b/c: "), "{log}");

    background("sync", &w, &res, &queue);
    for f in ["a/summary.json", "a/samples/000.csv", "a/samples/001.json", "b/c/samples/000.csv"] {
        assert!(res.join(f).exists(), "{f} not synced");
    }
    let phi_j = |p: &Path| -> f64 {
        let s: serde_json::Value = serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap();
        s["phi_j"].as_f64().unwrap()
    };
    let committed = phi_j(&res.join("a/samples/001.json"));

    // A fresh host: the run is rebuilt from results/ and checked, and a sample not committed
    // is run again, to the same bits.
    for f in ["a/samples/001.json", "a/samples/001.csv", "a/summary.json"] {
        std::fs::remove_file(res.join(f)).unwrap();
    }
    std::fs::remove_dir_all(w.join("a")).unwrap();
    background("start", &w, &res, &queue);
    assert!(wait_for(&w.join("a/summary.json")), "the restored run did not finish");
    assert_eq!(phi_j(&w.join("a/samples/001.json")), committed);

    // A committed sample the binary does not reproduce: no resume, no directory left.
    let csv = res.join("a/samples/000.csv");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[1] = lines[1].replacen(',', ",9", 1);
    std::fs::write(&csv, lines.join("\n") + "\n").unwrap();
    std::fs::remove_dir_all(w.join("a")).unwrap();
    background("start", &w, &res, &queue);
    let log = w.join("queue.log");
    for _ in 0..1200 {
        if std::fs::read_to_string(&log).unwrap().contains("does not reproduce") {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    assert!(std::fs::read_to_string(&log).unwrap().contains("does not reproduce"));
    for _ in 0..100 {
        if !w.join("a").exists() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    assert!(!w.join("a").exists(), "the refused restore left its directory");
}
