//! What `reproduce` does before it runs anything: the core-hour estimate of a preset's sweep
//! from a short measured benchmark, and the Slurm staging (the sweep planned, the AQS and
//! jamming stages written as config files, and the commands that run each stage).

use super::Plan;
use crate::bench;
use crate::config::Config;
use crate::error::Error;
use crate::protocol::shear::ShearSettings;
use crate::sweep;
use std::path::Path;

/// The sweep's cost at the speed measured on this machine.
#[derive(Clone, Copy, Debug)]
pub struct CostEstimate {
    pub tasks: usize,
    pub particle_steps: f64,
    pub particle_steps_per_s: f64,
}

impl CostEstimate {
    pub fn core_hours(&self) -> f64 {
        self.particle_steps / self.particle_steps_per_s / 3600.0
    }
}

impl std::fmt::Display for CostEstimate {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(
            f,
            "estimated cost of the sweep: {} tasks, {:.3e} particle-steps at {:.3e} \
             particle-steps/s per core = {:.0} core-hours (plus AQS and the jamming protocol)",
            self.tasks,
            self.particle_steps,
            self.particle_steps_per_s,
            self.core_hours()
        )
    }
}

/// Write the plan's sweep file into `out` and estimate its cost from a short benchmark of the
/// shear loop (N = 1000, phi 0.64, rate 1e-4, one core).
pub fn estimate_cost(plan: &Plan, out: &Path) -> Result<CostEstimate, Error> {
    let case = bench::Case {
        n: 1000,
        phi: 0.64,
        rate: 1e-4,
        dt: 0.1,
        steps: 2000,
        repeats: 3,
        sample_every: 5,
    };
    let t = bench::shear_throughput(&case, &Config::default())?;
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let sweep_file = out.join(super::SWEEP_INPUT);
    crate::io::write_atomic(&sweep_file, plan.sweep_toml.as_bytes())?;
    let table = sweep::plan(&sweep_file)?;
    let particle_steps = table
        .tasks
        .iter()
        .map(|x| {
            ShearSettings::from_config(&x.config, 0.0).total_steps as f64 * x.config.system.n as f64
        })
        .sum();
    Ok(CostEstimate { tasks: table.tasks.len(), particle_steps, particle_steps_per_s: t.median })
}

/// Plan the sweep in `out/sweep`, write the AQS and jamming stages as `aqs.toml` and
/// `jamming.toml`, and return the commands that run each stage (the jamming point as one
/// Slurm array element per sample) and then collect.
pub fn stage_slurm(plan: &Plan, out: &Path) -> Result<Vec<String>, Error> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    crate::io::write_json(&out.join("plan.json"), plan)?;
    let sweep_file = out.join(super::SWEEP_INPUT);
    crate::io::write_atomic(&sweep_file, plan.sweep_toml.as_bytes())?;
    let sdir = out.join("sweep");
    let table = sweep::create(&sweep_file, &sdir)?;
    let (aqs_toml, jam_toml) = (out.join("aqs.toml"), out.join("jamming.toml"));
    crate::io::write_atomic(&aqs_toml, plan.aqs.to_toml().as_bytes())?;
    crate::io::write_atomic(&jam_toml, plan.jamming.to_toml().as_bytes())?;
    let o = out.display();
    Ok(vec![
        format!("planned {} tasks in {}; next:", table.tasks.len(), sdir.display()),
        format!("  softshear sweep slurm {}   # then sbatch each script", sdir.display()),
        format!("  softshear aqs {} --out {o}/aqs   # one core", aqs_toml.display()),
        format!(
            "  CONFIG={} OUT={o}/jamming sbatch --array=0-{} examples/slurm/jamming.sbatch",
            jam_toml.display(),
            plan.jamming.jamming.samples.saturating_sub(1)
        ),
        format!("  softshear reproduce --collect --out {o}"),
    ])
}
