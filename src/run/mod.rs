//! Run directories: a computation that lives in a directory, advances in chunks, checkpoints,
//! resumes with the same bits, and ends with a summary written last (so that its presence
//! marks a finished run). One driver ([`execute`]) owns locking, resume, chunking, progress,
//! signals, checkpoints and the summary write; each protocol is one [`Job`]: the shear run
//! ([`shear`]), AQS ([`aqs`]) and a jamming-point sample ([`jamming`]). The flow curve
//! ([`flow_curve`]) is a sequence of shear and AQS directories.
//!
//! A run directory holds `config.toml` (the resolved config, written once the preparation has
//! succeeded), `checkpoint.json` while unfinished, the protocol's own outputs and
//! `summary.json`. Resuming: a directory with a checkpoint continues from it (the config must
//! describe the same physics, [`same_physics`]); output files are cut back to the length they
//! had at the checkpoint, so a killed and resumed run ends with the same bits as an
//! uninterrupted one.

pub mod aqs;
pub mod flow_curve;
pub mod jamming;
pub mod shear;

pub use crate::io::read_json;
pub use crate::io::SERIES;
pub use shear::{run_shear, Performance, Schedule, Summary, SERIES_COLUMNS};

use crate::config::Config;
use crate::error::Error;
use crate::io;
use crate::minimize;
use crate::neighbor::NeighborList;
use crate::prepare;
pub use crate::prepare::{initial_state, Preparation};
use crate::protocol::At;
use crate::state::State;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::fs::OpenOptions;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

pub const CHECKPOINT: &str = "checkpoint.json";
pub const SUMMARY: &str = "summary.json";
pub const TRAJECTORY: &str = "trajectory.xyz";
/// The trajectory with `output.trajectory_format = "gsd"`.
pub const TRAJECTORY_GSD: &str = "trajectory.gsd";
pub const FINAL: &str = "final.xyz";
pub const CONFIG: &str = "config.toml";
pub const LOCK: &str = "run.lock";

/// Whether `dir` or a directory below it (two levels down) holds a checkpoint, in any of the
/// layouts the protocols write: a run's [`CHECKPOINT`] (shear, AQS), a flow curve's rate or
/// AQS subdirectory's ([`flow_curve`]), or a jamming sample's `samples/NNN.ckpt.json`
/// ([`jamming::SAMPLE_CHECKPOINT`]). The binary uses it to say whether an interrupted run left
/// anything to resume.
pub fn holds_checkpoint(dir: &Path) -> bool {
    let sample = format!(".{}", jamming::SAMPLE_CHECKPOINT);
    let is_checkpoint = |p: &Path| {
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
        name == CHECKPOINT || name.ends_with(&sample)
    };
    let entries = |d: &Path| std::fs::read_dir(d).into_iter().flatten().flatten().map(|e| e.path());
    entries(dir).any(|p| {
        is_checkpoint(&p)
            || entries(&p).any(|q| is_checkpoint(&q) || entries(&q).any(|r| is_checkpoint(&r)))
    })
}

/// Version of the checkpoint layout; a checkpoint of another layout is refused with a clear
/// message rather than misread. Bump it whenever a serialised state type changes meaning.
pub const CHECKPOINT_FORMAT: u32 = 2;

/// What a run is doing, for progress displays.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Preparing the start (FIRE).
    Relax,
    /// Finite-rate shear steps.
    Shear,
    /// AQS steps.
    Aqs,
    /// AQS steps summed over the samples of a jamming-point run.
    Samples,
}

/// Where the run stands, for progress displays. While relaxing, `step` counts FIRE
/// iterations, `total_steps` is the iteration cap and `fmax` the current max|F| (else NaN).
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    pub phase: Phase,
    pub step: u64,
    pub total_steps: u64,
    pub strain: f64,
    pub fmax: f64,
}

/// How the caller steers a run: a stop flag (set by a signal handler) and a progress callback.
pub struct Control<'a> {
    pub stop: &'a AtomicBool,
    pub progress: &'a mut (dyn FnMut(Progress) + Send),
    /// Testing hook: behave as if stopped once this many steps are done.
    pub halt_after_steps: Option<u64>,
}

