//! Throughput benchmark of the shear loop: particle-steps per second, as the median of several
//! timed repeats, optionally beside LAMMPS running the same model (docs/model.md §14) in the same call.
//! Timings are measured here and reported by the binary; no test asserts on them.

use crate::config::Config;
use crate::error::Error;
use crate::minimize;
use crate::neighbor::NeighborList;
use crate::prepare::{random_packing, random_packing_of};
use crate::protocol::shear::{Discard, ShearRun, ShearSettings, StageTimers};
use crate::run::jamming;
use crate::sizes::Sizes;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::AtomicBool;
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
    /// Coulomb friction of the contacts (`--set contact.friction=MU`; LAMMPS's
    /// `tangential linear_history` with the same k_t and eta_t, bench/in.shear.lmp).
    pub mu: f64,
    /// 3, or 2 for disks (`--set system.dimension=2`; LAMMPS's `dimension 2` beside them).
    pub dimension: u8,
}

#[derive(Clone, Debug, Serialize)]
pub struct Timing {
    pub case: Case,
    /// Particle-steps per second of each repeat.
    pub rates: Vec<f64>,
    pub median: f64,
    pub mean_neighbors: f64,
    /// Pairs per particle of the inner list at the end (what the force loop visits).
    pub mean_near: f64,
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

/// Particle-steps of one timed repeat by default, the same work at every N. At N = 1000 that is
/// 2e4 steps, long enough to amortise the first list build: repeats of 2000 steps measured
/// 2.8e7 particle-steps/s at rate 1e-6, where 2e4 steps measure 3.2e7.
pub const TIMED_PARTICLE_STEPS: f64 = 2e7;

/// The Coulomb coefficient of the standard frictional rows (the one-pair-loop goals are set at
/// it; docs/model.md §2.2 for the law). With `--set contact.friction` every row is frictional
/// already, and the extra frictional rows are left out.
pub const FRICTIONAL_MU: f64 = 0.5;
/// The area fraction of the 2D rows: 0.86, a dense state 0.017 above the disks' phi_J ≈ 0.843
/// (docs/model.md §16), z ≈ 4.2 (examples/quick2d.toml).
pub const PLANAR_PHI: f64 = 0.86;

/// Timed steps per repeat at `n` particles ([`TIMED_PARTICLE_STEPS`]).
pub fn timed_steps(n: usize) -> u64 {
    (TIMED_PARTICLE_STEPS / n as f64).ceil() as u64
}

/// Relax a random packing (to a loose tolerance: the benchmark times the shear loop) and time
/// `repeats` consecutive stretches of `steps` shear steps after a warm-up stretch.
pub fn shear_throughput(case: &Case, base: &Config) -> Result<Timing, Error> {
    Ok(shear_throughput_beside(case, base, None)?.0)
}

/// [`shear_throughput`] with `other(r)` (the baseline's repeat r of the same case) run after
/// each timed stretch r, so that the two alternate and a drift in the machine's speed (these
/// hosts vary by 15-40 % from one minute to the next) falls on both; returns the baseline's
/// rates beside ours.
pub fn shear_throughput_beside(
    case: &Case,
    base: &Config,
    mut other: Option<&mut (dyn FnMut(usize) -> Result<f64, Error> + Send)>,
) -> Result<(Timing, Vec<f64>), Error> {
    let mut run = prepared(case, base)?;
    let (mut rates, mut theirs) = (Vec::new(), Vec::new());
    for r in 0..case.repeats {
        rates.push(time_steps(&mut run, case.steps)?);
        if let Some(f) = other.as_mut() {
            theirs.push(f(r)?);
        }
    }
    let timing = Timing {
        case: case.clone(),
        median: median(&rates),
        rates,
        mean_neighbors: run.nl.mean_neighbors(),
        mean_near: run.nl.mean_near(),
    };
    Ok((timing, theirs))
}

/// The median over repeats of a[r] / b[r]: the ratio of two rates measured back to back,
/// which a drift of the machine between repeats does not move as it moves the ratio of the
/// two medians.
pub fn paired_ratio(a: &[f64], b: &[f64]) -> f64 {
    median(&a.iter().zip(b).map(|(x, y)| x / y).collect::<Vec<_>>())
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

/// Particle-steps per second of LAMMPS's shear loop for the same case, its repeat `r` (run
/// between ours, [`shear_throughput_beside`]).
fn lammps_once(case: &Case, input: &Path, workdir: &Path, r: usize) -> Result<f64, Error> {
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
            ("mu", case.mu.to_string()),
            ("dim", case.dimension.to_string()),
        ],
    )?;
    let t = loop_time(&log, true).ok_or_else(|| log_error("no Loop time line"))?;
    Ok(case.n as f64 * case.steps as f64 / t)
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
    let mut nl = NeighborList::with(&mut state, &base.neighbor)?;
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
    let (mut run, start_iterations) =
        jamming::start_sample(&cfg, cfg.system.seed, &AtomicBool::new(false))?;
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
    cfg.system.dimension = case.dimension;
    // The tangential law follows from it (k_t and eta_t resolve from k and eta when unset).
    cfg.contact.friction = case.mu;
    cfg.shear.rate = case.rate;
    cfg.shear.max_dt = case.dt;
    cfg.shear.max_strain_step = case.rate * case.dt;
    cfg.shear.strain = f64::MAX;
    cfg.shear.window = [0.0, f64::MAX];
    cfg.output.sample_every = case.sample_every;
    let sizes = Sizes { dimension: case.dimension, ..Sizes::paper() };
    let mut state = random_packing_of(&sizes, case.n, case.phi, cfg.system.seed);
    let mut nl = NeighborList::with(&mut state, &cfg.neighbor)?;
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
    /// The median over repeats of together / alone, each pair measured back to back
    /// ([`paired_ratio`]).
    pub speedup: f64,
    /// Whether the runs ended with the same bits (the same case run by each arrangement).
    pub identical: bool,
    /// Seconds per stage over the timed steps, alone and together (thread scaling only).
    pub stages: Option<[StageTimers; 2]>,
    /// Neighbour-list builds during the timed steps of one run.
    pub builds: u64,
    /// Thread scaling only: independent copies of the run, one per thread, timed between
    /// the two arrangements: what the machine's cores give this run with nothing shared.
    pub copies: Option<Copies>,
}

