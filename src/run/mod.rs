//! One shear run end to end in a run directory: prepare (random packing or file, FIRE),
//! shear, checkpoint, resume, and write the outputs. Used by `softshear run` and by sweeps.
//!
//! Directory contents: `config.toml` (resolved config), `timeseries.csv`, `summary.json`
//! (written last: its presence marks a finished run), `final.xyz`, optional
//! `trajectory.xyz`, and `checkpoint.json` while the run is unfinished.
//!
//! Resuming: a directory with a checkpoint continues from it (the config must be the same);
//! the series files are cut back to the length they had at the checkpoint, so a killed and
//! resumed run ends with the same bits as an uninterrupted one.

use crate::config::Config;
use crate::error::Error;
use crate::io::{self, xyz};
use crate::minimize::{self, FireReport};
use crate::neighbor::NeighborList;
use crate::observe::Observables;
use crate::prepare::random_packing;
use crate::protocol::shear::{ShearObserver, ShearRun, ShearSettings, StageTimers};
use crate::state::State;
use crate::stats::WindowSummary;
use serde::{Deserialize, Serialize};
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

pub const CHECKPOINT: &str = "checkpoint.json";
pub const SUMMARY: &str = "summary.json";
pub const SERIES: &str = "timeseries.csv";
pub const TRAJECTORY: &str = "trajectory.xyz";
pub const FINAL: &str = "final.xyz";
pub const CONFIG: &str = "config.toml";

/// Columns of timeseries.csv.
pub const SERIES_COLUMNS: [&str; 10] = [
    "strain",
    "sigma_el",
    "sigma_dis",
    "sigma_kin",
    "pressure_el",
    "pressure_dis",
    "pressure_kin",
    "energy",
    "z",
    "max_overlap",
];

/// Steps between progress reports and checkpoint checks.
const CHUNK_STEPS: u64 = 1000;

/// Where the run stands, for progress displays.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    pub phase: &'static str,
    pub step: u64,
    pub total_steps: u64,
    pub strain: f64,
}

/// How the caller steers a run: a stop flag (set by a signal handler) and a progress callback.
pub struct Control<'a> {
    pub stop: &'a AtomicBool,
    pub progress: &'a mut (dyn FnMut(Progress) + Send),
    /// Testing hook: behave as if stopped once this many shear steps are done.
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

/// What a run directory holds when a run starts.
enum Start<C> {
    Done,
    Resume(Box<C>),
    Fresh,
}

/// Version of the checkpoint layout; a checkpoint of another layout is refused with a clear
/// message rather than misread. Bump it whenever a serialised state type changes meaning.
pub const CHECKPOINT_FORMAT: u32 = 2;

/// Exclusive use of a run directory by one process (`run.lock` holding host and pid), so two
/// processes never write the same files. A lock left by a dead process on this host is taken
/// over; one from another host must be removed by hand.
pub struct RunLock(PathBuf);