impl Control<'_> {
    /// The step at which the next chunk of `chunk` steps from `step` ends (earlier if the
    /// testing halt falls inside it).
    pub fn chunk_end(&self, step: u64, chunk: u64) -> u64 {
        let next = step + chunk;
        self.halt_after_steps.map_or(next, |h| next.min(h.max(step)))
    }

    /// Whether a run at `step` has been asked to stop (signal, or the testing halt).
    pub fn should_stop(&self, step: u64) -> bool {
        self.stop.load(Ordering::SeqCst) || self.halt_after_steps.is_some_and(|h| step >= h)
    }
}

pub enum Outcome<S = Summary> {
    Completed(Box<S>),
    AlreadyDone,
    Interrupted {
        step: u64,
    },
    /// This process did its share of a run shared with others (a subset of the jamming
    /// samples), and `done` of `total` parts are complete; the process that completes the
    /// last writes the summary.
    Partial {
        done: usize,
        total: usize,
    },
}

/// A finished computation's result in one line (what the command line prints).
pub trait OneLine {
    fn headline(&self) -> String;
}

/// A resumable computation: its serialised form is the checkpoint; the files it appends to
/// are opened beside it ([`Job::Files`]) and cut back to the lengths it recorded.
pub trait Job: Serialize + DeserializeOwned {
    /// The output files written while the job advances.
    type Files;
    /// What the finished job reports (written as its summary file).
    type Summary: Serialize;
    const PHASE: Phase;
    /// Steps between progress reports, stop checks and checkpoint checks.
    const CHUNK_STEPS: u64;
    /// Steps done and planned, and the strain reached.
    fn at(&self) -> At;
    /// Open the output files in `dir`: fresh (and write the start's outputs), or cut back to
    /// the lengths recorded by [`Job::sync`] in this checkpoint.
    fn open(&mut self, dir: &Path, fresh: bool) -> Result<Self::Files, Error>;
    /// Advance to step `until` (or the end). A job whose steps are long (a minimisation) may
    /// watch `stop` inside a step and return [`Error::Interrupted`], left at the last finished
    /// step, so that the caller checkpoints it there.
    fn advance(
        &mut self,
        until: u64,
        files: &mut Self::Files,
        stop: &AtomicBool,
    ) -> Result<(), Error>;
    /// Account `seconds` of wall time spent advancing.
    fn add_wall(&mut self, seconds: f64);
    /// Flush the output files and record their lengths, before the job is saved.
    fn sync(&mut self, files: &mut Self::Files) -> Result<(), Error>;
    /// Write the final outputs into `dir` and return the summary.
    fn finish(&mut self, dir: &Path, files: Self::Files) -> Result<Self::Summary, Error>;
}

/// The files of one job: its directory, lock, checkpoint and summary.
pub struct Place {
    pub dir: PathBuf,
    pub lock: PathBuf,
    pub checkpoint: PathBuf,
    pub summary: PathBuf,
}

impl Place {
    /// A run directory: `run.lock`, `checkpoint.json`, `summary.json`.
    pub fn run_dir(dir: &Path) -> Self {
        Self {
            dir: dir.to_path_buf(),
            lock: dir.join(LOCK),
            checkpoint: dir.join(CHECKPOINT),
            summary: dir.join(SUMMARY),
        }
    }
}

