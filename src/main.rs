//! The `softshear` command line: a thin layer over the library (parse, steer, report).

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use softshear::bench::{self, Case};
use softshear::config::Config;
use softshear::run::{self, Control, Outcome, Progress};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// Exit status of a run stopped by a signal after writing its checkpoint (EX_TEMPFAIL: rerun
/// the same command to resume).
const EXIT_INTERRUPTED: i32 = 75;
/// AQS steps timed by `bench --sections jamming` (about 9e4 FIRE iterations each at N = 1000).
const JAMMING_BENCH_STEPS: u64 = 10;

#[derive(Parser)]
#[command(name = "softshear", version, about = "Sheared dense soft athermal spheres near jamming")]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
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
        /// about 11 core-hours) or paper (the full grid; weeks of CPU).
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
    },
    /// Redraw every figure and the report of a reproduction from its collected data.
    Plot {
        /// The reproduction's output directory.
        dir: PathBuf,
    },
    /// Throughput of the shear loop in particle-steps per second (median of repeats), and
    /// beside it LAMMPS on the same model when `lmp` is on PATH.
    Bench(BenchArgs),
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum PresetArg {
    Quick,
    Lowrate,
    Paper,
    #[value(hide = true)]
    Tiny,
}

#[derive(Subcommand)]
enum SweepCmd {
    /// Expand SWEEP (a TOML sweep file) into DIR/tasks.json; re-planning an extended sweep
    /// keeps every finished task (directories are named by parameters).
    Plan {
        sweep: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
    /// Run every unfinished task of DIR locally, K at a time; rerun to resume after a kill.
    Run {
        dir: PathBuf,
        /// Concurrent tasks (0 = all cores).
        #[arg(long, default_value_t = 0)]
        jobs: usize,
    },
    /// Write sbatch --array scripts for DIR into DIR/slurm (submit with sbatch).
    Slurm {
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
        #[arg(long)]
        partition: Option<String>,
        #[arg(long, default_value = "1G")]
        mem: String,
        /// softshear executable on the nodes [default: this executable].
        #[arg(long)]
        exe: Option<String>,
    },
    /// Counts of done / partial / failed / pending tasks and the error line of each failure.
    Status { dir: PathBuf },
    /// Ensemble tables, stress PDFs and Widom lines from the finished tasks into DIR/collect.
    Collect { dir: PathBuf },
}

#[derive(Args)]
struct RunArgs {
    /// TOML config (see README, "Config reference"); unknown keys are errors.
    config: PathBuf,
    /// Override a config key, e.g. --set shear.rate=1e-3 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Output directory [default: out/<config file stem>].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads (overrides run.threads; 0 = all cores). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Testing hook: stop as if interrupted after this many shear steps.
    #[arg(long, hide = true)]
    halt_after_steps: Option<u64>,
}

#[derive(Args)]
struct JammingArgs {
    #[command(flatten)]
    run: RunArgs,
    /// Compute only these samples, `K` or `A-B` (inclusive, counted from 0), so that a run can
    /// be split over the elements of a Slurm job array sharing one --out; the process that
    /// completes the last sample writes summary.json.
    #[arg(long, value_parser = parse_samples)]
    samples: Option<std::ops::Range<usize>>,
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

#[derive(Args)]
struct BenchArgs {
    /// Sections to run: `single` (one-core table against LAMMPS), `ensemble` (independent runs
    /// on all cores), `threads` (one large run on all cores, bits checked), `fire` (FIRE
    /// relaxation against LAMMPS `min_style fire`); not by default: `jamming` (FIRE iterations
    /// and their cost in the jamming-point protocol, N = 1000, about a minute).
    #[arg(long, value_delimiter = ',', default_values_t = ["single".to_string(), "ensemble".into(), "threads".into(), "fire".into()])]
    sections: Vec<String>,
    /// Particle numbers of the single-core table (with --phi and --rate: their grid instead of
    /// the standard cases N = 1000 and 8000 at phi 0.64, phi 0.62 and 0.65, and rate 1e-6).
    #[arg(long, value_delimiter = ',')]
    n: Vec<usize>,
    /// Volume fractions of the single-core grid (default 0.64).
    #[arg(long, value_delimiter = ',')]
    phi: Vec<f64>,
    /// Shear rates of the single-core grid (1/t0; default 1e-4).
    #[arg(long, value_delimiter = ',')]
    rate: Vec<f64>,
    /// Time step (t0).
    #[arg(long, default_value_t = 0.1)]
    dt: f64,
    /// Timed steps per repeat (0: 2e7 / N, i.e. the same work at every N).
    #[arg(long, default_value_t = 0)]
    steps: u64,
    /// Timed repeats (the median is reported).
    #[arg(long, default_value_t = 5)]
    repeats: usize,
    /// Observe every this many steps, as in production.
    #[arg(long, default_value_t = 5)]
    sample_every: u64,
    /// Threads of the single-core table (0 = all cores).
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// N of the thread-scaling section.
    #[arg(long, default_value_t = 64000)]
    large_n: usize,
    /// Override a config key of the benchmarked model (contact, neighbour, FIRE settings),
    /// e.g. --set fire.dt_max=0.3 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Skip LAMMPS even if `lmp` is on PATH.
    #[arg(long)]
    no_lammps: bool,
    /// LAMMPS input for the comparison.
    #[arg(long, default_value = "bench/in.shear.lmp")]
    lammps_input: PathBuf,
    /// Write the results as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
}

fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let code = match cli.command {
        Cmd::Run(a) => cmd_run(a, Protocol::Shear),
        Cmd::Aqs(a) => cmd_run(a, Protocol::Aqs),
        Cmd::JammingPoint(a) => cmd_run(a.run, Protocol::Jamming(a.samples)),
        Cmd::FlowCurve(a) => cmd_run(a, Protocol::FlowCurve),
        Cmd::Bench(a) => cmd_bench(a).map(|_| 0),
        Cmd::Sweep(c) => cmd_sweep(c),
        Cmd::Reproduce { preset, out, jobs, slurm, collect } => {
            cmd_reproduce(preset, &out, jobs, slurm, collect)
        }
        Cmd::Plot { dir } => {
            softshear::reproduce::figures_and_report(&dir).map(|_| 0).map_err(Into::into)
        }
        Cmd::RunTask { dir, id, force } => cmd_run_task(&dir, id, force),
        Cmd::Ising { h, out } => cmd_ising(&h, &out).map(|_| 0),
    };
    match code {
        Ok(c) => std::process::exit(c),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::exit(1);
        }
    }
}

