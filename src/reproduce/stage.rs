//! What `reproduce` does before it runs anything: the core-hour estimate of a preset's sweep
//! from a short measured benchmark, and the Slurm staging (the sweep planned, the AQS and
//! jamming stages written as config files, and the commands that run each stage).

use super::plan::{write_sweep_input, Plan, LOWRATE_PHIS, LOWRATE_PHIS_2D};
use crate::bench;
use crate::config::Config;
use crate::error::Error;
use crate::protocol::shear::ShearSettings;
use crate::sweep;
use std::path::Path;

/// FIRE iterations per AQS step at N = 1000, phi = 0.65, Delta gamma = 5e-5 (the AQS stage):
/// 1.20e8 over the 6e4 steps to gamma = 3 of the lowrate campaign's AQS stage
/// (`results/lowrate/aqs/summary.json`), 2.0e3 a step. The first 400 steps alone average
/// 1.3e3: the plastic events of the steady state cost more.
const AQS_ITERATIONS_PER_STEP: f64 = 2.0e3;
/// Pressure-controlled FIRE iterations per AQS step of the jamming protocol at N = 1000
/// (P_t = 1e-5, Delta gamma = 1e-3): 6.5e4, and 2e4 at N = 256 (examples/jamming.toml).
const JAMMING_ITERATIONS_PER_STEP: f64 = 6.5e4;
/// Growth of the iterations per step with N, from those two sizes: (6.5e4 / 2e4) = (1000 /
/// 256)^0.87. Used for both minimising stages at other N.
const ITERATIONS_N_EXPONENT: f64 = 0.87;

/// The cost of every stage at the speed measured on this machine. FIRE iterations are costed
/// as shear steps at the fast benchmark rate (one force evaluation each; they measure somewhat
/// cheaper), so the AQS and jamming estimates err high.
#[derive(Clone, Copy, Debug)]
pub struct CostEstimate {
    pub tasks: usize,
    pub particle_steps: f64,
    /// Core-seconds of the sweep, each task at the speed of its rate ([`speed_at`]).
    pub sweep_core_s: f64,
    /// Particle-iterations of the AQS stage and of the jamming protocol.
    pub aqs_particle_steps: f64,
    pub jamming_particle_steps: f64,
    /// Measured particle-steps/s at [`BENCH_RATES`]: (fast, slow).
    pub particle_steps_per_s: f64,
    pub particle_steps_per_s_slow: f64,
}

/// The benchmark's rates: the shear loop runs faster at slow rates (fewer list rebuilds; the
/// bench tables in docs/performance.md §1: 1.2x between 1e-4 and 1e-6), and most of a long
/// preset's steps are at 1e-6.
pub const BENCH_RATES: [f64; 2] = [1e-4, 1e-6];

/// A task's speed at `rate`: the benchmark's, geometric between the two rates, and held at the
/// nearer one outside them.
fn speed_at(rate: f64, fast: f64, slow: f64) -> f64 {
    let (a, b) = (BENCH_RATES[0].log10(), BENCH_RATES[1].log10());
    let t = ((rate.log10() - a) / (b - a)).clamp(0.0, 1.0);
    fast * (slow / fast).powf(t)
}

impl CostEstimate {
    fn hours(&self, particle_steps: f64) -> f64 {
        particle_steps / self.particle_steps_per_s / 3600.0
    }

    /// The sweep alone.
    pub fn core_hours(&self) -> f64 {
        self.sweep_core_s / 3600.0
    }

    /// Every stage.
    pub fn total_core_hours(&self) -> f64 {
        self.core_hours() + self.hours(self.aqs_particle_steps + self.jamming_particle_steps)
    }
}

impl std::fmt::Display for CostEstimate {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(
            f,
            "estimated cost at {:.3e} (rate {:e}) and {:.3e} (rate {:e}) particle-steps/s per core \
             (measured now): sweep {} tasks, {:.3e} particle-steps = {:.1} core-hours; AQS {:.1}; \
             jamming point {:.1}; total {:.1} core-hours",
            self.particle_steps_per_s,
            BENCH_RATES[0],
            self.particle_steps_per_s_slow,
            BENCH_RATES[1],
            self.tasks,
            self.particle_steps,
            self.core_hours(),
            self.hours(self.aqs_particle_steps),
            self.hours(self.jamming_particle_steps),
            self.total_core_hours()
        )
    }
}

