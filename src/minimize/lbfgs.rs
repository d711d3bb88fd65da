//! L-BFGS (Nocedal, Math. Comp. 35, 773 (1980); Liu & Nocedal, Math. Program. 45, 503 (1989);
//! docs/model.md §5.3) on the same objective and to the same convergence test as FIRE: the
//! elastic energy at fixed box, or the enthalpy U + P_t V with the box edge free.
//!
//! Why it is here (the minimiser study, docs/performance.md §5): near jamming under pressure control FIRE spends most of an AQS
//! step in a slow collective relaxation at forces of order P_t. A quasi-Newton step, which
//! learns the curvature of the soft modes from the last few gradients, crosses it in fewer
//! force evaluations (docs/performance.md §5).
//!
//! The degrees of freedom are the positions, in particle-id order (the neighbour list re-sorts
//! the particles in memory, the history must not follow it), and, under pressure control, the
//! box coordinate x_b = c ln L with c = sqrt(V) at the start (as FIRE's, [`super::box_scale`],
//! held fixed so that the history's gradients are of one variable). The line search is
//! backtracking on the Armijo condition, with the change of H computed as
//! Delta U + P_t V_0 (expm1(3 ln(L/L_0)) - expm1(3 ln(L'/L_0))) so that it is resolved when
//! P_t V is ten orders above the energy's change.

use super::{evaluate_energy, BoxDof, FireParams, FireReport, Minimiser};
use crate::error::Error;
use crate::forces;
use crate::neighbor::max_length_squared;
use crate::observe::Observables;
use crate::state::State;
use std::collections::VecDeque;
use std::sync::atomic::Ordering;

/// Correction pairs kept (the memory m). Measured in a prototype on the jamming protocol
/// (N = 256, P_t = 1e-5, 10 AQS steps from one relaxed state, scipy's L-BFGS-B): 8582 force
/// evaluations per step at m = 5, 7775 at 10, 7160 at 20, against 17243 for FIRE on the same
/// steps (docs/performance.md §5.4).
pub const LBFGS_MEMORY: usize = 10;
/// Largest displacement of any degree of freedom in one step (d): the first step, and any
/// step the curvature estimate makes longer, is cut to it (LAMMPS's `min_modify dmax` 0.1).
pub const LBFGS_MAX_STEP: f64 = 0.1;
/// Armijo's sufficient-decrease constant c_1 (Nocedal & Wright, Numerical Optimization, §3.1).
const ARMIJO: f64 = 1e-4;
/// Relative rounding of Delta H: U sums the energies of about 3N contacts, each rounded to
/// 1.1e-16, so 1e-13 covers N up to about 1e5 with a margin (the line search's acceptance).
const ROUNDING: f64 = 1e-13;
/// Backtracking factor of the line search.
const BACKTRACK: f64 = 0.5;
/// A line search that has halved this many times without sufficient decrease restarts from
/// steepest descent; twice in a row is a failure.
const MAX_BACKTRACKS: u32 = 40;

/// One correction pair s = x' - x, y = g' - g with rho = 1 / (y . s).
struct Pair {
    s: Vec<f64>,
    y: Vec<f64>,
    rho: f64,
}