#[derive(Clone)]
enum Protocol {
    Shear,
    Aqs,
    /// With the samples to compute (all when None).
    Jamming(Option<std::ops::Range<usize>>),
    FlowCurve,
}

/// Report a finished run in one line and return the exit status.
fn finish<S>(out: &std::path::Path, outcome: Outcome<S>, line: impl Fn(&S) -> String) -> i32 {
    match outcome {
        Outcome::AlreadyDone => {
            println!("{}: already complete (summary.json present); nothing to do", out.display());
            0
        }
        Outcome::Interrupted { .. } => {
            eprintln!(
                "interrupted; checkpoint in {}; rerun the same command to resume",
                out.display()
            );
            EXIT_INTERRUPTED
        }
        Outcome::Completed(s) => {
            println!("{}; outputs in {}", line(&s), out.display());
            0
        }
        Outcome::Partial { done, total } => {
            println!(
                "{done} of {total} samples complete in {}; the process that completes the last \
                 writes summary.json",
                out.display()
            );
            0
        }
    }
}

fn cmd_run(a: RunArgs, protocol: Protocol) -> Result<i32> {
    let mut sets = a.set.clone();
    if let Some(t) = a.threads {
        sets.push(format!("run.threads={t}"));
    }
    let cfg = Config::load(&a.config, &sets)?;
    let out = a
        .out
        .unwrap_or_else(|| PathBuf::from("out").join(a.config.file_stem().unwrap_or_default()));
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&stop)).context("installing signal handler")?;
    }
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} {msg} [{bar:30}] {human_pos}/{human_len} steps  {per_sec}  ETA {eta}",
        )
        .expect("template")
        .progress_chars("=> "),
    );
    let mut progress = |p: Progress| {
        if p.phase == run::Phase::Relax {
            bar.set_message("relaxing (FIRE)");
            bar.tick();
        } else if p.phase == run::Phase::Samples {
            bar.set_length(p.total_steps);
            bar.set_position(p.step);
            bar.set_message("AQS steps over all samples");
        } else {
            bar.set_length(p.total_steps);
            bar.set_position(p.step);
            bar.set_message(format!("strain {:.4}", p.strain));
        }
    };
    let mut ctl =
        Control { stop: &stop, progress: &mut progress, halt_after_steps: a.halt_after_steps };
    let code = match protocol {
        Protocol::Shear => {
            let o = run::run_shear(&cfg, &out, &mut ctl);
            bar.finish_and_clear();
            finish(&out, o?, |s| {
                let ss = &s.steady_state;
                format!(
                    "done: N = {}, phi = {:.4}, rate = {:e}: <sigma_el> = {:.4e} ± {:.1e}, \
                     <z> = {:.4} ± {:.1e}, chi_sigma = {:.3} ± {:.2}, chi_z = {:.3} ± {:.2}; \
                     {:.3e} particle-steps/s",
                    s.preparation.n,
                    s.preparation.phi,
                    s.schedule.rate,
                    ss.sigma_el.mean,
                    ss.sigma_el.se,
                    ss.z.mean,
                    ss.z.se,
                    ss.chi_sigma.mean,
                    ss.chi_sigma.se,
                    ss.chi_z.mean,
                    ss.chi_z.se,
                    s.performance.particle_steps_per_s
                )
            })
        }
        Protocol::Aqs => {
            let o = run::aqs::run_aqs(&cfg, &out, &mut ctl);
            bar.finish_and_clear();
            finish(&out, o?, |s| {
                format!(
                    "done: AQS N = {}, phi = {:.4}: sigma_Y = {:.4e} ± {:.1e}, mu = {:.3}, \
                     <z> = {:.4}, {} stress drops, {} FIRE iterations",
                    s.preparation.n,
                    s.preparation.phi,
                    s.sigma_y.mean,
                    s.sigma_y.se,
                    s.friction,
                    s.steady_state.z.mean,
                    s.drops.count,
                    s.fire_iterations
                )
            })
        }
        Protocol::Jamming(samples) => {
            let which = samples.unwrap_or(0..cfg.jamming.samples);
            let o = run::jamming::run_jamming_samples(&cfg, &out, &mut ctl, which);
            bar.finish_and_clear();
            finish(&out, o?, |s| {
                format!(
                    "done: N = {}, {} samples: phi_J = {} (isotropic {}), \
                     z = {:.3}, z_nr = {:.3}, {:.0} s",
                    s.n,
                    s.samples.len(),
                    s.phi_j.show(5),
                    s.phi_isotropic.show(5),
                    s.z.mean,
                    s.z_nr_final.mean,
                    s.wall_s
                )
            })
        }
        Protocol::FlowCurve => {
            let o = run::flow_curve::run_flow_curve(&cfg, &out, &mut ctl);
            bar.finish_and_clear();
            finish(&out, o?, |s| s.headline())
        }
    };
    Ok(code)
}

