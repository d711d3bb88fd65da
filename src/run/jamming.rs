//! The jamming point phi_J by the Kawasaki & Miyazaki (2020) protocol of the paper's appendix
//! (docs/model.md §4.3; `softshear jamming-point`): for each sample a random start, enthalpy-FIRE to the
//! target pressure P_t = 1e-5, then AQS with Delta gamma = 1e-3 to gamma = 1 under the same
//! pressure control, recording phi(gamma). phi_J is the mean of phi over gamma >= 0.5 and over
//! samples. The gamma = 0 value (isotropic compression alone) is reported for comparison: it
//! must come out lower (docs/model.md §10).
//!
//! Samples run in parallel across cores, and a run can be split over processes or cluster
//! nodes by sample ([`run_jamming_samples`]). Each finished sample writes `samples/NNN.csv`
//! (phi(gamma) table) and `samples/NNN.json`; a sample in flight checkpoints to
//! `samples/NNN.ckpt.json` every `output.checkpoint_interval` seconds and when stopped, so a
//! killed run loses at most one interval per sample, and a resumed sample gives the same bits
//! as an uninterrupted one (an N = 1000 sample is hours of FIRE).

use super::{execute, in_pool, initial_state, read_json, Control, Job, Outcome, Phase, Place};
use super::{Progress, CHECKPOINT_FORMAT, SUMMARY};
use crate::config::Config;
use crate::error::Error;
use crate::io::{self, Table};
use crate::minimize::{self, FireParams, PressureTarget};
use crate::neighbor::NeighborList;
use crate::observe::z_without_rattlers;
use crate::protocol::aqs::{AqsRow, AqsRun, AqsSettings};
use crate::protocol::At;
use crate::stats::Estimate;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::Instant;

pub const TABLE: &str = "phi_gamma.csv";

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct JammingSample {
    pub sample: usize,
    pub seed: u64,
    /// phi after the first pressure-controlled minimisation (no shear).
    pub phi_isotropic: f64,
    /// Mean phi over gamma >= average_from.
    pub phi_j: f64,
    /// Mean z (rattlers included) and z without rattlers at the end, over the same range.
    pub z: f64,
    pub z_nr_final: f64,
    pub rattlers_final: usize,
    pub fire_iterations: u64,
    pub wall_s: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct JammingSummary {
    pub softshear_version: String,
    pub protocol: String,
    pub config: Config,
    pub n: usize,
    /// Ensemble mean and standard error over samples.
    pub phi_j: Estimate,
    pub phi_isotropic: Estimate,
    pub z: Estimate,
    pub z_nr_final: Estimate,
    pub samples: Vec<JammingSample>,
    /// Wall time of the process that wrote the summary (samples run elsewhere excluded).
    pub wall_s: f64,
    /// Sum over samples of each sample's own wall time (about the CPU cost of the run).
    #[serde(default)]
    pub sample_wall_s: f64,
}

/// Every sample of the protocol; see [`run_jamming_samples`].
pub fn run_jamming_point(
    cfg: &Config,
    dir: &Path,
    ctl: &mut Control,
) -> Result<Outcome<JammingSummary>, Error> {
    run_jamming_samples(cfg, dir, ctl, 0..cfg.jamming.samples)
}

/// The samples `which` of the protocol in `dir`. Several processes may work in one directory
/// at once (the elements of a Slurm job array, each given its own samples, or a second run on
/// the same machine): each sample is locked by the process computing it
/// (`samples/NNN.lock`), a sample locked by another live process is left to it, and the
/// process that completes the last sample writes the ensemble table and the summary. Before
/// that, a process whose samples are done returns [`Outcome::Partial`].
pub fn run_jamming_samples(
    cfg: &Config,
    dir: &Path,
    ctl: &mut Control,
    which: Range<usize>,
) -> Result<Outcome<JammingSummary>, Error> {
    let total = cfg.jamming.samples;
    if which.is_empty() || which.end > total {
        return Err(Error::Config(format!(
            "samples: {}-{} is outside 0-{} (jamming.samples = {total})",
            which.start,
            which.end.saturating_sub(1),
            total.saturating_sub(1)
        )));
    }
    if cfg.system.init_file.is_some() && total > 1 {
        return Err(Error::Config(format!(
            "system.init_file with jamming.samples = {total}: every sample would start from the \
             same configuration; use jamming.samples = 1 (or random starts)"
        )));
    }
    if super::start_shared(super::Protocol::Jamming, cfg, dir)? {
        return Ok(Outcome::AlreadyDone);
    }
    let samples_dir = dir.join("samples");
    std::fs::create_dir_all(&samples_dir).map_err(|e| Error::io(&samples_dir, e))?;
    let t = Instant::now();
    let done = |k: usize| sample_file(&samples_dir, k, "json").exists();
    let pending: Vec<usize> = which.clone().filter(|&k| !done(k)).collect();
    // Progress counts AQS steps over the selected samples (a sample is hours at N = 1000).
    let per_sample = (cfg.jamming.strain / cfg.jamming.strain_step).round() as u64;
    let steps_done = Mutex::new((which.len() - pending.len()) as u64 * per_sample);
    let stop = ctl.stop;
    let halt = ctl.halt_after_steps;
    let progress = Mutex::new(&mut *ctl.progress);
    let advanced = |steps: u64| {
        let mut d = steps_done.lock().expect("lock");
        *d += steps;
        let mut p = progress.lock().expect("lock");
        (*p)(Progress {
            phase: Phase::Samples,
            step: *d,
            total_steps: which.len() as u64 * per_sample,
            strain: 0.0,
            fmax: f64::NAN,
        });
    };
    let results: Vec<Result<(), Error>> = in_pool(cfg, || {
        Ok(pending
            .par_iter()
            .map(|&k| one_sample(cfg, k, &samples_dir, stop, halt, &advanced))
            .collect())
    })?;
    for r in results {
        match r {
            Err(Error::Interrupted { .. }) => return Ok(Outcome::Interrupted { step: 0 }),
            other => other?,
        }
    }
    let complete = (0..total).filter(|&k| done(k)).count();
    if complete < total {
        return Ok(Outcome::Partial { done: complete, total });
    }
    let samples: Vec<JammingSample> = (0..total)
        .map(|k| read_json(&sample_file(&samples_dir, k, "json")))
        .collect::<Result<_, _>>()?;
    // The ensemble table: every sample's phi(gamma), concatenated in sample order. Written
    // under a private name and renamed, as another process may finish at the same moment.
    let tmp = dir.join(format!("{TABLE}.{}.tmp", std::process::id()));
    let mut table = Table::open(tmp.clone(), &with_sample(), true, 0)?;
    for k in 0..total {
        // Each sample's rows are numbers in the columns of AqsRow::COLUMNS.
        let rows: Vec<Vec<f64>> = io::read_rows(&sample_file(&samples_dir, k, "csv"))?;
        for r in rows {
            table.row(&std::iter::once(k as f64).chain(r).collect::<Vec<f64>>())?;
        }
    }
    table.flush()?;
    std::fs::rename(&tmp, dir.join(TABLE)).map_err(|e| Error::io(dir.join(TABLE), e))?;
    let col = |f: fn(&JammingSample) -> f64| {
        Estimate::of_samples(&samples.iter().map(f).collect::<Vec<_>>())
    };
    let summary = JammingSummary {
        softshear_version: env!("CARGO_PKG_VERSION").into(),
        protocol: "jamming-point".into(),
        config: cfg.clone(),
        n: cfg.system.n,
        phi_j: col(|s| s.phi_j),
        phi_isotropic: col(|s| s.phi_isotropic),
        z: col(|s| s.z),
        z_nr_final: col(|s| s.z_nr_final),
        wall_s: t.elapsed().as_secs_f64(),
        sample_wall_s: samples.iter().map(|s| s.wall_s).sum(),
        samples,
    };
    io::write_json(&dir.join(SUMMARY), &summary)?;
    Ok(Outcome::Completed(Box::new(summary)))
}

fn with_sample() -> Vec<&'static str> {
    let mut c = vec!["sample"];
    c.extend(AqsRow::COLUMNS);
    c
}

