//! Energy minimisation at fixed box and strain: FIRE (Bitzek et al., PRL 97, 170201 (2006);
//! docs/model.md §5.1) and FIRE 2.0 (Guénolé et al., Comput. Mater. Sci. 175, 109584 (2020); docs/model.md §5.2).
//!
//! The minimiser follows the elastic force -dU/dr only (no dashpot) with unit fictitious mass.
//! Its velocities live in `state.vel`, so that the neighbour list's re-sorting carries them
//! along; they are zeroed on exit.
//!
//! With friction (docs/model.md §2.2) the rotations are degrees of freedom too, in arc
//! length R theta so that they share the translational units: velocity R omega, force
//! tau / R, unit mass (so d omega/dt = tau / R^2); the tangential springs' history advances by
//! each iteration's drift, and the Coulomb slider acts as in the dynamics.

use crate::contact::SpringDashpot;
use crate::error::Error;
use crate::forces::{self, ForceField, Scratch};
use crate::neighbor::{max_length_squared, NeighborList};
use crate::observe::Observables;
use crate::state::State;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::ops::{Add, Mul};
use std::sync::atomic::{AtomicBool, Ordering};

mod lbfgs;
pub use lbfgs::{LBFGS_MAX_STEP, LBFGS_MEMORY};

/// Convergence tolerance on max_i |F_i| (the paper's AQS criterion, units k d; docs/model.md §4.1).
pub const DEFAULT_FORCE_TOL: f64 = 1e-9;
/// Iteration cap (docs/model.md §5.1).
pub const DEFAULT_MAX_ITER: u64 = 10_000_000;
/// Initial FIRE time step (ambiguity A15).
pub const DEFAULT_DT_START: f64 = 0.01;
/// Largest FIRE time step. Spec A15 recommends 0.1 as safe; the velocity-Verlet bound of these
/// contacts is 2/omega_max ~ 0.5 (docs/model.md §5.1). Measured (`softshear bench --sections fire`:
/// random N = 1000, phi = 0.65 packings to max|F| < 1e-9, median force evaluations): 50147 at
/// 0.1, 13784 at 0.3, 10158 at 0.4, 9776 at 0.45, 11647 at 0.5 (past the bound). In the
/// jamming-point protocol (N = 1000, P_t = 1e-5, first 50 AQS steps of one sample) 0.4 takes
/// 5.9e4 iterations per step against 9.4e4 at 0.3 and 6.8e4 at 0.5, and at N = 256 over 20
/// samples it gives the same phi_J as 0.3 within the standard error (README, "Measured
/// jamming point"). 0.4 keeps a margin below the bound.
pub const DEFAULT_DT_MAX: f64 = 0.4;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FireVariant {
    /// Bitzek 2006: velocity Verlet, N_min = 5, alpha_start = 0.1.
    Fire,
    /// Guénolé 2020: semi-implicit Euler, half step back, initial delay, N_delay = 20,
    /// alpha_start = 0.25 (LAMMPS `min_style fire` defaults).
    Fire2,
    /// Not a FIRE: L-BFGS with m = 10 and a backtracking line search (docs/model.md §5.3),
    /// to the same tolerance and iteration cap (counted in force evaluations). Frictionless
    /// states only (friction has no energy to search along).
    Lbfgs,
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

impl FireParams {
    /// The time steps in the units the minimiser integrates in: `fire.dt_start` and
    /// `fire.dt_max` are in units of the contact time sqrt(m_f / k) (unit fictitious mass,
    /// docs/model.md §5.1), so that a stiffer contact keeps the same stability margin (with
    /// k = 10 the fixed 0.4 sat past the velocity-Verlet bound and FIRE never converged).
    /// At k = 1, the paper's unit, the factor is exactly 1 and the bits are unchanged.
    pub fn in_contact_time(&self, stiffness: f64) -> Self {
        let t = (1.0 / stiffness).sqrt();
        Self { dt_start: self.dt_start * t, dt_max: self.dt_max * t, ..*self }
    }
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
            FireVariant::Fire | FireVariant::Lbfgs => Constants {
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
    /// Elastic pressure at the end.
    pub pressure: f64,
}

/// Pressure control for [`fire_at_pressure`]: minimise the enthalpy H = U + P_t V over the
/// particle positions and epsilon = ln L (docs/model.md §4.3 (a)).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PressureTarget {
    /// P_t (k/d).
    pub pressure: f64,
    /// Converged when |P - P_t| < tolerance * P_t (docs/model.md §4.3: 1e-3).
    pub tolerance: f64,
    /// The box coordinate's scale as a multiple of sqrt(V) ([`box_scale`]; 1 in checkpoints
    /// written before it existed).
    #[serde(default = "one")]
    pub box_scale: f64,
}

fn one() -> f64 {
    1.0
}

/// The box coordinate's scale factor: 1, c = sqrt(V) (see [`box_scale`]). A first look
/// (the minimiser study, docs/performance.md §5.1; one N = 256 sample, its first 20 AQS steps at P_t = 1e-5) counted 2.74e4 FIRE
/// iterations per step at 1, 2.42e4 at 2, 1.79e4 at 3, 1.80e4 at 4 and 3.00e4 at 10, while 0.1
/// and 0.3 failed to converge. Over 4 samples x 100 AQS steps (session 10) 3 gave 2.19e4
/// iterations per step against 2.07e4 at 1, within the samples' spread, so the default stays.
pub const DEFAULT_BOX_SCALE: f64 = 1.0;

/// Minimise the elastic energy of `state` at fixed box and strain to max|F_i| < force_tol.
pub fn fire(
    state: &mut State,
    nl: &mut NeighborList,
    law: &SpringDashpot,
    params: &FireParams,
) -> Result<FireReport, Error> {
    minimise(state, nl, law, params, None, None)
}

/// How a caller watches a long minimisation: a stop flag (a signal), checked every
/// [`STOP_CHECK`] iterations, and a report of (iterations, max|F|) every [`REPORT_EVERY`].
pub struct Watch<'a> {
    pub stop: &'a AtomicBool,
    pub report: &'a mut (dyn FnMut(u64, f64) + Send),
}