fn cmd_bench(a: BenchArgs) -> Result<()> {
    const KNOWN: [&str; 5] = ["single", "ensemble", "threads", "fire", "jamming"];
    if let Some(bad) = a.sections.iter().find(|s| !KNOWN.contains(&s.as_str())) {
        bail!("--sections: unknown section `{bad}` (allowed: {})", KNOWN.join(", "));
    }
    let on = |s: &str| a.sections.iter().any(|x| x == s);
    let base = Config::from_toml("", &a.set)?;
    let lammps = !a.no_lammps && which("lmp") && a.lammps_input.exists();
    let input = if lammps { Some(std::fs::canonicalize(&a.lammps_input)?) } else { None };
    let work = std::env::temp_dir().join(format!("softshear-bench-{}", std::process::id()));
    std::fs::create_dir_all(&work)?;
    let case = |n: usize, phi: f64, rate: f64| Case {
        n,
        phi,
        rate,
        dt: a.dt,
        steps: if a.steps > 0 { a.steps } else { (2e7 / n as f64).ceil() as u64 },
        repeats: a.repeats,
        sample_every: a.sample_every,
    };
    let mut results = serde_json::Map::new();
    if on("single") {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(a.threads).build()?;
        let cases: Vec<Case> = if a.n.is_empty() && a.phi.is_empty() && a.rate.is_empty() {
            vec![
                case(1000, 0.64, 1e-4),
                case(8000, 0.64, 1e-4),
                case(1000, 0.62, 1e-4),
                case(1000, 0.65, 1e-4),
                case(1000, 0.64, 1e-6),
            ]
        } else {
            let or = |v: &[f64], d: f64| if v.is_empty() { vec![d] } else { v.to_vec() };
            let ns = if a.n.is_empty() { vec![1000] } else { a.n.clone() };
            let mut v = Vec::new();
            for &n in &ns {
                for &phi in &or(&a.phi, 0.64) {
                    for &rate in &or(&a.rate, 1e-4) {
                        v.push(case(n, phi, rate));
                    }
                }
            }
            v
        };
        println!(
            "{:>7} {:>6} {:>8} {:>5} {:>14} {:>14} {:>7} {:>6}",
            "N", "phi", "rate", "dt", "softshear", "LAMMPS", "ratio", "nbrs"
        );
        let mut rows = Vec::new();
        for c in &cases {
            let t = pool.install(|| bench::shear_throughput(c, &base))?;
            let lmp = match &input {
                Some(i) => Some(bench::lammps_throughput(c, i, &work)?),
                None => None,
            };
            let lmp_med = lmp.as_ref().map(|v| bench::median(v));
            println!(
                "{:>7} {:>6} {:>8.1e} {:>5} {:>14.4e} {:>14} {:>7} {:>6.2}",
                c.n,
                c.phi,
                c.rate,
                c.dt,
                t.median,
                lmp_med.map_or("-".into(), |v| format!("{v:.4e}")),
                lmp_med.map_or("-".into(), |v| format!("{:.2}x", t.median / v)),
                t.mean_neighbors
            );
            rows.push(serde_json::json!({
                "softshear": t,
                "lammps_particle_steps_per_s": lmp,
                "lammps_median": lmp_med,
            }));
        }
        println!(
            "particle-steps/s, median of {} repeats on {} thread(s); nbrs = half-list neighbours \
             per particle",
            a.repeats, a.threads
        );
        results.insert("single".into(), rows.into());
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let scaling =
        |what: &str, s: &bench::Scaling| {
            println!(
                "{what}: N = {}, {} workers: {:.4e} alone, {:.4e} together, speedup {:.2}x, \
             identical bits: {}",
                s.case.n,
                s.workers,
                bench::median(&s.alone),
                bench::median(&s.together),
                s.speedup,
                s.identical
            );
            if let Some([a, b]) = s.stages {
                println!(
                "  seconds alone / together: force {:.2} / {:.2}, neighbour list {:.2} / {:.2} \
                 ({} builds), integrate {:.2} / {:.2}, observe {:.2} / {:.2}",
                a.force, b.force, a.neighbor, b.neighbor, s.builds, a.integrate, b.integrate,
                a.observe, b.observe
            );
            }
        };
    if on("ensemble") {
        let s = bench::ensemble_scaling(&case(1000, 0.64, 1e-4), &base, cores)?;
        scaling("ensemble (independent runs, one thread each)", &s);
        results.insert("ensemble".into(), serde_json::to_value(&s)?);
    }
    if on("threads") {
        let s = bench::thread_scaling(&case(a.large_n, 0.64, 1e-4), &base, cores)?;
        scaling("threads (one run on all cores)", &s);
        results.insert("threads".into(), serde_json::to_value(&s)?);
    }
    if on("fire") {
        // Spec §4.1 / issue 4: a random phi = 0.65, N = 1000 packing to max|F| < 1e-9, against
        // LAMMPS min_style fire to 1e-8 (max component) on a packing of the same size.
        let (n, phi) = (1000, 0.65);
        let ours: Vec<bench::Relaxation> = (0..a.repeats as u64)
            .map(|k| {
                let p = softshear::minimize::FireParams { force_tol: 1e-9, ..base.fire };
                bench::fire_relaxation(n, phi, base.system.seed + k, &base, &p)
            })
            .collect::<Result<_, _>>()?;
        let theirs: Vec<bench::Relaxation> = match &input {
            Some(i) => (0..a.repeats as u64)
                .map(|k| bench::lammps_fire(n, phi, k, 1e-8, i, &work))
                .collect::<Result<_, _>>()?,
            None => Vec::new(),
        };
        let med = |v: &[bench::Relaxation], f: fn(&bench::Relaxation) -> f64| {
            bench::median(&v.iter().map(f).collect::<Vec<_>>())
        };
        println!(
            "fire: N = {n}, phi = {phi}, median of {} packings: softshear to max|F| < 1e-9: {:.0} \
             force evaluations, {:.3} s; LAMMPS min_style fire to 1e-8: {}",
            a.repeats,
            med(&ours, |r| r.force_evaluations as f64),
            med(&ours, |r| r.wall_s),
            if theirs.is_empty() {
                "-".to_string()
            } else {
                format!(
                    "{:.0} force evaluations, {:.3} s",
                    med(&theirs, |r| r.force_evaluations as f64),
                    med(&theirs, |r| r.wall_s)
                )
            }
        );
        results.insert("fire".into(), serde_json::json!({ "softshear": ours, "lammps": theirs }));
    }
    if on("jamming") {
        // Issue 3: what one sample of the jamming-point protocol costs (spec §4.3 defaults).
        let c = bench::jamming_cost(1000, JAMMING_BENCH_STEPS, &base)?;
        let per_step =
            bench::median(&c.step_iterations.iter().map(|&k| k as f64).collect::<Vec<_>>());
        let mean_step =
            c.step_iterations.iter().sum::<u64>() as f64 / c.step_iterations.len() as f64;
        println!(
            "jamming: N = {}, P_t = {:e}: start {} FIRE iterations in {:.1} s; {} AQS steps: \
             median {per_step:.0} iterations per step (mean {mean_step:.0}), {:.1} us per iteration",
            c.n, base.jamming.pressure, c.start_iterations, c.start_s, c.step_iterations.len(),
            c.us_per_iteration
        );
        results.insert("jamming".into(), serde_json::to_value(&c)?);
    }
    let _ = std::fs::remove_dir_all(&work);
    if let Some(p) = a.json {
        std::fs::write(&p, serde_json::to_string_pretty(&results)?)?;
    }
    Ok(())
}

fn stop_flag() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&stop)).context("installing signal handler")?;
    }
    Ok(stop)
}

