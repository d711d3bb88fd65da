//! Throughput benchmark of the shear loop: particle-steps per second, as the median of several
//! timed repeats, optionally beside LAMMPS running the same model (docs/model.md §14) in the same call.
//! Timings are measured here and reported by the binary; no test asserts on them.

use crate::config::Config;
use crate::error::Error;
use crate::minimize;
use crate::neighbor::NeighborList;
use crate::prepare::random_packing;
use crate::protocol::shear::{Discard, ShearRun, ShearSettings, StageTimers};
use crate::run::jamming;
use serde::Serialize;
use std::path::Path;
use std::process::Command;
use std::time::Instant;

/// One benchmark case.
#[derive(Clone, Debug, Serialize)]
pub struct Case {
    pub n: usize,
    pub phi: f64,
    pub rate: f64,
    pub dt: f64,
    pub steps: u64,
    pub repeats: usize,
    pub sample_every: u64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Timing {
    pub case: Case,
    /// Particle-steps per second of each repeat.
    pub rates: Vec<f64>,
    pub median: f64,
    pub mean_neighbors: f64,
}

pub fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    let n = s.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

/// Relax a random packing (to a loose tolerance: the benchmark times the shear loop) and time
/// `repeats` consecutive stretches of `steps` shear steps after a warm-up stretch.
pub fn shear_throughput(case: &Case, base: &Config) -> Result<Timing, Error> {
    let mut run = prepared(case, base)?;
    let rates = (0..case.repeats)
        .map(|_| time_steps(&mut run, case.steps))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Timing {
        case: case.clone(),
        median: median(&rates),
        rates,
        mean_neighbors: run.nl.mean_neighbors(),
    })
}

/// Run LAMMPS (`lmp` on PATH) once on the reference input with `-var` pairs and return its log.
fn run_lammps(input: &Path, workdir: &Path, vars: &[(&str, String)]) -> Result<String, Error> {
    let mut cmd = Command::new("lmp");
    cmd.current_dir(workdir).args(["-in", &input.display().to_string(), "-screen", "none"]);
    for (k, v) in vars {
        cmd.args(["-var", k, v]);
    }
    let o = cmd.args(["-log", "lammps.log"]).output().map_err(|e| Error::io("lmp", e))?;
    if !o.status.success() {
        return Err(Error::Format {
            path: "lmp".into(),
            what: format!("LAMMPS failed: {}", String::from_utf8_lossy(&o.stderr).trim()),
        });
    }
    std::fs::read_to_string(workdir.join("lammps.log")).map_err(|e| Error::io("lammps.log", e))
}

fn log_error(what: &str) -> Error {
    Error::Format { path: "lammps.log".into(), what: what.into() }
}

/// Seconds of the first ("Loop time of" the minimisation) or the last (the shear run) loop
/// of a LAMMPS log.
fn loop_time(log: &str, from_end: bool) -> Option<f64> {
    let mut lines = log.lines().filter(|l| l.starts_with("Loop time of"));
    let l = if from_end { lines.next_back() } else { lines.next() }?;
    l.split_whitespace().nth(3)?.parse().ok()
}

/// Particle-steps per second of LAMMPS's shear loop for the same case, one per repeat.
pub fn lammps_throughput(case: &Case, input: &Path, workdir: &Path) -> Result<Vec<f64>, Error> {
    let mut out = Vec::new();
    for r in 0..case.repeats {
        let log = run_lammps(
            input,
            workdir,
            &[
                ("N", case.n.to_string()),
                ("phi", case.phi.to_string()),
                ("rate", case.rate.to_string()),
                ("nsteps", case.steps.to_string()),
                ("dtfac", case.dt.to_string()),
                ("tag", format!("bench{r}")),
                ("ftol", "1e-6".into()),
            ],
        )?;
        let t = loop_time(&log, true).ok_or_else(|| log_error("no Loop time line"))?;
        out.push(case.n as f64 * case.steps as f64 / t);
    }
    Ok(out)
}

/// One relaxation of a random packing by FIRE.
#[derive(Clone, Debug, Serialize)]
pub struct Relaxation {
    pub force_evaluations: u64,
    pub wall_s: f64,
    /// Final max_i |F_i| (softshear) or max force component (LAMMPS `norm max`).
    pub fmax: f64,
}

