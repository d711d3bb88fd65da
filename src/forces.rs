//! The one pair loop: contact forces from the neighbour list, fused with the per-particle and
//! global contact observables when they are wanted (HOOMD-style: the contact law is a small
//! evaluator inlined here). Each pair's sqrt and division are done once.
//!
//! Each pair of the half list adds its force to i and subtracts it from j (Newton's third
//! law, as LAMMPS with `newton on`), row after row. Particle p so receives its terms in one
//! canonical order: the rows before p ascending, then its own row.
//!
//! On several threads the particles are cut into contiguous blocks (cell order, so each is a
//! compact slab), one task each. A block first gives each of its particles the terms of its
//! *cross* pairs, those with the first member in an earlier block, in pair (= row) order
//! (listed once per list build, [`CrossPairs`]), evaluating them itself; then it scatters its own rows, re-evaluating (not writing) the pairs
//! that reach into later blocks. The rows of earlier blocks all precede the block's own rows,
//! so every particle still receives its terms in the canonical order, and the global sums are
//! reduced per row chunk in row order: the result has the same bits for any number of blocks,
//! hence for any thread count (the determinism contract). Cross pairs, a few per cent of all,
//! are evaluated twice; nothing is buffered.

use crate::contact::SpringDashpot;
use crate::neighbor::{unpack, CrossPairs, NeighborList, PairTable};
use crate::parallel::{parallel_blocks, split_at, Balance, CHUNK};
use crate::space::ImageShifts;
use crate::state::State;
use glam::DVec3;
use rayon::prelude::*;
use std::time::Instant;

/// Sums over the pairs in contact for one force evaluation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PairSums {
    /// sum f^el_x r_y over contacts i < j.
    pub fxry_el: f64,
    /// sum f^dis_x r_y over contacts i < j.
    pub fxry_dis: f64,
    /// sum f^el . r over contacts i < j.
    pub virial_el: f64,
    /// sum f^dis . r over contacts i < j.
    pub virial_dis: f64,
    /// sum (k/2) xi^2 over contacts i < j (the energy U).
    pub energy: f64,
    /// sum_i z_i (twice the number of contacts).
    pub contacts: u64,
    /// sum_i s_i^2 with s_i = sum_j f^el_x r_y (proportional to sigma_i).
    pub s2: f64,
    /// sum_i z_i^2.
    pub z2: u64,
    pub max_overlap: f64,
    /// Contacts at the Coulomb limit (frictional contacts only, docs/model.md §2.2).
    pub sliding: u64,
}

impl PairSums {
    fn add(mut self, o: &PairSums) -> Self {
        self.fxry_el += o.fxry_el;
        self.fxry_dis += o.fxry_dis;
        self.virial_el += o.virial_el;
        self.virial_dis += o.virial_dis;
        self.energy += o.energy;
        self.contacts += o.contacts;
        self.s2 += o.s2;
        self.z2 += o.z2;
        self.max_overlap = self.max_overlap.max(o.max_overlap);
        self.sliding += o.sliding;
        self
    }
}

/// The per-particle observables written by an observing evaluation.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    /// s_i = sum_j f^el_{ij,x} r_{ij,y}; sigma_i = -(N / 2V) s_i (paper, per-particle stress).
    pub s: Vec<f64>,
    /// Contact number z_i.
    pub z: Vec<u32>,
    /// Block bounds of the threaded loop.
    pub balance: Balance,
}

