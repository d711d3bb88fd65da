//! An AQS run in a run directory (`softshear aqs`): relaxed start, AQS steps with FIRE to the
//! force tolerance, `aqs.csv` (one row per minimised step), `drops.csv` (stress drops),
//! `summary.json` with sigma_Y = <sigma_el> over the window; checkpoints and resume as for
//! shear runs.

use super::{in_pool, relaxed_start, start, Control, Outcome, Preparation, Progress, Start, Table};
use super::{CHECKPOINT, FINAL, SUMMARY};
use crate::config::Config;
use crate::error::Error;
use crate::io::{self, xyz};
use crate::minimize::FireReport;
use crate::protocol::aqs::{AqsRow, AqsRun, AqsSettings};
use crate::stats::{Estimate, WindowSummary};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;

pub const TABLE: &str = "aqs.csv";
pub const DROPS: &str = "drops.csv";

/// Steps between progress reports and checkpoint checks.
const CHUNK_STEPS: u64 = 20;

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
    /// Yield stress sigma_Y = <sigma_el> over the window (spec §4.2).
    pub sigma_y: Estimate,
    /// Macroscopic friction <sigma_el> / <P_el> (spec §10: about 0.1).
    pub friction: f64,
    pub steady_state: WindowSummary,
    pub drops: DropStats,
    pub fire_iterations: u64,
    pub wall_s: f64,
}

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
    in_pool(cfg, || run_in_pool(cfg, dir, ctl))
}

fn run_in_pool(cfg: &Config, dir: &Path, ctl: &mut Control) -> Result<Outcome<AqsSummary>, Error> {
    let ckpt_path = dir.join(CHECKPOINT);
    let (start, _lock) = start::<Checkpoint>(super::Protocol::Aqs, cfg, dir, |c| &c.config)?;
    let (mut ck, fresh) = match start {
        Start::Done => return Ok(Outcome::AlreadyDone),
        Start::Resume(ck) => (*ck, false),
        Start::Fresh => {
            (ctl.progress)(Progress { phase: "relax", step: 0, total_steps: 0, strain: 0.0 });
            let (state, nl, preparation) = relaxed_start(cfg)?;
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
            (
                Checkpoint {
                    format: super::CHECKPOINT_FORMAT,
                    config: cfg.clone(),
                    preparation,
                    run,
                    table_bytes: 0,
                    wall_s: 0.0,
                },
                true,
            )
        }
    };
    let mut table = Table::open(dir.join(TABLE), &AqsRow::COLUMNS, fresh, ck.table_bytes)?;
    if fresh {
        table.row(&ck.run.last.values())?;
        ck.table_bytes = table.flush()?;
        io::write_atomic(&ckpt_path, &serde_json::to_vec(&ck).expect("serialisable"))?;
    }
    let mut last_ckpt = Instant::now();
    let total = ck.run.settings.total_steps;
    while !ck.run.done() {
        let t = Instant::now();
        ck.run.advance(ctl.chunk_end(ck.run.state.step, CHUNK_STEPS), &mut |row| {
            table.row(&row.values())
        })?;
        ck.wall_s += t.elapsed().as_secs_f64();
        (ctl.progress)(Progress {
            phase: "aqs",
            step: ck.run.state.step,
            total_steps: total,
            strain: ck.run.last.strain,
        });
        let stop = ctl.should_stop(ck.run.state.step);
        if (!ck.run.done() && stop)
            || last_ckpt.elapsed().as_secs_f64() >= cfg.output.checkpoint_interval
        {
            ck.table_bytes = table.flush()?;
            io::write_atomic(&ckpt_path, &serde_json::to_vec(&ck).expect("serialisable"))?;
            last_ckpt = Instant::now();
            if !ck.run.done() && stop {
                return Ok(Outcome::Interrupted { step: ck.run.state.step });
            }
        }
    }
    table.flush()?;
    let mut drops = Table::open(dir.join(DROPS), &["strain", "size"], true, 0)?;
    for d in &ck.run.drops {
        drops.row(&[d.strain, d.size])?;
    }
    drops.flush()?;
    io::write_atomic(&dir.join(FINAL), xyz::frame(&ck.run.state, None).as_bytes())?;
    let ss = ck.run.stats.summary();
    let sizes: Vec<f64> = ck.run.drops.iter().map(|d| d.size).collect();
    let summary = AqsSummary {
        softshear_version: env!("CARGO_PKG_VERSION").into(),
        protocol: "aqs".into(),
        seed: cfg.system.seed,
        config: cfg.clone(),
        preparation: ck.preparation.clone(),
        steps: total,
        strain_step: ck.run.settings.strain_step,
        sigma_y: ss.sigma_el,
        friction: ss.sigma_el.mean / ss.pressure_el.mean,
        drops: DropStats {
            count: sizes.len(),
            mean_size: sizes.iter().sum::<f64>() / sizes.len().max(1) as f64,
            max_size: sizes.iter().cloned().fold(0.0, f64::max),
        },
        steady_state: ss,
        fire_iterations: ck.run.fire_iterations,
        wall_s: ck.wall_s,
    };
    io::write_json(&dir.join(SUMMARY), &summary)?;
    std::fs::remove_file(&ckpt_path).map_err(|e| Error::io(&ckpt_path, e))?;
    Ok(Outcome::Completed(Box::new(summary)))
}