fn cmd_sweep(c: SweepCmd) -> Result<i32> {
    use softshear::sweep;
    match c {
        SweepCmd::Plan { sweep: file, out } => {
            let t = sweep::create(&file, &out)?;
            let done = t
                .tasks
                .iter()
                .filter(|x| sweep::state_of(&out, x) == sweep::TaskState::Done)
                .count();
            println!(
                "{} tasks planned in {} ({} already done)",
                t.tasks.len(),
                out.display(),
                done
            );
        }
        SweepCmd::Run { dir, jobs } => {
            let stop = stop_flag()?;
            let bar = ProgressBar::new(0);
            bar.set_style(
                ProgressStyle::with_template("[{bar:30}] {pos}/{len} tasks {msg}  ETA {eta}")
                    .expect("template")
                    .progress_chars("=> "),
            );
            let report = |p: sweep::SweepProgress| {
                bar.set_length(p.total as u64);
                bar.set_position(p.done as u64);
                bar.set_message(format!("running {} failed {}", p.running, p.failed));
            };
            let p = sweep::run_local(&dir, jobs, &stop, &report)?;
            bar.finish_and_clear();
            println!("{}/{} tasks done, {} failed", p.done, p.total, p.failed);
            if p.done < p.total && p.failed == 0 {
                eprintln!("interrupted; rerun the same command to resume");
                return Ok(EXIT_INTERRUPTED);
            }
            return Ok(if p.failed > 0 { 1 } else { 0 });
        }
        SweepCmd::Slurm { dir, max_array, throttle, time, partition, mem, exe } => {
            let table = sweep::load(&dir)?;
            let exe = match exe {
                Some(e) => e,
                None => std::env::current_exe()?.display().to_string(),
            };
            let dir = std::fs::canonicalize(&dir)?;
            let o = sweep::slurm::SlurmOptions { max_array, throttle, time, partition, mem, exe };
            let sd = dir.join("slurm");
            std::fs::create_dir_all(sd.join("logs"))?;
            for (name, text) in sweep::slurm::scripts(&dir, &table, &o) {
                std::fs::write(sd.join(&name), text)?;
                println!("sbatch {}", sd.join(name).display());
            }
        }
        SweepCmd::Status { dir } => {
            let (p, failures) = sweep::status(&dir)?;
            println!(
                "{} tasks: {} done, {} partial (checkpointed), {} failed, {} pending",
                p.total,
                p.done,
                p.running,
                p.failed,
                p.total - p.done - p.running - p.failed
            );
            for (name, err) in failures {
                println!("failed {name}: {err}");
            }
        }
        SweepCmd::Collect { dir } => {
            let c = sweep::collect::collect(&dir)?;
            println!(
                "collected {}/{} tasks into {} points; tables in {}",
                c.tasks_done,
                c.tasks_total,
                c.ensemble.len(),
                dir.join(sweep::collect::OUT).display()
            );
            for w in &c.widom {
                println!(
                    "rate {:e} {}: peak at phi = {} (90 % range {}..{}), chi = {:.3}{}",
                    w.rate,
                    w.observable,
                    w.point.phi_max,
                    w.point.phi_lo,
                    w.point.phi_hi,
                    w.point.chi_max,
                    if w.point.at_edge { " [on the grid edge: no interior peak]" } else { "" }
                );
            }
        }
    }
    Ok(0)
}