/// Particle-iterations of a minimising stage of `steps` AQS steps at `n` particles, from its
/// iterations per step at N = 1000.
fn minimising_cost(n: usize, steps: f64, per_step_at_1000: f64) -> f64 {
    let per_step = per_step_at_1000 * (n as f64 / 1000.0).powf(ITERATIONS_N_EXPONENT);
    steps * per_step * n as f64
}

/// Write the plan's sweep file into `out` and estimate the cost of every stage from a short
/// benchmark of the shear loop at both [`BENCH_RATES`] on one core: N = 1000 at phi = 0.64 in
/// 3D, N = 1024 disks at 0.835 in 2D (each 0.006 below its phi_J, the low-rate grids' fourth
/// point).
pub fn estimate_cost(plan: &Plan, out: &Path) -> Result<CostEstimate, Error> {
    let dimension = plan.preset.dimension();
    let (n, phi) =
        if dimension == 2 { (1024, LOWRATE_PHIS_2D[3]) } else { (1000, LOWRATE_PHIS[3]) };
    let speed = |rate: f64| -> Result<f64, Error> {
        let case = bench::Case {
            n,
            phi,
            rate,
            dt: 0.1,
            steps: bench::timed_steps(n),
            repeats: 3,
            sample_every: 5,
            mu: 0.0,
            dimension,
        };
        Ok(bench::shear_throughput(&case, &Config::default())?.median)
    };
    let (fast, slow) = (speed(BENCH_RATES[0])?, speed(BENCH_RATES[1])?);
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let sweep_file = write_sweep_input(plan, out)?;
    let table = sweep::plan(&sweep_file)?;
    let cost = |x: &sweep::Task| {
        ShearSettings::from_config(&x.config, 0.0).total_steps as f64 * x.config.system.n as f64
    };
    let particle_steps: f64 = table.tasks.iter().map(cost).sum();
    let sweep_core_s: f64 =
        table.tasks.iter().map(|x| cost(x) / speed_at(x.config.shear.rate, fast, slow)).sum();
    let a = &plan.aqs;
    let aqs_steps = (a.aqs.strain / a.aqs.strain_step).round();
    let j = &plan.jamming;
    let jam_steps = (j.jamming.strain / j.jamming.strain_step).round() * j.jamming.samples as f64;
    Ok(CostEstimate {
        tasks: table.tasks.len(),
        particle_steps,
        sweep_core_s,
        aqs_particle_steps: minimising_cost(a.system.n, aqs_steps, AQS_ITERATIONS_PER_STEP),
        jamming_particle_steps: minimising_cost(j.system.n, jam_steps, JAMMING_ITERATIONS_PER_STEP),
        particle_steps_per_s: fast,
        particle_steps_per_s_slow: slow,
    })
}

/// Plan the sweep in `out/sweep`, write the AQS and jamming stages as `aqs.toml` and
/// `jamming.toml`, and return the commands that run each stage (the jamming point as one
/// Slurm array element per sample) and then collect.
pub fn stage_slurm(plan: &Plan, out: &Path) -> Result<Vec<String>, Error> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    crate::io::write_json(&out.join("plan.json"), plan)?;
    let sweep_file = write_sweep_input(plan, out)?;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speed_is_the_benchmarks_at_its_rates_geometric_between_and_held_outside() {
        let (fast, slow) = (2.0e7, 2.4e7);
        assert_eq!(speed_at(1e-4, fast, slow), fast);
        assert!((speed_at(1e-6, fast, slow) - slow).abs() < 1e-6 * slow);
        assert!((speed_at(1e-5, fast, slow) - (fast * slow).sqrt()).abs() < 1e-6 * slow);
        assert_eq!(speed_at(1e-2, fast, slow), fast);
        assert!((speed_at(1e-7, fast, slow) - slow).abs() < 1e-6 * slow);
    }
}