/// Iterations between progress reports of a watched minimisation.
pub const REPORT_EVERY: u64 = 4096;

/// [`fire`] under `watch`: it gives up with [`Error::Interrupted`] once the stop flag is set,
/// and is otherwise the same, bit for bit.
pub fn fire_watched(
    state: &mut State,
    nl: &mut NeighborList,
    law: &SpringDashpot,
    params: &FireParams,
    watch: Watch,
) -> Result<FireReport, Error> {
    minimise(state, nl, law, params, None, Some(watch))
}

/// Iterations between checks of the stop flag (about a millisecond at N = 1000).
pub const STOP_CHECK: u64 = 64;

/// Minimise the enthalpy U + P_t V at fixed strain, the box edge free (isotropic rescaling of
/// L, positions and the Lees-Edwards offset), to max|F_i| < force_tol together with
/// |P - P_t| < tolerance P_t.
///
/// The box degree of freedom is x_b = c ln L with c = sqrt(V) ([`box_scale`]), whose
/// generalised force is F_b = -dH/dx_b = 3V (P - P_t) / c (P the elastic virial pressure), so
/// FIRE's global mixing treats it as one more stiff coordinate (the balance ASE's
/// ExpCellFilter strikes by scaling the cell degrees of freedom).
pub fn fire_at_pressure(
    state: &mut State,
    nl: &mut NeighborList,
    law: &SpringDashpot,
    params: &FireParams,
    target: &PressureTarget,
) -> Result<FireReport, Error> {
    minimise(state, nl, law, params, Some(*target), None)
}

/// [`fire_at_pressure`] that gives up with [`Error::Interrupted`] once `stop` is set.
pub fn fire_at_pressure_or_stop(
    state: &mut State,
    nl: &mut NeighborList,
    law: &SpringDashpot,
    params: &FireParams,
    target: &PressureTarget,
    stop: &AtomicBool,
) -> Result<FireReport, Error> {
    let mut quiet = |_: u64, _: f64| {};
    minimise(state, nl, law, params, Some(*target), Some(Watch { stop, report: &mut quiet }))
}

/// c in x_b = c ln L, times `factor` (`jamming.box_scale`). The enthalpy's curvature along x_b
/// is about 9 V phi K / c^2 (K = dP/dphi, of order 0.5 k/d near jamming), so c = sqrt(V)
/// makes the box mode as stiff as a particle mode and FIRE's common time step suits both.
fn box_scale(state: &State, factor: f64) -> f64 {
    factor * state.space.volume().sqrt()
}