fn cmd_reproduce(
    preset: PresetArg,
    out: &std::path::Path,
    jobs: usize,
    slurm: bool,
    collect: bool,
) -> Result<i32> {
    use softshear::reproduce::{self, Preset};
    let t0 = std::time::Instant::now();
    if collect {
        let h = reproduce::figures_and_report(out)?;
        print_headline(out, &h);
        return Ok(0);
    }
    let preset = match preset {
        PresetArg::Quick => Preset::Quick,
        PresetArg::Lowrate => Preset::Lowrate,
        PresetArg::Paper => Preset::Paper,
        PresetArg::Tiny => Preset::Tiny,
    };
    let plan = reproduce::plan(preset);
    let sweep_file = out.join("sweep_input.toml");
    if preset != Preset::Quick && preset != Preset::Tiny || slurm {
        // Cost estimate from a short measured benchmark.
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
        std::fs::create_dir_all(out)?;
        softshear::io::write_atomic(&sweep_file, plan.sweep_toml.as_bytes())?;
        let table = softshear::sweep::plan(&sweep_file)?;
        let steps: f64 = table
            .tasks
            .iter()
            .map(|x| {
                let s = softshear::protocol::shear::ShearSettings::from_config(&x.config, 0.0);
                s.total_steps as f64 * x.config.system.n as f64
            })
            .sum();
        println!(
            "estimated cost of the sweep: {} tasks, {:.3e} particle-steps at {:.3e} particle-steps/s per core = {:.0} core-hours (plus AQS and the jamming protocol)",
            table.tasks.len(),
            steps,
            t.median,
            steps / t.median / 3600.0
        );
    }
    if slurm {
        // (sweep_input.toml was written for the estimate above.)
        softshear::io::write_json(&out.join("plan.json"), &plan)?;
        let sdir = out.join("sweep");
        let table = softshear::sweep::create(&sweep_file, &sdir)?;
        // The AQS and jamming stages as config files, so that each is one command (the
        // jamming point one Slurm array element per sample).
        let (aqs_toml, jam_toml) = (out.join("aqs.toml"), out.join("jamming.toml"));
        softshear::io::write_atomic(&aqs_toml, plan.aqs.to_toml().as_bytes())?;
        softshear::io::write_atomic(&jam_toml, plan.jamming.to_toml().as_bytes())?;
        let o = out.display();
        println!("planned {} tasks in {}; next:", table.tasks.len(), sdir.display());
        println!("  softshear sweep slurm {}   # then sbatch each script", sdir.display());
        println!("  softshear aqs {} --out {o}/aqs   # one core", aqs_toml.display());
        println!(
            "  CONFIG={} OUT={o}/jamming sbatch --array=0-{} examples/slurm/jamming.sbatch",
            jam_toml.display(),
            plan.jamming.jamming.samples.saturating_sub(1)
        );
        println!("  softshear reproduce --collect --out {o}");
        return Ok(0);
    }
    let stop = stop_flag()?;
    let bar = ProgressBar::new_spinner();
    let progress = |m: &str| {
        bar.set_message(m.to_string());
        bar.tick();
    };
    let st = reproduce::Stages { jobs, stop: &stop, progress: &progress };
    let r = reproduce::reproduce(&plan, out, &st)?;
    bar.finish_and_clear();
    match r {
        reproduce::Done::Interrupted => {
            eprintln!("interrupted; rerun the same command to resume");
            Ok(EXIT_INTERRUPTED)
        }
        reproduce::Done::Finished(h) => {
            print_headline(out, &h);
            println!("wall time {:.0} s", t0.elapsed().as_secs_f64());
            Ok(0)
        }
    }
}