/// A sample in flight (`samples/NNN.ckpt.json`).
#[derive(Serialize, Deserialize)]
struct SampleCheckpoint {
    format: u32,
    run: AqsRun,
    rows: Vec<AqsRow>,
    /// FIRE iterations of the initial (isotropic) minimisation.
    start_iterations: u64,
    wall_s: f64,
    /// Which sample, its seed and where phi_J averages from (set when the job starts or
    /// resumes; not part of the checkpoint).
    #[serde(skip)]
    id: (usize, u64, f64),
}

/// The start of one sample (docs/model.md §4.3 steps 1–2): the initial configuration of
/// `cfg` (a random packing at `system.phi` from `seed`, or `system.init_file`),
/// pressure-controlled FIRE to `jamming.pressure`, and the pressure-controlled AQS run that
/// follows, with the FIRE iterations the start took.
/// `stop` ends the (long) first minimisation early with [`Error::Interrupted`].
pub fn start_sample(cfg: &Config, seed: u64, stop: &AtomicBool) -> Result<(AqsRun, u64), Error> {
    let j = &cfg.jamming;
    let target =
        PressureTarget { pressure: j.pressure, tolerance: j.pressure_tol, box_scale: j.box_scale };
    let (mut state, _) = initial_state(cfg, seed)?;
    let mut nl = NeighborList::with(&mut state, &cfg.neighbor)?;
    let (law, fire) = (&cfg.contact, &cfg.fire);
    let rep = minimize::fire_at_pressure_or_stop(&mut state, &mut nl, law, fire, &target, stop)?;
    let settings = AqsSettings {
        strain_step: j.strain_step,
        total_steps: (j.strain / j.strain_step).round() as u64,
        law: cfg.contact,
        fire: FireParams { variant: j.step_minimizer.unwrap_or(cfg.fire.variant), ..cfg.fire },
        pressure: Some(target),
    };
    Ok((AqsRun::new(state, nl, settings, [0.0, j.strain], &rep), rep.iterations))
}