impl RunLock {
    pub fn acquire(dir: &Path) -> Result<Self, Error> {
        Self::file(dir.join("run.lock"), dir)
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
                    let held = std::fs::read_to_string(&p).unwrap_or_default();
                    let mut it = held.split_whitespace();
                    let (h, pid) = (it.next().unwrap_or(""), it.next().unwrap_or(""));
                    let alive = Path::new("/proc").join(pid).exists() && !pid.is_empty();
                    if h != host.trim() || (alive && pid != std::process::id().to_string()) {
                        return Err(Error::Busy(format!(
                            "{} is in use by process {pid} on {h} (remove {} if that process is gone)",
                            what.display(),
                            p.display()
                        )));
                    }
                    let _ = std::fs::remove_file(&p);
                }
                Err(e) => return Err(Error::io(&p, e)),
            }
        }
        Err(Error::Config(format!("{}: could not take {}", what.display(), p.display())))
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// Decide whether `dir` holds a finished run, a checkpoint to resume, or nothing yet (then it
/// is created with the resolved config), and lock it for this process. A finished run or
/// checkpoint of another config, or a checkpoint of another layout, is refused.
fn start<C: serde::de::DeserializeOwned>(
    protocol: Protocol,
    cfg: &Config,
    dir: &Path,
    config_of: impl Fn(&C) -> &Config,
) -> Result<(Start<C>, Option<RunLock>), Error> {
    if finished(protocol, cfg, dir)? {
        return Ok((Start::Done, None));
    }
    let lock = RunLock::acquire(dir)?;
    let ckpt_path = dir.join(CHECKPOINT);
    if ckpt_path.exists() {
        let ck: C = read_checkpoint(&ckpt_path)?;
        if !same_physics(protocol, config_of(&ck), cfg) {
            return Err(Error::Config(format!(
                "{} holds a checkpoint of a different config; choose another --out or delete it",
                dir.display()
            )));
        }
        return Ok((Start::Resume(Box::new(ck)), Some(lock)));
    }
    io::write_atomic(&dir.join(CONFIG), cfg.to_toml().as_bytes())?;
    Ok((Start::Fresh, Some(lock)))
}

/// [`start`] for a directory that several processes work in at once, each locking the parts
/// it computes (the samples of a jamming-point run): true when the run is finished, else the
/// directory exists and holds the config.
fn start_shared(protocol: Protocol, cfg: &Config, dir: &Path) -> Result<bool, Error> {
    if finished(protocol, cfg, dir)? {
        return Ok(true);
    }
    io::write_atomic(&dir.join(CONFIG), cfg.to_toml().as_bytes())?;
    Ok(false)
}

/// Whether `dir` holds a finished run of `cfg`; refuses a finished or started run of another
/// config, and creates `dir` otherwise.
fn finished(protocol: Protocol, cfg: &Config, dir: &Path) -> Result<bool, Error> {
    #[derive(Deserialize)]
    struct ConfigOnly {
        config: Config,
    }
    let summary_path = dir.join(SUMMARY);
    if summary_path.exists() {
        let done: ConfigOnly = read_json(&summary_path)?;
        if same_physics(protocol, &done.config, cfg) {
            return Ok(true);
        }
        return Err(Error::Config(format!(
            "{} holds a finished run with a different config; choose another --out",
            dir.display()
        )));
    }
    let config_path = dir.join(CONFIG);
    if config_path.exists() {
        let text = std::fs::read_to_string(&config_path).map_err(|e| Error::io(&config_path, e))?;
        let old = Config::from_toml(&text, &[])?;
        if !same_physics(protocol, &old, cfg) {
            return Err(Error::Config(format!(
                "{} was started with a different config; choose another --out",
                dir.display()
            )));
        }
    }
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    Ok(false)
}

