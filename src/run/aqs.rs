//! An AQS run in a run directory (`softshear aqs`): relaxed start, AQS steps with FIRE to the
//! force tolerance, `aqs.csv` (one row per minimised step), `drops.csv` (stress drops),
//! `summary.json` with sigma_Y = <sigma_el> over the window; checkpoints and resume as for
//! shear runs.

use super::{execute_in_dir, in_pool, relaxed_start, Control, Job, Outcome, Phase, Preparation};
use super::{Protocol, CHECKPOINT_FORMAT, FINAL};
use crate::config::Config;
use crate::error::Error;
use crate::io::{self, xyz, Table};
use crate::minimize::FireReport;
use crate::protocol::aqs::{AqsRow, AqsRun, AqsSettings};
use crate::protocol::At;
use crate::stats::{Estimate, WindowSummary};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::atomic::AtomicBool;

pub const TABLE: &str = "aqs.csv";
pub const DROPS: &str = "drops.csv";

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DropStats {
    pub count: usize,
    pub mean_size: f64,
    pub max_size: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct AqsSummary {
    pub softshear_version: String,
    pub protocol: String,
    pub seed: u64,
    pub config: Config,
    pub preparation: Preparation,
    pub steps: u64,
    pub strain_step: f64,
    /// Yield stress sigma_Y = <sigma_el> over the window (docs/model.md §4.2).
    pub sigma_y: Estimate,
    /// Macroscopic friction <sigma_el> / <P_el> (docs/model.md §10: about 0.1).
    pub friction: f64,
    pub steady_state: WindowSummary,
    pub drops: DropStats,
    pub fire_iterations: u64,
    pub wall_s: f64,
}

/// The AQS run in flight (`checkpoint.json`).
#[derive(Serialize, Deserialize)]
struct Checkpoint {
    format: u32,
    config: Config,
    preparation: Preparation,
    run: AqsRun,
    table_bytes: u64,
    wall_s: f64,
}

pub fn run_aqs(cfg: &Config, dir: &Path, ctl: &mut Control) -> Result<Outcome<AqsSummary>, Error> {
    in_pool(cfg, || {
        execute_in_dir(
            Protocol::Aqs,
            cfg,
            dir,
            ctl,
            |c: &mut Checkpoint| &mut c.config,
            |ctl| prepare(cfg, ctl),
        )
    })
}

/// docs/model.md §4.2: the relaxed start (as for a shear run) and the AQS run from it.
fn prepare(cfg: &Config, ctl: &mut Control) -> Result<Checkpoint, Error> {
    let (state, nl, preparation) = relaxed_start(cfg, ctl)?;
    let settings = AqsSettings {
        strain_step: cfg.aqs.strain_step,
        total_steps: (cfg.aqs.strain / cfg.aqs.strain_step).round() as u64,
        law: cfg.contact,
        fire: cfg.fire,
        pressure: None,
    };
    let rep = preparation.fire.unwrap_or(FireReport {
        iterations: 0,
        force_evaluations: 0,
        fmax: f64::NAN,
        energy: f64::NAN,
        pressure: f64::NAN,
    });
    let run = AqsRun::new(state, nl, settings, cfg.aqs.window, &rep);
    Ok(Checkpoint {
        format: CHECKPOINT_FORMAT,
        config: cfg.clone(),
        preparation,
        run,
        table_bytes: 0,
        wall_s: 0.0,
    })
}

impl Job for Checkpoint {
    type Files = Table;
    type Summary = AqsSummary;
    const PHASE: Phase = Phase::Aqs;
    const CHUNK_STEPS: u64 = 20;

    fn at(&self) -> At {
        self.run.at()
    }

    fn open(&mut self, dir: &Path, fresh: bool) -> Result<Table, Error> {
        let mut table = Table::open(dir.join(TABLE), &AqsRow::COLUMNS, fresh, self.table_bytes)?;
        if fresh {
            table.row(&self.run.last.values())?;
        }
        Ok(table)
    }

    fn advance(&mut self, until: u64, table: &mut Table, stop: &AtomicBool) -> Result<(), Error> {
        self.run.advance_or_stop(until, Some(stop), &mut |row| table.row(&row.values()))
    }

    fn add_wall(&mut self, seconds: f64) {
        self.wall_s += seconds;
    }

    fn sync(&mut self, table: &mut Table) -> Result<(), Error> {
        self.table_bytes = table.flush()?;
        Ok(())
    }

    fn finish(&mut self, dir: &Path, _table: Table) -> Result<AqsSummary, Error> {
        let cfg = &self.config;
        let mut drops = Table::open(dir.join(DROPS), &["strain", "size"], true, 0)?;
        for d in &self.run.drops {
            drops.row(&[d.strain, d.size])?;
        }
        drops.flush()?;
        io::write_atomic(&dir.join(FINAL), xyz::frame(&self.run.state, None).as_bytes())?;
        let ss = self.run.stats.summary();
        let sizes: Vec<f64> = self.run.drops.iter().map(|d| d.size).collect();
        Ok(AqsSummary {
            softshear_version: env!("CARGO_PKG_VERSION").into(),
            protocol: "aqs".into(),
            seed: cfg.system.seed,
            config: cfg.clone(),
            preparation: self.preparation.clone(),
            steps: self.run.settings.total_steps,
            strain_step: self.run.settings.strain_step,
            sigma_y: ss.sigma_el,
            friction: ss.sigma_el.mean / ss.pressure_el.mean,
            drops: DropStats {
                count: sizes.len(),
                mean_size: sizes.iter().sum::<f64>() / sizes.len().max(1) as f64,
                max_size: sizes.iter().cloned().fold(0.0, f64::max),
            },
            steady_state: ss,
            fire_iterations: self.run.fire_iterations,
            wall_s: self.wall_s,
        })
    }
}

impl super::OneLine for AqsSummary {
    fn headline(&self) -> String {
        format!(
            "done: AQS N = {}, phi = {:.4}: sigma_Y = {:.4e} ± {:.1e}, mu = {:.3}, \
             <z> = {:.4}, {} stress drops, {} FIRE iterations",
            self.preparation.n,
            self.preparation.phi,
            self.sigma_y.mean,
            self.sigma_y.se,
            self.friction,
            self.steady_state.z.mean,
            self.drops.count,
            self.fire_iterations
        )
    }
}