/// Run `J` in `place`, the one driver of every protocol: take the lock, skip a finished job,
/// resume a checkpoint (`check` vets it) or start one (`fresh`), advance chunk by chunk with
/// progress, stop on request with a checkpoint, checkpoint every `interval` seconds, then
/// write the final outputs and the summary, and remove the checkpoint.
pub fn execute<J: Job>(
    place: &Place,
    interval: f64,
    ctl: &mut Control,
    fresh: impl FnOnce(&mut Control) -> Result<J, Error>,
    check: impl FnOnce(&mut J) -> Result<(), Error>,
) -> Result<Outcome<J::Summary>, Error> {
    let _lock = RunLock::file(place.lock.clone(), &place.dir)?;
    io::remove_stale_temporaries(&place.dir);
    if place.summary.exists() {
        // Finished by another process since the caller looked.
        return Ok(Outcome::AlreadyDone);
    }
    let resumed = place.checkpoint.exists();
    let mut job = if resumed {
        let mut j: J = read_checkpoint(&place.checkpoint)?;
        check(&mut j)?;
        j
    } else {
        match fresh(ctl) {
            // Stopped while preparing (FIRE): nothing to save, nothing written yet.
            Err(Error::Interrupted { step }) => return Ok(Outcome::Interrupted { step }),
            other => other?,
        }
    };
    let mut files = job.open(&place.dir, !resumed)?;
    if !resumed {
        save(&mut job, &mut files, &place.checkpoint)?;
    }
    let mut last_save = Instant::now();
    while !job.at().done() {
        let step = job.at().step;
        if ctl.should_stop(step) {
            save(&mut job, &mut files, &place.checkpoint)?;
            return Ok(Outcome::Interrupted { step });
        }
        let t = Instant::now();
        match job.advance(ctl.chunk_end(step, J::CHUNK_STEPS), &mut files, ctl.stop) {
            Err(Error::Interrupted { .. }) => {
                save(&mut job, &mut files, &place.checkpoint)?;
                return Ok(Outcome::Interrupted { step: job.at().step });
            }
            other => other?,
        }
        job.add_wall(t.elapsed().as_secs_f64());
        let at = job.at();
        (ctl.progress)(Progress {
            phase: J::PHASE,
            step: at.step,
            total_steps: at.total_steps,
            strain: at.strain,
            fmax: f64::NAN,
        });
        if !at.done() && last_save.elapsed().as_secs_f64() >= interval {
            save(&mut job, &mut files, &place.checkpoint)?;
            last_save = Instant::now();
        }
    }
    job.sync(&mut files)?;
    let summary = job.finish(&place.dir, files)?;
    io::write_json(&place.summary, &summary)?;
    std::fs::remove_file(&place.checkpoint).map_err(|e| Error::io(&place.checkpoint, e))?;
    Ok(Outcome::Completed(Box::new(summary)))
}

fn save<J: Job>(job: &mut J, files: &mut J::Files, path: &Path) -> Result<(), Error> {
    job.sync(files)?;
    io::write_atomic(path, &serde_json::to_vec(job).expect("a checkpoint serialises"))
}

/// [`execute`] in a run directory of `protocol` for `cfg`: a finished run or a checkpoint of
/// another config is refused, a resumed checkpoint continues under `cfg` (the same physics;
/// the summary records the config of the command that finished the run), and `config.toml`
/// is written once `fresh` has prepared the start.
pub fn execute_in_dir<J: Job>(
    protocol: Protocol,
    cfg: &Config,
    dir: &Path,
    ctl: &mut Control,
    config_of: impl FnOnce(&mut J) -> &mut Config,
    fresh: impl FnOnce(&mut Control) -> Result<J, Error>,
) -> Result<Outcome<J::Summary>, Error> {
    if finished(protocol, cfg, dir)? {
        // A kill between the summary and the lock's removal left the lock of a dead process
        // in a finished directory; a live holder's stays.
        let lock = dir.join(LOCK);
        if lock.exists() && RunLock::holder(&lock).is_none() {
            let _ = std::fs::remove_file(&lock);
        }
        return Ok(Outcome::AlreadyDone);
    }
    let check = |j: &mut J| {
        let c = config_of(j);
        if same_physics(protocol, c, cfg) {
            *c = cfg.clone();
            Ok(())
        } else {
            Err(Error::Mismatch(format!(
                "{} holds a checkpoint of a different config; choose another --out or delete it",
                dir.display()
            )))
        }
    };
    let fresh = |ctl: &mut Control| {
        let j = fresh(ctl)?;
        io::write_atomic(&dir.join(CONFIG), cfg.to_toml().as_bytes())?;
        Ok(j)
    };
    execute(&Place::run_dir(dir), cfg.output.checkpoint_interval, ctl, fresh, check)
}

