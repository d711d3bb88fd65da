//! The `softshear` command line: a thin layer over the library (parse, steer, report).

use anyhow::{Context, Result};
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
    JammingPoint(RunArgs),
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
        /// quick (about 15 minutes on 2 cores) or paper (the full grid; days of CPU).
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
struct BenchArgs {
    /// Particle numbers to time.
    #[arg(long, value_delimiter = ',', default_values_t = [1000usize, 8000])]
    n: Vec<usize>,
    /// Volume fractions to time.
    #[arg(long, value_delimiter = ',', default_values_t = [0.64])]
    phi: Vec<f64>,
    /// Shear rates (1/t0).
    #[arg(long, value_delimiter = ',', default_values_t = [1e-4])]
    rate: Vec<f64>,
    /// Time step (t0).
    #[arg(long, default_value_t = 0.1)]
    dt: f64,
    /// Timed steps per repeat.
    #[arg(long, default_value_t = 5000)]
    steps: u64,
    /// Timed repeats (the median is reported).
    #[arg(long, default_value_t = 5)]
    repeats: usize,
    /// Observe every this many steps, as in production.
    #[arg(long, default_value_t = 5)]
    sample_every: u64,
    /// Threads (0 = all cores).
    #[arg(long, default_value_t = 1)]
    threads: usize,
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
        Cmd::JammingPoint(a) => cmd_run(a, Protocol::Jamming),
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

#[derive(Clone, Copy)]
enum Protocol {
    Shear,
    Aqs,
    Jamming,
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
        if p.phase == "relax" {
            bar.set_message("relaxing (FIRE)");
            bar.tick();
        } else if p.phase == "samples" {
            bar.set_length(p.total_steps);
            bar.set_position(p.step);
            bar.set_message("samples done");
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
        Protocol::Jamming => {
            let o = run::jamming::run_jamming_point(&cfg, &out, &mut ctl);
            bar.finish_and_clear();
            finish(&out, o?, |s| {
                format!(
                    "done: N = {}, {} samples: phi_J = {:.5} ± {:.5} (isotropic {:.5} ± {:.5}), \
                     z = {:.3}, z_nr = {:.3}, {:.0} s",
                    s.n,
                    s.samples.len(),
                    s.phi_j.mean,
                    s.phi_j.se,
                    s.phi_isotropic.mean,
                    s.phi_isotropic.se,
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
    let pool = rayon::ThreadPoolBuilder::new().num_threads(a.threads).build()?;
    let base = Config::default();
    let lammps = !a.no_lammps && which("lmp") && a.lammps_input.exists();
    let work = std::env::temp_dir().join(format!("softshear-bench-{}", std::process::id()));
    std::fs::create_dir_all(&work)?;
    let mut results = Vec::new();
    println!(
        "{:>7} {:>6} {:>8} {:>5} {:>14} {:>14} {:>7} {:>6}",
        "N", "phi", "rate", "dt", "softshear", "LAMMPS", "ratio", "nbrs"
    );
    for &n in &a.n {
        for &phi in &a.phi {
            for &rate in &a.rate {
                let case = Case {
                    n,
                    phi,
                    rate,
                    dt: a.dt,
                    steps: a.steps,
                    repeats: a.repeats,
                    sample_every: a.sample_every,
                };
                let t = pool.install(|| bench::shear_throughput(&case, &base))?;
                let lmp = if lammps {
                    let input = std::fs::canonicalize(&a.lammps_input)?;
                    Some(bench::lammps_throughput(&case, &input, &work)?)
                } else {
                    None
                };
                let lmp_med = lmp.as_ref().map(|v| bench::median(v));
                println!(
                    "{:>7} {:>6} {:>8.1e} {:>5} {:>14.4e} {:>14} {:>7} {:>6.2}",
                    n,
                    phi,
                    rate,
                    a.dt,
                    t.median,
                    lmp_med.map_or("-".into(), |v| format!("{v:.4e}")),
                    lmp_med.map_or("-".into(), |v| format!("{:.2}x", t.median / v)),
                    t.mean_neighbors
                );
                results.push(serde_json::json!({
                    "softshear": t,
                    "lammps_particle_steps_per_s": lmp,
                    "lammps_median": lmp_med,
                }));
            }
        }
    }
    println!("particle-steps/s, median of {} repeats of {} steps on {} thread(s); nbrs = half-list neighbours per particle", a.repeats, a.steps, a.threads);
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
        PresetArg::Paper => Preset::Paper,
        PresetArg::Tiny => Preset::Tiny,
    };
    let plan = reproduce::plan(preset);
    if preset == Preset::Paper || slurm {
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
        let f = out.join("sweep_input.toml");
        std::fs::write(&f, &plan.sweep_toml)?;
        let table = softshear::sweep::plan(&f)?;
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
        std::fs::create_dir_all(out)?;
        let f = out.join("sweep_input.toml");
        std::fs::write(&f, &plan.sweep_toml)?;
        softshear::io::write_json(&out.join("plan.json"), &plan)?;
        let sdir = out.join("sweep");
        let table = softshear::sweep::create(&f, &sdir)?;
        println!("planned {} tasks in {}; next:", table.tasks.len(), sdir.display());
        println!("  softshear sweep slurm {}   # then sbatch each script", sdir.display());
        println!("  softshear aqs / jamming-point with the configs in {}/plan.json, into {0}/aqs and {0}/jamming", out.display());
        println!("  softshear reproduce --collect --out {}", out.display());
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
    let e = |x: &Option<softshear::stats::Estimate>| {
        x.map_or("n/a".into(), |e| format!("{:.4} ± {:.4}", e.mean, e.se))
    };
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