/// The box degree of freedom of the pressure-controlled minimiser.
struct BoxDof {
    target: PressureTarget,
    v: f64,
    f: f64,
    pressure: f64,
}

impl BoxDof {
    fn converged(&self) -> bool {
        (self.pressure - self.target.pressure).abs() < self.target.tolerance * self.target.pressure
    }
}

/// Forces (and, under pressure control, the box force) at the current configuration.
fn evaluate(
    state: &mut State,
    nl: &NeighborList,
    field: &ForceField,
    per: &mut Scratch,
    bx: &mut Option<BoxDof>,
) {
    match bx {
        None => {
            forces::compute::<false>(state, nl, field, per);
        }
        Some(b) => {
            let virial = forces::compute_virial(state, nl, field, per);
            // P = W / (d V) and the enthalpy's force on ln L, d V (P - P_t) (d = 3, or 2 in 2D).
            let (v, d) = (state.space.volume(), state.space.dims());
            b.pressure = virial / (d * v);
            b.f = d * v * (b.pressure - b.target.pressure) / box_scale(state, b.target.box_scale);
        }
    }
}

/// Forces, U and (under pressure control) the pressure at the current configuration: what
/// L-BFGS's line search needs. Returns U.
fn evaluate_energy(m: &mut Minimiser, state: &mut State) -> f64 {
    let sums = forces::compute_energy(state, m.nl, &m.field, &mut m.per);
    if let Some(b) = m.bx.as_mut() {
        b.pressure = sums.virial_el / (state.space.dims() * state.space.volume());
    }
    sums.energy
}

/// [`minimise_here`], with the other workers kept awake when the loop runs in blocks
/// ([`crate::parallel::with_workers_awake`]).
fn minimise(
    state: &mut State,
    nl: &mut NeighborList,
    law: &SpringDashpot,
    params: &FireParams,
    target: Option<PressureTarget>,
    watch: Option<Watch>,
) -> Result<FireReport, Error> {
    let n = state.len();
    crate::parallel::with_workers_awake(n, || minimise_here(state, nl, law, params, target, watch))
}

/// Where a minimisation stands between iterations (jax-md's `FireState`): the step, the
/// mixing parameter, the counters of the step control, and the norms of the last evaluation.
struct FireState {
    dt: f64,
    alpha: f64,
    n_pos: u32,
    n_neg: u32,
    /// The FIRE 2006 velocity update pending from the last iteration.
    turn: Turn,
    iter: u64,
    evals: u64,
    norms: Norms,
}

/// What every iteration works with besides the particles.
struct Minimiser<'a> {
    nl: &'a mut NeighborList,
    field: ForceField,
    per: Scratch,
    bx: Option<BoxDof>,
    c: Constants,
    params: &'a FireParams,
    what: &'static str,
}

impl Minimiser<'_> {
    fn evaluate(&mut self, state: &mut State) {
        evaluate(state, self.nl, &self.field, &mut self.per, &mut self.bx);
    }

    fn not_converged(&self, what: String, s: &FireState) -> Error {
        Error::NotConverged {
            what,
            fmax: s.norms.fmax2.sqrt(),
            iterations: s.iter,
            tol: self.params.force_tol,
        }
    }
}

/// One FIRE 2006 iteration (docs/model.md §5.1): the velocity-Verlet MD step, then the mixing
/// and step control, in two passes over the particles: the last step's mixing (or zeroing),
/// the half kick, the drift and the box rescaling before the force evaluation; the second
/// half kick and the norms after it. The arithmetic is that of §5.1 in its order.
fn step_fire(m: &mut Minimiser, state: &mut State, s: &mut FireState) -> Result<(), Error> {
    let h = 0.5 * s.dt;
    kick_and_drift(state, m.nl, &mut m.bx, s.turn, h, s.dt);
    m.nl.update(state)?;
    // (Frictional contacts advance their history by this drift; dt is unused otherwise.)
    m.field.dt = s.dt;
    m.evaluate(state);
    s.evals += 1;
    s.norms = kick_and_norms(state, &mut m.bx, h);
    if s.norms.power > 0.0 {
        s.turn = Turn::mixing(s.alpha, &s.norms);
        s.n_pos += 1;
        if s.n_pos > m.c.n_delay {
            s.dt = (s.dt * m.c.f_inc).min(m.params.dt_max);
            s.alpha *= m.c.f_alpha;
        }
    } else {
        s.turn = Turn::Stop;
        s.dt *= m.c.f_dec;
        s.alpha = m.c.alpha_start;
        s.n_pos = 0;
    }
    Ok(())
}

