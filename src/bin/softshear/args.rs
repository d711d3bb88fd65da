//! The command line: every subcommand and option (clap derive). Nothing here computes.

use clap::{Args, Parser, Subcommand};
use softshear::{bench, reproduce::Preset};
use std::path::PathBuf;

#[derive(Parser)]
#[command(name = "softshear", version, about = "Sheared dense soft athermal spheres near jamming")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Cmd,
}

#[derive(Subcommand)]
pub enum Cmd {
    /// Run one finite-rate shear simulation: prepare (random packing + FIRE), shear under
    /// Lees-Edwards boundaries, write summary.json, timeseries.csv and final.xyz into DIR.
    /// Rerunning the same command on DIR resumes from its checkpoint or skips a finished run.
    Run(RunArgs),
    /// Athermal quasistatic shear: AQS steps of aqs.strain_step, each FIRE-minimised at fixed
    /// volume; writes aqs.csv, drops.csv and summary.json with sigma_Y into DIR.
    Aqs(RunArgs),
    /// The jamming point by the pressure-controlled AQS protocol (paper appendix): samples in
    /// parallel, phi(gamma) per sample, phi_J with its standard error in summary.json.
    JammingPoint(JammingArgs),
    /// Flow curve at system.phi: a shear run per flow_curve.rates plus AQS, and
    /// Herschel-Bulkley fits (sigma_Y fixed to AQS, and all free) in summary.json.
    FlowCurve(RunArgs),
    /// Ensemble sweeps over phi x rate x seed (and any other key): plan, run locally or on
    /// Slurm, show status, collect the ensemble tables.
    #[command(subcommand)]
    Sweep(SweepCmd),
    /// Run one task of a planned sweep (what each Slurm array element runs).
    RunTask {
        /// Sweep directory (holding tasks.json).
        dir: PathBuf,
        /// Task index in tasks.json.
        #[arg(long)]
        id: usize,
        /// Discard a task directory whose config differs from the task's.
        #[arg(long)]
        force: bool,
    },
    /// Mean-field Ising model of the paper's appendix: m(beta, h), chi(beta, h) and the chi
    /// peaks; writes ising.csv and ising_peaks.csv.
    Ising {
        /// Fields h.
        #[arg(long, value_delimiter = ',', default_values_t = softshear::ising::DEFAULT_FIELDS)]
        h: Vec<f64>,
        /// Output directory.
        #[arg(long, default_value = "out/ising")]
        out: PathBuf,
    },
    /// The paper end to end: sweep, AQS, jamming point, Ising, every figure and a report
    /// (DIR/report.html, DIR/report.md). Reruns reuse finished work.
    Reproduce {
        /// quick (about 15 minutes on 2 cores), lowrate (rates down to 1e-6 on a reduced grid,
        /// about 30 core-hours) or paper (the full grid, about 350 core-hours); quick2d and
        /// lowrate2d run the same study for disks; long presets print their measured estimate
        /// first.
        #[arg(long, value_enum, default_value = "quick")]
        preset: PresetArg,
        #[arg(long, default_value = "out/reproduce")]
        out: PathBuf,
        /// Concurrent tasks (0 = all cores).
        #[arg(long, default_value_t = 0)]
        jobs: usize,
        /// Plan the sweep and write Slurm scripts instead of running it locally.
        #[arg(long)]
        slurm: bool,
        /// Only (re)build figures and report from the finished stages in --out.
        #[arg(long)]
        collect: bool,
        /// Another finished reproduction (e.g. the 3D one beside a 2D one): its verdicts become
        /// a column of this report's scorecard.
        #[arg(long, value_name = "DIR")]
        beside: Option<PathBuf>,
    },
    /// Redraw every figure and the report of a reproduction from its collected data.
    Plot {
        /// The reproduction's output directory.
        dir: PathBuf,
        /// Another finished reproduction whose verdicts become a column of the scorecard.
        #[arg(long, value_name = "DIR")]
        beside: Option<PathBuf>,
    },
    /// Throughput of the shear loop in particle-steps per second (median of repeats), and
    /// beside it LAMMPS on the same model when `lmp` is on PATH.
    Bench(BenchArgs),
}