/// Independent copies of a run on the threads of a [`Scaling`], one each.
#[derive(Clone, Debug, Serialize)]
pub struct Copies {
    /// Aggregate particle-steps per second of the copies, per repeat.
    pub together: Vec<f64>,
    /// The median over repeats of together / alone ([`paired_ratio`]).
    pub speedup: f64,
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
        together.push(time_copies(&mut runs, case.steps)?);
    }
    let identical = runs.iter().all(|r| r.state.pos == single.state.pos);
    Ok(Scaling {
        case: case.clone(),
        workers: copies,
        speedup: paired_ratio(&together, &alone),
        alone,
        together,
        identical,
        stages: None,
        builds: single.nl.builds - builds0,
        copies: None,
    })
}

/// Aggregate particle-steps per second of `steps` more steps of every run of `runs` at once,
/// each on a thread of its own.
fn time_copies(runs: &mut [ShearRun], steps: u64) -> Result<f64, Error> {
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
                    pool.install(|| time_steps(r, steps).map(|_| ()))
                })
            })
            .collect();
        hs.into_iter().try_for_each(|h| h.join().expect("worker"))
    })?;
    let work: usize = runs.iter().map(|r| r.state.len()).sum();
    Ok(work as f64 * steps as f64 / t.elapsed().as_secs_f64())
}

/// Thread scaling of one large run: the same prepared run advanced on one thread and on
/// `threads` threads, alternating, then checked for identical bits.
pub fn thread_scaling(case: &Case, base: &Config, threads: usize) -> Result<Scaling, Error> {
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("thread pool");
    let many = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("thread pool");
    let run = one.install(|| prepared(case, base))?;
    let (mut a, mut b) = (run.clone(), run);
    // The threaded way itself is timed, on every step: the governor's probes would spend 96
    // of the stretch's steps serially, and one probe that met a descheduled worker would run
    // the rest serially too (Governor::pinned).
    b.pin_threads(true);
    let (builds0, t_a, t_b) = (a.nl.builds, a.timers, b.timers);
    // The machine's own ceiling beside it: as many independent copies of the run as threads,
    // one thread each, timed between the two (on these hosts it moved between 1.4x and 2.0x
    // from one minute to the next for two copies; docs/performance.md, session 36).
    let mut copies: Vec<ShearRun> = (0..threads).map(|_| a.clone()).collect();
    let (mut alone, mut together, mut apart) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..case.repeats {
        alone.push(one.install(|| time_steps(&mut a, case.steps))?);
        apart.push(time_copies(&mut copies, case.steps)?);
        together.push(many.install(|| time_steps(&mut b, case.steps))?);
    }
    let identical = copies.iter().all(|c| c.state.pos == a.state.pos);
    Ok(Scaling {
        case: case.clone(),
        workers: threads,
        speedup: paired_ratio(&together, &alone),
        identical: identical && a.state.pos == b.state.pos && a.state.vel == b.state.vel,
        copies: Some(Copies { speedup: paired_ratio(&apart, &alone), together: apart }),
        alone,
        together,
        stages: Some([a.timers.minus(&t_a), b.timers.minus(&t_b)]),
        builds: a.nl.builds - builds0,
    })
}

