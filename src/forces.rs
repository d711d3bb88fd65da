//! The one pair loop: contact forces from the neighbour list, fused with the per-particle and
//! global contact observables when they are wanted (HOOMD-style: the contact law is a small
//! evaluator inlined here).
//!
//! Two passes. (1) Each pair of the half list is evaluated once into a pair buffer (force and,
//! when observing, its stress term and contact flag). (2) Each particle gathers its pairs from
//! the incidence list in a fixed order. Global sums are reduced over fixed chunks in a fixed
//! order. Nothing depends on how work is split among threads, so results have the same bits
//! for any thread count (the determinism contract), and each pair's sqrt and division are done
//! once.

use crate::contact::SpringDashpot;
use crate::neighbor::{unpack, NeighborList};
use crate::space::ImageShifts;
use crate::state::State;
use glam::DVec3;
use rayon::prelude::*;

/// Particles per reduction chunk; fixed so that sums do not depend on the thread count.
pub const CHUNK: usize = 256;
/// Below this N the loop runs on the calling thread (same bits, no scheduling overhead).
pub const PARALLEL_MIN_PARTICLES: usize = 4096;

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
        self
    }
}

/// Workspace of the force loop: per-pair buffers and the per-particle observables written by
/// an observing evaluation.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    /// s_i = sum_j f^el_{ij,x} r_{ij,y}; sigma_i = -(N / 2V) s_i (paper, per-particle stress).
    pub s: Vec<f64>,
    /// Contact number z_i.
    pub z: Vec<u32>,
    pair_f: Vec<DVec3>,
    pair_s: Vec<f64>,
    pair_c: Vec<u8>,
}

/// What a force evaluation needs besides positions: the law and the current shear rate
/// (for the affine part of the dashpot's relative velocity, spec §3.2).
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub struct ForceField {
    pub law: SpringDashpot,
    pub shear_rate: f64,
    /// Include the dashpot; off for minimisation, which follows the energy gradient only.
    pub damped: bool,
}

/// A chunk's share of the pair buffers (force, stress term, contact flag), and of the
/// per-particle outputs (force, s_i, z_i).
type PairChunk<'a> = (usize, ((&'a mut [DVec3], &'a mut [f64]), &'a mut [u8]));
type ParticleChunk<'a> = (usize, ((&'a mut [DVec3], &'a mut [f64]), &'a mut [u32]));

/// Split `buf` into consecutive slices at the pair offsets of each particle chunk.
fn split_chunks<'a, T>(mut buf: &'a mut [T], nl: &NeighborList, n: usize) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(n.div_ceil(CHUNK));
    let mut first = 0usize;
    for c in (0..n).step_by(CHUNK) {
        let end = nl.start[(c + CHUNK).min(n)] as usize;
        let (a, b) = buf.split_at_mut(end - first);
        out.push(a);
        buf = b;
        first = end;
    }
    out
}

/// Compute forces into `state.force`. With `OBS`, also fill `scratch.s`, `scratch.z` and return
/// the pair sums.
pub fn compute<const OBS: bool>(
    state: &mut State,
    nl: &NeighborList,
    field: &ForceField,
    scratch: &mut Scratch,
) -> PairSums {
    let n = state.len();
    let npairs = nl.entries.len();
    scratch.pair_f.resize(npairs, DVec3::ZERO);
    if OBS {
        scratch.s.resize(n, 0.0);
        scratch.z.resize(n, 0);
        scratch.pair_s.resize(npairs, 0.0);
        scratch.pair_c.resize(npairs, 0);
    }
    let shifts = ImageShifts::new(&state.space, nl.offset_build, nl.strain_build);
    let ctx = Pairs {
        pos: &state.pos,
        vel: &state.vel,
        radius: &state.radius,
        nl,
        shifts: &shifts,
        law: field.law,
        gd: if field.law.dashpot_affine { field.shear_rate } else { 0.0 },
    };
    let parallel = n >= PARALLEL_MIN_PARTICLES && rayon::current_num_threads() > 1;
    let nchunks = n.div_ceil(CHUNK);

    // Pass 1: every pair once.
    let pf = split_chunks(&mut scratch.pair_f, nl, n);
    let pair_sums: Vec<PairSums> = if OBS {
        let ps = split_chunks(&mut scratch.pair_s, nl, n);
        let pc = split_chunks(&mut scratch.pair_c, nl, n);
        let work = pf.into_iter().zip(ps).zip(pc).enumerate();
        let one =
            |(c, ((f, s), k)): PairChunk| ctx.dispatch::<true>(c * CHUNK, f, s, k, field.damped);
        if parallel {
            work.collect::<Vec<_>>().into_par_iter().map(one).collect()
        } else {
            work.map(one).collect()
        }
    } else {
        let one = |(c, f): (usize, &mut [DVec3])| {
            ctx.dispatch::<false>(c * CHUNK, f, &mut [], &mut [], field.damped)
        };
        if parallel {
            pf.into_iter().enumerate().collect::<Vec<_>>().into_par_iter().for_each(|w| {
                one(w);
            });
        } else {
            pf.into_iter().enumerate().for_each(|w| {
                one(w);
            });
        }
        Vec::new()
    };

    // Pass 2: every particle gathers its pairs.
    let gather =
        Gather { nl, pair_f: &scratch.pair_f, pair_s: &scratch.pair_s, pair_c: &scratch.pair_c };
    let force = &mut state.force;
    let particle_sums: Vec<PairSums> = if OBS {
        let work = force
            .chunks_mut(CHUNK)
            .zip(scratch.s.chunks_mut(CHUNK))
            .zip(scratch.z.chunks_mut(CHUNK));
        let one = |(c, ((f, s), z)): ParticleChunk| gather.chunk::<true>(c * CHUNK, f, s, z);
        if parallel {
            work.enumerate().collect::<Vec<_>>().into_par_iter().map(one).collect()
        } else {
            work.enumerate().map(one).collect()
        }
    } else {
        let one = |(c, f): (usize, &mut [DVec3])| {
            gather.chunk::<false>(c * CHUNK, f, &mut [], &mut []);
        };
        if parallel {
            force.par_chunks_mut(CHUNK).enumerate().for_each(one);
        } else {
            force.chunks_mut(CHUNK).enumerate().for_each(one);
        }
        Vec::new()
    };
    debug_assert!(!OBS || (pair_sums.len() == nchunks && particle_sums.len() == nchunks));
    pair_sums.iter().chain(&particle_sums).fold(PairSums::default(), |a, p| a.add(p))
}

