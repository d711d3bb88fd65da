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
//! *cross* pairs, those with the first member in an earlier block (listed once per list build,
//! [`CrossPairs`]): it evaluates them itself, all of them in pair (= row) order, walking the
//! stored history as a row does, and then hands each particle its own in that order. Then it
//! scatters its own rows, re-evaluating (not writing) the pairs that reach into later blocks.
//! The rows of earlier blocks all precede the block's own rows, so every particle still
//! receives its terms in the canonical order, and the global sums are reduced per row chunk in
//! row order: the result has the same bits for any number of blocks, hence for any thread
//! count (the determinism contract). Cross pairs, a few per cent of all, are evaluated twice.
//! The loop is generic over the contact law (docs/model.md §2.3); a law summed in pair order
//! (the frictional one) has its later blocks keep their contacts' terms, which are summed
//! after the blocks, so its sums keep the serial loop's order.

use crate::contact::{
    Contact, ContactLaw, Drive, Geometry, Hertz, Law, Motion, Oriented, Pair, SpringDashpot, Terms,
};
use crate::friction::{ContactHistory, Cursor, Frictional, Lookup};
use crate::lanes::{Real, F8, LANES};
use crate::neighbor::{unpack, CrossPairs, NeighborList, PairTable};
use crate::parallel::{parallel_blocks, split_at, Balance, CHUNK};
use crate::space::ImageShifts;
use crate::state::State;
use glam::DVec3;
use rayon::prelude::*;
use std::ops::Range;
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
    /// Per block, its cross pairs' terms ([`Pairs::crossing`]).
    crossed: Vec<Vec<Crossed>>,
}

/// A cross pair's terms for its later member, as that member takes them: the force and
/// torque it subtracts and its s_i term (`touching` false: not in contact).
#[derive(Clone, Copy, Debug, Default)]
struct Crossed {
    force: DVec3,
    torque: DVec3,
    s: f64,
    touching: bool,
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
    #[serde(default, skip_serializing_if = "crate::contact::is_zero")]
    pub dt: f64,
    /// The box's dilation rate L'/L under constant pressure, whose affine flow the dashpot
    /// sees beside the shear's (docs/model.md Eq. 4.4b); 0 at constant volume (and absent).
    #[serde(default, skip_serializing_if = "crate::contact::is_zero")]
    pub dilation_rate: f64,
}

impl ForceField {
    /// The contact law alone, undamped (what minimisation follows).
    pub fn undamped(law: SpringDashpot) -> Self {
        Self { law, shear_rate: 0.0, damped: false, drag: 0.0, dt: 0.0, dilation_rate: 0.0 }
    }