/// AQS steps timed by `bench --sections jamming` (about 9e4 FIRE iterations each at N = 1000).
const JAMMING_BENCH_STEPS: u64 = 10;

/// What `softshear bench` runs (the binary maps its command-line options onto this).
#[derive(Clone, Debug)]
pub struct Options {
    /// Sections to run: `single` (one-core table against LAMMPS), `ensemble` (independent runs
    /// on all cores), `threads` (one large run on all cores, bits checked), `fire` (FIRE
    /// relaxation against LAMMPS `min_style fire`); not by default: `jamming` (force
    /// evaluations and time per AQS step and per sample of the jamming-point protocol, N =
    /// 1000, its steps by the configured minimiser and by L-BFGS: about two minutes).
    pub sections: Vec<String>,
    /// Particle numbers of the single-core table (with --phi and --rate: their grid instead of
    /// the standard cases N = 1000 and 8000 at phi 0.64, phi 0.62 and 0.65, and rate 1e-6).
    pub n: Vec<usize>,
    /// Volume fractions of the single-core grid (default 0.64).
    pub phi: Vec<f64>,
    /// Shear rates of the single-core grid (1/t0; default 1e-4).
    pub rate: Vec<f64>,
    /// Time step (t0).
    pub dt: f64,
    /// Timed steps per repeat (0: 2e7 / N, i.e. the same work at every N).
    pub steps: u64,
    /// Timed repeats (the median is reported).
    pub repeats: usize,
    /// Observe every this many steps, as in production.
    pub sample_every: u64,
    /// Threads of the single-core table (0 = all cores).
    pub threads: usize,
    /// N of the thread-scaling section.
    pub large_n: usize,
    /// Override a config key of the benchmarked model (contact, neighbour, FIRE settings),
    /// e.g. --set fire.dt_max=0.3 (repeatable).
    pub set: Vec<String>,
    /// Skip LAMMPS even if `lmp` is on PATH.
    pub no_lammps: bool,
    /// LAMMPS input for the comparison.
    pub lammps_input: PathBuf,
    /// Write the results as JSON here.
    pub json: Option<PathBuf>,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            sections: ["single", "ensemble", "threads", "fire"].map(String::from).to_vec(),
            n: Vec::new(),
            phi: Vec::new(),
            rate: Vec::new(),
            dt: 0.1,
            steps: 0,
            repeats: 5,
            sample_every: 5,
            threads: 1,
            large_n: 64000,
            set: Vec::new(),
            no_lammps: false,
            lammps_input: PathBuf::from("bench/in.shear.lmp"),
            json: None,
        }
    }
}

/// A standard 3D row's disk twin: N = 1024 for 1000 and 16384 for 8000 (square numbers of
/// disks), phi shifted by the jamming points' difference (0.64 -> [`PLANAR_PHI`]).
fn planar_row(n: usize, phi: f64) -> (usize, f64) {
    let n = if n == 1000 { 1024 } else { 16384 };
    let phi = if phi == 0.62 {
        0.84
    } else if phi == 0.65 {
        0.87
    } else {
        PLANAR_PHI
    };
    (n, phi)
}

/// The sections `bench` knows.
pub const SECTIONS: [&str; 5] = ["single", "ensemble", "threads", "fire", "jamming"];

/// What every section works with: the options, the model they override, LAMMPS's input when
/// `lmp` is on PATH, and a scratch directory.
struct Bench<'a> {
    a: &'a Options,
    base: Config,
    lammps: Option<PathBuf>,
    work: PathBuf,
}