/// Exclusive use of a run directory by one process (`run.lock` holding host and pid), so two
/// processes never write the same files. A lock left by a dead process on this host is taken
/// over; one from another host must be removed by hand.
pub struct RunLock(PathBuf);

impl RunLock {
    pub fn acquire(dir: &Path) -> Result<Self, Error> {
        Self::file(dir.join(LOCK), dir)
    }

    /// The lock file `p` guarding `what` (named in the error when it is busy).
    pub fn file(p: PathBuf, what: &Path) -> Result<Self, Error> {
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
        let me = format!("{} {}", host.trim(), std::process::id());
        for _ in 0..3 {
            match OpenOptions::new().write(true).create_new(true).open(&p) {
                Ok(mut f) => {
                    f.write_all(me.as_bytes()).map_err(|e| Error::io(&p, e))?;
                    return Ok(Self(p));
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    if let Some(holder) = Self::holder(&p) {
                        return Err(Error::Busy(format!(
                            "{} is in use by {holder} (remove {} if that process is gone)",
                            what.display(),
                            p.display()
                        )));
                    }
                    let _ = std::fs::remove_file(&p);
                }
                Err(e) => return Err(Error::io(&p, e)),
            }
        }
        Err(Error::Busy(format!("{}: could not take {}", what.display(), p.display())))
    }

    /// "process PID on HOST" when the lock file `p` is held by another live process (or one on
    /// another host, which this one cannot see); None when it is free, stale or ours.
    pub fn holder(p: &Path) -> Option<String> {
        let held = std::fs::read_to_string(p).ok()?;
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
        let mut it = held.split_whitespace();
        let (h, pid) = (it.next().unwrap_or(""), it.next().unwrap_or(""));
        let alive = Path::new("/proc").join(pid).exists() && !pid.is_empty();
        let ours = pid == std::process::id().to_string();
        (h != host.trim() || (alive && !ours)).then(|| format!("process {pid} on {h}"))
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// [`finished`] for a directory that several processes work in at once, each locking the
/// parts it computes (the samples of a jamming-point run): true when the run is finished,
/// else the directory exists and holds the config.
fn start_shared(protocol: Protocol, cfg: &Config, dir: &Path) -> Result<bool, Error> {
    if finished(protocol, cfg, dir)? {
        return Ok(true);
    }
    io::write_atomic(&dir.join(CONFIG), cfg.to_toml().as_bytes())?;
    Ok(false)
}

/// The config a run directory records, and whether the run finished: the summary's config
/// once it finished, `config.toml` once it started, nothing before.
pub fn recorded_config(dir: &Path) -> Result<Option<(Config, bool)>, Error> {
    #[derive(Deserialize)]
    struct ConfigOnly {
        config: Config,
    }
    let summary_path = dir.join(SUMMARY);
    if summary_path.exists() {
        return Ok(Some((read_json::<ConfigOnly>(&summary_path)?.config, true)));
    }
    let config_path = dir.join(CONFIG);
    if config_path.exists() {
        let text = std::fs::read_to_string(&config_path).map_err(|e| Error::io(&config_path, e))?;
        return Ok(Some((Config::from_toml(&text, &[])?, false)));
    }
    Ok(None)
}

/// Whether `dir` holds a finished run of `cfg`; refuses a finished or started run of another
/// config, and creates `dir` otherwise.
fn finished(protocol: Protocol, cfg: &Config, dir: &Path) -> Result<bool, Error> {
    if let Some(other) = Protocol::of_dir(dir).filter(|p| *p != protocol) {
        return Err(Error::Mismatch(format!(
            "{} holds the output of `softshear {}`, not `softshear {}`; choose another --out",
            dir.display(),
            other.command(),
            protocol.command()
        )));
    }
    match recorded_config(dir)? {
        Some((old, done)) if !same_physics(protocol, &old, cfg) => {
            let what = if done { "holds a finished run" } else { "was started" };
            Err(Error::Mismatch(format!(
                "{} {what} with a different config; choose another --out",
                dir.display()
            )))
        }
        Some((_, true)) => Ok(true),
        _ => {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
            Ok(false)
        }
    }
}

/// Read a checkpoint file, refusing one of another layout. The layout is read first, so that a
/// foreign checkpoint is named as such rather than misparsed.
fn read_checkpoint<C: DeserializeOwned>(path: &Path) -> Result<C, Error> {
    #[derive(Deserialize)]
    struct Format {
        format: Option<u32>,
    }
    let f: Format = read_json(path)?;
    if f.format != Some(CHECKPOINT_FORMAT) {
        return Err(Error::Mismatch(format!(
            "{} is a checkpoint of layout {:?} from another softshear build (this one reads \
             layout {CHECKPOINT_FORMAT}); finish it with that build or delete it",
            path.display(),
            f.format
        )));
    }
    read_json(path)
}

/// Run `f` on a thread pool of `cfg.run.threads` workers.
pub fn in_pool<T: Send>(
    cfg: &Config,
    f: impl FnOnce() -> Result<T, Error> + Send,
) -> Result<T, Error> {
    let threads =
        if cfg.run.threads == 0 { crate::parallel::usable_cores() } else { cfg.run.threads };
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::Config(format!("run.threads = {}: {e}", cfg.run.threads)))?
        .install(f)
}

/// Which protocol a run directory holds: it decides which config sections matter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Protocol {
    Shear,
    Aqs,
    Jamming,
}