    /// The same field for an evaluation that must not advance the frictional history (an
    /// observation between steps, the start's evaluation).
    pub fn reading(self) -> Self {
        Self { dt: 0.0, ..self }
    }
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
/// Every pair sum of [`ALL`] and the contact count, without the per-particle s_i, z_i (and
/// so without s2, z2): what a strain-series row or the piston needs.
const SUMS: u8 = 4;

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

/// Compute forces and return every pair sum of `compute::<true>` with its bits (the stresses,
/// pressures, energy, contact count, largest overlap and sliding count) but `s2` and `z2`,
/// which are zero; `scratch.s` and `scratch.z` are not to be read after it. What a
/// strain-series row or the piston needs: when a row comes every step (Δγ = 1e-4 with the
/// default `output.series_every`), a few per cent of the step (docs/performance.md, session 42).
pub fn compute_sums(
    state: &mut State,
    nl: &NeighborList,
    field: &ForceField,
    scratch: &mut Scratch,
) -> PairSums {
    compute_sums_in_blocks(state, nl, field, scratch, parallel_blocks(state.len()))
}

/// [`compute_sums`] with an explicit number of blocks (public so that tests can vary it).
#[doc(hidden)]
pub fn compute_sums_in_blocks(
    state: &mut State,
    nl: &NeighborList,
    field: &ForceField,
    scratch: &mut Scratch,
    blocks: usize,
) -> PairSums {
    // A frictional law observes in full (see `evaluate_law`); its s2, z2 are dropped likewise.
    PairSums { s2: 0.0, z2: 0, ..evaluate::<SUMS>(state, nl, field, scratch, blocks) }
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

/// The law of the field's contacts, then the one loop over its pairs (docs/model.md §2.3).
fn evaluate<const LEVEL: u8>(
    state: &mut State,
    nl: &NeighborList,
    field: &ForceField,
    scratch: &mut Scratch,
    blocks: usize,
) -> PairSums {
    let drive = Drive {
        shear_rate: field.shear_rate,
        dt: field.dt,
        damped: field.damped,
        dilation: field.dilation_rate,
    };
    let sums = match (field.law.law, field.law.tangential()) {
        (Law::Hooke, None) => {
            evaluate_law::<LEVEL, _>(state, nl, field.law, &drive, scratch, blocks)
        }
        (Law::Hertz, None) => {
            evaluate_law::<LEVEL, _>(state, nl, Hertz(field.law), &drive, scratch, blocks)
        }
        (Law::Hooke, Some(tangential)) => {
            state.enable_rotations();
            let law = Frictional { normal: field.law, tangential };
            evaluate_law::<LEVEL, _>(state, nl, law, &drive, scratch, blocks)
        }
        (Law::Hertz, Some(tangential)) => {
            state.enable_rotations();
            let law = Frictional { normal: Hertz(field.law), tangential };
            evaluate_law::<LEVEL, _>(state, nl, law, &drive, scratch, blocks)
        }
    };
    apply_drag(state, field);
    sums
}

/// Whether contacts of law `L` carry a history.
const fn has_history<L: ContactLaw>() -> bool {
    std::mem::size_of::<L::History>() != 0
}

fn evaluate_law<const LEVEL: u8, L: ContactLaw>(
    state: &mut State,
    nl: &NeighborList,
    law: L,
    drive: &Drive,
    scratch: &mut Scratch,
    blocks: usize,
) -> PairSums {
    if L::PAIR_ORDER_SUMS && LEVEL == SUMS {
        // Such a law keeps its sums beside the per-particle terms (`pair_order_sums` reads
        // them together), so it observes in full for the pair sums too.
        return evaluate_law::<ALL, L>(state, nl, law, drive, scratch, blocks);
    }
    let n = state.len();
    let bounds = scratch.balance.bounds(n, blocks);
    // Written only by observing evaluations; sized always so that every block has its share.
    scratch.s.resize(n, 0.0);
    scratch.z.resize(n, 0);
    let shifts = ImageShifts::new(&state.space, nl.offset_build, nl.strain_build);
    let mut force = std::mem::take(&mut state.force);
    force.resize(n, DVec3::ZERO);
    let mut torque = Vec::new();
    if L::ROTATES {
        torque = std::mem::take(&mut state.torque);
        torque.resize(n, DVec3::ZERO);
    }
    let history =
        if has_history::<L>() { std::mem::take(&mut state.history) } else { Default::default() };
    let lookup = has_history::<L>().then(|| Lookup::new(&history, nl.builds, &state.id));
    let ctx = Pairs {
        pos: &state.pos,
        vel: &state.vel,
        radius: &state.radius,
        omega: &state.omega,
        id: &state.id,
        nl: nl.active(),
        shifts: &shifts,
        law,
        drive: *drive,
        lookup: lookup.as_ref(),
    };
    let (sums, written) = if drive.damped {
        ctx.run::<LEVEL, true>(&bounds, &mut force, &mut torque, scratch)
    } else {
        ctx.run::<LEVEL, false>(&bounds, &mut force, &mut torque, scratch)
    };
    drop(lookup);
    state.force = force;
    if L::ROTATES {
        state.torque = torque;
    }
    if has_history::<L>() {
        state.history = match written {
            // An evaluation that advanced the contacts (dt > 0) replaces the history.
            Some(parts) => history_of(parts, nl.builds),
            None => history,
        };
    }
    sums
}

/// A pair in contact: j, the law's answer, the history key and the sign that orients it.
type Met<H> = (usize, Contact<H>, (u32, u32), f64);

/// A pair found in contact, before the law: j, its geometry and motion, the history key, the
/// sign that orients the stored history, and the past history in row i's orientation.
struct Touch<H> {
    j: usize,
    g: Geometry,
    m: Motion,
    key: (u32, u32),
    sign: f64,
    past: H,
}

/// The blocks' stored contacts, in block (= row) order, as the history table: the first
/// block's columns taken whole (the only block below the parallel threshold), the others'
/// appended, on all threads, into the room the first block reserved for them ([`Pairs::block`]).
fn history_of(parts: Vec<ContactHistory>, builds: u64) -> ContactHistory {
    let mut parts = parts.into_iter();
    let mut h = parts.next().unwrap_or_default();
    for p in parts {
        h.keys.par_extend(p.keys.par_iter().copied());
        h.rows.par_extend(p.rows.par_iter().copied());
        h.xi.par_extend(p.xi.par_iter().copied());
    }
    h.list_builds = builds;
    h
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
struct Pairs<'a, L: ContactLaw> {
    pos: &'a [DVec3],
    vel: &'a [DVec3],
    radius: &'a [f64],
    /// Angular velocities (rotating laws only; empty otherwise).
    omega: &'a [DVec3],
    id: &'a [u32],
    /// The pairs to visit: the inner list (docs/model.md §3.4).
    nl: &'a PairTable,
    shifts: &'a ImageShifts,
    law: L,
    drive: Drive,
    /// The stored contact history (laws with one only).
    lookup: Option<&'a Lookup<'a>>,
}

/// One block's share of the outputs: its particles' forces, s_i, z_i and torques (empty for
/// laws without), and the room for its cross pairs' terms.
type BlockOut<'a> =
    ((((&'a mut [DVec3], &'a mut [f64]), &'a mut [u32]), &'a mut [DVec3]), &'a mut Vec<Crossed>);

/// What a block returns besides its outputs: per chunk of CHUNK rows the pair sums and then
/// the particle sums (interleaved); for laws summed in pair order, the first block's sums
/// (`head`) or a later block's contact terms (`terms`); the contacts it stored (in the
/// history table's columns, the lower id's orientation), and how many slide.
struct BlockSums {
    chunks: Vec<PairSums>,
    /// The first block's sums in pair order (laws summed so).
    head: PairSums,
    terms: Vec<Terms>,
    stored: ContactHistory,
    sliding: u64,
}

impl BlockSums {
    /// One contact's terms of a law summed in pair order: the first block sums them at once;
    /// later ones keep them for the sum to go on through them after the blocks. (Only the
    /// virial below the observing level, as the serial loop summed.)
    #[inline(always)]
    fn pair_order<const LEVEL: u8>(&mut self, t: &Terms, first_block: bool) {
        if LEVEL == ALL && first_block {
            self.head.absorb(t);
        } else if LEVEL != FORCES && first_block {
            self.head.virial_el += t.virial_el;
        } else if LEVEL == ALL {
            self.terms.push(*t);
        } else if LEVEL != FORCES {
            self.terms.push(Terms { virial_el: t.virial_el, ..Terms::default() });
        }
    }
}

/// One row's particle.
struct Row {
    pos: DVec3,
    vel: DVec3,
    radius: f64,
    omega: DVec3,
    id: u32,
}

/// The history key of a pair and the sign that turns the stored value (the lower id's
/// orientation) into row i's.
#[inline(always)]
fn key_of(id_i: u32, id_j: u32) -> ((u32, u32), f64) {
    if id_i < id_j {
        ((id_i, id_j), 1.0)
    } else {
        ((id_j, id_i), -1.0)
    }
}

impl<L: ContactLaw> Pairs<'_, L> {
    /// The same evaluator with the per-particle slices cut to one length, so that the
    /// optimiser checks a neighbour index once for all of them (the hot loop's bounds checks
    /// cost about 7 % of a step at N = 1000).
    fn one_length(&self) -> Self {
        let n = self.pos.len();
        let omega = if L::ROTATES { &self.omega[..n] } else { self.omega };
        let id = if has_history::<L>() { &self.id[..n] } else { self.id };
        Self {
            pos: &self.pos[..n],
            vel: &self.vel[..n],
            radius: &self.radius[..n],
            omega,
            id,
            ..*self
        }
    }

    /// Row i's particle, loaded once for all its pairs.
    #[inline(always)]
    fn row(&self, i: usize) -> Row {
        Row {
            pos: self.pos[i],
            vel: self.vel[i],
            radius: self.radius[i],
            omega: if L::ROTATES { self.omega[i] } else { DVec3::ZERO },
            id: if has_history::<L>() { self.id[i] } else { 0 },
        }
    }

    /// One pair (row i, entry e) if the spheres touch: j, its geometry and motion, the history
    /// key and the sign that orients it, and its past history read by `past` (given the key).
    #[inline(always)]
    fn touch(
        &self,
        row: &Row,
        e: u32,
        past: impl FnOnce((u32, u32)) -> L::History,
    ) -> Option<Touch<L::History>> {
        let (j, code) = unpack(e);
        let d = row.pos - self.pos[j] - self.shifts.shift[code];
        let r2 = d.length_squared();
        let reach = row.radius + self.radius[j];
        // Strict contact (docs/model.md §2: xi > 0); coincident centres carry no defined normal.
        if !(r2 < reach * reach && r2 > 0.0) {
            return None;
        }
        let (key, sign) =
            if has_history::<L>() { key_of(row.id, self.id[j]) } else { ((0, 0), 1.0) };
        let past = if has_history::<L>() { past(key).flip(sign) } else { Default::default() };
        let omega_j = if L::ROTATES { self.omega[j] } else { DVec3::ZERO };
        let m = Motion {
            du: row.vel - self.vel[j],
            omega_i: row.omega,
            omega_j,
            rad_i: row.radius,
            rad_j: self.radius[j],
        };
        Some(Touch { j, g: Geometry { d, r2, reach }, m, key, sign, past })
    }

    /// All blocks `bounds` (one block: a plain serial scatter). Returns the sums and, when the
    /// evaluation advanced a law's history, the contacts each block stored.
    #[allow(clippy::type_complexity)]
    fn run<const LEVEL: u8, const DAMP: bool>(
        &self,
        bounds: &[usize],
        force: &mut [DVec3],
        torque: &mut [DVec3],
        scratch: &mut Scratch,
    ) -> (PairSums, Option<Vec<ContactHistory>>) {
        let cuts = || bounds.iter().copied();
        let s_parts = split_at(&mut scratch.s, cuts());
        let z_parts = split_at(&mut scratch.z, cuts());
        let t_parts = if L::ROTATES {
            split_at(torque, cuts())
        } else {
            (1..bounds.len()).map(|_| <&mut [DVec3]>::default()).collect()
        };
        scratch.crossed.resize_with(bounds.len() - 1, Vec::new);
        let work = split_at(force, cuts()).into_iter().zip(s_parts).zip(z_parts).zip(t_parts);
        let work = work.zip(scratch.crossed.iter_mut());
        let work = work.enumerate();
        let cross = (bounds.len() > 2).then(|| self.nl.cross_pairs(bounds));
        let one = |(b, out): (usize, BlockOut)| -> BlockSums {
            let (b0, b1, cross) = (bounds[b], bounds[b + 1], cross.as_deref());
            if L::IN_LANES {
                crate::isa::hot_lanes(
                    #[inline(always)]
                    || self.block::<LEVEL, DAMP>(b0, b1, cross, out),
                )
            } else {
                crate::isa::hot(
                    #[inline(always)]
                    || self.block::<LEVEL, DAMP>(b0, b1, cross, out),
                )
            }
        };
        let per_block: Vec<BlockSums> = if bounds.len() > 2 {
            // Finish times from the region's start (see Balance::record).
            let start = Instant::now();
            let timed = |w| {
                let sums = one(w);
                (sums, start.elapsed().as_secs_f64())
            };
            let (per_block, seconds): (Vec<_>, Vec<_>) =
                work.collect::<Vec<_>>().into_par_iter().map(timed).unzip();
            scratch.balance.record(&seconds);
            per_block
        } else {
            work.map(one).collect()
        };
        debug_assert!(
            !(L::PAIR_ORDER_SUMS && LEVEL == SUMS),
            "evaluate_law observes such a law in full"
        );
        let mut total = PairSums::default();
        if L::PAIR_ORDER_SUMS {
            total = pair_order_sums::<LEVEL>(&per_block, &scratch.s, &scratch.z);
        } else if LEVEL != FORCES {
            // Pair terms chunk by chunk in row order, then the particle terms likewise.
            for part in [0, 1] {
                for c in per_block.iter().flat_map(|v| v.chunks.iter().skip(part).step_by(2)) {
                    total = total.add(c);
                }
            }
        }
        let advanced = has_history::<L>() && self.drive.dt > 0.0;
        let stored = advanced.then(|| per_block.into_iter().map(|b| b.stored).collect());
        (total, stored)
    }

    /// The forces (torques, stress and contact counts when observing) on the block's rows
    /// from pairs owned by rows of earlier blocks (its cross pairs), in pair (= row) order;
    /// they start each row's sums, so a pair seen from two blocks adds up as in one serial
    /// pass. The block first evaluates all its cross pairs in pair order ([`Pairs::crossing`]),
    /// then hands each particle its own.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn earlier_rows<const LEVEL: u8, const DAMP: bool>(
        &self,
        pairs: &Self,
        b0: usize,
        cross: Option<&CrossPairs>,
        answers: &mut Vec<Crossed>,
        force: &mut [DVec3],
        s_out: &mut [f64],
        z_out: &mut [u32],
        torque: &mut [DVec3],
    ) {
        let obs = LEVEL == ALL;
        force.fill(DVec3::ZERO);
        if L::ROTATES {
            torque.fill(DVec3::ZERO);
        }
        if obs {
            s_out.fill(0.0);
            z_out.fill(0);
        }
        let Some(cross) = cross.filter(|_| b0 > 0) else { return };
        let block = cross.bounds.partition_point(|&b| b <= b0) - 1;
        pairs.crossing::<DAMP>(cross.of_block(block), answers);
        for (k, f) in force.iter_mut().enumerate() {
            for &m in cross.places_of(b0 + k) {
                let a = &answers[m as usize];
                if a.touching {
                    *f -= a.force;
                    if L::ROTATES {
                        torque[k] -= a.torque;
                    }
                    if obs {
                        s_out[k] += a.s;
                        z_out[k] += 1;
                    }
                }
            }
        }
    }

    /// The terms of the cross pairs `listed` (pair index, row; in pair order) for their later
    /// members, into `answers`: evaluated in the order the earlier block's rows meet them, so
    /// the history is walked as a row's is (a cursor moved on by galloping over the rows
    /// between), and in lanes for a law that is. One by one, each with a bisection for its
    /// history, they had cost over three times a pair of the block's own rows: a sixth of a
    /// later block's time at N = 64000 on two threads (docs/performance.md, session 37).
    #[inline(always)]
    fn crossing<const DAMP: bool>(&self, listed: &[(u32, u32)], answers: &mut Vec<Crossed>) {
        answers.clear();
        answers.resize(listed.len(), Crossed::default());
        let drive = Drive { damped: DAMP, ..self.drive };
        let mut put = |m: usize, c: Contact<L::History>, j: usize| {
            let torque = if L::ROTATES { c.arm * self.radius[j] } else { DVec3::ZERO };
            answers[m] = Crossed { force: c.force, torque, s: c.terms.fxry_el, touching: true };
        };
        let mut cursor = self.lookup.map(|l| l.cursor(listed.first().map_or(0, |p| p.1)));
        let mut batch = Batch::default();
        for (m, &(pair, i)) in listed.iter().enumerate() {
            if let (Some(l), Some(c)) = (self.lookup, cursor.as_mut()) {
                l.seek(c, i);
            }
            let row = self.row(i as usize);
            let e = self.nl.entries[pair as usize];
            let met = self.touch(
                &row,
                e,
                #[inline(always)]
                |key| self.past(&mut cursor, i as usize, key),
            );
            let Some(t) = met else { continue };
            if !L::IN_LANES {
                if let Some(c) = self.law.contact(&t.g, &t.m, t.past, &drive) {
                    put(m, c, t.j);
                }
                continue;
            }
            let n = batch.n;
            batch.pair.set_lane(n, &t.g, &t.m, t.past.stored());
            batch.met[n] = (m, t.j, t.key, t.sign);
            batch.n += 1;
            if batch.n == LANES {
                self.flush_crossing(&mut batch, &drive, &mut put);
            }
        }
        if batch.n > 0 {
            self.flush_crossing(&mut batch, &drive, &mut put);
        }
    }

    /// Evaluate a batch of cross pairs in lanes, handing each lane's (place, contact, j) to
    /// `put` in lane order.
    #[inline(always)]
    fn flush_crossing(
        &self,
        batch: &mut Batch,
        drive: &Drive,
        put: &mut impl FnMut(usize, Contact<L::History>, usize),
    ) {
        let met = &batch.met;
        self.law.contact_lanes(
            &batch.pair,
            drive,
            batch.n,
            #[inline(always)]
            |l: usize, c: Contact<L::History>| put(met[l].0, c, met[l].1),
        );
        batch.n = 0;
    }

    /// The block [b0, b1).
    #[inline(always)]
    fn block<const LEVEL: u8, const DAMP: bool>(
        &self,
        b0: usize,
        b1: usize,
        cross: Option<&CrossPairs>,
        ((((force, s), z), torque), crossed): BlockOut,
    ) -> BlockSums {
        let obs = LEVEL == ALL;
        let pairs = self.one_length();
        let keep = has_history::<L>() && self.drive.dt > 0.0;
        let mut stored = ContactHistory::default();
        if keep {
            // The block's share of the last evaluation's contacts, and some room to grow; the
            // first block's columns become the table, so it reserves room for every block's
            // (else the append reallocates and copies the table on one thread every step).
            let last = pairs.lookup.map_or(0, |l| l.contacts());
            let rows = if b0 == 0 { self.pos.len() } else { b1 - b0 };
            let hint = last * rows / self.pos.len().max(1) + rows / 8;
            stored.keys.reserve(hint);
            stored.rows.reserve(hint);
            stored.xi.reserve(hint);
        }
        let mut out = BlockSums {
            chunks: Vec::new(),
            head: PairSums::default(),
            terms: Vec::new(),
            stored,
            sliding: 0,
        };
        // Terms from the rows of earlier blocks, in pair (= row) order, come first.
        self.earlier_rows::<LEVEL, DAMP>(&pairs, b0, cross, crossed, force, s, z, torque);
        let mut o = Outs { force, s, z, torque, b0, keep };
        let mut cursor = pairs.lookup.map(|l| l.cursor(b0 as u32));
        for c in (b0..b1).step_by(CHUNK) {
            let mut sums = PairSums::default();
            let rows = c..(c + CHUNK).min(b1);
            if L::IN_LANES {
                pairs.rows_in_lanes::<LEVEL, DAMP>(rows, &mut cursor, &mut o, &mut out, &mut sums);
            } else {
                pairs.rows_one_by_one::<LEVEL, DAMP>(
                    rows,
                    &mut cursor,
                    &mut o,
                    &mut out,
                    &mut sums,
                );
            }
            out.chunks.push(sums);
            let mut part = PairSums::default();
            if obs && !L::PAIR_ORDER_SUMS {
                for p in c..(c + CHUNK).min(b1) {
                    let (s, z) = (o.s[p - b0], o.z[p - b0] as u64);
                    part.s2 += s * s;
                    part.contacts += z;
                    part.z2 += z * z;
                }
            }
            out.chunks.push(part);
        }
        out
    }

    /// The past history of `key` met in row `i`, walking the stored rows with `cursor`.
    #[inline(always)]
    fn past(&self, cursor: &mut Option<Cursor>, i: usize, key: (u32, u32)) -> L::History {
        match (self.lookup, cursor.as_mut()) {
            (Some(l), Some(cur)) => L::History::from_stored(l.get(cur, i as u32, key)),
            _ => Default::default(),
        }
    }

    /// Row i's pairs in contact, in list order, each with its past history (read with
    /// `cursor`), handed to `each` (an `#[inline(always)]` closure, else it stays out of
    /// line, off the v3 path: `isa.rs`). Testing a part of the row without a branch first and
    /// visiting only the entries in contact again was tried: 25 % slower frictionless, no
    /// faster frictional (docs/performance.md, session 33).
    #[inline(always)]
    fn contacts_of(
        &self,
        i: usize,
        row: &Row,
        cursor: &mut Option<Cursor>,
        mut each: impl FnMut(Touch<L::History>),
    ) {
        for &e in self.nl.neighbors(i) {
            if let Some(t) = self.touch(
                row,
                e,
                #[inline(always)]
                |key| self.past(cursor, i, key),
            ) {
                each(t);
            }
        }
    }

    /// The rows `rows` of a block, each pair's law evaluated as the pair is met (the row's
    /// force and sums held in registers).
    #[inline(always)]
    fn rows_one_by_one<const LEVEL: u8, const DAMP: bool>(
        &self,
        rows: Range<usize>,
        cursor: &mut Option<Cursor>,
        o: &mut Outs,
        out: &mut BlockSums,
        sums: &mut PairSums,
    ) {
        for i in rows {
            let li = i - o.b0;
            let row = self.row(i);
            let mut acc = RowSums::of::<LEVEL>(o, li);
            let drive = Drive { damped: DAMP, ..self.drive };
            self.contacts_of(
                i,
                &row,
                cursor,
                #[inline(always)]
                |t| {
                    if let Some(c) = self.law.contact(&t.g, &t.m, t.past, &drive) {
                        let met = (t.j, c, t.key, t.sign);
                        self.scatter::<LEVEL>(i, row.radius, met, &mut acc, o, out, sums);
                    }
                },
            );
            acc.put::<LEVEL>(o, li);
        }
    }

    /// The rows `rows` of a block with the law evaluated [`LANES`] contacts at a time: the
    /// pairs in contact are gathered in row order, and each full (or the last) batch's
    /// contacts are scattered in that order, so every particle receives its terms in the
    /// order of [`Pairs::rows_one_by_one`] and each lane has the one-contact bits: the same
    /// result.
    #[inline(always)]
    fn rows_in_lanes<const LEVEL: u8, const DAMP: bool>(
        &self,
        rows: Range<usize>,
        cursor: &mut Option<Cursor>,
        o: &mut Outs,
        out: &mut BlockSums,
        sums: &mut PairSums,
    ) {
        let mut batch = Batch::default();
        for i in rows {
            let row = self.row(i);
            self.contacts_of(
                i,
                &row,
                cursor,
                #[inline(always)]
                |t| {
                    let n = batch.n;
                    batch.pair.set_lane(n, &t.g, &t.m, t.past.stored());
                    batch.met[n] = (i, t.j, t.key, t.sign);
                    batch.n += 1;
                    if batch.n == LANES {
                        self.flush::<LEVEL, DAMP>(&mut batch, o, out, sums);
                    }
                },
            );
        }
        if batch.n > 0 {
            self.flush::<LEVEL, DAMP>(&mut batch, o, out, sums);
        }
    }

    /// Evaluate the batch's contacts in lanes and scatter them in their order.
    #[inline(always)]
    fn flush<const LEVEL: u8, const DAMP: bool>(
        &self,
        batch: &mut Batch,
        o: &mut Outs,
        out: &mut BlockSums,
        sums: &mut PairSums,
    ) {
        let drive = Drive { damped: DAMP, ..self.drive };
        let met = &batch.met;
        self.law.contact_lanes(
            &batch.pair,
            &drive,
            batch.n,
            #[inline(always)]
            |l: usize, contact: Contact<L::History>| {
                let (i, j, key, sign) = met[l];
                let li = i - o.b0;
                let mut acc = RowSums::of::<LEVEL>(o, li);
                self.scatter::<LEVEL>(
                    i,
                    self.radius[i],
                    (j, contact, key, sign),
                    &mut acc,
                    o,
                    out,
                    sums,
                );
                acc.put::<LEVEL>(o, li);
            },
        );
        batch.n = 0;
    }

    /// Contact `met` of row i (radius `rad_i`): its force and terms into the row's running
    /// sums `acc`, the other member's outputs (when in the block), the stored history and
    /// the block's sums.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn scatter<const LEVEL: u8>(
        &self,
        i: usize,
        rad_i: f64,
        (j, contact, key, sign): Met<L::History>,
        acc: &mut RowSums,
        o: &mut Outs,
        out: &mut BlockSums,
        sums: &mut PairSums,
    ) {
        let obs = LEVEL == ALL;
        let (f, t) = (contact.force, &contact.terms);
        acc.f += f;
        if L::ROTATES {
            o.torque[i - o.b0] -= contact.arm * rad_i;
        }
        if o.keep {
            out.stored.keys.push(key);
            out.stored.rows.push(i as u32);
            out.stored.xi.push(contact.history.flip(sign).stored());
        }
        if L::PAIR_ORDER_SUMS {
            out.sliding += contact.sliding as u64;
            out.pair_order::<LEVEL>(t, o.b0 == 0);
        } else {
            if LEVEL == VIRIAL || LEVEL == ENERGY {
                sums.virial_el += t.virial_el;
            }
            if LEVEL == ENERGY {
                sums.energy += t.energy;
            }
            if obs || LEVEL == SUMS {
                sums.absorb(t);
            }
            if LEVEL == SUMS {
                // Both members' z_i, which ALL counts per particle (exact either way).
                sums.contacts += 2;
            }
        }
        if obs {
            acc.s += t.fxry_el;
            acc.z += 1;
        }
        let lj = j.wrapping_sub(o.b0);
        // A cross pair's other member belongs to a later block (j > i >= b0, so lj is past
        // the block's end), which evaluates the pair for itself.
        if let Some(fj) = o.force.get_mut(lj) {
            *fj -= f;
            if L::ROTATES {
                o.torque[lj] -= contact.arm * self.radius[j];
            }
            if obs {
                o.s[lj] += t.fxry_el;
                o.z[lj] += 1;
            }
        }
    }
}

/// A block's outputs (its particles' forces, s_i, z_i, torques), its first row and whether
/// it stores the contacts' history.
struct Outs<'a> {
    force: &'a mut [DVec3],
    s: &'a mut [f64],
    z: &'a mut [u32],
    torque: &'a mut [DVec3],
    b0: usize,
    keep: bool,
}