/// Read a checkpoint file, refusing one of another layout. The layout is read first, so that a
/// foreign checkpoint is named as such rather than misparsed.
fn read_checkpoint<C: serde::de::DeserializeOwned>(path: &Path) -> Result<C, Error> {
    #[derive(Deserialize)]
    struct Format {
        format: Option<u32>,
    }
    let f: Format = read_json(path)?;
    if f.format != Some(CHECKPOINT_FORMAT) {
        return Err(Error::Config(format!(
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
    rayon::ThreadPoolBuilder::new()
        .num_threads(cfg.run.threads)
        .build()
        .map_err(|e| Error::Config(format!("run.threads = {}: {e}", cfg.run.threads)))?
        .install(f)
}

/// How the start was prepared.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Preparation {
    pub source: String,
    pub n: usize,
    pub phi: f64,
    pub l: f64,
    pub fire: Option<FireReport>,
    pub wall_s: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Performance {
    /// Wall time of the shear loop alone.
    pub shear_wall_s: f64,
    pub particle_steps_per_s: f64,
    pub stages_s: StageTimers,
    pub list_builds: u64,
    pub mean_neighbors: f64,
    pub threads: usize,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Schedule {
    pub rate: f64,
    pub dt: f64,
    pub dgamma: f64,
    pub steps: u64,
    pub strain: f64,
    pub window: [f64; 2],
}

/// summary.json.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Summary {
    pub softshear_version: String,
    pub protocol: String,
    pub seed: u64,
    pub config: Config,
    pub preparation: Preparation,
    pub schedule: Schedule,
    pub steady_state: WindowSummary,
    /// Raw window moments (sample count, sums, sums of squares, local mean squares), so that
    /// ensembles can pool samples (empty in summaries of builds that did not record them).
    #[serde(default)]
    pub window_totals: crate::stats::Block,
    pub performance: Performance,
}

#[derive(Serialize, Deserialize)]
struct Checkpoint {
    format: u32,
    softshear_version: String,
    config: Config,
    preparation: Preparation,
    run: ShearRun,
    series_bytes: u64,
    trajectory_bytes: u64,
    shear_wall_s: f64,
}

/// Run (or resume, or skip if finished) the shear run of `cfg` in `dir`.
pub fn run_shear(cfg: &Config, dir: &Path, ctl: &mut Control) -> Result<Outcome, Error> {
    in_pool(cfg, || run_in_pool(cfg, dir, ctl))
}

fn run_in_pool(cfg: &Config, dir: &Path, ctl: &mut Control) -> Result<Outcome, Error> {
    let summary_path = dir.join(SUMMARY);
    let ckpt_path = dir.join(CHECKPOINT);
    let (start, _lock) = start::<Checkpoint>(Protocol::Shear, cfg, dir, |c| &c.config)?;
    let (mut ck, fresh) = match start {
        Start::Done => return Ok(Outcome::AlreadyDone),
        Start::Resume(ck) => (*ck, false),
        Start::Fresh => (prepare(cfg, ctl)?, true),
    };
    let mut out = RunFiles::open(dir, fresh, ck.series_bytes, ck.trajectory_bytes, cfg)?;
    if fresh {
        ck.run.observe_start(&mut out)?;
        save(&ckpt_path, &mut ck, &mut out)?;
    }
    let total = ck.run.settings.total_steps;
    let mut last_ckpt = Instant::now();
    while !ck.run.done() {
        let t = Instant::now();
        ck.run.advance(ctl.chunk_end(ck.run.state.step, CHUNK_STEPS), &mut out)?;
        ck.shear_wall_s += t.elapsed().as_secs_f64();
        (ctl.progress)(Progress {
            phase: "shear",
            step: ck.run.state.step,
            total_steps: total,
            strain: ck.run.last.strain,
        });
        if !ck.run.done() && ctl.should_stop(ck.run.state.step) {
            save(&ckpt_path, &mut ck, &mut out)?;
            return Ok(Outcome::Interrupted { step: ck.run.state.step });
        }
        if last_ckpt.elapsed().as_secs_f64() >= cfg.output.checkpoint_interval {
            save(&ckpt_path, &mut ck, &mut out)?;
            last_ckpt = Instant::now();
        }
    }
    out.flush()?;
    io::write_atomic(&dir.join(FINAL), xyz::frame(&ck.run.state, None).as_bytes())?;
    let summary = summarize(cfg, &ck);
    io::write_json(&summary_path, &summary)?;
    std::fs::remove_file(&ckpt_path).map_err(|e| Error::io(&ckpt_path, e))?;
    Ok(Outcome::Completed(Box::new(summary)))
}

/// Which protocol a run directory holds: it decides which config sections matter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Protocol {
    Shear,
    Aqs,
    Jamming,
}

/// Two configs describe the same run if they differ at most in thread count, checkpoint
/// interval (neither changes the bits) and sections the protocol does not read (a shear run
/// does not read `[aqs]`, so a flow curve can change its AQS settings without orphaning its
/// finished rates).
fn same_physics(protocol: Protocol, a: &Config, b: &Config) -> bool {
    let norm = |c: &Config| {
        let mut c = c.clone();
        c.run.threads = 0;
        c.output.checkpoint_interval = 0.0;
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
    norm(a) == norm(b)
}

/// The initial configuration of `cfg`: a random packing or the init file.
pub fn initial_state(cfg: &Config) -> Result<(State, String), Error> {
    match &cfg.system.init_file {
        Some(p) => {
            let s = xyz::read(p)?;
            Ok((s, p.display().to_string()))
        }
        None => Ok((
            random_packing(cfg.system.n, cfg.system.phi, cfg.system.seed),
            format!("random packing, seed {}", cfg.system.seed),
        )),
    }
}

/// Spec §4.1 steps 1–2: place (or read) the start and relax it with FIRE at fixed volume,
/// leaving u = 0.
pub fn relaxed_start(cfg: &Config) -> Result<(State, NeighborList, Preparation), Error> {
    let t = Instant::now();
    let (mut state, source) = initial_state(cfg)?;
    let mut nl = NeighborList::new(&mut state, cfg.neighbor.skin)?;
    let fire = if cfg.system.relax {
        Some(minimize::fire(&mut state, &mut nl, &cfg.contact, &cfg.fire)?)
    } else {
        None
    };
    for u in state.vel.iter_mut() {
        *u = glam::DVec3::ZERO;
    }
    let preparation = Preparation {
        source,
        n: state.len(),
        phi: state.phi(),
        l: state.space.l,
        fire,
        wall_s: t.elapsed().as_secs_f64(),
    };
    Ok((state, nl, preparation))
}

/// Spec §4.1 steps 1–3: the relaxed start, then the shear run set up at gamma = 0.
fn prepare(cfg: &Config, ctl: &mut Control) -> Result<Checkpoint, Error> {
    (ctl.progress)(Progress { phase: "relax", step: 0, total_steps: 0, strain: 0.0 });
    let (state, nl, preparation) = relaxed_start(cfg)?;
    let settings = ShearSettings::from_config(cfg, state.space.strain);
    let run = ShearRun::new(state, nl, settings, cfg.shear.window);
    Ok(Checkpoint {
        format: CHECKPOINT_FORMAT,
        softshear_version: env!("CARGO_PKG_VERSION").into(),
        config: cfg.clone(),
        preparation,
        run,
        series_bytes: 0,
        trajectory_bytes: 0,
        shear_wall_s: 0.0,
    })
}

fn save(path: &Path, ck: &mut Checkpoint, out: &mut RunFiles) -> Result<(), Error> {
    let (s, t) = out.flush()?;
    ck.series_bytes = s;
    ck.trajectory_bytes = t;
    let text = serde_json::to_vec(ck).expect("checkpoint serialises");
    io::write_atomic(path, &text)
}

fn summarize(cfg: &Config, ck: &Checkpoint) -> Summary {
    let r = &ck.run;
    let s = &r.settings;
    let n = r.state.len();
    Summary {
        softshear_version: env!("CARGO_PKG_VERSION").into(),
        protocol: "shear".into(),
        seed: cfg.system.seed,
        config: cfg.clone(),
        preparation: ck.preparation.clone(),
        schedule: Schedule {
            rate: s.integrator.rate,
            dt: s.integrator.dt,
            dgamma: s.integrator.dgamma(),
            steps: s.total_steps,
            strain: r.last.strain,
            window: cfg.shear.window,
        },
        steady_state: r.stats.summary(),
        window_totals: r.stats.totals(),
        performance: Performance {
            shear_wall_s: ck.shear_wall_s,
            particle_steps_per_s: n as f64 * s.total_steps as f64 / ck.shear_wall_s,
            stages_s: r.timers,
            list_builds: r.nl.builds,
            mean_neighbors: r.nl.mean_neighbors(),
            threads: rayon::current_num_threads(),
        },
    }
}

pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, Error> {
    let text = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    serde_json::from_slice(&text)
        .map_err(|e| Error::Format { path: path.display().to_string(), what: e.to_string() })
}

/// An append-only CSV table of numbers that can be cut back to a checkpointed length.
pub struct Table {
    w: csv::Writer<File>,
    path: PathBuf,
}

impl Table {
    /// Open `path`: fresh (truncated, header written) or resumed (cut back to `len` bytes).
    pub fn open(path: PathBuf, columns: &[&str], fresh: bool, len: u64) -> Result<Self, Error> {
        let file = open_at(&path, fresh, len)?;
        let mut w = csv::WriterBuilder::new().has_headers(false).from_writer(file);
        if fresh {
            w.write_record(columns).map_err(|e| csv_err(&path, e))?;
        }
        Ok(Self { w, path })
    }

    /// One row, numbers in shortest round-trip form.
    pub fn row(&mut self, values: &[f64]) -> Result<(), Error> {
        self.w
            .write_record(values.iter().map(|v| format!("{v:e}")))
            .map_err(|e| csv_err(&self.path, e))
    }

    /// Flush and return the file length.
    pub fn flush(&mut self) -> Result<u64, Error> {
        self.w.flush().map_err(|e| Error::io(&self.path, e))?;
        Ok(self.w.get_ref().metadata().map_err(|e| Error::io(&self.path, e))?.len())
    }
}

/// The series and trajectory files of a shear run directory.
struct RunFiles {
    series: Table,
    traj: Option<(BufWriter<File>, PathBuf)>,
}

impl RunFiles {
    fn open(
        dir: &Path,
        fresh: bool,
        series_len: u64,
        traj_len: u64,
        cfg: &Config,
    ) -> Result<Self, Error> {
        let series = Table::open(dir.join(SERIES), &SERIES_COLUMNS, fresh, series_len)?;
        let traj = if cfg.output.trajectory_every > 0.0 {
            let p = dir.join(TRAJECTORY);
            Some((BufWriter::new(open_at(&p, fresh, traj_len)?), p))
        } else {
            None
        };
        Ok(Self { series, traj })
    }

    /// Flush both files and return their lengths.
    fn flush(&mut self) -> Result<(u64, u64), Error> {
        let s = self.series.flush()?;
        let t = match &mut self.traj {
            Some((w, p)) => {
                w.flush().map_err(|e| Error::io(&*p, e))?;
                w.get_ref().metadata().map_err(|e| Error::io(&*p, e))?.len()
            }
            None => 0,
        };
        Ok((s, t))
    }
}

/// Open for appending: fresh files are truncated, resumed ones cut back to `len` bytes.
fn open_at(path: &Path, fresh: bool, len: u64) -> Result<File, Error> {
    let mut f = OpenOptions::new()
        .create(true)
        .write(true)
        .truncate(fresh)
        .open(path)
        .map_err(|e| Error::io(path, e))?;
    if !fresh {
        f.set_len(len).map_err(|e| Error::io(path, e))?;
    }
    std::io::Seek::seek(&mut f, std::io::SeekFrom::End(0)).map_err(|e| Error::io(path, e))?;
    Ok(f)
}

pub(crate) fn csv_err(path: &Path, e: csv::Error) -> Error {
    Error::Format { path: path.display().to_string(), what: e.to_string() }
}

impl ShearObserver for RunFiles {
    fn series(&mut self, o: &Observables) -> Result<(), Error> {
        let row = [
            o.strain,
            o.sigma_el,
            o.sigma_dis,
            o.sigma_kin,
            o.pressure_el,
            o.pressure_dis,
            o.pressure_kin,
            o.energy,
            o.z,
            o.max_overlap,
        ];
        self.series.row(&row)
    }

    fn frame(&mut self, state: &State, sigma_i: &[f64], z_i: &[u32]) -> Result<(), Error> {
        if let Some((w, p)) = &mut self.traj {
            let text = xyz::frame(state, Some(xyz::Extras { sigma_i, z_i }));
            w.write_all(text.as_bytes()).map_err(|e| Error::io(&*p, e))?;
        }
        Ok(())
    }
}

pub mod aqs;
pub mod flow_curve;
pub mod jamming;