/// What a force evaluation needs besides positions: the law and the current shear rate
/// (for the affine part of the dashpot's relative velocity, docs/model.md §3.2).
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub struct ForceField {
    pub law: SpringDashpot,
    pub shear_rate: f64,
    /// Include the dashpot; off for minimisation, which follows the energy gradient only.
    pub damped: bool,
    /// Background drag zeta: F_i += -zeta u_i on the peculiar velocity when damped
    /// (docs/model.md §3.7); 0 in the paper, and in checkpoints written before it existed.
    #[serde(default)]
    pub drag: f64,
    /// The time step, by which a frictional contact's history advances (docs/model.md §2.2);
    /// 0 without friction (and absent from frictionless checkpoints).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub dt: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

impl ForceField {
    /// The contact law alone, undamped (what minimisation follows).
    pub fn undamped(law: SpringDashpot) -> Self {
        Self { law, shear_rate: 0.0, damped: false, drag: 0.0, dt: 0.0 }
    }

    /// The same field for an evaluation that must not advance the frictional history (an
    /// observation between steps, the start's evaluation).
    pub fn reading(self) -> Self {
        Self { dt: 0.0, ..self }
    }
}

/// A contact's observable terms.
#[derive(Clone, Copy, Debug, Default)]
struct Terms {
    /// f^el_x r_y.
    fxry_el: f64,
    fxry_dis: f64,
    /// f^el . r and f^dis . r.
    virial_el: f64,
    virial_dis: f64,
    energy: f64,
    xi: f64,
}

impl PairSums {
    #[inline(always)]
    fn absorb(&mut self, t: &Terms) {
        self.fxry_el += t.fxry_el;
        self.fxry_dis += t.fxry_dis;
        self.virial_el += t.virial_el;
        self.virial_dis += t.virial_dis;
        self.energy += t.energy;
        self.max_overlap = self.max_overlap.max(t.xi);
    }
}

/// What an evaluation accumulates besides the forces.
const FORCES: u8 = 0;
/// The elastic virial alone (what pressure-controlled FIRE needs at every iteration).
const VIRIAL: u8 = 1;
/// Every pair sum and the per-particle s_i, z_i.
const ALL: u8 = 2;
/// The elastic virial and the energy (what L-BFGS's line search needs at every evaluation).
const ENERGY: u8 = 3;

/// Compute forces into `state.force`. With `OBS`, also fill `scratch.s`, `scratch.z` and return
/// the pair sums. Runs in as many blocks as the thread pool has threads (one below
/// [`PARALLEL_MIN_PARTICLES`]); the bits do not depend on it.
pub fn compute<const OBS: bool>(
    state: &mut State,
    nl: &NeighborList,
    field: &ForceField,
    scratch: &mut Scratch,
) -> PairSums {
    compute_in_blocks::<OBS>(state, nl, field, scratch, parallel_blocks(state.len()))
}

/// Compute forces and return the elastic virial sum_{i<j} f^el_ij . r_ij alone, with the same
/// bits as `compute::<true>(..).virial_el` (same terms, same chunked order) at about the cost
/// of a plain force evaluation.
pub fn compute_virial(
    state: &mut State,
    nl: &NeighborList,
    field: &ForceField,
    scratch: &mut Scratch,
) -> f64 {
    evaluate::<VIRIAL>(state, nl, field, scratch, parallel_blocks(state.len())).virial_el
}

/// Compute forces and return the elastic virial and the energy (`virial_el` and `energy` of
/// the sums, the other fields zero), with the bits of `compute::<true>` for both.
pub fn compute_energy(
    state: &mut State,
    nl: &NeighborList,
    field: &ForceField,
    scratch: &mut Scratch,
) -> PairSums {
    evaluate::<ENERGY>(state, nl, field, scratch, parallel_blocks(state.len()))
}

/// [`compute`] with an explicit number of blocks (public so that tests can vary it).
#[doc(hidden)]
pub fn compute_in_blocks<const OBS: bool>(
    state: &mut State,
    nl: &NeighborList,
    field: &ForceField,
    scratch: &mut Scratch,
    blocks: usize,
) -> PairSums {
    if OBS {
        evaluate::<ALL>(state, nl, field, scratch, blocks)
    } else {
        evaluate::<FORCES>(state, nl, field, scratch, blocks)
    }
}

fn evaluate<const LEVEL: u8>(
    state: &mut State,
    nl: &NeighborList,
    field: &ForceField,
    scratch: &mut Scratch,
    blocks: usize,
) -> PairSums {
    if let Some(t) = field.law.tangential() {
        let sums = crate::friction::evaluate(state, nl, field, t, scratch, LEVEL == ALL);
        apply_drag(state, field);
        return sums;
    }
    let n = state.len();
    let bounds = scratch.balance.bounds(n, blocks);
    // Written only by observing evaluations; sized always so that every block has its share.
    scratch.s.resize(n, 0.0);
    scratch.z.resize(n, 0);
    let shifts = ImageShifts::new(&state.space, nl.offset_build, nl.strain_build);
    let mut force = std::mem::take(&mut state.force);
    let ctx = Pairs {
        pos: &state.pos,
        vel: &state.vel,
        radius: &state.radius,
        nl: nl.active(),
        shifts: &shifts,
        law: field.law,
        gd: if field.law.dashpot_affine { field.shear_rate } else { 0.0 },
    };
    let sums = if field.damped {
        ctx.run::<LEVEL, true>(&bounds, &mut force, scratch)
    } else {
        ctx.run::<LEVEL, false>(&bounds, &mut force, scratch)
    };
    state.force = force;
    apply_drag(state, field);
    sums
}

/// The background drag F_i -= zeta u_i (docs/model.md §3.7), with the half-step velocities,
/// as the dashpot uses them (§3.5).
fn apply_drag(state: &mut State, field: &ForceField) {
    if field.damped && field.drag != 0.0 {
        for (f, u) in state.force.iter_mut().zip(&state.vel) {
            *f -= *u * field.drag;
        }
    }
}

/// The pair evaluator.
#[derive(Clone, Copy)]
struct Pairs<'a> {
    pos: &'a [DVec3],
    vel: &'a [DVec3],
    radius: &'a [f64],
    /// The pairs to visit: the inner list (docs/model.md §3.4).
    nl: &'a PairTable,
    shifts: &'a ImageShifts,
    law: SpringDashpot,
    gd: f64,
}