/// The extension of a sample's checkpoint (`samples/NNN.ckpt.json`).
pub const SAMPLE_CHECKPOINT: &str = "ckpt.json";

/// Sample `k`'s file `NNN.ext` in the samples directory (result, table, checkpoint, lock).
fn sample_file(dir: &Path, k: usize, ext: &str) -> PathBuf {
    dir.join(format!("{k:03}.{ext}"))
}

impl Job for SampleCheckpoint {
    type Files = ();
    type Summary = JammingSample;
    const PHASE: Phase = Phase::Samples;
    const CHUNK_STEPS: u64 = 10;

    fn at(&self) -> At {
        self.run.at()
    }
    fn open(&mut self, _dir: &Path, _fresh: bool) -> Result<(), Error> {
        Ok(())
    }
    fn advance(&mut self, until: u64, _: &mut (), stop: &AtomicBool) -> Result<(), Error> {
        let rows = &mut self.rows;
        self.run.advance_or_stop(until, Some(stop), &mut |r| {
            rows.push(*r);
            Ok(())
        })
    }
    fn add_wall(&mut self, seconds: f64) {
        self.wall_s += seconds;
    }
    fn sync(&mut self, _: &mut ()) -> Result<(), Error> {
        Ok(())
    }

    /// Writes the sample's phi(gamma) table; the driver writes `NNN.json`.
    fn finish(&mut self, dir: &Path, _: ()) -> Result<JammingSample, Error> {
        let (k, seed, average_from) = self.id;
        let rows = &self.rows;
        let late: Vec<&AqsRow> = rows.iter().filter(|r| r.strain >= average_from - 1e-12).collect();
        let (z_nr, rattlers) =
            z_without_rattlers(&self.run.state, &self.run.nl, &self.run.settings.law);
        let mut table = Table::open(sample_file(dir, k, "csv"), &AqsRow::COLUMNS, true, 0)?;
        for r in rows {
            table.row(&r.values())?;
        }
        table.flush()?;
        Ok(JammingSample {
            sample: k,
            seed,
            phi_isotropic: rows[0].phi,
            phi_j: late.iter().map(|r| r.phi).sum::<f64>() / late.len() as f64,
            z: late.iter().map(|r| r.z).sum::<f64>() / late.len() as f64,
            z_nr_final: z_nr,
            rattlers_final: rattlers,
            fire_iterations: self.start_iterations + self.run.fire_iterations,
            wall_s: self.wall_s,
        })
    }
}

/// One sample of the protocol through the run driver, under its own lock (left alone when
/// another live process holds it): `NNN.lock`, `NNN.ckpt.json` while in flight, `NNN.csv`
/// and `NNN.json` when complete. `advanced(n)` is told of every n AQS steps done (those of a
/// resumed checkpoint first).
fn one_sample(
    cfg: &Config,
    k: usize,
    dir: &Path,
    stop: &AtomicBool,
    halt: Option<u64>,
    advanced: &(dyn Fn(u64) + Sync),
) -> Result<(), Error> {
    let seed = cfg.system.seed + k as u64;
    let place = Place {
        dir: dir.to_path_buf(),
        lock: sample_file(dir, k, "lock"),
        checkpoint: sample_file(dir, k, SAMPLE_CHECKPOINT),
        summary: sample_file(dir, k, "json"),
    };
    // AQS steps reported so far (a resumed sample reports its checkpoint's steps first).
    let reported = AtomicU64::new(0);
    let mut progress = |p: Progress| {
        advanced(p.step - reported.swap(p.step, Ordering::Relaxed));
    };
    let mut ctl = Control { stop, progress: &mut progress, halt_after_steps: halt };
    let id = (k, seed, cfg.jamming.average_from);
    let fresh = |ctl: &mut Control| {
        if ctl.should_stop(0) {
            // Stopped before this sample began: leave it for the resumed run.
            return Err(Error::Interrupted { step: 0 });
        }
        let t = Instant::now();
        let (run, start_iterations) = start_sample(cfg, seed, ctl.stop)?;
        Ok(SampleCheckpoint {
            format: CHECKPOINT_FORMAT,
            rows: vec![run.last],
            run,
            start_iterations,
            wall_s: t.elapsed().as_secs_f64(),
            id,
        })
    };
    let resumed = |j: &mut SampleCheckpoint| {
        j.id = id;
        advanced(j.run.state.step);
        reported.store(j.run.state.step, Ordering::Relaxed);
        Ok(())
    };
    match execute(&place, cfg.output.checkpoint_interval, &mut ctl, fresh, resumed) {
        Ok(Outcome::Interrupted { step }) => Err(Error::Interrupted { step }),
        Ok(_) | Err(Error::Busy(_)) => Ok(()),
        Err(e) => Err(e),
    }
}

impl super::OneLine for JammingSummary {
    fn headline(&self) -> String {
        format!(
            "done: N = {}, {} samples: phi_J = {} (isotropic {}), z = {:.3}, z_nr = {:.3}, {:.0} s",
            self.n,
            self.samples.len(),
            self.phi_j.show(5),
            self.phi_isotropic.show(5),
            self.z.mean,
            self.z_nr_final.mean,
            self.wall_s
        )
    }
}
