//! Ensemble sweeps: a sweep file expands a base config over lists of values into a task table
//! with parameter-named task directories; tasks run locally on K cores or as a Slurm job array,
//! each idempotently (done tasks are skipped, killed ones resume from their checkpoint, a task
//! whose config changed is refused unless forced); `collect` turns finished tasks into the
//! ensemble tables (see [`collect`]).
//!
//! Sweep file (TOML):
//!
//! ```toml
//! base = "../examples/quick.toml"   # optional, relative to the sweep file
//! [set]                              # fixed overrides of the base
//! "shear.strain" = 3.0
//! [grid]                             # every combination of these
//! "system.phi" = [0.62, 0.63]
//! "shear.rate" = [1e-2, 1e-3]
//! "system.seed" = { from = 1, count = 4 }
//! [[extra]]                          # more points over the same keys (optional, repeatable)
//! "shear.rate" = [1e-2]              # a key left out (the seed here) takes [grid]'s values
//! "system.phi" = [0.625]
//! ```
//!
//! The tasks are the union of the grids, in the main grid's order, so extra points (a finer phi
//! grid near a peak at one rate, say) leave every other task as it was.
//!
//! Task order and names do not depend on the order of keys or values in the file: keys are
//! sorted by name, values numerically. A task's directory is named by its parameters, so
//! extending a grid never orphans finished results.

pub mod collect;
pub mod figures;
pub mod finite_size;
pub mod slurm;

use crate::config::Config;
use crate::error::Error;
use crate::io;
use crate::run::{self, Control, Outcome};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

pub const TASKS: &str = "tasks.json";
pub const SWEEP: &str = "sweep.toml";
pub const ERROR: &str = "error.txt";

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    base: Option<PathBuf>,
    #[serde(default)]
    set: toml::Table,
    #[serde(default)]
    grid: toml::Table,
    /// More points: each a grid over [`SweepFile::grid`]'s keys (a key left out takes the
    /// main grid's values), the tasks being the union.
    #[serde(default)]
    extra: Vec<toml::Table>,
}

/// One task: its parameters (key, value as TOML text) and its directory name.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Task {
    pub id: usize,
    pub name: String,
    pub params: Vec<(String, String)>,
    pub config: Config,
    /// The task's identity: [`run::physics_hash`] of its config (absent in the tables of
    /// earlier builds, where the config itself decides).
    #[serde(default)]
    pub hash: String,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TaskTable {
    pub softshear_version: String,
    pub tasks: Vec<Task>,
    /// Directories of tasks whose config changed, moved aside by the last [`create`].
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stale: Vec<String>,
}

/// Move task `t`'s directory to `NAME.WHY-K` (the first free K) and return the new path.
fn move_aside(dir: &Path, t: &Task, why: &str) -> Result<String, Error> {
    let d = task_dir(dir, t);
    let aside = (1..)
        .map(|k| d.with_file_name(format!("{}.{why}-{k}", t.name)))
        .find(|p| !p.exists())
        .expect("a free name");
    std::fs::rename(&d, &aside).map_err(|e| Error::io(&d, e))?;
    Ok(aside.display().to_string())
}

/// Start the failed tasks of the sweep in `dir` afresh: each failed directory (its error
/// and any checkpoint it resumed from) is moved to `NAME.failed-K`, kept for inspection.
/// Returns the new paths.
pub fn restart_failed(dir: &Path) -> Result<Vec<String>, Error> {
    let table = load(dir)?;
    let failed = table.tasks.iter().filter(|t| state_of(dir, t) == TaskState::Failed);
    failed.map(|t| move_aside(dir, t, "failed")).collect()
}

/// The config a task directory's run was made with: its summary's, else its `config.toml`
/// (a started run), else none.
pub fn recorded_config(dir: &Path, t: &Task) -> Result<Option<Config>, Error> {
    Ok(run::recorded_config(&task_dir(dir, t))?.map(|(c, _)| c))
}

/// A grid value: a number or other TOML value, ordered numerically where possible.
fn sort_key(v: &toml::Value) -> (u8, f64, String) {
    match v {
        toml::Value::Integer(i) => (0, *i as f64, String::new()),
        toml::Value::Float(f) => (0, *f, String::new()),
        other => (1, 0.0, other.to_string()),
    }
}

fn value_order(a: &toml::Value, b: &toml::Value) -> std::cmp::Ordering {
    let (x, y) = (sort_key(a), sort_key(b));
    x.0.cmp(&y.0).then(x.1.total_cmp(&y.1)).then(x.2.cmp(&y.2))
}