/// FIRE from a random packing of `n` spheres at `phi` (seed `seed`) to `params.force_tol`.
pub fn fire_relaxation(
    n: usize,
    phi: f64,
    seed: u64,
    base: &Config,
    params: &minimize::FireParams,
) -> Result<Relaxation, Error> {
    let t = Instant::now();
    let mut state = random_packing(n, phi, seed);
    let mut nl = NeighborList::new(&mut state, base.neighbor.skin)?;
    let r = minimize::fire(&mut state, &mut nl, &base.contact, params)?;
    Ok(Relaxation {
        force_evaluations: r.force_evaluations,
        wall_s: t.elapsed().as_secs_f64(),
        fmax: r.fmax,
    })
}

/// The cost of the jamming-point protocol (docs/model.md §4.3) at `n`: the pressure-controlled FIRE
/// from a random start to `jamming.pressure`, then `steps` pressure-controlled AQS steps.
#[derive(Clone, Debug, Serialize)]
pub struct JammingCost {
    pub n: usize,
    pub start_iterations: u64,
    pub start_s: f64,
    /// FIRE iterations of each AQS step.
    pub step_iterations: Vec<u64>,
    pub steps_s: f64,
    /// Wall time per FIRE iteration over the AQS steps.
    pub us_per_iteration: f64,
}

pub fn jamming_cost(n: usize, steps: u64, base: &Config) -> Result<JammingCost, Error> {
    let mut cfg = base.clone();
    cfg.system.n = n;
    let t = Instant::now();
    let (mut run, start_iterations) = jamming::start_sample(&cfg, cfg.system.seed)?;
    let start_s = t.elapsed().as_secs_f64();
    let mut step_iterations = Vec::new();
    let t = Instant::now();
    run.advance(steps, &mut |r| {
        step_iterations.push(r.fire_iterations);
        Ok(())
    })?;
    let steps_s = t.elapsed().as_secs_f64();
    let total: u64 = step_iterations.iter().sum();
    Ok(JammingCost {
        n,
        start_iterations,
        start_s,
        us_per_iteration: steps_s / total.max(1) as f64 * 1e6,
        step_iterations,
        steps_s,
    })
}

/// LAMMPS `min_style fire` (its defaults, `norm max`, tmax as in the reference input) on a
/// random packing of the same size to the force tolerance `ftol`.
pub fn lammps_fire(
    n: usize,
    phi: f64,
    seed: u64,
    ftol: f64,
    input: &Path,
    workdir: &Path,
) -> Result<Relaxation, Error> {
    let log = run_lammps(
        input,
        workdir,
        &[
            ("N", n.to_string()),
            ("phi", phi.to_string()),
            ("nsteps", "1".into()),
            ("seed", (12345 + seed).to_string()),
            ("ftol", ftol.to_string()),
            ("miniter", "10000000".into()),
            ("tag", "fire".into()),
        ],
    )?;
    let evals = log
        .lines()
        .find_map(|l| l.trim().strip_prefix("Iterations, force evaluations = "))
        .and_then(|v| v.split_whitespace().nth(1)?.parse().ok())
        .ok_or_else(|| log_error("no force-evaluation count"))?;
    let fmax = log
        .lines()
        .find_map(|l| l.trim().strip_prefix("Force max component initial, final = "))
        .and_then(|v| v.split_whitespace().nth(1)?.parse().ok())
        .ok_or_else(|| log_error("no final force"))?;
    let wall_s = loop_time(&log, false).ok_or_else(|| log_error("no Loop time line"))?;
    Ok(Relaxation { force_evaluations: evals, wall_s, fmax })
}

/// Prepare a shear run of `case` and return it after one warm-up stretch.
fn prepared(case: &Case, base: &Config) -> Result<ShearRun, Error> {
    let mut cfg = base.clone();
    cfg.system.n = case.n;
    cfg.system.phi = case.phi;
    cfg.shear.rate = case.rate;
    cfg.shear.max_dt = case.dt;
    cfg.shear.max_strain_step = case.rate * case.dt;
    cfg.shear.strain = f64::MAX;
    cfg.shear.window = [0.0, f64::MAX];
    cfg.output.sample_every = case.sample_every;
    let mut state = random_packing(case.n, case.phi, cfg.system.seed);
    let mut nl = NeighborList::new(&mut state, cfg.neighbor.skin)?;
    let fire = minimize::FireParams { force_tol: 1e-6, ..cfg.fire };
    minimize::fire(&mut state, &mut nl, &cfg.contact, &fire)?;
    let settings = ShearSettings::from_config(&cfg, 0.0);
    let mut run = ShearRun::new(state, nl, settings, cfg.shear.window);
    run.advance(case.steps, &mut Discard)?;
    Ok(run)
}