/// One block's share of the outputs: its particles' forces, s_i and z_i.
type BlockOut<'a> = ((&'a mut [DVec3], &'a mut [f64]), &'a mut [u32]);

impl Pairs<'_> {
    /// The same evaluator with the per-particle slices cut to one length, so that the
    /// optimiser checks a neighbour index once for all of them (the hot loop's bounds checks
    /// cost about 7 % of a step at N = 1000).
    fn one_length(&self) -> Self {
        let n = self.pos.len();
        Self { pos: &self.pos[..n], vel: &self.vel[..n], radius: &self.radius[..n], ..*self }
    }

    /// One pair (i, entry e): the force on i and the observable terms `LEVEL` asks for; None
    /// when the spheres do not touch.
    #[inline(always)]
    fn eval<const LEVEL: u8, const DAMP: bool>(
        &self,
        ri: DVec3,
        ui: DVec3,
        rad_i: f64,
        e: u32,
    ) -> Option<(DVec3, Terms)> {
        let (j, code) = unpack(e);
        let d = ri - self.pos[j] - self.shifts.shift[code];
        let r2 = d.length_squared();
        let c = rad_i + self.radius[j];
        // Strict contact (docs/model.md §2: xi > 0); coincident centres carry no defined normal.
        if !(r2 < c * c && r2 > 0.0) {
            return None;
        }
        let r = r2.sqrt();
        let inv = 1.0 / r;
        let nrm = d * inv;
        let xi = c - r;
        let (f_el, f_dis) = if DAMP {
            let mut w = ui - self.vel[j];
            w.x += self.gd * d.y;
            self.law.normal_force(xi, w.dot(nrm))
        } else {
            (self.law.stiffness * xi, 0.0)
        };
        let mut t = Terms::default();
        if LEVEL == VIRIAL || LEVEL == ENERGY {
            t.virial_el = f_el * r;
        }
        if LEVEL == ENERGY {
            t.energy = self.law.energy(xi);
        }
        if LEVEL == ALL {
            let ry_over_r = d.y * inv;
            t = Terms {
                fxry_el: f_el * d.x * ry_over_r,
                fxry_dis: f_dis * d.x * ry_over_r,
                virial_el: f_el * r,
                virial_dis: f_dis * r,
                energy: self.law.energy(xi),
                xi,
            };
        }
        Some((nrm * (f_el + f_dis), t))
    }

    /// All blocks `bounds` (one block: a plain serial scatter).
    fn run<const LEVEL: u8, const DAMP: bool>(
        &self,
        bounds: &[usize],
        force: &mut [DVec3],
        scratch: &mut Scratch,
    ) -> PairSums {
        let cuts = || bounds.iter().copied();
        let s_parts = split_at(&mut scratch.s, cuts());
        let z_parts = split_at(&mut scratch.z, cuts());
        let work = split_at(force, cuts()).into_iter().zip(s_parts).zip(z_parts).enumerate();
        let cross = (bounds.len() > 2).then(|| self.nl.cross_pairs(bounds));
        let one = |(b, out): (usize, BlockOut)| -> Vec<PairSums> {
            crate::isa::hot(
                #[inline(always)]
                || self.block::<LEVEL, DAMP>(bounds[b], bounds[b + 1], cross.as_deref(), out),
            )
        };
        let per_chunk: Vec<Vec<PairSums>> = if bounds.len() > 2 {
            let timed = |w| {
                let t = Instant::now();
                let sums = one(w);
                (sums, t.elapsed().as_secs_f64())
            };
            let (per_chunk, seconds): (Vec<_>, Vec<_>) =
                work.collect::<Vec<_>>().into_par_iter().map(timed).unzip();
            scratch.balance.record(&seconds);
            per_chunk
        } else {
            work.map(one).collect()
        };
        let mut total = PairSums::default();
        if LEVEL != FORCES {
            // Pair terms chunk by chunk in row order, then the particle terms likewise.
            for part in [0, 1] {
                for c in per_chunk.iter().flat_map(|v| v.iter().skip(part).step_by(2)) {
                    total = total.add(c);
                }
            }
        }
        total
    }

    /// The block [b0, b1). Returns, per chunk of CHUNK rows, the pair sums and then the
    /// particle sums (interleaved).
    #[inline(always)]
    fn block<const LEVEL: u8, const DAMP: bool>(
        &self,
        b0: usize,
        b1: usize,
        cross: Option<&CrossPairs>,
        ((force, s_out), z_out): BlockOut,
    ) -> Vec<PairSums> {
        let obs = LEVEL == ALL;
        let pairs = self.one_length();
        // Terms from the rows of earlier blocks, in pair (= row) order, come first.
        for (k, f) in force.iter_mut().enumerate() {
            *f = DVec3::ZERO;
            let (mut s, mut z) = (0.0, 0u32);
            if let Some(cross) = cross.filter(|_| b0 > 0) {
                for &(pair, i) in cross.of(b0 + k) {
                    let e = self.nl.entries[pair as usize];
                    let i = i as usize;
                    let (ri, ui, rad_i) = (pairs.pos[i], pairs.vel[i], pairs.radius[i]);
                    if let Some((fij, t)) = pairs.eval::<LEVEL, DAMP>(ri, ui, rad_i, e) {
                        *f -= fij;
                        if obs {
                            s += t.fxry_el;
                            z += 1;
                        }
                    }
                }
            }
            if obs {
                s_out[k] = s;
                z_out[k] = z;
            }
        }
        let mut out = Vec::new();
        for c in (b0..b1).step_by(CHUNK) {
            let mut sums = PairSums::default();
            for i in c..(c + CHUNK).min(b1) {
                let (ri, ui, rad_i) = (pairs.pos[i], pairs.vel[i], pairs.radius[i]);
                let li = i - b0;
                let mut fi = force[li];
                let (mut si, mut zi) = if obs { (s_out[li], z_out[li]) } else { (0.0, 0) };
                for &e in self.nl.neighbors(i) {
                    if let Some((f, t)) = pairs.eval::<LEVEL, DAMP>(ri, ui, rad_i, e) {
                        fi += f;
                        if LEVEL == VIRIAL || LEVEL == ENERGY {
                            sums.virial_el += t.virial_el;
                        }
                        if LEVEL == ENERGY {
                            sums.energy += t.energy;
                        }
                        if obs {
                            sums.absorb(&t);
                            si += t.fxry_el;
                            zi += 1;
                        }
                        let lj = unpack(e).0.wrapping_sub(b0);
                        // A cross pair's other member belongs to a later block (j > i >= b0,
                        // so lj is past the block's end), which evaluates the pair for
                        // itself.
                        if let Some(fj) = force.get_mut(lj) {
                            *fj -= f;
                            if obs {
                                s_out[lj] += t.fxry_el;
                                z_out[lj] += 1;
                            }
                        }
                    }
                }
                force[li] = fi;
                if obs {
                    s_out[li] = si;
                    z_out[li] = zi;
                }
            }
            out.push(sums);
            let mut part = PairSums::default();
            if obs {
                for p in c..(c + CHUNK).min(b1) {
                    let (s, z) = (s_out[p - b0], z_out[p - b0] as u64);
                    part.s2 += s * s;
                    part.contacts += z;
                    part.z2 += z * z;
                }
            }
            out.push(part);
        }
        out
    }
}
