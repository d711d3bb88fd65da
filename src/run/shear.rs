//! One shear run in a run directory (`softshear run`, each sweep task): the relaxed start,
//! the shear protocol, `timeseries.csv` (and `trajectory.xyz` when asked), `final.xyz` and
//! `summary.json` with the steady-state window statistics.

use super::{execute_in_dir, in_pool, relaxed_start, Control, Job, Outcome, Phase, Preparation};
use super::{Protocol, CHECKPOINT_FORMAT, FINAL, TRAJECTORY, TRAJECTORY_GSD};
use crate::config::{Config, TrajectoryFormat};
use crate::error::Error;
use crate::io::{self, xyz, Table, SERIES};
use crate::observe::Observables;
use crate::protocol::shear::{ShearObserver, ShearRun, ShearSettings, StageTimers};
use crate::protocol::At;
use crate::state::State;
use crate::stats::WindowSummary;
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// The velocity correlation functions, when sampled (docs/model.md §6.6).
pub const CORRELATION: &str = "velocity_correlation.csv";
const CORRELATION_COLUMNS: [&str; 5] =
    ["r", "c_full", "c_transverse", "pairs_full", "pairs_transverse"];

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

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Performance {
    /// Wall time of the shear loop alone.
    pub shear_wall_s: f64,
    pub particle_steps_per_s: f64,
    pub stages_s: StageTimers,
    pub list_builds: u64,
    pub mean_neighbors: f64,
    pub threads: usize,
    /// The instruction-set path of the hot loops ("V3" or "Baseline", docs/model.md §3.8;
    /// absent from summaries written before it existed). The bits do not depend on it.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub isa: String,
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
    /// The velocity correlations' length scales, when `output.correlation_every` > 0
    /// (`velocity_correlation.csv` holds the functions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity_correlation: Option<crate::correlation::CorrelationSummary>,
    /// The window mean of the fraction of contacts at the Coulomb limit, with friction
    /// (docs/model.md §2.2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sliding_fraction: Option<f64>,
    /// Raw window moments (sample count, sums, sums of squares, local mean squares), so that
    /// ensembles can pool samples (empty in summaries of builds that did not record them).
    #[serde(default)]
    pub window_totals: crate::stats::Block,
    /// phi, mu and I over the window, under constant pressure (docs/model.md §4.4).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub constant_pressure: Option<crate::stats::PistonSummary>,
    pub performance: Performance,
}

/// The shear run in flight (`checkpoint.json`).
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
    in_pool(cfg, || {
        execute_in_dir(
            Protocol::Shear,
            cfg,
            dir,
            ctl,
            |c: &mut Checkpoint| &mut c.config,
            |ctl| prepare(cfg, ctl),
        )
    })
}

/// docs/model.md §4.1 steps 1–3: the relaxed start, then the shear run set up at gamma = 0.
fn prepare(cfg: &Config, ctl: &mut Control) -> Result<Checkpoint, Error> {
    let (state, nl, preparation) = relaxed_start(cfg, ctl)?;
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

impl Job for Checkpoint {
    type Files = RunFiles;
    type Summary = Summary;
    const PHASE: Phase = Phase::Shear;
    const CHUNK_STEPS: u64 = 1000;

    fn at(&self) -> At {
        self.run.at()
    }

    fn open(&mut self, dir: &Path, fresh: bool) -> Result<RunFiles, Error> {
        let mut files =
            RunFiles::open(dir, fresh, self.series_bytes, self.trajectory_bytes, &self.config)?;
        if fresh {
            self.run.observe_start(&mut files)?;
        }
        Ok(files)
    }

    fn advance(&mut self, until: u64, files: &mut RunFiles, _: &AtomicBool) -> Result<(), Error> {
        self.run.advance(until, files)
    }

    fn add_wall(&mut self, seconds: f64) {
        self.shear_wall_s += seconds;
    }

    fn sync(&mut self, files: &mut RunFiles) -> Result<(), Error> {
        (self.series_bytes, self.trajectory_bytes) = files.flush()?;
        Ok(())
    }

    fn finish(&mut self, dir: &Path, _files: RunFiles) -> Result<Summary, Error> {
        io::write_atomic(&dir.join(FINAL), xyz::frame(&self.run.state, None).as_bytes())?;
        let c = &self.run.correlation;
        if c.samples > 0 {
            let mut t = Table::open(dir.join(CORRELATION), &CORRELATION_COLUMNS, true, 0)?;
            for r in c.rows() {
                let row =
                    [r.r, r.full, r.transverse, r.full_pairs as f64, r.transverse_pairs as f64];
                t.row(&row)?;
            }
            t.flush()?;
        }
        Ok(summarize(&self.config, self))
    }
}

/// The state a shear run's checkpoint holds (for readers such as the Python package).
pub fn checkpointed_state(path: &Path) -> Result<State, Error> {
    let ck: Checkpoint = super::read_checkpoint(path)?;
    Ok(ck.run.state)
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
        velocity_correlation: (r.correlation.samples > 0).then(|| r.correlation.summary()),
        sliding_fraction: (r.sliding.samples > 0).then(|| r.sliding.mean()),
        window_totals: r.stats.totals(),
        constant_pressure: r.constant_pressure.as_ref().map(|cp| {
            let c = &cfg.contact;
            let p = cp.piston.settings.pressure;
            let k_bulk = crate::barostat::bulk_modulus_estimate(c.law, c.stiffness, p);
            cp.window.summary(&cp.piston, s.integrator.rate, r.state.space.l, k_bulk)
        }),
        performance: Performance {
            shear_wall_s: ck.shear_wall_s,
            particle_steps_per_s: n as f64 * s.total_steps as f64 / ck.shear_wall_s,
            stages_s: r.timers,
            list_builds: r.nl.builds,
            mean_neighbors: r.nl.mean_neighbors(),
            threads: rayon::current_num_threads(),
            isa: crate::isa::selected().name().into(),
        },
    }
}

