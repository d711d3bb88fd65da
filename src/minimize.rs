//! Energy minimisation at fixed box and strain: FIRE (Bitzek et al., PRL 97, 170201 (2006);
//! spec §5.1) and FIRE 2.0 (Guénolé et al., Comput. Mater. Sci. 175, 109584 (2020); spec §5.2).
//!
//! The minimiser follows the elastic force -dU/dr only (no dashpot) with unit fictitious mass.
//! Its velocities live in `state.vel`, so that the neighbour list's re-sorting carries them
//! along; they are zeroed on exit.

use crate::contact::SpringDashpot;
use crate::error::Error;
use crate::forces::{self, ForceField, PerParticle};
use crate::neighbor::NeighborList;
use crate::observe::Observables;
use crate::state::State;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Convergence tolerance on max_i |F_i| (the paper's AQS criterion, units k d; spec §4.1).
pub const DEFAULT_FORCE_TOL: f64 = 1e-9;
/// Iteration cap (spec §5.1).
pub const DEFAULT_MAX_ITER: u64 = 10_000_000;
/// Initial and largest FIRE time step (ambiguity A15).
pub const DEFAULT_DT_START: f64 = 0.01;
pub const DEFAULT_DT_MAX: f64 = 0.1;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FireVariant {
    /// Bitzek 2006: velocity Verlet, N_min = 5, alpha_start = 0.1.
    Fire,
    /// Guénolé 2020: semi-implicit Euler, half step back, initial delay, N_delay = 20,
    /// alpha_start = 0.25 (LAMMPS `min_style fire` defaults).
    Fire2,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FireParams {
    pub variant: FireVariant,
    pub force_tol: f64,
    pub max_iter: u64,
    pub dt_start: f64,
    pub dt_max: f64,
}

impl Default for FireParams {
    fn default() -> Self {
        Self {
            variant: FireVariant::Fire,
            force_tol: DEFAULT_FORCE_TOL,
            max_iter: DEFAULT_MAX_ITER,
            dt_start: DEFAULT_DT_START,
            dt_max: DEFAULT_DT_MAX,
        }
    }
}

/// FIRE constants of the two variants (Bitzek 2006 Table; Guénolé 2020 / LAMMPS min.cpp).
struct Constants {
    n_delay: u32,
    f_inc: f64,
    f_dec: f64,
    alpha_start: f64,
    f_alpha: f64,
    /// Smallest time step as a fraction of dt_start (FIRE 2.0's tmin = 0.02).
    dt_min_factor: f64,
    /// FIRE 2.0 gives up after this many consecutive uphill steps.
    max_uphill: u32,
}

impl FireVariant {
    fn constants(self) -> Constants {
        match self {
            FireVariant::Fire => Constants {
                n_delay: 5,
                f_inc: 1.1,
                f_dec: 0.5,
                alpha_start: 0.1,
                f_alpha: 0.99,
                dt_min_factor: 0.0,
                max_uphill: u32::MAX,
            },
            FireVariant::Fire2 => Constants {
                n_delay: 20,
                f_inc: 1.1,
                f_dec: 0.5,
                alpha_start: 0.25,
                f_alpha: 0.99,
                dt_min_factor: 0.02,
                max_uphill: 2000,
            },
        }
    }
}

/// What a minimisation did.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FireReport {
    pub iterations: u64,
    pub force_evaluations: u64,
    pub fmax: f64,
    /// Potential energy per particle at the end.
    pub energy: f64,
}

/// Minimise the elastic energy of `state` at fixed box and strain to max|F_i| < force_tol.
pub fn fire(
    state: &mut State,
    nl: &mut NeighborList,
    law: &SpringDashpot,
    params: &FireParams,
) -> Result<FireReport, Error> {
    let field = ForceField {
        law: *law,
        shear_rate: 0.0,
        damped: false,
    };
    let mut per = PerParticle::default();
    let c = params.variant.constants();
    let dt_min = c.dt_min_factor * params.dt_start;
    let mut dt = params.dt_start;
    let mut alpha = c.alpha_start;
    let (mut n_pos, mut n_neg) = (0u32, 0u32);
    let tol2 = params.force_tol * params.force_tol;
    for v in state.vel.iter_mut() {
        *v = DVec3::ZERO;
    }
    forces::compute::<false>(state, nl, &field, &mut per);
    let mut evals = 1u64;
    let mut norms = Norms::of(state);
    let mut iter = 0u64;
    while norms.fmax2 >= tol2 {
        if iter >= params.max_iter {
            return Err(Error::NotConverged {
                what: "FIRE".into(),
                fmax: norms.fmax2.sqrt(),
                iterations: iter,
                tol: params.force_tol,
            });
        }
        match params.variant {
            FireVariant::Fire => {
                // Velocity-Verlet MD step, then the FIRE mixing and step control.
                kick(state, 0.5 * dt);
                drift(state, nl, dt);
                nl.update(state)?;
                forces::compute::<false>(state, nl, &field, &mut per);
                evals += 1;
                kick(state, 0.5 * dt);
                norms = Norms::of(state);
                mix(state, alpha, &norms);
                if norms.power > 0.0 {
                    n_pos += 1;
                    if n_pos > c.n_delay {
                        dt = (dt * c.f_inc).min(params.dt_max);
                        alpha *= c.f_alpha;
                    }
                } else {
                    dt *= c.f_dec;
                    zero(state);
                    alpha = c.alpha_start;
                    n_pos = 0;
                }
            }
            FireVariant::Fire2 => {
                if norms.power > 0.0 {
                    n_pos += 1;
                    n_neg = 0;
                    if n_pos > c.n_delay {
                        dt = (dt * c.f_inc).min(params.dt_max);
                        alpha *= c.f_alpha;
                    }
                } else {
                    n_pos = 0;
                    n_neg += 1;
                    if n_neg > c.max_uphill {
                        return Err(Error::NotConverged {
                            what: "FIRE 2.0 (too many uphill steps)".into(),
                            fmax: norms.fmax2.sqrt(),
                            iterations: iter,
                            tol: params.force_tol,
                        });
                    }
                    if iter >= c.n_delay as u64 {
                        if dt * c.f_dec >= dt_min {
                            dt *= c.f_dec;
                        }
                        alpha = c.alpha_start;
                    }
                    drift(state, nl, -0.5 * dt);
                    zero(state);
                }
                kick(state, dt);
                let n = Norms::of(state);
                mix(state, alpha, &n);
                drift(state, nl, dt);
                nl.update(state)?;
                forces::compute::<false>(state, nl, &field, &mut per);
                evals += 1;
                norms = Norms::of(state);
            }
        }
        iter += 1;
    }
    zero(state);
    let sums = forces::compute::<true>(state, nl, &field, &mut per);
    let energy = Observables::from_sums(state, &sums, 1.0).energy;
    Ok(FireReport {
        iterations: iter,
        force_evaluations: evals + 1,
        fmax: norms.fmax2.sqrt(),
        energy,
    })
}

/// max_i |F_i|^2, |F|, |v| and the power F . v over all 3N degrees of freedom.
struct Norms {
    fmax2: f64,
    f_norm: f64,
    v_norm: f64,
    power: f64,
}

impl Norms {
    fn of(state: &State) -> Self {
        let (mut fmax2, mut f2, mut v2, mut p) = (0.0f64, 0.0, 0.0, 0.0);
        for (f, v) in state.force.iter().zip(&state.vel) {
            let a = f.length_squared();
            fmax2 = fmax2.max(a);
            f2 += a;
            v2 += v.length_squared();
            p += f.dot(*v);
        }
        Self {
            fmax2,
            f_norm: f2.sqrt(),
            v_norm: v2.sqrt(),
            power: p,
        }
    }
}

fn kick(state: &mut State, h: f64) {
    for (v, f) in state.vel.iter_mut().zip(&state.force) {
        *v += *f * h;
    }
}

fn drift(state: &mut State, nl: &mut NeighborList, dt: f64) {
    let mut max2: f64 = 0.0;
    for ((p, v), d) in state.pos.iter_mut().zip(&state.vel).zip(nl.disp.iter_mut()) {
        let s = *v * dt;
        *p += s;
        *d += s;
        max2 = max2.max(d.length_squared());
    }
    nl.note_displacement(max2.sqrt());
}

/// v <- (1 - alpha) v + alpha |v| F/|F|.
fn mix(state: &mut State, alpha: f64, n: &Norms) {
    if n.f_norm == 0.0 {
        return;
    }
    let b = alpha * n.v_norm / n.f_norm;
    for (v, f) in state.vel.iter_mut().zip(&state.force) {
        *v = *v * (1.0 - alpha) + *f * b;
    }
}

fn zero(state: &mut State) {
    for v in state.vel.iter_mut() {
        *v = DVec3::ZERO;
    }
}