impl Protocol {
    pub const ALL: [Protocol; 3] = [Protocol::Shear, Protocol::Aqs, Protocol::Jamming];

    /// The `protocol` field of its summary.
    pub fn name(self) -> &'static str {
        match self {
            Protocol::Shear => "shear",
            Protocol::Aqs => "aqs",
            Protocol::Jamming => "jamming-point",
        }
    }

    /// The subcommand that runs it.
    pub fn command(self) -> &'static str {
        match self {
            Protocol::Shear => "run",
            Protocol::Aqs => "aqs",
            Protocol::Jamming => "jamming-point",
        }
    }

    /// The file only this protocol's directories hold, from the start of a run on.
    fn marker(self) -> &'static str {
        match self {
            Protocol::Shear => SERIES,
            Protocol::Aqs => aqs::TABLE,
            Protocol::Jamming => "samples",
        }
    }

    /// The protocol whose outputs `dir` holds, if any: from the summary's `protocol` field,
    /// else from the marker files (so directories of every earlier build are recognised).
    fn of_dir(dir: &Path) -> Option<Protocol> {
        #[derive(Deserialize)]
        struct ProtocolOnly {
            protocol: String,
        }
        if let Ok(p) = read_json::<ProtocolOnly>(&dir.join(SUMMARY)) {
            return Protocol::ALL.into_iter().find(|x| x.name() == p.protocol);
        }
        Protocol::ALL.into_iter().find(|x| dir.join(x.marker()).exists())
    }
}

/// Two configs describe the same run if they differ at most in thread count, checkpoint
/// interval (neither changes the bits) and sections the protocol does not read (a shear run
/// does not read `[aqs]`, so a flow curve can change its AQS settings without orphaning its
/// finished rates).
pub fn same_physics(protocol: Protocol, a: &Config, b: &Config) -> bool {
    physics_of(protocol, a) == physics_of(protocol, b)
}

/// The identity of a run: a 64-bit FNV-1a hash (hex) of the config as [`same_physics`]
/// compares it, so equal for configs that give the same bits.
pub fn physics_hash(protocol: Protocol, cfg: &Config) -> String {
    let text = without_added_defaults(&physics_of(protocol, cfg).to_toml());
    let h =
        text.bytes().fold(0xcbf29ce484222325u64, |h, b| (h ^ b as u64).wrapping_mul(0x100000001b3));
    format!("{h:016x}")
}