fn print_headline(out: &std::path::Path, h: &softshear::reproduce::Headline) {
    let e = |x: &Option<softshear::stats::Estimate>| x.map_or("n/a".into(), |e| e.show(4));
    println!("phi_J = {} (paper 0.6461; isotropic {})", e(&h.phi_j), e(&h.phi_j_isotropic));
    if let Some(f) = &h.hb_fixed {
        println!(
            "Herschel-Bulkley n = {:.3} ± {:.3} with sigma_Y = {:.3e} from AQS (paper 0.62)",
            f.n, f.n_err, f.sigma_y
        );
    }
    for w in &h.peaks {
        println!(
            "rate {:e} {}: peak at phi = {}{}",
            w.rate,
            w.observable,
            w.point.phi_max,
            if w.point.at_edge { " (grid edge: no interior peak)" } else { "" }
        );
    }
    println!("report: {}", out.join("report.html").display());
}

fn cmd_run_task(dir: &std::path::Path, id: usize, force: bool) -> Result<i32> {
    let table = softshear::sweep::load(dir)?;
    let t = table.tasks.get(id).with_context(|| {
        format!("--id {id}: the sweep has tasks 0..{}", table.tasks.len().saturating_sub(1))
    })?;
    let stop = stop_flag()?;
    Ok(finish(
        &softshear::sweep::task_dir(dir, t),
        softshear::sweep::run_task(dir, t, &stop, force)?,
        |s| {
            format!(
                "done: task {id} ({}), <sigma_el> = {:.4e}",
                t.name, s.steady_state.sigma_el.mean
            )
        },
    ))
}