/// Run the sections of `a`, telling `say` each result line as it is measured (a bench run
/// takes minutes); returns the results as JSON (also written to `a.json` when given).
pub fn run(a: &Options, say: &mut dyn FnMut(String)) -> Result<serde_json::Value, Error> {
    if let Some(bad) = a.sections.iter().find(|s| !SECTIONS.contains(&s.as_str())) {
        return Err(Error::Config(format!(
            "--sections: unknown section `{bad}` (allowed: {})",
            SECTIONS.join(", ")
        )));
    }
    let base = Config::from_toml("", &a.set)?;
    if base.system.init_file.is_some() {
        return Err(Error::Config(
            "--set system.init_file: the bench prepares its own packings (N and phi of each case)"
                .into(),
        ));
    }
    let lammps = match !a.no_lammps && which("lmp") && a.lammps_input.exists() {
        true => Some(
            std::fs::canonicalize(&a.lammps_input).map_err(|e| Error::io(&a.lammps_input, e))?,
        ),
        false => None,
    };
    let work = std::env::temp_dir().join(format!("softshear-bench-{}", std::process::id()));
    std::fs::create_dir_all(&work).map_err(|e| Error::io(&work, e))?;
    let b = Bench { a, base, lammps, work };
    let mut results = serde_json::Map::new();
    for section in SECTIONS.iter().filter(|s| a.sections.iter().any(|x| x == *s)) {
        let v = match *section {
            "single" => b.single(say)?,
            "ensemble" => b.scaling(say, false)?,
            "threads" => b.scaling(say, true)?,
            "fire" => b.fire(say)?,
            _ => b.jamming(say)?,
        };
        results.insert(section.to_string(), v);
    }
    results.insert("isa".into(), crate::isa::selected().name().into());
    let _ = std::fs::remove_dir_all(&b.work);
    let results = serde_json::Value::Object(results);
    if let Some(p) = &a.json {
        crate::io::write_json(p, &results)?;
    }
    Ok(results)
}