/// One FIRE 2.0 iteration (docs/model.md §5.2): step control on the last power (with the
/// initial delay and the half step back when uphill), semi-implicit Euler, mixing after the
/// velocity update.
fn step_fire2(m: &mut Minimiser, state: &mut State, s: &mut FireState) -> Result<(), Error> {
    let c = &m.c;
    if s.norms.power > 0.0 {
        s.n_pos += 1;
        s.n_neg = 0;
        if s.n_pos > c.n_delay {
            s.dt = (s.dt * c.f_inc).min(m.params.dt_max);
            s.alpha *= c.f_alpha;
        }
    } else {
        s.n_pos = 0;
        s.n_neg += 1;
        if s.n_neg > c.max_uphill {
            return Err(m.not_converged(format!("{} 2.0 (too many uphill steps)", m.what), s));
        }
        if s.iter >= c.n_delay as u64 {
            if s.dt * c.f_dec >= c.dt_min_factor * m.params.dt_start {
                s.dt *= c.f_dec;
            }
            s.alpha = c.alpha_start;
        }
        drift(state, m.nl, &mut m.bx, -0.5 * s.dt);
        zero(state, &mut m.bx);
    }
    kick(state, &mut m.bx, s.dt);
    let n = Norms::of(state, &m.bx);
    mix(state, &mut m.bx, s.alpha, &n);
    drift(state, m.nl, &mut m.bx, s.dt);
    m.nl.update(state)?;
    m.evaluate(state);
    s.evals += 1;
    s.norms = Norms::of(state, &m.bx);
    Ok(())
}

fn minimise_here(
    state: &mut State,
    nl: &mut NeighborList,
    law: &SpringDashpot,
    params: &FireParams,
    target: Option<PressureTarget>,
    mut watch: Option<Watch>,
) -> Result<FireReport, Error> {
    // A non-finite coordinate has no contacts (every distance test fails), so the rest would
    // relax around it and the state pass as a minimum.
    if let Some(i) = state.pos.iter().position(|p| !p.is_finite()) {
        return Err(Error::Blowup {
            step: state.step,
            strain: state.space.strain,
            what: format!("non-finite position of particle {i} at the start of a minimisation"),
        });
    }
    let params = &params.in_contact_time(law.stiffness);
    let bx = target.map(|target| BoxDof { target, v: 0.0, f: 0.0, pressure: 0.0 });
    let what = if bx.is_some() { "pressure-controlled FIRE" } else { "FIRE" };
    let c = params.variant.constants();
    if law.tangential().is_some() {
        let why = match params.variant {
            FireVariant::Fire => None,
            FireVariant::Fire2 => {
                Some("its half step back would leave the tangential history behind")
            }
            FireVariant::Lbfgs => Some("a frictional packing has no energy for its line search"),
        };
        if let Some(why) = why {
            let v = format!("{:?}", params.variant).to_lowercase();
            return Err(Error::Config(format!(
                "fire.variant = {v} with contact.friction > 0: not supported ({why}); use fire"
            )));
        }
        state.enable_rotations();
    }
    let field = ForceField::undamped(*law);
    let mut m = Minimiser { nl, field, per: Scratch::default(), bx, c, params, what };
    zero(state, &mut m.bx);
    if params.variant == FireVariant::Lbfgs {
        return lbfgs::minimise(&mut m, state, params, &mut watch);
    }
    m.evaluate(state);
    let norms = Norms::of(state, &m.bx);
    let mut s = FireState {
        dt: params.dt_start,
        alpha: m.c.alpha_start,
        n_pos: 0,
        n_neg: 0,
        turn: Turn::Stop,
        iter: 0,
        evals: 1,
        norms,
    };
    let tol2 = params.force_tol * params.force_tol;
    while !(s.norms.fmax2 < tol2 && m.bx.as_ref().is_none_or(|b| b.converged())) {
        if s.iter >= params.max_iter {
            return Err(m.not_converged(what.into(), &s));
        }
        if let Some(w) = watch.as_mut().filter(|_| s.iter.is_multiple_of(STOP_CHECK)) {
            if w.stop.load(Ordering::Relaxed) {
                return Err(Error::Interrupted { step: state.step });
            }
            if s.iter.is_multiple_of(REPORT_EVERY) {
                (w.report)(s.iter, s.norms.fmax2.sqrt());
            }
        }
        match params.variant {
            FireVariant::Fire => step_fire(&mut m, state, &mut s)?,
            FireVariant::Fire2 => step_fire2(&mut m, state, &mut s)?,
            FireVariant::Lbfgs => unreachable!("L-BFGS returned above"),
        }
        s.iter += 1;
    }
    zero(state, &mut m.bx);
    let sums = forces::compute::<true>(state, m.nl, &m.field.reading(), &mut m.per);
    let obs = Observables::from_sums(state, &sums, 1.0);
    Ok(FireReport {
        iterations: s.iter,
        force_evaluations: s.evals + 1,
        fmax: s.norms.fmax2.sqrt(),
        energy: obs.energy,
        pressure: obs.pressure_el,
    })
}