#[derive(Subcommand)]
pub enum SweepCmd {
    /// Expand SWEEP (a TOML sweep file) into DIR/tasks.json; re-planning an extended sweep
    /// keeps every finished task (directories are named by parameters), and a task whose
    /// config changed is moved aside (DIR/tasks/NAME.stale-K) and runs again.
    Plan {
        /// The sweep file: base config, [set] overrides, [grid] lists or { from, count }.
        sweep: PathBuf,
        /// The sweep directory to write (tasks.json, tasks/).
        #[arg(long)]
        out: PathBuf,
    },
    /// Run every unfinished task of DIR locally, K at a time; rerun to resume after a kill.
    Run {
        /// The sweep directory (holding tasks.json).
        dir: PathBuf,
        /// Concurrent tasks (0 = all cores).
        #[arg(long, default_value_t = 0)]
        jobs: usize,
        /// Start failed tasks afresh instead of resuming them (their directories are kept as
        /// NAME.failed-K).
        #[arg(long)]
        restart_failed: bool,
    },
    /// Write sbatch --array scripts for DIR into DIR/slurm (submit with sbatch).
    Slurm {
        /// The sweep directory (holding tasks.json).
        dir: PathBuf,
        /// Largest array the cluster accepts (MaxArraySize - 1).
        #[arg(long, default_value_t = 1000)]
        max_array: usize,
        /// Concurrent elements per array (%M).
        #[arg(long, default_value_t = 100)]
        throttle: usize,
        /// Time limit per element.
        #[arg(long, default_value = "24:00:00")]
        time: String,
        /// Slurm partition (the cluster's default when absent).
        #[arg(long)]
        partition: Option<String>,
        /// Memory per element.
        #[arg(long, default_value = "1G")]
        mem: String,
        /// softshear executable on the nodes [default: this executable].
        #[arg(long)]
        exe: Option<String>,
    },
    /// Counts of done / partial / failed / pending tasks and the error line of each failure.
    Status {
        /// The sweep directory (holding tasks.json).
        dir: PathBuf,
    },
    /// Ensemble tables, stress PDFs and Widom lines from the finished tasks into DIR/collect.
    Collect {
        /// The sweep directory (holding tasks.json).
        dir: PathBuf,
    },
}

#[derive(Args)]
pub struct RunArgs {
    /// TOML config (see README, "Config reference"); unknown keys are errors.
    pub config: PathBuf,
    /// Override a config key, e.g. --set shear.rate=1e-3 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Output directory [default: out/<config file stem>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads (overrides run.threads; 0 = all cores). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Testing hook: stop as if interrupted after this many shear steps.
    #[arg(long, hide = true)]
    pub halt_after_steps: Option<u64>,
}

#[derive(Args)]
pub struct JammingArgs {
    #[command(flatten)]
    pub run: RunArgs,
    /// Compute only these samples, `K` or `A-B` (inclusive, counted from 0), so that a run can
    /// be split over the elements of a Slurm job array sharing one --out; the process that
    /// completes the last sample writes summary.json.
    #[arg(long, value_parser = parse_samples)]
    pub samples: Option<std::ops::Range<usize>>,
}

/// `K` or `A-B` as the half-open range of sample indices.
fn parse_samples(s: &str) -> Result<std::ops::Range<usize>, String> {
    let num = |t: &str| {
        t.trim().parse::<usize>().map_err(|_| format!("`{s}` is not K or A-B (sample indices)"))
    };
    let (a, b) = match s.split_once('-') {
        Some((a, b)) => (num(a)?, num(b)?),
        None => (num(s)?, num(s)?),
    };
    if b < a {
        return Err(format!("`{s}`: the last sample is before the first"));
    }
    Ok(a..b + 1)
}