impl Bench<'_> {
    fn case(&self, n: usize, phi: f64, rate: f64) -> Case {
        self.case_mu(n, phi, rate, self.base.contact.friction)
    }

    /// The 2D twin of a standard row on a 3D base (none on a 2D base, whose rows are 2D):
    /// disks at the same distance above their jamming point (phi_J ≈ 0.843, docs/model.md §16).
    fn planar(&self, n: usize, phi: f64, rate: f64) -> Option<Case> {
        (!self.base.system.is_planar()).then(|| Case { dimension: 2, ..self.case(n, phi, rate) })
    }

    /// The frictional twin of `case` on a frictionless base (none when the base has friction:
    /// `case` is frictional then).
    fn frictional(&self, n: usize, phi: f64, rate: f64) -> Option<Case> {
        (self.base.contact.friction == 0.0).then(|| self.case_mu(n, phi, rate, FRICTIONAL_MU))
    }

    fn case_mu(&self, n: usize, phi: f64, rate: f64, mu: f64) -> Case {
        let a = self.a;
        Case {
            n,
            phi,
            rate,
            dt: a.dt,
            steps: if a.steps > 0 { a.steps } else { timed_steps(n) },
            repeats: a.repeats,
            sample_every: a.sample_every,
            mu,
            dimension: self.base.system.dimension,
        }
    }

    /// The cases of the single-core table: the standard seven (six when the base config has
    /// friction), or the grid of --n/--phi/--rate.
    /// Beside the five of the paper's regime (strain steps of 1e-5 and 1e-7 at dt = 0.1), a
    /// strain step of 1e-4 (`examples/quick.toml`'s, where list builds are frequent) and a
    /// frictional row.
    fn cases(&self) -> Vec<Case> {
        let a = self.a;
        if a.n.is_empty() && a.phi.is_empty() && a.rate.is_empty() {
            // On a 2D base the same rows for disks (N and phi of [`planar_row`]).
            let row = |n: usize, phi: f64| {
                if self.base.system.is_planar() {
                    planar_row(n, phi)
                } else {
                    (n, phi)
                }
            };
            let mut v: Vec<Case> =
                [(1000, 0.64, 1e-4), (8000, 0.64, 1e-4), (1000, 0.62, 1e-4), (1000, 0.65, 1e-4)]
                    .into_iter()
                    .chain([(1000, 0.64, 1e-6), (1000, 0.64, 1e-3)])
                    .map(|(n, phi, rate)| {
                        let (n, phi) = row(n, phi);
                        self.case(n, phi, rate)
                    })
                    .collect();
            let (n, phi) = row(1000, 0.64);
            v.extend(self.frictional(n, phi, 1e-4));
            v.extend(self.planar(1024, PLANAR_PHI, 1e-4));
            v.extend(self.planar(16384, PLANAR_PHI, 1e-4));
            return v;
        }
        let or = |v: &[f64], d: f64| if v.is_empty() { vec![d] } else { v.to_vec() };
        let ns = if a.n.is_empty() { vec![1000] } else { a.n.clone() };
        let mut v = Vec::new();
        for &n in &ns {
            for &phi in &or(&a.phi, 0.64) {
                for &rate in &or(&a.rate, 1e-4) {
                    v.push(self.case(n, phi, rate));
                }
            }
        }
        v
    }

    /// The shear loop on `--threads` threads, each case next to LAMMPS.
    fn single(&self, say: &mut dyn FnMut(String)) -> Result<serde_json::Value, Error> {
        let a = self.a;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(a.threads)
            .build()
            .map_err(|e| Error::Config(format!("--threads {}: {e}", a.threads)))?;
        say(format!(
            "{:>7} {:>2} {:>6} {:>8} {:>5} {:>4} {:>14} {:>14} {:>7} {:>6}",
            "N", "d", "phi", "rate", "dt", "mu", "softshear", "LAMMPS", "ratio", "nbrs"
        ));
        let mut rows = Vec::new();
        for c in &self.cases() {
            let mut lammps =
                |r| lammps_once(c, self.lammps.as_deref().expect("lmp"), &self.work, r);
            let beside =
                self.lammps.is_some().then_some(&mut lammps as &mut (dyn FnMut(_) -> _ + Send));
            let (t, lmp) = pool.install(|| shear_throughput_beside(c, &self.base, beside))?;
            let lmp = self.lammps.is_some().then_some(lmp);
            let lmp_med = lmp.as_ref().map(|v| median(v));
            let ratio = lmp.as_ref().map(|v| paired_ratio(&t.rates, v));
            say(format!(
                "{:>7} {:>2} {:>6} {:>8.1e} {:>5} {:>4} {:>14.4e} {:>14} {:>7} {:>6.2} {:>6.2}",
                c.n,
                c.dimension,
                c.phi,
                c.rate,
                c.dt,
                c.mu,
                t.median,
                lmp_med.map_or("-".into(), |v| format!("{v:.4e}")),
                ratio.map_or("-".into(), |v| format!("{v:.2}x")),
                t.mean_neighbors,
                t.mean_near
            ));
            rows.push(serde_json::json!({
                "softshear": t,
                "lammps_particle_steps_per_s": lmp,
                "lammps_median": lmp_med,
                "ratio": ratio,
            }));
        }
        say(format!(
            "particle-steps/s, median of {} repeats on {} thread(s), the {} path \
             (docs/model.md §3.8), LAMMPS's repeats alternating with ours; ratio = the median \
             of the repeats' ratios; nbrs = half-list neighbours per particle, near = those of \
             the inner list",
            a.repeats,
            a.threads,
            crate::isa::selected().name()
        ));
        Ok(rows.into())
    }

    /// Independent N = 1000 runs on every core (`threads` false), or one large run on every
    /// core against one thread.
    fn scaling(
        &self,
        say: &mut dyn FnMut(String),
        threads: bool,
    ) -> Result<serde_json::Value, Error> {
        let cores = crate::parallel::usable_cores();
        if threads {
            // One large run, frictionless (or as configured) and frictional.
            let mut out = Vec::new();
            let phi = if self.base.system.is_planar() { PLANAR_PHI } else { 0.64 };
            let mut cases = vec![self.case(self.a.large_n, phi, 1e-4)];
            cases.extend(self.frictional(self.a.large_n, phi, 1e-4));
            for c in cases {
                let s = thread_scaling(&c, &self.base, cores)?;
                out.push(self.say_scaling(say, "threads (one run on all cores)", s));
            }
            return Ok(out.into());
        }
        let c = self.case(1000, 0.64, 1e-4);
        let s = ensemble_scaling(&c, &self.base, cores)?;
        Ok(self.say_scaling(say, "ensemble (independent runs, one thread each)", s))
    }

    /// Tell `say` a scaling result; returns it as JSON.
    fn say_scaling(
        &self,
        say: &mut dyn FnMut(String),
        what: &str,
        s: Scaling,
    ) -> serde_json::Value {
        say(format!(
            "{what}: N = {}, mu = {}, {} workers: {:.4e} alone, {:.4e} together, speedup \
             {:.2}x, identical bits: {}",
            s.case.n,
            s.case.mu,
            s.workers,
            median(&s.alone),
            median(&s.together),
            s.speedup,
            s.identical
        ));
        if let Some(c) = &s.copies {
            say(format!(
                "  the machine's ceiling: {} independent copies, one thread each, {:.4e} \
                 together, speedup {:.2}x (threaded / copies: {:.2})",
                s.workers,
                median(&c.together),
                c.speedup,
                paired_ratio(&s.together, &c.together)
            ));
        }
        if let Some([a, b]) = s.stages {
            say(format!(
                "  seconds alone / together: force {:.2} / {:.2}, neighbour list {:.2} / {:.2} \
                 ({} builds), integrate {:.2} / {:.2}, observe {:.2} / {:.2}",
                a.force,
                b.force,
                a.neighbor,
                b.neighbor,
                s.builds,
                a.integrate,
                b.integrate,
                a.observe,
                b.observe
            ));
        }
        serde_json::to_value(&s).expect("serialisable")
    }

    /// docs/model.md §4.1: a random phi = 0.65, N = 1000 packing to max|F| < 1e-9, against
    /// LAMMPS min_style fire to 1e-8 (max component) on a packing of the same size.
    fn fire(&self, say: &mut dyn FnMut(String)) -> Result<serde_json::Value, Error> {
        let (a, base) = (self.a, &self.base);
        let (n, phi) = (1000, 0.65);
        let ours: Vec<Relaxation> = (0..a.repeats as u64)
            .map(|k| {
                let p = crate::minimize::FireParams { force_tol: 1e-9, ..base.fire };
                fire_relaxation(n, phi, base.system.seed + k, base, &p)
            })
            .collect::<Result<_, _>>()?;
        let theirs: Vec<Relaxation> = match &self.lammps {
            Some(i) => (0..a.repeats as u64)
                .map(|k| lammps_fire(n, phi, k, 1e-8, i, &self.work))
                .collect::<Result<_, _>>()?,
            None => Vec::new(),
        };
        let med = |v: &[Relaxation], f: fn(&Relaxation) -> f64| {
            median(&v.iter().map(f).collect::<Vec<_>>())
        };
        say(format!(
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
        ));
        Ok(serde_json::json!({ "softshear": ours, "lammps": theirs }))
    }

    /// What one sample of the jamming-point protocol costs (docs/model.md §4.3 defaults), with
    /// its AQS steps relaxed by the configured minimiser and by L-BFGS (docs/model.md §5.3)
    /// from the same isotropic start: force evaluations and wall time per step, and per
    /// sample (the start plus `jamming.strain / jamming.strain_step` steps at the mean).
    fn jamming(&self, say: &mut dyn FnMut(String)) -> Result<serde_json::Value, Error> {
        let mut lbfgs = self.base.clone();
        lbfgs.jamming.step_minimizer = Some(minimize::FireVariant::Lbfgs);
        let j = &self.base.jamming;
        let steps_per_sample = (j.strain / j.strain_step).round();
        let mut out = Vec::new();
        for (name, cfg) in [("configured", &self.base), ("lbfgs", &lbfgs)] {
            let c = jamming_cost(1000, JAMMING_BENCH_STEPS, cfg)?;
            let per_step = median(&c.step_iterations.iter().map(|&k| k as f64).collect::<Vec<_>>());
            let total = c.step_iterations.iter().sum::<u64>() as f64;
            let mean_step = total / c.step_iterations.len() as f64;
            let step_s = c.steps_s / c.step_iterations.len() as f64;
            let sample = (
                c.start_iterations as f64 + steps_per_sample * mean_step,
                c.start_s + steps_per_sample * step_s,
            );
            say(format!(
                "jamming ({name} steps): N = {}, P_t = {:e}: start {} FIRE iterations in {:.1} s; {} AQS \
                 steps: median {per_step:.0} force evaluations per step (mean {mean_step:.0}), {step_s:.2} s \
                 per step, {:.1} us per evaluation; per sample of {steps_per_sample} steps {:.2e} \
                 evaluations, {:.0} s",
                c.n, j.pressure, c.start_iterations, c.start_s, c.step_iterations.len(),
                c.us_per_iteration, sample.0, sample.1
            ));
            out.push((name, mean_step, step_s, c));
        }
        say(format!(
            "jamming: L-BFGS steps take {:.2}x the force evaluations and {:.2}x the time per step \
             of the configured steps",
            out[1].1 / out[0].1,
            out[1].2 / out[0].2
        ));
        let rows: serde_json::Map<String, serde_json::Value> = out
            .into_iter()
            .map(|(name, _, _, c)| {
                (name.to_string(), serde_json::to_value(&c).expect("serialisable"))
            })
            .collect();
        Ok(serde_json::Value::Object(rows))
    }
}