/// The axes of a grid table, sorted by key, each with its values sorted and deduplicated; a
/// key of `inherit` that `grid` leaves out keeps its values there.
fn axes_of(
    grid: &toml::Table,
    inherit: &[(String, Vec<toml::Value>)],
) -> Result<Vec<(String, Vec<toml::Value>)>, Error> {
    let mut axes: Vec<(String, Vec<toml::Value>)> = Vec::new();
    for (k, v) in grid {
        let mut vals = expand(k, v)?;
        vals.sort_by(value_order);
        vals.dedup();
        axes.push((k.clone(), vals));
    }
    for (k, vals) in inherit {
        if !grid.contains_key(k) {
            axes.push((k.clone(), vals.clone()));
        }
    }
    axes.sort_by(|a, b| a.0.cmp(&b.0));
    Ok(axes)
}

/// Every combination of the axes' values, in their order (the first axis slowest).
fn combinations(axes: &[(String, Vec<toml::Value>)]) -> Vec<Vec<(String, toml::Value)>> {
    let mut combos: Vec<Vec<(String, toml::Value)>> = vec![Vec::new()];
    for (k, vals) in axes {
        combos = combos
            .into_iter()
            .flat_map(|c| {
                vals.iter().map(move |v| {
                    let mut c = c.clone();
                    c.push((k.clone(), v.clone()));
                    c
                })
            })
            .collect();
    }
    combos
}

/// Short text of a value for directory names: plain decimals for moderate numbers, exponent
/// form for small or large ones.
fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::Float(f) => {
            let a = f.abs();
            if a != 0.0 && !(1e-3..1e6).contains(&a) {
                format!("{f:e}")
            } else {
                format!("{f}")
            }
        }
        toml::Value::String(s) => s.replace(['/', ' ', '='], "-"),
        other => other.to_string(),
    }
}

fn expand(key: &str, v: &toml::Value) -> Result<Vec<toml::Value>, Error> {
    match v {
        toml::Value::Array(a) if !a.is_empty() => Ok(a.clone()),
        toml::Value::Table(t) => {
            let from = t.get("from").and_then(|x| x.as_integer());
            let count = t.get("count").and_then(|x| x.as_integer());
            match (from, count) {
                (Some(f), Some(c)) if c > 0 => Ok((f..f + c).map(toml::Value::Integer).collect()),
                _ => Err(Error::Config(format!(
                    "grid.\"{key}\": a range needs integers from and count >= 1"
                ))),
            }
        }
        _ => Err(Error::Config(format!(
            "grid.\"{key}\": expected a non-empty list or {{ from, count }}"
        ))),
    }
}