/// The series and trajectory files of a shear run directory.
struct RunFiles {
    series: Table,
    traj: Option<Trajectory>,
    /// The series has the frictional column `sliding` after the others.
    friction: bool,
    /// The series has the constant-pressure columns [`PISTON_COLUMNS`] last.
    piston: bool,
}

/// The columns of timeseries.csv under constant pressure, after the others (docs/model.md §4.4).
pub const PISTON_COLUMNS: [&str; 3] = ["phi", "mu", "inertial_number"];

enum Trajectory {
    Xyz(BufWriter<File>, PathBuf),
    Gsd(Box<io::gsd::GsdTrajectory>),
}

impl RunFiles {
    fn open(
        dir: &Path,
        fresh: bool,
        series_len: u64,
        traj_len: u64,
        cfg: &Config,
    ) -> Result<Self, Error> {
        let friction = cfg.contact.is_frictional();
        let mut columns = SERIES_COLUMNS.to_vec();
        if friction {
            columns.push("sliding");
        }
        let piston = cfg.shear.pressure.is_some();
        if piston {
            columns.extend(PISTON_COLUMNS);
        }
        let series = Table::open(dir.join(SERIES), &columns, fresh, series_len)?;
        // The trajectory's length: its bytes (extended XYZ) or its frames (GSD).
        let traj = match (cfg.output.trajectory_every > 0.0, cfg.output.trajectory_format) {
            (false, _) => None,
            (true, TrajectoryFormat::Xyz) => {
                let p = dir.join(TRAJECTORY);
                Some(Trajectory::Xyz(BufWriter::new(io::table::open_at(&p, fresh, traj_len)?), p))
            }
            (true, TrajectoryFormat::Gsd) => {
                let p = dir.join(TRAJECTORY_GSD);
                Some(Trajectory::Gsd(Box::new(io::gsd::GsdTrajectory::open(&p, fresh, traj_len)?)))
            }
        };
        Ok(Self { series, traj, friction, piston })
    }

    /// Flush both files and return their lengths.
    fn flush(&mut self) -> Result<(u64, u64), Error> {
        let s = self.series.flush()?;
        let t = match &mut self.traj {
            Some(Trajectory::Xyz(w, p)) => {
                w.flush().map_err(|e| Error::io(&*p, e))?;
                w.get_ref().sync_data().map_err(|e| Error::io(&*p, e))?;
                w.get_ref().metadata().map_err(|e| Error::io(&*p, e))?.len()
            }
            Some(Trajectory::Gsd(g)) => {
                g.sync()?;
                g.frames()
            }
            None => 0,
        };
        Ok((s, t))
    }
}

impl ShearObserver for RunFiles {
    fn series(&mut self, o: &Observables) -> Result<(), Error> {
        let mut row = vec![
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
        if self.friction {
            row.push(o.sliding);
        }
        if self.piston {
            row.extend([o.phi, o.mu, o.inertial_number]);
        }
        self.series.row(&row)
    }

    fn frame(&mut self, state: &State, sigma_i: &[f64], z_i: &[u32]) -> Result<(), Error> {
        match &mut self.traj {
            Some(Trajectory::Xyz(w, p)) => {
                let text = xyz::frame(state, Some(xyz::Extras { sigma_i, z_i }));
                w.write_all(text.as_bytes()).map_err(|e| Error::io(&*p, e))
            }
            Some(Trajectory::Gsd(g)) => g.frame(state, sigma_i, z_i),
            None => Ok(()),
        }
    }
}

impl super::OneLine for Summary {
    fn headline(&self) -> String {
        let ss = &self.steady_state;
        if let Some(cp) = &self.constant_pressure {
            return format!(
                "done: N = {}, P = {:e}, rate = {:e}: mu = {:.4} ± {:.1e}, phi = {:.5} ± {:.1e}, \
                 I = {:.3e}; {:.3e} particle-steps/s",
                self.preparation.n,
                cp.target_pressure,
                self.schedule.rate,
                cp.mu.mean,
                cp.mu.se,
                cp.phi.mean,
                cp.phi.se,
                cp.inertial_number.mean,
                self.performance.particle_steps_per_s
            );
        }
        format!(
            "done: N = {}, phi = {:.4}, rate = {:e}: <sigma_el> = {:.4e} ± {:.1e}, \
             <z> = {:.4} ± {:.1e}, chi_sigma = {:.3} ± {:.2}, chi_z = {:.3} ± {:.2}; \
             {:.3e} particle-steps/s",
            self.preparation.n,
            self.preparation.phi,
            self.schedule.rate,
            ss.sigma_el.mean,
            ss.sigma_el.se,
            ss.z.mean,
            ss.z.se,
            ss.chi_sigma.mean,
            ss.chi_sigma.se,
            ss.chi_z.mean,
            ss.chi_z.se,
            self.performance.particle_steps_per_s
        )
    }
}
