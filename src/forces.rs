//! The one pair loop: contact forces from the neighbour list, fused with the per-particle and
//! global contact observables when they are wanted (HOOMD-style: the contact law is a small
//! evaluator inlined here).
//!
//! Every particle sums its own neighbours in ascending index order and global sums are reduced
//! over fixed chunks of particles in a fixed order, so the result has the same bits for any
//! number of threads (the determinism contract). Pair terms are exactly antisymmetric because
//! image translations are exact negations of each other ([`crate::space::ImageShifts`]).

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

/// Sums over ordered pairs (each contact seen from both sides) for one force evaluation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PairSums {
    /// sum f^el_x r_y over ordered contacts.
    pub fxry_el: f64,
    /// sum f^dis_x r_y over ordered contacts.
    pub fxry_dis: f64,
    /// sum f^el . r over ordered contacts.
    pub virial_el: f64,
    /// sum f^dis . r over ordered contacts.
    pub virial_dis: f64,
    /// sum (k/2) xi^2 over ordered contacts (twice the energy).
    pub energy2: f64,
    /// sum_i z_i.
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
        self.energy2 += o.energy2;
        self.contacts += o.contacts;
        self.s2 += o.s2;
        self.z2 += o.z2;
        self.max_overlap = self.max_overlap.max(o.max_overlap);
        self
    }
}

/// Per-particle observables written by an observing force evaluation.
#[derive(Clone, Debug, Default)]
pub struct PerParticle {
    /// s_i = sum_j f^el_{ij,x} r_{ij,y}; sigma_i = -(N / 2V) s_i (paper, per-particle stress).
    pub s: Vec<f64>,
    /// Contact number z_i.
    pub z: Vec<u32>,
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

/// Compute forces into `state.force`. With `OBS`, also fill `per` and return the pair sums.
pub fn compute<const OBS: bool>(
    state: &mut State,
    nl: &NeighborList,
    field: &ForceField,
    per: &mut PerParticle,
) -> PairSums {
    let n = state.len();
    if OBS {
        per.s.resize(n, 0.0);
        per.z.resize(n, 0);
    }
    let shifts = ImageShifts::new(&state.space, nl.offset_build, nl.strain_build);
    let ctx = Ctx {
        pos: &state.pos,
        vel: &state.vel,
        radius: &state.radius,
        nl,
        shifts: &shifts,
        law: field.law,
        gd: if field.law.dashpot_affine { field.shear_rate } else { 0.0 },
    };
    let force = &mut state.force;
    let parallel = n >= PARALLEL_MIN_PARTICLES && rayon::current_num_threads() > 1;
    let partials: Vec<PairSums> = if OBS {
        if parallel {
            force
                .par_chunks_mut(CHUNK)
                .zip(per.s.par_chunks_mut(CHUNK))
                .zip(per.z.par_chunks_mut(CHUNK))
                .enumerate()
                .map(|(c, ((f, s), z))| ctx.dispatch::<true>(c * CHUNK, f, s, z, field.damped))
                .collect()
        } else {
            force
                .chunks_mut(CHUNK)
                .zip(per.s.chunks_mut(CHUNK))
                .zip(per.z.chunks_mut(CHUNK))
                .enumerate()
                .map(|(c, ((f, s), z))| ctx.dispatch::<true>(c * CHUNK, f, s, z, field.damped))
                .collect()
        }
    } else {
        if parallel {
            force.par_chunks_mut(CHUNK).enumerate().for_each(|(c, f)| {
                ctx.dispatch::<false>(c * CHUNK, f, &mut [], &mut [], field.damped);
            });
        } else {
            force.chunks_mut(CHUNK).enumerate().for_each(|(c, f)| {
                ctx.dispatch::<false>(c * CHUNK, f, &mut [], &mut [], field.damped);
            });
        }
        return PairSums::default();
    };
    partials.iter().fold(PairSums::default(), |a, p| a.add(p))
}

struct Ctx<'a> {
    pos: &'a [DVec3],
    vel: &'a [DVec3],
    radius: &'a [f64],
    nl: &'a NeighborList,
    shifts: &'a ImageShifts,
    law: SpringDashpot,
    gd: f64,
}

impl Ctx<'_> {
    /// Dispatch to the kernel monomorphised for the dashpot on or off.
    #[inline(always)]
    fn dispatch<const OBS: bool>(
        &self,
        first: usize,
        f: &mut [DVec3],
        s: &mut [f64],
        z: &mut [u32],
        damped: bool,
    ) -> PairSums {
        if damped {
            self.chunk::<OBS, true>(first, f, s, z)
        } else {
            self.chunk::<OBS, false>(first, f, s, z)
        }
    }

    #[inline(always)]
    fn chunk<const OBS: bool, const DAMP: bool>(
        &self,
        first: usize,
        force: &mut [DVec3],
        s_out: &mut [f64],
        z_out: &mut [u32],
    ) -> PairSums {
        let mut sums = PairSums::default();
        for (k, f_out) in force.iter_mut().enumerate() {
            let i = first + k;
            let ri = self.pos[i];
            let ui = self.vel[i];
            let rad_i = self.radius[i];
            let mut f = DVec3::ZERO;
            let mut s = 0.0;
            let mut z = 0u32;
            for &e in self.nl.neighbors(i) {
                let (j, code) = unpack(e);
                let d = ri - self.pos[j] - self.shifts.shift[code];
                let r2 = d.length_squared();
                let c = rad_i + self.radius[j];
                // Strict contact (spec §2: xi > 0); coincident centres carry no defined normal.
                if !(r2 < c * c && r2 > 0.0) {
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
                f += nrm * (f_el + f_dis);
                if OBS {
                    let ry_over_r = d.y * inv;
                    let fxry_el = f_el * d.x * ry_over_r;
                    s += fxry_el;
                    z += 1;
                    sums.fxry_dis += f_dis * d.x * ry_over_r;
                    sums.virial_el += f_el * r;
                    sums.virial_dis += f_dis * r;
                    sums.energy2 += self.law.energy(xi);
                    sums.max_overlap = sums.max_overlap.max(xi);
                }
            }
            *f_out = f;
            if OBS {
                s_out[k] = s;
                z_out[k] = z;
                sums.fxry_el += s;
                sums.s2 += s * s;
                sums.contacts += z as u64;
                sums.z2 += (z as u64) * (z as u64);
            }
        }
        sums
    }
}