/// Expand a sweep file into its task table (configs validated).
pub fn plan(sweep_path: &Path) -> Result<TaskTable, Error> {
    let text = std::fs::read_to_string(sweep_path).map_err(|e| Error::io(sweep_path, e))?;
    let sf: SweepFile = toml::from_str(&text)
        .map_err(|e| Error::Config(format!("{}: {}", sweep_path.display(), e.message())))?;
    let base_text = match &sf.base {
        Some(b) => {
            let p = sweep_path.parent().unwrap_or(Path::new(".")).join(b);
            std::fs::read_to_string(&p).map_err(|e| Error::io(&p, e))?
        }
        None => String::new(),
    };
    let mut fixed: Vec<String> = Vec::new();
    for (k, v) in &sf.set {
        fixed.push(format!("{k}={v}"));
    }
    let axes = axes_of(&sf.grid, &[])?;
    let mut combos = combinations(&axes);
    for (k, extra) in sf.extra.iter().enumerate() {
        if let Some(key) = extra.keys().find(|key| !sf.grid.contains_key(*key)) {
            return Err(Error::Config(format!(
                "extra[{k}].\"{key}\": not a key of [grid] (an extra grid adds points over the same keys)"
            )));
        }
        combos.extend(combinations(&axes_of(extra, &axes)?));
    }
    // The union in the main grid's order (keys by name, values numerically), which leaves a
    // sweep without extras exactly as it was.
    combos.sort_by(|a, b| {
        a.iter()
            .zip(b)
            .map(|((_, x), (_, y))| value_order(x, y))
            .find(|o| o.is_ne())
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    combos.dedup();
    let mut tasks = Vec::with_capacity(combos.len());
    for (id, combo) in combos.into_iter().enumerate() {
        let mut sets = fixed.clone();
        sets.extend(combo.iter().map(|(k, v)| format!("{k}={v}")));
        let config = Config::from_toml(&base_text, &sets)?;
        let name = if combo.is_empty() {
            "single".to_string()
        } else {
            combo
                .iter()
                .map(|(k, v)| format!("{}={}", k.rsplit('.').next().unwrap_or(k), value_text(v)))
                .collect::<Vec<_>>()
                .join("_")
        };
        let params = combo.iter().map(|(k, v)| (k.clone(), v.to_string())).collect();
        let hash = run::physics_hash(run::Protocol::Shear, &config);
        tasks.push(Task { id, name, params, config, hash });
    }
    let mut names: Vec<&str> = tasks.iter().map(|t| t.name.as_str()).collect();
    names.sort_unstable();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        return Err(Error::Config(format!("two tasks share the directory name {}", w[0])));
    }
    Ok(TaskTable { softshear_version: env!("CARGO_PKG_VERSION").into(), tasks, stale: Vec::new() })
}

/// Write the task table of `sweep_path` into `dir` (with a copy of the sweep file). A task
/// directory holding a run of another config (the sweep's `[set]` or base changed since) is
/// stale: it is moved aside to `<name>.stale-K`, never deleted, so that the task runs again;
/// [`TaskTable::stale`] names them.
///
/// Planning is refused while the sweep is in use: while a `sweep run` executor works in it
/// (it would go on with the old configs and mix them into `collect`), or while a task that
/// would move aside is running (a Slurm element, `run-task`). Nothing moves before all are
/// checked.
pub fn create(sweep_path: &Path, dir: &Path) -> Result<TaskTable, Error> {
    let mut table = plan(sweep_path)?;
    std::fs::create_dir_all(dir.join("tasks")).map_err(|e| Error::io(dir, e))?;
    if let Some(holder) = executor_of(dir)? {
        return Err(Error::Busy(format!(
            "{}: a sweep executor ({holder}) is running in it; stop it before planning again",
            dir.display()
        )));
    }
    let mut stale = Vec::new();
    for t in &table.tasks {
        if let Some(old) = recorded_config(dir, t)? {
            if !run::same_physics(run::Protocol::Shear, &old, &t.config) {
                // Taken and released: busy means a live process is running the old config.
                drop(run::RunLock::acquire(&task_dir(dir, t))?);
                stale.push(t);
            }
        }
    }
    for t in stale {
        table.stale.push(move_aside(dir, t, "stale")?);
    }
    let text = std::fs::read(sweep_path).map_err(|e| Error::io(sweep_path, e))?;
    io::write_atomic(&dir.join(SWEEP), &text)?;
    io::write_json(&dir.join(TASKS), &table)?;
    Ok(table)
}

/// The lock file of one `sweep run` executor (several may share a sweep: each skips the
/// tasks another holds).
fn executor_lock(dir: &Path) -> PathBuf {
    dir.join(format!("{EXECUTOR_LOCK_PREFIX}{}.lock", std::process::id()))
}

const EXECUTOR_LOCK_PREFIX: &str = "executor.";

/// A live executor of the sweep in `dir` other than this process, if any.
fn executor_of(dir: &Path) -> Result<Option<String>, Error> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    Ok(entries.flatten().find_map(|e| {
        let name = e.file_name().to_string_lossy().into_owned();
        let mine = name.starts_with(EXECUTOR_LOCK_PREFIX) && name.ends_with(".lock");
        if !mine {
            return None;
        }
        let holder = run::RunLock::holder(&e.path());
        if holder.is_none() && e.path() != executor_lock(dir) {
            // Left by a dead executor.
            let _ = std::fs::remove_file(e.path());
        }
        holder
    }))
}

pub fn load(dir: &Path) -> Result<TaskTable, Error> {
    run::read_json(&dir.join(TASKS))
}

