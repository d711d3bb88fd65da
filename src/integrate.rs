//! Time integration under simple shear: velocity Verlet on peculiar velocities with the affine
//! shift each step (docs/model.md §3.5; Saitoh & Mizuno 2016's "affine shift + integrate" scheme).
//!
//! Per step: (1) half kick u += dt F / 2m; (2) affine shift x += dgamma (y - L/2) and
//! gamma += dgamma; (3) drift r += dt u; then (4) forces from half-step velocities, done by the
//! caller, and (5) the second half kick. In SLLOD mode (docs/model.md §3.2) the term -gammadot u_y e_x is
//! added, split symmetrically over the two half kicks.

use crate::neighbor::{max_length_squared, max_separation_squared, NeighborList};
use crate::parallel::{block_bounds, parallel_blocks, split_at};
use crate::state::State;
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Particles per tile of the integrator's passes (4 arrays x 128 x 24 B = 12 KiB, in L1).
const TILE: usize = 128;

/// Paper's bound Delta t <= 0.1 t0 (docs/model.md §3.1).
pub const DEFAULT_MAX_DT: f64 = 0.1;
/// Paper's bound Delta gamma <= 1e-6 (docs/model.md §3.1).
pub const DEFAULT_MAX_STRAIN_STEP: f64 = 1e-6;

/// Equation of motion for the peculiar velocity (ambiguity A6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Dynamics {
    /// m du/dt = F (the paper's scheme).
    Paper,
    /// m du/dt = F - m gammadot u_y e_x (SLLOD; lab-frame Newton at constant rate).
    Sllod,
}