/// x += a y, then x . w with the updated x, in one pass; the dot product in four interleaved
/// partial sums (a fixed order, so the same bits on every run) that the compiler keeps in
/// SIMD lanes. Fusing the update with the next dot product halves the passes of the two-loop
/// recursion, which at m = 10 otherwise cost more than the force evaluation at N = 256.
fn axpy_dot(x: &mut [f64], a: f64, y: &[f64], w: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let n = x.len() / 4 * 4;
    let (xh, xt) = x.split_at_mut(n);
    for ((x, y), w) in xh.chunks_exact_mut(4).zip(y.chunks_exact(4)).zip(w.chunks_exact(4)) {
        for k in 0..4 {
            x[k] += a * y[k];
            acc[k] += w[k] * x[k];
        }
    }
    let mut tail = 0.0;
    for ((x, y), w) in xt.iter_mut().zip(&y[n..]).zip(&w[n..]) {
        *x += a * y;
        tail += w * *x;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// a . b, in the partial sums of [`axpy_dot`].
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let n = a.len() / 4 * 4;
    for (x, y) in a[..n].chunks_exact(4).zip(b[..n].chunks_exact(4)) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    let tail: f64 = a[n..].iter().zip(&b[n..]).map(|(x, y)| x * y).sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// The search direction p = -H g by the two-loop recursion, with the initial inverse Hessian
/// gamma I, gamma = s.y / y.y of the newest pair (Nocedal & Wright, Algorithm 7.4), each
/// update fused with the next dot product ([`axpy_dot`]).
fn direction(memory: &VecDeque<Pair>, g: &[f64]) -> Vec<f64> {
    let mut q = g.to_vec();
    let m = memory.len();
    let Some(newest) = memory.back() else {
        q.iter_mut().for_each(|q| *q = -*q);
        return q;
    };
    // Newest to oldest: a_k = rho_k s_k . q, then q -= a_k y_k.
    let mut a = vec![0.0; m];
    a[m - 1] = newest.rho * dot(&q, &newest.s);
    for k in (1..m).rev() {
        a[k - 1] = memory[k - 1].rho * axpy_dot(&mut q, -a[k], &memory[k].y, &memory[k - 1].s);
    }
    let gamma = 1.0 / (newest.rho * dot(&newest.y, &newest.y));
    // q -= a_0 y_0; r = gamma q, and b_0 = rho_0 y_0 . r with gamma taken out of the dot.
    let mut b = memory[0].rho * gamma * axpy_dot(&mut q, -a[0], &memory[0].y, &memory[0].y);
    q.iter_mut().for_each(|q| *q *= gamma);
    // Oldest to newest: r += (a_k - b_k) s_k, then b_{k+1} = rho_{k+1} y_{k+1} . r.
    for k in 0..m - 1 {
        b = memory[k + 1].rho * axpy_dot(&mut q, a[k] - b, &memory[k].s, &memory[k + 1].y);
    }
    let last = &memory[m - 1];
    for (q, s) in q.iter_mut().zip(&last.s) {
        *q = -(*q + (a[m - 1] - b) * s);
    }
    q
}

/// Where the minimisation stands: the gradient g = -F in id order (box last), U and
/// ln(L/L_0), and the counters.
struct Point {
    g: Vec<f64>,
    energy: f64,
    ln_l: f64,
    fmax2: f64,
}

/// The gradient of the current evaluation in id order. The variables are q = r L_0 / L (the
/// positions in the starting box) and x_b, so dH/dq = -F L / L_0, and dH/dx_b, at fixed q, is
/// 3 V (P_t - P) / c.
fn point(state: &State, bx: &Option<BoxDof>, c: f64, energy: f64, ln_l: f64) -> Point {
    let n = state.len();
    let mut g = vec![0.0; 3 * n + usize::from(bx.is_some())];
    let mut fmax2_bits = 0u64;
    let lambda = ln_l.exp();
    for (slot, f) in state.force.iter().enumerate() {
        let k = 3 * state.id[slot] as usize;
        g[k] = -f.x * lambda;
        g[k + 1] = -f.y * lambda;
        g[k + 2] = -f.z * lambda;
        // Same max as FIRE's norms: the largest bit pattern, NaN above all.
        fmax2_bits = fmax2_bits.max(f.length_squared().to_bits());
    }
    if let Some(b) = bx {
        g[3 * n] =
            -state.space.dims() * state.space.volume() * (b.pressure - b.target.pressure) / c;
    }
    Point { g, energy, ln_l, fmax2: f64::from_bits(fmax2_bits) }
}

/// Move every variable by `t` p (p in id order) from ln(L/L_0) = `ln_l`, keeping the
/// neighbour list valid: r += (L/L_0) t p_q, then the rescaling by exp(t p_b / c), so that q
/// moves by exactly t p_q. Returns the change of ln L.
fn move_by(
    m: &mut Minimiser,
    state: &mut State,
    p: &[f64],
    t: f64,
    c: f64,
    ln_l: f64,
) -> Result<f64, Error> {
    let n = state.len();
    let scale = t * ln_l.exp();
    {
        let (pos, disp) = (&mut state.pos, &mut m.nl.disp);
        for (slot, (r, d)) in pos.iter_mut().zip(disp.iter_mut()).enumerate() {
            let k = 3 * state.id[slot] as usize;
            let s = glam::DVec3::new(p[k], p[k + 1], p[k + 2]) * scale;
            *r += s;
            *d += s;
        }
    }
    m.nl.note_displacement(max_length_squared(&m.nl.disp).sqrt());
    let mut d_ln_l = 0.0;
    if m.bx.is_some() {
        d_ln_l = p[3 * n] * t / c;
        super::rescale(state, m.nl, d_ln_l.exp());
    }
    m.nl.update(state)?;
    Ok(d_ln_l)
}

/// Minimise with L-BFGS from the current state (velocities zero, forces not yet evaluated).
pub(super) fn minimise(
    m: &mut Minimiser,
    state: &mut State,
    params: &FireParams,
    watch: &mut Option<super::Watch>,
) -> Result<FireReport, Error> {
    let v0 = state.space.volume();
    let c = super::box_scale(state, m.bx.as_ref().map_or(1.0, |b| b.target.box_scale));
    let pv0 = m.bx.as_ref().map_or(0.0, |b| b.target.pressure * v0);
    // H - H_0 from U and ln(L/L_0) (module doc).
    // V / V_0 = exp(d ln(L/L_0)), d the dimension.
    let d = state.space.dims();
    let enthalpy = |x: &Point| x.energy + pv0 * (d * x.ln_l).exp_m1();
    let mut evals = 1u64;
    let u = evaluate_energy(m, state);
    let mut x = point(state, &m.bx, c, u, 0.0);
    let mut memory: VecDeque<Pair> = VecDeque::with_capacity(LBFGS_MEMORY);
    let tol2 = params.force_tol * params.force_tol;
    let mut restarts_in_a_row = 0;
    let mut iter = 0u64;
    let not_converged = |what: &str, x: &Point, evals: u64| Error::NotConverged {
        what: what.into(),
        fmax: x.fmax2.sqrt(),
        iterations: evals,
        tol: params.force_tol,
    };
    let converged = |x: &Point, bx: &Option<BoxDof>| {
        x.fmax2 < tol2 && bx.as_ref().is_none_or(|b| b.converged())
    };
    while !converged(&x, &m.bx) {
        if evals >= params.max_iter {
            return Err(not_converged("L-BFGS", &x, evals));
        }
        if let Some(w) = watch.as_mut().filter(|_| iter.is_multiple_of(super::STOP_CHECK)) {
            if w.stop.load(Ordering::Relaxed) {
                return Err(Error::Interrupted { step: state.step });
            }
            if iter.is_multiple_of(super::REPORT_EVERY) {
                (w.report)(evals, x.fmax2.sqrt());
            }
        }
        iter += 1;
        let mut p = direction(&memory, &x.g);
        let mut slope = dot(&p, &x.g);
        if slope >= 0.0 {
            // Not a descent direction (the curvature estimate has gone bad): steepest descent.
            memory.clear();
            p = x.g.iter().map(|g| -g).collect();
            slope = dot(&p, &x.g);
        }
        let longest = p.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let mut t = if longest > LBFGS_MAX_STEP { LBFGS_MAX_STEP / longest } else { 1.0 };
        let h0 = enthalpy(&x);
        let mut moved = 0.0;
        let mut ln_l = x.ln_l;
        let mut backtracks = 0;
        let next = loop {
            ln_l += move_by(m, state, &p, t - moved, c, ln_l)?;
            moved = t;
            let u = evaluate_energy(m, state);
            evals += 1;
            let y = point(state, &m.bx, c, u, ln_l);
            // Near the tolerance the sufficient decrease is below the rounding of Delta H
            // (U is a sum over every contact): a change inside that rounding counts as no
            // increase, and the gradient, not H, then decides convergence.
            let h1 = enthalpy(&y);
            let rounding = ROUNDING * (h0.abs() + h1.abs() + x.energy.abs() + y.energy.abs());
            if h1 - h0 <= ARMIJO * t * slope + rounding {
                break Some(y);
            }
            backtracks += 1;
            if backtracks > MAX_BACKTRACKS {
                break None;
            }
            t *= BACKTRACK;
        };
        let Some(next) = next else {
            // No decrease along p to rounding: go back and restart from steepest descent.
            ln_l += move_by(m, state, &p, -moved, c, ln_l)?;
            let u = evaluate_energy(m, state);
            evals += 1;
            x = point(state, &m.bx, c, u, ln_l);
            restarts_in_a_row += 1;
            if restarts_in_a_row > 1 || memory.is_empty() {
                return Err(not_converged("L-BFGS (line search)", &x, evals));
            }
            memory.clear();
            continue;
        };
        restarts_in_a_row = 0;
        let s: Vec<f64> = p.iter().map(|p| p * t).collect();
        let y: Vec<f64> = next.g.iter().zip(&x.g).map(|(a, b)| a - b).collect();
        let sy = dot(&s, &y);
        // Keep only pairs of positive curvature, which keep H positive definite.
        if sy > 0.0 {
            if memory.len() == LBFGS_MEMORY {
                memory.pop_front();
            }
            memory.push_back(Pair { s, y, rho: 1.0 / sy });
        }
        x = next;
    }
    let sums = forces::compute::<true>(state, m.nl, &m.field.reading(), &mut m.per);
    let obs = Observables::from_sums(state, &sums, 1.0);
    Ok(FireReport {
        iterations: evals,
        force_evaluations: evals + 1,
        fmax: x.fmax2.sqrt(),
        energy: obs.energy,
        pressure: obs.pressure_el,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The two-loop recursion against the dense BFGS update H <- (I - rho s y^T) H
    /// (I - rho y s^T) + rho s s^T from H_0 = gamma I (Nocedal & Wright, eq. 6.17), on pairs
    /// of a random quadratic (y = A s, A symmetric positive definite), at odd lengths so that
    /// the partial sums' tails are exercised; and the secant equation H y = s of the newest
    /// pair.
    #[test]
    fn two_loop_recursion_is_the_dense_bfgs_inverse_hessian() {
        let mut seed = 7u64;
        let mut rnd = move || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for n in [1usize, 7, 13] {
            let b: Vec<Vec<f64>> = (0..n).map(|_| (0..n).map(|_| rnd()).collect()).collect();
            // A = B B^T + I.
            let a: Vec<Vec<f64>> = (0..n)
                .map(|i| {
                    (0..n)
                        .map(|j| (0..n).map(|k| b[i][k] * b[j][k]).sum::<f64>() + f64::from(i == j))
                        .collect()
                })
                .collect();
            let mut memory = VecDeque::new();
            for _ in 0..4 {
                let s: Vec<f64> = (0..n).map(|_| rnd()).collect();
                let y: Vec<f64> = (0..n).map(|i| (0..n).map(|j| a[i][j] * s[j]).sum()).collect();
                let rho = 1.0 / dot(&s, &y);
                memory.push_back(Pair { s, y, rho });
            }
            let newest = memory.back().unwrap();
            let gamma = 1.0 / (newest.rho * dot(&newest.y, &newest.y));
            let mut h: Vec<Vec<f64>> =
                (0..n).map(|i| (0..n).map(|j| gamma * f64::from(i == j)).collect()).collect();
            for p in &memory {
                // V = I - rho y s^T; H <- V^T H V + rho s s^T.
                let v: Vec<Vec<f64>> = (0..n)
                    .map(|i| (0..n).map(|j| f64::from(i == j) - p.rho * p.y[i] * p.s[j]).collect())
                    .collect();
                let hv: Vec<Vec<f64>> = (0..n)
                    .map(|i| (0..n).map(|j| (0..n).map(|k| h[i][k] * v[k][j]).sum()).collect())
                    .collect();
                h = (0..n)
                    .map(|i| {
                        (0..n)
                            .map(|j| {
                                (0..n).map(|k| v[k][i] * hv[k][j]).sum::<f64>()
                                    + p.rho * p.s[i] * p.s[j]
                            })
                            .collect()
                    })
                    .collect();
            }
            let g: Vec<f64> = (0..n).map(|_| rnd()).collect();
            let p = direction(&memory, &g);
            for i in 0..n {
                let want: f64 = -(0..n).map(|j| h[i][j] * g[j]).sum::<f64>();
                assert!(
                    (p[i] - want).abs() < 1e-10 * (1.0 + want.abs()),
                    "n {n}, {i}: {} vs {want}",
                    p[i]
                );
            }
            let p = direction(&memory, &newest.y);
            for (i, (p, s)) in p.iter().zip(&newest.s).enumerate() {
                assert!((p + s).abs() < 1e-10, "secant, n {n}, {i}");
            }
        }
    }
}
