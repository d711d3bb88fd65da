//! Shared fixtures for the integration tests.
#![allow(dead_code)]

use softshear::config::Config;
use softshear::run::{self, Control, Outcome};
use softshear::state::State;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::AtomicBool;

/// A config for a short, cheap run.
pub fn small_config(n: usize, phi: f64, rate: f64, strain: f64) -> Config {
    let mut c = Config::default();
    c.system.n = n;
    c.system.phi = phi;
    c.shear.rate = rate;
    c.shear.strain = strain;
    c.shear.window = [0.0, strain];
    c.shear.max_strain_step = rate * 0.1;
    c.fire.force_tol = 1e-8;
    c.output.series_every = strain / 20.0;
    c
}

/// An AQS protocol of four strain steps of 1e-3, all in the window.
pub fn quick_aqs(c: &mut Config) {
    c.aqs.strain_step = 1e-3;
    c.aqs.strain = 0.004;
    c.aqs.window = [0.0, 0.004];
}

/// A jamming-point protocol of one sample that finishes in moments: far above jamming
/// (P_t = 1e-2, where FIRE converges in hundreds of iterations), two AQS steps.
pub fn quick_jamming(c: &mut Config) {
    c.jamming.pressure = 1e-2;
    c.jamming.pressure_tol = 1e-2;
    c.jamming.strain_step = 1e-3;
    c.jamming.strain = 0.002;
    c.jamming.average_from = 0.0;
    c.jamming.samples = 1;
}

/// Brute-force O(N^2) contacts: (i, j, minimum-image separation) for i < j, xi > 0.
pub fn brute_contacts(s: &State) -> Vec<(usize, usize, glam::DVec3)> {
    let mut out = Vec::new();
    for i in 0..s.len() {
        for j in i + 1..s.len() {
            let d = s.space.min_image(s.space.wrap(s.pos[i]) - s.space.wrap(s.pos[j]));
            let c = s.radius[i] + s.radius[j];
            if d.length_squared() < c * c {
                out.push((i, j, d));
            }
        }
    }
    out
}

/// max_i |F_i|, the elastic pressure (1/dV) sum_pairs f . r and the shear stress
/// -(1/V) sum_pairs f_x r_y (docs/model.md §6.1) of the central force magnitude `f(xi)`, by
/// brute force over all pairs with the minimum image: independent of the neighbour list, the
/// force loop and a minimiser's own report.
pub fn brute_force(s: &State, f: impl Fn(f64) -> f64) -> (f64, f64, f64) {
    let mut force = vec![glam::DVec3::ZERO; s.len()];
    let (mut virial, mut fxry) = (0.0, 0.0);
    for (i, j, d) in brute_contacts(s) {
        let r = d.length();
        let fij = f(s.radius[i] + s.radius[j] - r) * d / r;
        force[i] += fij;
        force[j] -= fij;
        virial += fij.dot(d);
        fxry += fij.x * d.y;
    }
    let fmax = force.iter().map(|f| f.length()).fold(0.0, f64::max);
    let v = s.space.volume();
    (fmax, virial / (s.space.dims() * v), -fxry / v)
}

/// Run (or resume) the shear protocol of `cfg` in `dir`, quietly; `halt` stops it as a signal
/// would once that many steps are done.
pub fn shear(cfg: &Config, dir: &Path, halt: Option<u64>) -> Outcome {
    let stop = AtomicBool::new(false);
    let mut progress = |_p: run::Progress| {};
    let mut ctl = Control { stop: &stop, progress: &mut progress, halt_after_steps: halt };
    run::run_shear(cfg, dir, &mut ctl).unwrap()
}

/// Run `cfg` whole on one thread, and again stopped after 120 steps and resumed on two; assert
/// that both give the same time series and final configuration, and return the whole run's
/// directory (under `tmp`).
pub fn whole_equals_resumed_on_two_threads(cfg: &Config, tmp: &Path) -> std::path::PathBuf {
    let mut one = cfg.clone();
    one.run.threads = 1;
    let whole = tmp.join("whole");
    shear(&one, &whole, None);
    let split = tmp.join("split");
    assert!(matches!(shear(&one, &split, Some(120)), Outcome::Interrupted { .. }));
    let mut two = cfg.clone();
    two.run.threads = 2;
    shear(&two, &split, None);
    for f in ["timeseries.csv", "final.xyz"] {
        let a = std::fs::read(whole.join(f)).unwrap();
        assert_eq!(a, std::fs::read(split.join(f)).unwrap(), "{f}");
    }
    whole
}

/// Keys of `[run]` that bound the work a config may ask for: added after the golden hashes
/// were written, recorded in every config, and without effect on any other bit.
const RUN_LIMITS: [&str; 2] = ["max_steps", "max_output_gib"];

/// Every file of `dir` except timings: the summaries without their wall-clock fields.
pub fn contents(dir: &Path) -> Vec<(String, String)> {
    fn strip(v: &mut serde_json::Value) {
        if let Some(m) = v.as_object_mut() {
            m.retain(|k, _| {
                !["wall", "performance", "per_s", "threads"].iter().any(|w| k.contains(w))
                    && !RUN_LIMITS.contains(&k.as_str())
            });
            m.values_mut().for_each(strip);
        } else if let Some(a) = v.as_array_mut() {
            a.iter_mut().for_each(strip);
        }
    }
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
                continue;
            }
            let name = p.strip_prefix(dir).unwrap().display().to_string();
            let text = std::fs::read_to_string(&p).unwrap();
            let text = if name.ends_with(".json") {
                let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
                strip(&mut v);
                v.to_string()
            } else if name == "config.toml" {
                let kept = |l: &&str| {
                    !l.starts_with("threads") && !RUN_LIMITS.iter().any(|k| l.starts_with(k))
                };
                text.lines().filter(kept).collect::<Vec<_>>().join("\n")
            } else {
                text
            };
            out.push((name, text));
        }
    }
    out.sort();
    out
}

/// The binary under test, with no Slurm allocation leaking in from the environment (it would
/// set the thread count of `threads = 0`).
pub fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_softshear"));
    c.env_remove("SLURM_CPUS_PER_TASK");
    c
}

/// What a finished command wrote to stderr.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A file under `tests/` (the good and bad configs, the sweeps, the snapshots).
pub fn fixture(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests").join(p)
}