/// Step schedule Delta t = min(max_dt, max_strain_step / rate), Delta gamma = rate Delta t
/// (docs/model.md §3.6, §13).
pub fn step_schedule(rate: f64, max_dt: f64, max_strain_step: f64) -> (f64, f64) {
    let dt = if rate > 0.0 { max_dt.min(max_strain_step / rate) } else { max_dt };
    (dt, rate * dt)
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct ShearIntegrator {
    pub dt: f64,
    pub rate: f64,
    pub mass: f64,
    pub dynamics: Dynamics,
}

impl ShearIntegrator {
    pub fn dgamma(&self) -> f64 {
        self.rate * self.dt
    }

    /// Steps (1)–(3); the strain is set to gamma_0 + step * dgamma so it carries no
    /// accumulated round-off. Records displacements in the neighbour list. Large systems run
    /// in the force loop's blocks, so each thread keeps touching the same particles.
    pub fn first_half(&self, state: &mut State, nl: &mut NeighborList, strain0: f64) {
        self.kick_and_first_half::<false>(state, nl, strain0);
    }

    /// Step (5) of the last step, then steps (1)–(3) of the next, in one pass: the same
    /// arithmetic as [`Self::second_half`] followed by [`Self::first_half`], for steps whose
    /// full-step velocities nobody observes.
    pub fn second_and_first_half(&self, state: &mut State, nl: &mut NeighborList, strain0: f64) {
        self.kick_and_first_half::<true>(state, nl, strain0);
    }

    fn kick_and_first_half<const FINISH: bool>(
        &self,
        state: &mut State,
        nl: &mut NeighborList,
        strain0: f64,
    ) {
        if !state.mass.is_empty() {
            return self.kick_and_first_half_per_mass::<FINISH>(state, nl, strain0);
        }
        let h = 0.5 * self.dt / self.mass;
        let dg = self.dgamma();
        let half_sllod = 0.5 * self.dt * self.rate;
        let y0 = 0.5 * state.space.l;
        let dt = self.dt;
        let sllod = self.dynamics == Dynamics::Sllod;
        // The largest displacement since the inner list's refresh too, from its reference
        // displacements (empty when there is no inner list), while d is in cache.
        let since = |d: &[DVec3], r: &[DVec3]| max_separation_squared(d, r).to_bits();
        let one = |(((p, u), (f, d)), r): BlockRefs| -> (f64, u64) {
            crate::isa::hot(
                #[inline(always)]
                move || {
                    if sllod {
                        for ((p, u), (f, d)) in
                            p.iter_mut().zip(u.iter_mut()).zip(f.iter().zip(d.iter_mut()))
                        {
                            if FINISH {
                                *u += *f * h;
                                u.x -= half_sllod * u.y;
                            }
                            *u += *f * h;
                            u.x -= half_sllod * u.y;
                            p.x += dg * (p.y - y0);
                            let step = *u * dt;
                            *p += step;
                            *d += step;
                        }
                        return (max_length_squared(d), since(d, r));
                    }
                    // The same arithmetic in the same order per particle, as three passes over each
                    // tile of TILE particles (small enough to stay in L1 between them): the affine
                    // shift (from the pre-drift y), kick and drift over the flat components, which
                    // vectorise (3-vectors do not fill SIMD lanes), and the largest displacement.
                    let (mut max_bits, mut since_bits) = (0u64, 0u64);
                    let tiles = p
                        .chunks_mut(TILE)
                        .zip(u.chunks_mut(TILE))
                        .zip(f.chunks(TILE).zip(d.chunks_mut(TILE)));
                    for (k, ((p, u), (f, d))) in tiles.enumerate() {
                        for p in p.iter_mut() {
                            p.x += dg * (p.y - y0);
                        }
                        let pf: &mut [f64] = bytemuck::cast_slice_mut(p);
                        let uf: &mut [f64] = bytemuck::cast_slice_mut(u);
                        let df: &mut [f64] = bytemuck::cast_slice_mut(d);
                        let ff: &[f64] = bytemuck::cast_slice(f);
                        for (((p, u), f), d) in pf.iter_mut().zip(uf.iter_mut()).zip(ff).zip(df) {
                            if FINISH {
                                *u += *f * h;
                            }
                            *u += *f * h;
                            let step = *u * dt;
                            *p += step;
                            *d += step;
                        }
                        // (Bit patterns order as the values here, NaN above all.)
                        max_bits = max_bits.max(max_length_squared(d).to_bits());
                        if !r.is_empty() {
                            since_bits = since_bits.max(since(d, &r[k * TILE..k * TILE + d.len()]));
                        }
                    }
                    (f64::from_bits(max_bits), since_bits)
                },
            )
        };
        let cuts = block_bounds(state.len(), parallel_blocks(state.len()));
        let force = &state.force;
        let (disp, reference) = nl.displacements();
        let inner = !reference.is_empty();
        let parts = split_at(&mut state.pos, cuts.iter().copied())
            .into_iter()
            .zip(split_at(&mut state.vel, cuts.iter().copied()))
            .zip(
                cuts.windows(2)
                    .map(|w| &force[w[0]..w[1]])
                    .zip(split_at(disp, cuts.iter().copied())),
            )
            .zip(cuts.windows(2).map(|w| reference.get(w[0]..w[1]).unwrap_or(&[])));
        let per: Vec<(f64, u64)> = if cuts.len() > 2 {
            parts.collect::<Vec<_>>().into_par_iter().map(one).collect()
        } else {
            parts.map(one).collect()
        };
        let max2 = per.iter().map(|m| m.0.to_bits()).max().map_or(0.0, f64::from_bits);
        nl.note_displacement(max2.sqrt());
        if inner {
            let since2 = per.iter().map(|m| m.1).max().map_or(0.0, f64::from_bits);
            nl.note_near_displacement(since2.sqrt());
        }
        kick_rotations(state, self.dt, self.mass, if FINISH { 2 } else { 1 });
        state.step += 1;
        state.space.strain = strain0 + state.step as f64 * dg;
    }

    /// Steps (1)–(3) with a mass per particle (`system.masses = "volume"`, docs/model.md §1.1):
    /// the same arithmetic per particle with h_i = dt / 2 m_i, in one serial pass; the paper's
    /// equal masses keep the blocked, vectorised path above.
    fn kick_and_first_half_per_mass<const FINISH: bool>(
        &self,
        state: &mut State,
        nl: &mut NeighborList,
        strain0: f64,
    ) {
        let (dt, dg) = (self.dt, self.dgamma());
        let half_sllod = 0.5 * dt * self.rate;
        let y0 = 0.5 * state.space.l;
        let sllod = self.dynamics == Dynamics::Sllod;
        let (disp, reference) = nl.displacements();
        let kicks = if FINISH { 2 } else { 1 };
        let each = state.pos.iter_mut().zip(state.vel.iter_mut()).zip(&state.force);
        for (((p, u), &f), (d, &m)) in each.zip(disp.iter_mut().zip(&state.mass)) {
            let h = 0.5 * dt / m;
            for _ in 0..kicks {
                *u += f * h;
                if sllod {
                    u.x -= half_sllod * u.y;
                }
            }
            p.x += dg * (p.y - y0);
            let step = *u * dt;
            *p += step;
            *d += step;
        }
        let max2 = max_length_squared(disp);
        let since2 = (!reference.is_empty()).then(|| max_separation_squared(disp, reference));
        nl.note_displacement(max2.sqrt());
        if let Some(since2) = since2 {
            nl.note_near_displacement(since2.sqrt());
        }
        kick_rotations(state, self.dt, self.mass, kicks);
        state.step += 1;
        state.space.strain = strain0 + state.step as f64 * dg;
    }

    /// Step (5).
    pub fn second_half(&self, state: &mut State) {
        let half_sllod = 0.5 * self.dt * self.rate;
        let sllod = self.dynamics == Dynamics::Sllod;
        if !state.mass.is_empty() {
            for (u, (f, m)) in state.vel.iter_mut().zip(state.force.iter().zip(&state.mass)) {
                *u += *f * (0.5 * self.dt / m);
                if sllod {
                    u.x -= half_sllod * u.y;
                }
            }
            kick_rotations(state, self.dt, self.mass, 1);
            return;
        }
        let h = 0.5 * self.dt / self.mass;
        let one = |(u, f): (&mut [DVec3], &[DVec3])| {
            crate::isa::hot(
                #[inline(always)]
                move || {
                    for (u, f) in u.iter_mut().zip(f) {
                        *u += *f * h;
                        if sllod {
                            u.x -= half_sllod * u.y;
                        }
                    }
                },
            )
        };
        let cuts = block_bounds(state.len(), parallel_blocks(state.len()));
        let force = &state.force;
        let parts = split_at(&mut state.vel, cuts.iter().copied())
            .into_iter()
            .zip(cuts.windows(2).map(|w| &force[w[0]..w[1]]));
        if cuts.len() > 2 {
            parts.collect::<Vec<_>>().into_par_iter().for_each(one);
        } else {
            parts.for_each(one);
        }
        kick_rotations(state, self.dt, self.mass, 1);
    }
}

/// `kicks` half kicks of the angular velocities, omega += dt tau / (2 I_i) each, with the
/// torques of the last evaluation (frictional states only; docs/model.md §2.2). Spheres need
/// no orientation, so velocity Verlet for omega is these kicks alone.
///
/// Elementwise, so it runs in the force loop's blocks on threads with the same bits. Disks
/// (2D) rotate about z with I = m R^2 / 2; their torques lie along z.
fn kick_rotations(state: &mut State, dt: f64, mass: f64, kicks: u32) {
    if state.omega.is_empty() {
        return;
    }
    // The moment of inertia as a function item, not a pointer: one loop for each, inlined.
    if state.space.is_planar() {
        kick_rotations_with(state, dt, mass, kicks, crate::friction::inertia_2d);
    } else {
        kick_rotations_with(state, dt, mass, kicks, crate::friction::inertia);
    }
}

/// [`kick_rotations`] with the moment of inertia `inertia(m, R)`.
fn kick_rotations_with(
    state: &mut State,
    dt: f64,
    mass: f64,
    kicks: u32,
    inertia: impl Fn(f64, f64) -> f64 + Sync,
) {
    let (masses, torque, radius) = (&state.mass, &state.torque, &state.radius);
    let one = |(w, lo): (&mut [DVec3], usize)| {
        for (k, w) in w.iter_mut().enumerate() {
            let i = lo + k;
            let m = if masses.is_empty() { mass } else { masses[i] };
            let h = 0.5 * dt / inertia(m, radius[i]);
            for _ in 0..kicks {
                *w += torque[i] * h;
            }
        }
    };
    let cuts = block_bounds(state.omega.len(), parallel_blocks(state.omega.len()));
    let parts =
        split_at(&mut state.omega, cuts.iter().copied()).into_iter().zip(cuts.iter().copied());
    if cuts.len() > 2 {
        parts.collect::<Vec<_>>().into_par_iter().for_each(one);
    } else {
        parts.for_each(one);
    }
}

/// A block's positions, velocities, forces and displacements since the last list build, and
/// the displacements at the inner list's refresh (empty without one).
type BlockRefs<'a> =
    (((&'a mut [DVec3], &'a mut [DVec3]), (&'a [DVec3], &'a mut [DVec3])), &'a [DVec3]);
