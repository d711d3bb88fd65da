//! Slurm job arrays for a sweep: one `sbatch --array` script per block of at most
//! `max_array` tasks (a cluster's MaxArraySize), throttled with `%M`. Each element runs
//! `softshear run-task DIR --id I`. Slurm signals the job 120 s before its time limit (and on
//! preemption); the task then checkpoints and exits with status 75, and the script requeues
//! it, so the next start resumes where it stopped.

use super::TaskTable;
use crate::error::Error;
use std::path::Path;

#[derive(Clone, Debug)]
pub struct SlurmOptions {
    /// Largest array a cluster accepts (Slurm's default MaxArraySize is 1001: indices 0..1000).
    pub max_array: usize,
    /// At most this many elements of an array run at once.
    pub throttle: usize,
    pub time: String,
    pub partition: Option<String>,
    pub mem: String,
    /// The softshear executable the nodes run.
    pub exe: String,
}

impl Default for SlurmOptions {
    fn default() -> Self {
        Self {
            max_array: 1000,
            throttle: 100,
            time: "24:00:00".into(),
            partition: None,
            mem: "1G".into(),
            exe: "softshear".into(),
        }
    }
}

/// (file name, script text) for each array block.
pub fn scripts(dir: &Path, table: &TaskTable, o: &SlurmOptions) -> Vec<(String, String)> {
    let n = table.tasks.len();
    let per = o.max_array.max(1);
    let dir_s = dir.display().to_string();
    let name = dir.file_name().map_or("sweep".into(), |f| f.to_string_lossy().into_owned());
    (0..n.div_ceil(per))
        .map(|b| {
            let offset = b * per;
            let len = per.min(n - offset);
            let mut s = String::new();
            s.push_str("#!/bin/bash\n");
            s.push_str(&format!("#SBATCH --job-name=softshear-{name}-{b}\n"));
            s.push_str(&format!("#SBATCH --array=0-{}%{}\n", len - 1, o.throttle.max(1)));
            s.push_str("#SBATCH --ntasks=1\n#SBATCH --cpus-per-task=1\n");
            s.push_str(&format!("#SBATCH --mem={}\n", o.mem));
            s.push_str(&format!("#SBATCH --time={}\n", o.time));
            if let Some(p) = &o.partition {
                s.push_str(&format!("#SBATCH --partition={p}\n"));
            }
            s.push_str(&format!("#SBATCH --output={dir_s}/slurm/logs/%A_%a.out\n"));
            s.push_str("#SBATCH --open-mode=append\n#SBATCH --requeue\n");
            s.push_str("#SBATCH --signal=B:TERM@120\n");
            s.push_str(&format!(
                "# tasks {offset}..{} of {n} in {dir_s}/tasks.json\n",
                offset + len - 1
            ));
            s.push_str("set -u\n");
            s.push_str(&format!("id=$(( {offset} + SLURM_ARRAY_TASK_ID ))\n"));
            s.push_str(&format!("\"{}\" run-task \"{dir_s}\" --id \"$id\" &\n", o.exe));
            s.push_str("pid=$!\n");
            s.push_str("# Forward the time-limit / preemption signal: the task checkpoints and exits 75.\n");
            s.push_str("trap 'kill -TERM \"$pid\" 2>/dev/null' TERM\n");
            s.push_str("wait \"$pid\"; rc=$?\n");
            s.push_str("if [ \"$rc\" -gt 128 ]; then wait \"$pid\"; rc=$?; fi\n");
            s.push_str("if [ \"$rc\" -eq 75 ]; then\n");
            s.push_str("  scontrol requeue \"${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}\"\n");
            s.push_str("fi\nexit \"$rc\"\n");
            (format!("array_{b}.sbatch"), s)
        })
        .collect()
}

/// Write the array scripts of the sweep in `dir` into `dir/slurm` (with `logs/` for their
/// output) and return their paths.
pub fn write_scripts(dir: &Path, o: &SlurmOptions) -> Result<Vec<std::path::PathBuf>, Error> {
    let table = super::load(dir)?;
    let dir = std::fs::canonicalize(dir).map_err(|e| Error::io(dir, e))?;
    let sd = dir.join("slurm");
    std::fs::create_dir_all(sd.join("logs")).map_err(|e| Error::io(&sd, e))?;
    let mut paths = Vec::new();
    for (name, text) in scripts(&dir, &table, o) {
        let p = sd.join(name);
        crate::io::write_atomic(&p, text.as_bytes())?;
        paths.push(p);
    }
    Ok(paths)
}