fn which(cmd: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(cmd).is_file()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_case_runs_the_friction_it_names() {
        // The frictional row must time the frictional law on a frictionless base config (and
        // the frictionless rows the frictionless one), rotations and all.
        let base = Config::from_toml("", &[]).unwrap();
        let case = |mu| Case {
            n: 200,
            phi: 0.64,
            rate: 1e-4,
            dt: 0.1,
            steps: 3,
            repeats: 1,
            sample_every: 5,
            mu,
            dimension: 3,
        };
        let run = prepared(&case(FRICTIONAL_MU), &base).unwrap();
        assert!(run.settings.field.law.is_frictional());
        assert_eq!(run.settings.field.law.friction, FRICTIONAL_MU);
        assert_eq!(run.state.omega.len(), 200, "no rotations");
        let run = prepared(&case(0.0), &base).unwrap();
        assert!(!run.settings.field.law.is_frictional());
        // A 2D row runs disks in the plane.
        let run = prepared(&Case { dimension: 2, phi: PLANAR_PHI, ..case(0.0) }, &base).unwrap();
        assert!(run.state.space.is_planar() && run.state.pos.iter().all(|p| p.z == 0.0));
    }

    #[test]
    fn the_standard_table_adds_one_frictional_row_to_a_frictionless_base() {
        let a = Options::default();
        let rows = |set: &[String]| -> Vec<(f64, u8)> {
            let base = Config::from_toml("", set).unwrap();
            let b = Bench { a: &a, base, lammps: None, work: PathBuf::new() };
            b.cases().iter().map(|c| (c.mu, c.dimension)).collect()
        };
        let mus = |set: &[String]| -> Vec<f64> { rows(set).iter().map(|r| r.0).collect() };
        assert_eq!(mus(&[]), [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, FRICTIONAL_MU, 0.0, 0.0]);
        // With friction configured every row has it, and no row repeats the first.
        assert_eq!(mus(&["contact.friction=0.3".into()]), [0.3; 8]);
        // Two 2D rows on a 3D base; a 2D base runs every row in 2D, adding none.
        let dims: Vec<u8> = rows(&[]).iter().map(|r| r.1).collect();
        assert_eq!(dims, [3, 3, 3, 3, 3, 3, 3, 2, 2]);
        assert!(rows(&["system.dimension=2".into()]).iter().all(|r| r.1 == 2));
        assert_eq!(rows(&["system.dimension=2".into()]).len(), 7);
    }

    #[test]
    fn the_paired_ratio_follows_the_machine_where_the_medians_do_not() {
        // Ours twice the baseline in two repeats of three while the machine's speed drifts:
        // the ratio of the medians reads 2.5, the paired ratio 2.
        let (ours, theirs) = ([2.0, 10.0, 5.0], [1.0, 5.0, 2.0]);
        assert_eq!(median(&ours) / median(&theirs), 2.5);
        assert_eq!(paired_ratio(&ours, &theirs), 2.0);
        // The baseline runs between our timed stretches, once per repeat, in order.
        let base = Config::from_toml("", &[]).unwrap();
        let case = Case {
            n: 200,
            phi: 0.64,
            rate: 1e-4,
            dt: 0.1,
            steps: 3,
            repeats: 3,
            sample_every: 5,
            mu: 0.0,
            dimension: 3,
        };
        let mut seen = Vec::new();
        let mut other = |r: usize| -> Result<f64, Error> {
            seen.push(r);
            Ok(1.0)
        };
        let (t, b) = shear_throughput_beside(&case, &base, Some(&mut other)).unwrap();
        assert_eq!((t.rates.len(), b), (3, vec![1.0; 3]));
        assert_eq!(seen, [0, 1, 2]);
    }
}