/// max_i |F_i|^2, |F|, |v| and the power F . v over all degrees of freedom (the box one too).
struct Norms {
    fmax2: f64,
    f_norm: f64,
    v_norm: f64,
    power: f64,
}

impl Norms {
    fn of(state: &State, bx: &Option<BoxDof>) -> Self {
        let mut acc = NormSums::default();
        for (f, v) in state.force.iter().zip(&state.vel) {
            acc.add(*f, *v);
        }
        acc.add_rotations(state);
        acc.finish(bx)
    }
}

/// Running sums of [`Norms`] over the particles, in particle order.
#[derive(Default)]
struct NormSums {
    fmax2_bits: u64,
    f2: f64,
    v2: f64,
    power: f64,
}

impl NormSums {
    #[inline(always)]
    fn add(&mut self, f: DVec3, v: DVec3) {
        let a = f.length_squared();
        // The largest |F|^2 as the largest bit pattern (u64 order is f64 order for values
        // >= 0, with NaN above all): a NaN force keeps the minimisation from converging,
        // where f64::max would skip it. Kept as bits, so the loop-carried max stays in
        // the integer unit.
        self.fmax2_bits = self.fmax2_bits.max(a.to_bits());
        self.f2 += a;
        self.v2 += v.length_squared();
        self.power += f.dot(v);
    }

    /// The rotational degrees of freedom (frictional states), in arc length: force tau / R,
    /// velocity R omega.
    fn add_rotations(&mut self, state: &State) {
        for ((t, w), &r) in state.torque.iter().zip(&state.omega).zip(&state.radius) {
            self.add(*t / r, *w * r);
        }
    }

    /// Add the box degree of freedom, if any, and take the norms.
    fn finish(mut self, bx: &Option<BoxDof>) -> Norms {
        if let Some(b) = bx {
            self.f2 += b.f * b.f;
            self.v2 += b.v * b.v;
            self.power += b.f * b.v;
        }
        Norms {
            fmax2: f64::from_bits(self.fmax2_bits),
            f_norm: self.f2.sqrt(),
            v_norm: self.v2.sqrt(),
            power: self.power,
        }
    }
}

/// What FIRE 2006 does to the velocities after a step: mix them towards the force (power
/// F . v > 0), or stop (power <= 0).
#[derive(Clone, Copy)]
enum Turn {
    /// v <- keep v + toward F, i.e. (1 - alpha) v + alpha |v| F/|F|.
    Mix {
        keep: f64,
        toward: f64,
    },
    Stop,
}

impl Turn {
    fn mixing(alpha: f64, n: &Norms) -> Self {
        if n.f_norm == 0.0 {
            return Turn::Mix { keep: 1.0, toward: 0.0 };
        }
        Turn::Mix { keep: 1.0 - alpha, toward: alpha * n.v_norm / n.f_norm }
    }

    /// The updated velocity of one degree of freedom (a particle's, or the box's).
    #[inline(always)]
    fn apply<T>(self, v: T, f: T) -> T
    where
        T: Mul<f64, Output = T> + Add<Output = T> + Default,
    {
        match self {
            Turn::Mix { keep, toward } => v * keep + f * toward,
            Turn::Stop => T::default(),
        }
    }
}

