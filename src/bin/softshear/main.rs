//! The `softshear` command line: parse (`args.rs`), dispatch to the library, print one-line
//! results, and map outcomes to exit codes. Nothing here computes.

mod args;

use anyhow::{Context, Result};
use args::{Cli, Cmd, RunArgs, SweepCmd};
use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use softshear::config::Config;
use softshear::reproduce::{self, Headline};
use softshear::run::{self, Control, OneLine, Outcome, Phase, Progress};
use softshear::{bench, sweep};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Exit status of a run stopped by a signal after writing its checkpoint (EX_TEMPFAIL: rerun
/// the same command to resume).
const EXIT_INTERRUPTED: i32 = 75;

fn main() {
    // Rust ignores SIGPIPE, so printing into a closed pipe (`softshear sweep collect D | head`)
    // would panic; the default action ends the process quietly, as for any Unix filter.
    #[cfg(unix)]
    // SAFETY: at the start of main, before any thread exists; SIG_DFL is a valid handler.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    // The path is chosen once, here, so that a bad SOFTSHEAR_ISA stops the run up front.
    match softshear::isa::requested() {
        Ok(isa) => {
            softshear::isa::select(isa);
        }
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
    let code = match cli.command {
        Cmd::Run(a) => with_run(a, |c, o, ctl| Ok(finish(o, run::run_shear(c, o, ctl)?))),
        Cmd::Aqs(a) => with_run(a, |c, o, ctl| Ok(finish(o, run::aqs::run_aqs(c, o, ctl)?))),
        Cmd::JammingPoint(j) => with_run(j.run, |c, o, ctl| {
            let which = j.samples.clone().unwrap_or(0..c.jamming.samples);
            Ok(finish(o, run::jamming::run_jamming_samples(c, o, ctl, which)?))
        }),
        Cmd::FlowCurve(a) => {
            with_run(a, |c, o, ctl| Ok(finish(o, run::flow_curve::run_flow_curve(c, o, ctl)?)))
        }
        Cmd::Bench(a) => {
            bench::run(&a.into(), &mut |l| println!("{l}")).map(|_| 0).map_err(Into::into)
        }
        Cmd::Sweep(c) => cmd_sweep(c),
        Cmd::Reproduce { preset, out, jobs, slurm, collect, beside } => {
            cmd_reproduce(preset.into(), &out, jobs, slurm, collect, beside.as_deref())
        }
        Cmd::Plot { dir, beside } => reproduce::figures_and_report(&dir, beside.as_deref())
            .map(|h| print_headline(&dir, &h))
            .map(|_| 0)
            .map_err(Into::into),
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

/// Report an outcome in one line and return the exit status.
fn finish<S: OneLine>(out: &Path, outcome: Outcome<S>) -> i32 {
    match outcome {
        Outcome::AlreadyDone => {
            println!("{}: already complete (summary.json present); nothing to do", out.display());
            0
        }
        Outcome::Interrupted { .. } if !run::holds_checkpoint(out) => {
            eprintln!(
                "interrupted before the first checkpoint; nothing to resume in {}; rerun the \
                 same command to start",
                out.display()
            );
            EXIT_INTERRUPTED
        }
        Outcome::Interrupted { .. } => {
            eprintln!(
                "interrupted; checkpoint in {}; rerun the same command to resume",
                out.display()
            );
            EXIT_INTERRUPTED
        }
        Outcome::Completed(s) => {
            println!("{}; outputs in {}", s.headline(), out.display());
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

/// Install the signal handlers, load the config of `a`, show the progress bar, and run `f`.
/// The handlers come first, so that a signal in the first milliseconds is an interrupt (75)
/// like any other, not a kill (143).
fn with_run(
    a: RunArgs,
    f: impl FnOnce(&Config, &Path, &mut Control) -> Result<i32>,
) -> Result<i32> {
    let mut sets = a.set.clone();
    if let Some(t) = a.threads {
        sets.push(format!("run.threads={t}"));
    }
    let stop = stop_flag()?;
    let cfg = Config::load(&a.config, &sets)?;
    let out = a
        .out
        .unwrap_or_else(|| PathBuf::from("out").join(a.config.file_stem().unwrap_or_default()));
    let bar = ProgressBar::new(0);
    let steps = ProgressStyle::with_template(
        "{spinner} {msg} [{bar:30}] {human_pos}/{human_len} steps  {per_sec}  ETA {eta}",
    )
    .expect("template")
    .progress_chars("=> ");
    // FIRE stops at its tolerance, long before its cap: a bar and an ETA against the cap
    // ("0/10,000,000 steps, ETA 3m") would say nothing true.
    let relaxing = ProgressStyle::with_template("{spinner} {msg}  {per_sec}").expect("template");
    bar.set_style(steps.clone());
    let relax_shown = AtomicBool::new(false);
    let mut progress = |p: Progress| {
        if p.phase == Phase::Relax {
            if !relax_shown.swap(true, Ordering::Relaxed) {
                bar.set_style(relaxing.clone());
            }
            bar.set_position(p.step);
            let f =
                if p.fmax.is_nan() { String::new() } else { format!(", max|F| {:.1e}", p.fmax) };
            bar.set_message(format!("relaxing (FIRE, {} iterations{f})", p.step));
            return;
        }
        if relax_shown.swap(false, Ordering::Relaxed) {
            bar.set_style(steps.clone());
        }
        bar.set_length(p.total_steps);
        bar.set_position(p.step);
        if p.phase == Phase::Samples {
            bar.set_message("AQS steps over all samples");
        } else {
            bar.set_message(format!("strain {:.4}", p.strain));
        }
    };
    let mut ctl =
        Control { stop: &stop, progress: &mut progress, halt_after_steps: a.halt_after_steps };
    let r = f(&cfg, &out, &mut ctl);
    bar.finish_and_clear();
    r
}

fn stop_flag() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&stop)).context("installing signal handler")?;
    }
    Ok(stop)
}

fn cmd_sweep(c: SweepCmd) -> Result<i32> {
    match c {
        SweepCmd::Plan { sweep: file, out } => {
            let t = sweep::create(&file, &out)?;
            let done =
                t.tasks.iter().filter(|x| sweep::state_of(&out, x) == sweep::TaskState::Done);
            println!(
                "{} tasks planned in {} ({} already done)",
                t.tasks.len(),
                out.display(),
                done.count()
            );
            for s in &t.stale {
                println!("config changed: the old results moved to {s}; the task runs again");
            }
        }
        SweepCmd::Run { dir, jobs, restart_failed } => {
            if restart_failed {
                for p in sweep::restart_failed(&dir)? {
                    println!("restarting a failed task; its old directory is {p}");
                }
            }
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
            let exe = match exe {
                Some(e) => e,
                None => std::env::current_exe()?.display().to_string(),
            };
            let o = sweep::slurm::SlurmOptions { max_array, throttle, time, partition, mem, exe };
            for script in sweep::slurm::write_scripts(&dir, &o)? {
                println!("sbatch {}", script.display());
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
            let out = dir.join(sweep::collect::OUT);
            let drawn = sweep::figures::draw(&c, &out.join(sweep::figures::DIR))?;
            println!(
                "collected {}/{} tasks into {} points; tables in {}, {} figures in {}",
                c.tasks_done,
                c.tasks_total,
                c.ensemble.len(),
                out.display(),
                drawn.len(),
                out.join(sweep::figures::DIR).display()
            );
            for w in &c.widom {
                println!("{w}");
            }
            for (task, why) in &c.skipped {
                println!("skipped {task}: {why}");
            }
            if !c.without_series.is_empty() {
                println!(
                    "{} tasks without their time series: in the ensemble, not in P(sigma)",
                    c.without_series.len()
                );
            }
        }
    }
    Ok(0)
}

fn cmd_reproduce(
    preset: reproduce::Preset,
    out: &Path,
    jobs: usize,
    slurm: bool,
    collect: bool,
    beside: Option<&Path>,
) -> Result<i32> {
    let t0 = std::time::Instant::now();
    if collect {
        print_headline(out, &reproduce::figures_and_report(out, beside)?);
        return Ok(0);
    }
    let plan = reproduce::plan(preset);
    if preset.is_long() || slurm {
        println!("{}", reproduce::estimate_cost(&plan, out)?);
    }
    if slurm {
        for line in reproduce::stage_slurm(&plan, out)? {
            println!("{line}");
        }
        return Ok(0);
    }
    let stop = stop_flag()?;
    let bar = ProgressBar::new_spinner();
    let progress = |m: &str| {
        bar.set_message(m.to_string());
        bar.tick();
    };
    let st = reproduce::Stages { jobs, stop: &stop, progress: &progress, beside };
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

fn print_headline(out: &Path, h: &Headline) {
    for line in h.lines() {
        println!("{line}");
    }
    println!("report: {}", out.join("report.html").display());
}

fn cmd_run_task(dir: &Path, id: usize, force: bool) -> Result<i32> {
    let table = sweep::load(dir)?;
    let t = table.tasks.get(id).with_context(|| {
        format!("--id {id}: the sweep has tasks 0..{}", table.tasks.len().saturating_sub(1))
    })?;
    let stop = stop_flag()?;
    Ok(finish(&sweep::task_dir(dir, t), sweep::run_task(dir, t, &stop, force)?))
}

fn cmd_ising(h: &[f64], out: &Path) -> Result<()> {
    for p in softshear::ising::write_tables(h, out)? {
        println!("{p}");
    }
    println!("tables in {}", out.display());
    Ok(())
}