/// A row's running force and, when observing, s_i and z_i.
struct RowSums {
    f: DVec3,
    s: f64,
    z: u32,
}

impl RowSums {
    /// Block row `li`'s sums so far (its terms from earlier rows).
    #[inline(always)]
    fn of<const LEVEL: u8>(o: &Outs, li: usize) -> Self {
        let (s, z) = if LEVEL == ALL { (o.s[li], o.z[li]) } else { (0.0, 0) };
        Self { f: o.force[li], s, z }
    }

    /// Write them back.
    #[inline(always)]
    fn put<const LEVEL: u8>(&self, o: &mut Outs, li: usize) {
        o.force[li] = self.f;
        if LEVEL == ALL {
            (o.s[li], o.z[li]) = (self.s, self.z);
        }
    }
}

/// Up to [`LANES`] pairs in contact gathered for the law: their inputs in lanes, and per
/// lane (i, j, history key, sign).
struct Batch {
    pair: Pair<F8>,
    met: [(usize, usize, (u32, u32), f64); LANES],
    n: usize,
}

impl Default for Batch {
    fn default() -> Self {
        // Lanes not filled compute a contact at unit distance, not 0 / 0 (their answer is
        // dropped either way).
        let unit = F8::splat(1.0);
        let mut pair = Pair::<F8> { r2: unit, reach: unit, ..Default::default() };
        pair.d.x = unit;
        Self { pair, met: [(0, 0, (0, 0), 1.0); LANES], n: 0 }
    }
}

/// The sums of a law summed in pair order: every contact's terms one after the other, in row
/// order across the blocks (the first block's already summed, the others' kept), then the
/// particle terms in particle order. (The elastic virial at every level but the plain forces,
/// the rest when observing, as the serial frictional loop summed them.)
fn pair_order_sums<const LEVEL: u8>(per_block: &[BlockSums], s: &[f64], z: &[u32]) -> PairSums {
    let mut sums = per_block.first().map_or_else(PairSums::default, |b| b.head);
    for t in per_block.iter().skip(1).flat_map(|b| &b.terms) {
        if LEVEL == ALL {
            sums.absorb(t);
        } else {
            sums.virial_el += t.virial_el;
        }
    }
    sums.sliding = per_block.iter().map(|b| b.sliding).sum();
    if LEVEL == ALL {
        for (&s, &z) in s.iter().zip(z) {
            sums.s2 += s * s;
            sums.contacts += z as u64;
            sums.z2 += (z as u64) * (z as u64);
        }
    }
    sums
}