/// Particle-steps per second of `steps` more steps of `run`.
fn time_steps(run: &mut ShearRun, steps: u64) -> Result<f64, Error> {
    let t = Instant::now();
    let target = run.state.step + steps;
    run.advance(target, &mut Discard)?;
    Ok(run.state.len() as f64 * steps as f64 / t.elapsed().as_secs_f64())
}

/// Throughput of several workers against one, measured alternately so that drifts in machine
/// speed hit both.
#[derive(Clone, Debug, Serialize)]
pub struct Scaling {
    pub case: Case,
    pub workers: usize,
    /// Particle-steps per second of one worker alone, per repeat.
    pub alone: Vec<f64>,
    /// Aggregate particle-steps per second of all workers, per repeat.
    pub together: Vec<f64>,
    /// median(together) / median(alone).
    pub speedup: f64,
    /// Whether the runs ended with the same bits (the same case run by each arrangement).
    pub identical: bool,
    /// Seconds per stage over the timed steps, alone and together (thread scaling only).
    pub stages: Option<[StageTimers; 2]>,
    /// Neighbour-list builds during the timed steps of one run.
    pub builds: u64,
}

/// Ensemble throughput: `copies` independent runs of `case` at once, one per thread, against
/// one run alone.
pub fn ensemble_scaling(case: &Case, base: &Config, copies: usize) -> Result<Scaling, Error> {
    let run = prepared(case, base)?;
    let mut runs: Vec<ShearRun> = (0..copies).map(|_| run.clone()).collect();
    let mut single = run;
    let builds0 = single.nl.builds;
    let (mut alone, mut together) = (Vec::new(), Vec::new());
    for _ in 0..case.repeats {
        alone.push(time_steps(&mut single, case.steps)?);
        let t = Instant::now();
        std::thread::scope(|s| {
            let hs: Vec<_> = runs
                .iter_mut()
                .map(|r| {
                    s.spawn(move || -> Result<(), Error> {
                        let pool = rayon::ThreadPoolBuilder::new()
                            .num_threads(1)
                            .build()
                            .expect("thread pool");
                        pool.install(|| time_steps(r, case.steps).map(|_| ()))
                    })
                })
                .collect();
            hs.into_iter().try_for_each(|h| h.join().expect("worker"))
        })?;
        let work = (copies * case.n) as f64 * case.steps as f64;
        together.push(work / t.elapsed().as_secs_f64());
    }
    let identical = runs.iter().all(|r| r.state.pos == single.state.pos);
    Ok(Scaling {
        case: case.clone(),
        workers: copies,
        speedup: median(&together) / median(&alone),
        alone,
        together,
        identical,
        stages: None,
        builds: single.nl.builds - builds0,
    })
}

/// Thread scaling of one large run: the same prepared run advanced on one thread and on
/// `threads` threads, alternating, then checked for identical bits.
pub fn thread_scaling(case: &Case, base: &Config, threads: usize) -> Result<Scaling, Error> {
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("thread pool");
    let many = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("thread pool");
    let run = one.install(|| prepared(case, base))?;
    let (mut a, mut b) = (run.clone(), run);
    let (builds0, t_a, t_b) = (a.nl.builds, a.timers, b.timers);
    let (mut alone, mut together) = (Vec::new(), Vec::new());
    for _ in 0..case.repeats {
        alone.push(one.install(|| time_steps(&mut a, case.steps))?);
        together.push(many.install(|| time_steps(&mut b, case.steps))?);
    }
    Ok(Scaling {
        case: case.clone(),
        workers: threads,
        speedup: median(&together) / median(&alone),
        identical: a.state.pos == b.state.pos && a.state.vel == b.state.vel,
        alone,
        together,
        stages: Some([a.timers.minus(&t_a), b.timers.minus(&t_b)]),
        builds: a.nl.builds - builds0,
    })
}