fn cmd_ising(h: &[f64], out: &std::path::Path) -> Result<()> {
    use softshear::ising;
    std::fs::create_dir_all(out)?;
    let mut w = csv::Writer::from_path(out.join("ising.csv"))?;
    w.write_record(["h", "beta", "m", "chi"])?;
    for &hh in h {
        for k in 0..=3500 {
            let b = 0.05 + 1e-4 * k as f64;
            w.write_record(
                [hh, b, ising::magnetization(b, hh), ising::susceptibility(b, hh)]
                    .map(|v| format!("{v:e}")),
            )?;
        }
    }
    w.flush()?;
    let mut w = csv::Writer::from_path(out.join("ising_peaks.csv"))?;
    w.write_record(["h", "beta_max", "chi_max", "m_at_max", "m_at_beta_c"])?;
    for &hh in h {
        let p = ising::peak(hh, 0.05, 0.4, 1e-5);
        println!(
            "h = {hh:e}: chi max {:.4} at beta = {:.5} (m = {:.4}); m(beta_c) = {:.4}",
            p.chi_max, p.beta_max, p.m_at_max, p.m_at_beta_c
        );
        w.write_record(
            [p.h, p.beta_max, p.chi_max, p.m_at_max, p.m_at_beta_c].map(|v| format!("{v:e}")),
        )?;
    }
    w.flush()?;
    println!("tables in {}", out.display());
    Ok(())
}

fn which(cmd: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(cmd).is_file()))
}