pub fn task_dir(dir: &Path, t: &Task) -> PathBuf {
    dir.join("tasks").join(&t.name)
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TaskState {
    Done,
    Failed,
    Partial,
    Pending,
}

pub fn state_of(dir: &Path, t: &Task) -> TaskState {
    let d = task_dir(dir, t);
    if d.join(run::SUMMARY).exists() {
        TaskState::Done
    } else if d.join(ERROR).exists() {
        TaskState::Failed
    } else if d.join(run::CHECKPOINT).exists() {
        TaskState::Partial
    } else {
        TaskState::Pending
    }
}

/// Run one task (what a Slurm array element runs). `force` discards a directory whose config
/// differs from the task's. A task another process is running is left alone (reported as
/// interrupted, no error recorded).
pub fn run_task(dir: &Path, t: &Task, stop: &AtomicBool, force: bool) -> Result<Outcome, Error> {
    let d = task_dir(dir, t);
    let _ = std::fs::remove_file(d.join(ERROR));
    let mut progress = |_p: run::Progress| {};
    let mut ctl = Control { stop, progress: &mut progress, halt_after_steps: None };
    let mut cfg = t.config.clone();
    cfg.run.threads = 1;
    let r = match run::run_shear(&cfg, &d, &mut ctl) {
        Err(Error::Mismatch(_)) if force => {
            std::fs::remove_dir_all(&d).map_err(|e| Error::io(&d, e))?;
            run::run_shear(&cfg, &d, &mut ctl)
        }
        // The run's advice (another --out) is not run-task's.
        Err(Error::Mismatch(_)) => Err(Error::Mismatch(format!(
            "{} holds a run of a different config than task {} of the sweep; rerun with \
             --force to discard it, or plan the sweep again (it moves such runs aside)",
            d.display(),
            t.id
        ))),
        other => other,
    };
    if let Err(Error::Busy(_)) = &r {
        // Another executor is running this task: not a failure, and not ours to record.
        return Ok(Outcome::Interrupted { step: 0 });
    }
    if let Err(e) = &r {
        std::fs::create_dir_all(&d).map_err(|e| Error::io(&d, e))?;
        io::write_atomic(&d.join(ERROR), format!("{e}\n").as_bytes())?;
    }
    r
}

/// Counts for a progress display.
#[derive(Clone, Copy, Debug, Default)]
pub struct SweepProgress {
    pub total: usize,
    pub done: usize,
    pub running: usize,
    pub failed: usize,
}

/// Run every unfinished task on `jobs` worker threads. Returns the final counts; interrupted
/// tasks keep their checkpoints and count as neither done nor failed.
pub fn run_local(
    dir: &Path,
    jobs: usize,
    stop: &AtomicBool,
    report: &(dyn Fn(SweepProgress) + Sync),
) -> Result<SweepProgress, Error> {
    let _executor = run::RunLock::file(executor_lock(dir), dir)?;
    let table = load(dir)?;
    let pending: Vec<&Task> =
        table.tasks.iter().filter(|t| state_of(dir, t) != TaskState::Done).collect();
    let total = table.tasks.len();
    let done = AtomicUsize::new(total - pending.len());
    let running = AtomicUsize::new(0);
    let failed = AtomicUsize::new(0);
    let counts = || SweepProgress {
        total,
        done: done.load(Ordering::SeqCst),
        running: running.load(Ordering::SeqCst),
        failed: failed.load(Ordering::SeqCst),
    };
    report(counts());
    // Plain worker threads pulling from a shared index: each task builds its own one-thread
    // pool, and blocking in a nested rayon pool would let an outer rayon worker start more tasks
    // than `jobs`.
    let jobs = if jobs == 0 { crate::parallel::usable_cores() } else { jobs };
    let next = AtomicUsize::new(0);
    std::thread::scope(|scope| {
        for _ in 0..jobs.min(pending.len()) {
            scope.spawn(|| loop {
                if stop.load(Ordering::SeqCst) {
                    return;
                }
                let Some(t) = pending.get(next.fetch_add(1, Ordering::SeqCst)) else { return };
                running.fetch_add(1, Ordering::SeqCst);
                report(counts());
                let r = run_task(dir, t, stop, false);
                running.fetch_sub(1, Ordering::SeqCst);
                match r {
                    Ok(Outcome::Completed(_)) | Ok(Outcome::AlreadyDone) => {
                        done.fetch_add(1, Ordering::SeqCst);
                    }
                    // (Partial is a jamming-point state; sweep tasks are shear runs.)
                    Ok(Outcome::Interrupted { .. } | Outcome::Partial { .. }) => {}
                    Err(_) => {
                        failed.fetch_add(1, Ordering::SeqCst);
                    }
                }
                report(counts());
            });
        }
    });
    Ok(counts())
}

/// One line per unfinished task state, with the error line of failed ones.
pub fn status(dir: &Path) -> Result<(SweepProgress, Vec<(String, String)>), Error> {
    let table = load(dir)?;
    let mut p = SweepProgress { total: table.tasks.len(), ..Default::default() };
    let mut failures = Vec::new();
    for t in &table.tasks {
        match state_of(dir, t) {
            TaskState::Done => p.done += 1,
            TaskState::Failed => {
                p.failed += 1;
                let e = std::fs::read_to_string(task_dir(dir, t).join(ERROR)).unwrap_or_default();
                failures.push((t.name.clone(), e.trim().to_string()));
            }
            TaskState::Partial => p.running += 1,
            TaskState::Pending => {}
        }
    }
    Ok((p, failures))
}