/// Config keys added since run identities were first hashed. Each is hashed only when it
/// differs from its default, so that adding a key with a default (the old behaviour) keeps the
/// identity of every run made before it.
const ADDED_KEYS: &[&str] = &[
    "neighbor.margin",
    "drag.coefficient",
    "output.correlation_every",
    "output.trajectory_format",
    "jamming.box_scale",
    "run.max_steps",
    "run.max_output_gib",
];

/// The TOML text of a config without the lines of [`ADDED_KEYS`] that hold their default.
fn without_added_defaults(text: &str) -> String {
    let keyed_lines = |t: &str| -> Vec<(String, String)> {
        let mut section = String::new();
        let mut out = Vec::new();
        for line in t.lines() {
            if let Some(name) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
                section = name.to_string();
            }
            let key = line.split_once(" = ").map(|(k, _)| format!("{section}.{k}"));
            out.push((key.unwrap_or_default(), line.to_string()));
        }
        out
    };
    let defaults = keyed_lines(&Config::default().to_toml());
    let kept: Vec<String> = keyed_lines(text)
        .into_iter()
        .filter(|(key, line)| {
            let added = ADDED_KEYS.contains(&key.as_str());
            !(added && defaults.iter().any(|d| &d.0 == key && &d.1 == line))
        })
        .map(|(_, line)| line)
        .collect();
    // A section left empty (one added with its keys) goes too, with its blank line.
    let mut out = String::new();
    let mut k = 0;
    while k < kept.len() {
        if kept[k].starts_with('[') && kept.get(k + 1).is_none_or(|l| l.is_empty()) {
            k += 2;
            continue;
        }
        out.push_str(&kept[k]);
        out.push('\n');
        k += 1;
    }
    out
}

/// `c` without what does not change a run of `protocol`.
fn physics_of(protocol: Protocol, c: &Config) -> Config {
    let norm = |c: &Config| {
        let mut c = c.clone();
        c.run = Default::default();
        c.output.checkpoint_interval = 0.0;
        c.neighbor.margin = crate::config::NeighborConfig::default().margin;
        // The dashpot it resolved into carries the physics.
        c.contact.restitution = None;
        // A config built in code (not read from TOML) may leave the tangential law's defaults
        // unresolved; config.toml records them resolved, and they are the same law.
        c.resolve_friction();
        c.flow_curve = Default::default();
        if protocol != Protocol::Aqs {
            c.aqs = Default::default();
        }
        if protocol != Protocol::Jamming {
            c.jamming = Default::default();
        }
        if protocol != Protocol::Shear {
            c.shear = Default::default();
        }
        c
    };
    norm(c)
}

/// docs/model.md §4.1 steps 1–2 ([`prepare::start`]), reporting FIRE's progress as the
/// run's relaxation phase and stopping at the run's signal.
pub fn relaxed_start(
    cfg: &Config,
    ctl: &mut Control,
) -> Result<(State, NeighborList, Preparation), Error> {
    let relax = |step: u64, fmax: f64| Progress {
        phase: Phase::Relax,
        step,
        total_steps: cfg.fire.max_iter,
        strain: 0.0,
        fmax,
    };
    (ctl.progress)(relax(0, f64::NAN));
    let mut report = |k: u64, fmax: f64| (ctl.progress)(relax(k, fmax));
    prepare::start(cfg, minimize::Watch { stop: ctl.stop, report: &mut report })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each protocol's layout is recognised, and a directory with outputs but no checkpoint
    /// (what a run interrupted before its first checkpoint leaves) is not.
    #[test]
    fn holds_checkpoint_knows_every_layout() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path();
        let touch = |rel: &str| {
            let p = d.join(rel);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, "{}").unwrap();
        };
        touch("none/config.toml");
        touch("none/samples/000.csv");
        touch("run/checkpoint.json");
        touch("flow/rate_1e-4/checkpoint.json");
        touch(&format!("jam/samples/003.{}", jamming::SAMPLE_CHECKPOINT));
        assert!(!holds_checkpoint(&d.join("none")));
        assert!(!holds_checkpoint(&d.join("missing")));
        for layout in ["run", "flow", "jam"] {
            assert!(holds_checkpoint(&d.join(layout)), "{layout}");
        }
    }
}