/// Pass 1: the pair evaluator over a chunk of particles' half-list rows.
struct Pairs<'a> {
    pos: &'a [DVec3],
    vel: &'a [DVec3],
    radius: &'a [f64],
    nl: &'a NeighborList,
    shifts: &'a ImageShifts,
    law: SpringDashpot,
    gd: f64,
}

impl Pairs<'_> {
    /// Dispatch to the kernel monomorphised for the dashpot on or off.
    #[inline(always)]
    fn dispatch<const OBS: bool>(
        &self,
        first: usize,
        f: &mut [DVec3],
        s: &mut [f64],
        c: &mut [u8],
        damped: bool,
    ) -> PairSums {
        if damped {
            self.chunk::<OBS, true>(first, f, s, c)
        } else {
            self.chunk::<OBS, false>(first, f, s, c)
        }
    }

    /// Rows first .. first + CHUNK; the output slices start at the first row's first pair.
    #[inline(always)]
    fn chunk<const OBS: bool, const DAMP: bool>(
        &self,
        first: usize,
        f_out: &mut [DVec3],
        s_out: &mut [f64],
        c_out: &mut [u8],
    ) -> PairSums {
        let mut sums = PairSums::default();
        let n = self.pos.len();
        let base = self.nl.start[first] as usize;
        for i in first..(first + CHUNK).min(n) {
            let ri = self.pos[i];
            let ui = self.vel[i];
            let rad_i = self.radius[i];
            let lo = self.nl.start[i] as usize;
            for (k, &e) in self.nl.neighbors(i).iter().enumerate() {
                let slot = lo + k - base;
                let (j, code) = unpack(e);
                let d = ri - self.pos[j] - self.shifts.shift[code];
                let r2 = d.length_squared();
                let c = rad_i + self.radius[j];
                // Strict contact (spec §2: xi > 0); coincident centres carry no defined normal.
                if !(r2 < c * c && r2 > 0.0) {
                    f_out[slot] = DVec3::ZERO;
                    if OBS {
                        s_out[slot] = 0.0;
                        c_out[slot] = 0;
                    }
                    continue;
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
                f_out[slot] = nrm * (f_el + f_dis);
                if OBS {
                    let ry_over_r = d.y * inv;
                    let fxry_el = f_el * d.x * ry_over_r;
                    s_out[slot] = fxry_el;
                    c_out[slot] = 1;
                    sums.fxry_el += fxry_el;
                    sums.fxry_dis += f_dis * d.x * ry_over_r;
                    sums.virial_el += f_el * r;
                    sums.virial_dis += f_dis * r;
                    sums.energy += self.law.energy(xi);
                    sums.max_overlap = sums.max_overlap.max(xi);
                }
            }
        }
        sums
    }
}

/// Pass 2: each particle sums its pairs with their signs, in the incidence order.
struct Gather<'a> {
    nl: &'a NeighborList,
    pair_f: &'a [DVec3],
    pair_s: &'a [f64],
    pair_c: &'a [u8],
}

impl Gather<'_> {
    #[inline(always)]
    fn chunk<const OBS: bool>(
        &self,
        first: usize,
        force: &mut [DVec3],
        s_out: &mut [f64],
        z_out: &mut [u32],
    ) -> PairSums {
        let mut sums = PairSums::default();
        for (k, f_out) in force.iter_mut().enumerate() {
            let p = first + k;
            let mut f = DVec3::ZERO;
            let mut s = 0.0;
            let mut z = 0u32;
            // Pairs (i, p) with i < p contribute -f, then p's own row (p, j) +f: two
            // branch-free runs in a fixed order.
            for &pair in self.nl.incident(p) {
                let pair = pair as usize;
                f -= self.pair_f[pair];
                if OBS {
                    s += self.pair_s[pair];
                    z += self.pair_c[pair] as u32;
                }
            }
            for pair in self.nl.start[p] as usize..self.nl.start[p + 1] as usize {
                f += self.pair_f[pair];
                if OBS {
                    s += self.pair_s[pair];
                    z += self.pair_c[pair] as u32;
                }
            }
            *f_out = f;
            if OBS {
                s_out[k] = s;
                z_out[k] = z;
                sums.s2 += s * s;
                sums.contacts += z as u64;
                sums.z2 += (z as u64) * (z as u64);
            }
        }
        sums
    }
}