/// `softshear bench`'s options ([`bench::Options`], whose defaults these are).
#[derive(Clone, Debug, Args)]
pub struct BenchArgs {
    /// Sections to run: `single` (one-core table against LAMMPS), `ensemble` (independent runs
    /// on all cores), `threads` (one large run on all cores, bits checked), `fire` (FIRE
    /// relaxation against LAMMPS `min_style fire`); not by default: `jamming` (force
    /// evaluations and time per AQS step and per sample of the jamming-point protocol, N =
    /// 1000, its steps by the configured minimiser and by L-BFGS: about two minutes).
    #[arg(long, value_delimiter = ',', default_values_t = bench::Options::default().sections)]
    pub sections: Vec<String>,
    /// Particle numbers of the single-core table (with --phi and --rate: their grid instead of
    /// the standard cases N = 1000 and 8000 at phi 0.64, phi 0.62 and 0.65, and rate 1e-6).
    #[arg(long, value_delimiter = ',')]
    pub n: Vec<usize>,
    /// Volume fractions of the single-core grid (default 0.64).
    #[arg(long, value_delimiter = ',')]
    pub phi: Vec<f64>,
    /// Shear rates of the single-core grid (1/t0; default 1e-4).
    #[arg(long, value_delimiter = ',')]
    pub rate: Vec<f64>,
    /// Time step (t0).
    #[arg(long, default_value_t = bench::Options::default().dt)]
    pub dt: f64,
    /// Timed steps per repeat (0: 2e7 / N, i.e. the same work at every N).
    #[arg(long, default_value_t = bench::Options::default().steps)]
    pub steps: u64,
    /// Timed repeats (the median is reported).
    #[arg(long, default_value_t = bench::Options::default().repeats)]
    pub repeats: usize,
    /// Observe every this many steps, as in production.
    #[arg(long, default_value_t = bench::Options::default().sample_every)]
    pub sample_every: u64,
    /// Threads of the single-core table (0 = all cores).
    #[arg(long, default_value_t = bench::Options::default().threads)]
    pub threads: usize,
    /// N of the thread-scaling section.
    #[arg(long, default_value_t = bench::Options::default().large_n)]
    pub large_n: usize,
    /// Override a config key of the benchmarked model (contact, neighbour, FIRE settings),
    /// e.g. --set fire.dt_max=0.3 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Skip LAMMPS even if `lmp` is on PATH.
    #[arg(long)]
    pub no_lammps: bool,
    /// LAMMPS input for the comparison.
    #[arg(long, default_value_os_t = bench::Options::default().lammps_input)]
    pub lammps_input: PathBuf,
    /// Write the results as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

impl From<BenchArgs> for bench::Options {
    fn from(a: BenchArgs) -> Self {
        Self {
            sections: a.sections,
            n: a.n,
            phi: a.phi,
            rate: a.rate,
            dt: a.dt,
            steps: a.steps,
            repeats: a.repeats,
            sample_every: a.sample_every,
            threads: a.threads,
            large_n: a.large_n,
            set: a.set,
            no_lammps: a.no_lammps,
            lammps_input: a.lammps_input,
            json: a.json,
        }
    }
}

/// `reproduce --preset` ([`Preset`]; clap's names for it stay in the binary).
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum PresetArg {
    Quick,
    Lowrate,
    Paper,
    /// Seconds: for tests of the whole chain.
    #[value(hide = true)]
    Tiny,
    /// The quick preset for disks (2D), about 15 minutes on 2 cores.
    Quick2d,
    /// The low-rate preset for disks (2D), rates down to 1e-6.
    Lowrate2d,
    /// Seconds, in 2D: for tests of the whole chain.
    #[value(hide = true)]
    Tiny2d,
}

impl From<PresetArg> for Preset {
    fn from(p: PresetArg) -> Self {
        match p {
            PresetArg::Quick => Preset::Quick,
            PresetArg::Lowrate => Preset::Lowrate,
            PresetArg::Paper => Preset::Paper,
            PresetArg::Tiny => Preset::Tiny,
            PresetArg::Quick2d => Preset::Quick2d,
            PresetArg::Lowrate2d => Preset::Lowrate2d,
            PresetArg::Tiny2d => Preset::Tiny2d,
        }
    }
}