/// The velocity update `turn`, the half kick v += h F and the drift r += dt v (with the box
/// degree of freedom and its rescaling), in one pass.
fn kick_and_drift(
    state: &mut State,
    nl: &mut NeighborList,
    bx: &mut Option<BoxDof>,
    turn: Turn,
    h: f64,
    dt: f64,
) {
    let lambda = bx.as_mut().map(|b| {
        b.v = turn.apply(b.v, b.f) + b.f * h;
        (b.v * dt / box_scale(state, b.target.box_scale)).exp()
    });
    // Component by component over the flat arrays, which vectorise (3-vectors do not fill
    // SIMD lanes); each component sees the same operations in the same order as before.
    let pf: &mut [f64] = bytemuck::cast_slice_mut(&mut state.pos);
    let vf: &mut [f64] = bytemuck::cast_slice_mut(&mut state.vel);
    let df: &mut [f64] = bytemuck::cast_slice_mut(&mut nl.disp);
    let ff: &[f64] = bytemuck::cast_slice(&state.force);
    for (((p, v), f), d) in pf.iter_mut().zip(vf.iter_mut()).zip(ff).zip(df.iter_mut()) {
        *v = turn.apply(*v, *f);
        *v += *f * h;
        let s = *v * dt;
        *p += s;
        *d += s;
        if let Some(l) = lambda {
            *p *= l;
        }
    }
    nl.note_displacement(max_length_squared(&nl.disp).sqrt());
    if let Some(l) = lambda {
        state.space.l *= l;
        nl.note_rescale(l);
    }
    kick_rotations(state, Some(turn), h);
}

/// The rotations' share of a FIRE step (frictional states): the velocity update `turn`, if
/// any, then the half kick omega += h tau / R^2 (unit mass in arc length).
fn kick_rotations(state: &mut State, turn: Option<Turn>, h: f64) {
    for ((w, t), &r) in state.omega.iter_mut().zip(&state.torque).zip(&state.radius) {
        let g = *t / (r * r);
        if let Some(turn) = turn {
            *w = turn.apply(*w, g);
        }
        *w += g * h;
    }
}

/// The half kick v += h F and the [`Norms`] after it, in one pass.
fn kick_and_norms(state: &mut State, bx: &mut Option<BoxDof>, h: f64) -> Norms {
    let mut acc = NormSums::default();
    for (v, f) in state.vel.iter_mut().zip(&state.force) {
        *v += *f * h;
        acc.add(*f, *v);
    }
    kick_rotations(state, None, h);
    acc.add_rotations(state);
    if let Some(b) = bx {
        b.v += b.f * h;
    }
    acc.finish(bx)
}

fn kick(state: &mut State, bx: &mut Option<BoxDof>, h: f64) {
    for (v, f) in state.vel.iter_mut().zip(&state.force) {
        *v += *f * h;
    }
    if let Some(b) = bx {
        b.v += b.f * h;
    }
}

fn drift(state: &mut State, nl: &mut NeighborList, bx: &mut Option<BoxDof>, dt: f64) {
    for ((p, v), d) in state.pos.iter_mut().zip(&state.vel).zip(nl.disp.iter_mut()) {
        let s = *v * dt;
        *p += s;
        *d += s;
    }
    nl.note_displacement(max_length_squared(&nl.disp).sqrt());
    if let Some(b) = bx {
        let d_ln_l = b.v * dt / box_scale(state, b.target.box_scale);
        rescale(state, nl, d_ln_l.exp());
    }
}

/// Isotropic rescaling L -> lambda L, r -> lambda r (and with them the Lees-Edwards offset;
/// the strain is unchanged), keeping the neighbour list valid (docs/model.md §4.3 step 3).
pub fn rescale(state: &mut State, nl: &mut NeighborList, lambda: f64) {
    state.space.l *= lambda;
    for p in state.pos.iter_mut() {
        *p *= lambda;
    }
    nl.note_rescale(lambda);
}

/// v <- (1 - alpha) v + alpha |v| F/|F|.
fn mix(state: &mut State, bx: &mut Option<BoxDof>, alpha: f64, n: &Norms) {
    if n.f_norm == 0.0 {
        return;
    }
    let b = alpha * n.v_norm / n.f_norm;
    for (v, f) in state.vel.iter_mut().zip(&state.force) {
        *v = *v * (1.0 - alpha) + *f * b;
    }
    if let Some(x) = bx {
        x.v = x.v * (1.0 - alpha) + x.f * b;
    }
}

fn zero(state: &mut State, bx: &mut Option<BoxDof>) {
    for v in state.vel.iter_mut().chain(state.omega.iter_mut()) {
        *v = DVec3::ZERO;
    }
    if let Some(b) = bx {
        b.v = 0.0;
    }
}
