//! Throughput benchmark of the shear loop: particle-steps per second, as the median of several
//! timed repeats, optionally beside LAMMPS running the same model (spec §14) in the same call.
//! Timings are measured here and reported by the binary; no test asserts on them.

use crate::config::Config;
use crate::error::Error;
use crate::minimize;
use crate::neighbor::NeighborList;
use crate::prepare::random_packing;
use crate::protocol::shear::{Discard, ShearRun, ShearSettings};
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
    let mut cfg = base.clone();
    cfg.system.n = case.n;
    cfg.system.phi = case.phi;
    cfg.shear.rate = case.rate;
    cfg.shear.max_dt = case.dt;
    cfg.shear.max_strain_step = case.rate * case.dt;
    cfg.shear.strain = case.rate * case.dt * (case.steps * (case.repeats as u64 + 1)) as f64 * 1.01;
    cfg.shear.window = [0.0, cfg.shear.strain];
    cfg.output.sample_every = case.sample_every;
    let mut state = random_packing(case.n, case.phi, cfg.system.seed);
    let mut nl = NeighborList::new(&mut state, cfg.neighbor.skin)?;
    let fire = minimize::FireParams { force_tol: 1e-6, ..cfg.fire };
    minimize::fire(&mut state, &mut nl, &cfg.contact, &fire)?;
    let settings = ShearSettings::from_config(&cfg, 0.0);
    let mut run = ShearRun::new(state, nl, settings, cfg.shear.window);
    run.advance(case.steps, &mut Discard)?;
    let mut rates = Vec::with_capacity(case.repeats);
    for _ in 0..case.repeats {
        let t = Instant::now();
        let target = run.state.step + case.steps;
        run.advance(target, &mut Discard)?;
        rates.push(case.n as f64 * case.steps as f64 / t.elapsed().as_secs_f64());
    }
    Ok(Timing {
        case: case.clone(),
        median: median(&rates),
        rates,
        mean_neighbors: run.nl.mean_neighbors(),
    })
}

/// Run LAMMPS (`lmp` on PATH) on the reference input for the same case and return the
/// particle-steps per second of its shear loop (the last "Loop time" line), one per repeat.
pub fn lammps_throughput(case: &Case, input: &Path, workdir: &Path) -> Result<Vec<f64>, Error> {
    let mut out = Vec::new();
    for r in 0..case.repeats {
        let o = Command::new("lmp")
            .current_dir(workdir)
            .args(["-in", &input.display().to_string(), "-screen", "none"])
            .args(["-var", "N", &case.n.to_string(), "-var", "phi", &case.phi.to_string()])
            .args([
                "-var",
                "rate",
                &case.rate.to_string(),
                "-var",
                "nsteps",
                &case.steps.to_string(),
            ])
            .args(["-var", "dtfac", &case.dt.to_string(), "-var", "tag", &format!("bench{r}")])
            .args(["-var", "ftol", "1e-6"])
            .args(["-log", "lammps.log"])
            .output()
            .map_err(|e| Error::io("lmp", e))?;
        if !o.status.success() {
            return Err(Error::Format {
                path: "lmp".into(),
                what: format!("LAMMPS failed: {}", String::from_utf8_lossy(&o.stderr).trim()),
            });
        }
        let log = std::fs::read_to_string(workdir.join("lammps.log"))
            .map_err(|e| Error::io("lammps.log", e))?;
        let t = log
            .lines()
            .rev()
            .find(|l| l.starts_with("Loop time of"))
            .and_then(|l| l.split_whitespace().nth(3)?.parse::<f64>().ok())
            .ok_or_else(|| Error::Format {
                path: "lammps.log".into(),
                what: "no Loop time line".into(),
            })?;
        out.push(case.n as f64 * case.steps as f64 / t);
    }
    Ok(out)
}
