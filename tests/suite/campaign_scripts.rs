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
