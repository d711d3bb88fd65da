//! Tangential friction: the Cundall–Strack linear spring-dashpot with a Coulomb slider and
//! per-contact history, and the frictional pair loop (docs/model.md §2.2). Off (mu = 0, the
//! paper's frictionless spheres) the engine never enters this file and allocates none of it.
//!
//! Per contact of normal n (from j to i), per time step:
//! - relative velocity of the contact points v = (u_i - u_j + gammadot d_y e_x)
//!   - (R_i omega_i + R_j omega_j) x n, tangential part v_t = v - (v . n) n;
//! - the stored displacement xi_t is turned into the new tangent plane keeping its length
//!   (objectivity; LAMMPS `tangential linear_history`), then xi_t += v_t dt;
//! - F_t = -k_t xi_t - eta_t v_t; if |F_t| > mu |F_n| (the Coulomb slider) F_t is cut to
//!   mu |F_n| along itself and xi_t = -(F_t + eta_t v_t) / k_t, the spring that holds it;
//! - F_t acts on i at its contact point, -F_t on j: torques -R_i n x F_t and -R_j n x F_t.
//!
//! References: Cundall & Strack, Geotechnique 29, 47 (1979); Silbert et al., PRE 64, 051302
//! (2001) (k_t = 2/7 k); Luding, Granular Matter 10, 235 (2008).
//!
//! The history is keyed by the pair's particle ids, so it survives neighbour-list builds, the
//! inner list's refreshes, the re-sorting of particles and Lees-Edwards crossings (the pair's
//! separation is continuous across the boundary). An evaluation advances it by the field's
//! `dt` (the step just drifted: the MD step, or FIRE's); one with `dt = 0` (an observation,
//! the start's evaluation) reads it without changing it, so observing never changes the
//! dynamics. An affine strain step outside the dynamics (AQS) adds its own tangential
//! displacement ([`shear_history`]).
//!
//! The loop is serial over the rows of the half list in order (its bits do not depend on the
//! thread count); the frictionless loop of `forces.rs` keeps its speed.

use crate::contact::SpringDashpot;
use crate::forces::{ForceField, PairSums, Scratch};
use crate::neighbor::{unpack, NeighborList};
use crate::space::ImageShifts;
use crate::state::State;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// k_t / k = 2/7: the tangential and normal oscillations of two solid spheres then have the
/// same period (Silbert et al. 2001; LAMMPS's default for `Kt NULL`).
pub const DEFAULT_KT_OVER_K: f64 = 2.0 / 7.0;
/// eta_t / eta = 1/2 (LAMMPS's default for `gamma_t NULL`).
pub const DEFAULT_ETAT_OVER_ETA: f64 = 0.5;
/// Moment of inertia of a solid sphere, I = (2/5) m R^2.
pub const INERTIA_FACTOR: f64 = 0.4;

/// The tangential law of a frictional contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tangential {
    /// k_t.
    pub stiffness: f64,
    /// eta_t.
    pub damping: f64,
    /// mu.
    pub friction: f64,
}

impl SpringDashpot {
    /// The tangential law, when the contacts have friction (mu > 0).
    pub fn tangential(&self) -> Option<Tangential> {
        (self.friction > 0.0).then(|| Tangential {
            stiffness: self.tangential_stiffness.unwrap_or(DEFAULT_KT_OVER_K * self.stiffness),
            damping: self.tangential_damping.unwrap_or(DEFAULT_ETAT_OVER_ETA * self.damping),
            friction: self.friction,
        })
    }
}

/// Lookups of one evaluation in the history of the last. On the same list build the rows
/// are valid and visited in order: the stored contacts of row i follow those of earlier rows,
/// so a lookup skips to row i and scans its few entries. After a build (particles re-sorted),
/// a binary search in an index sorted once.
struct Lookup<'a> {
    history: &'a ContactHistory,
    walk: bool,
    cursor: usize,
    sorted: Option<Vec<u32>>,
}

impl<'a> Lookup<'a> {
    fn new(history: &'a ContactHistory, list_builds: u64) -> Self {
        let walk = history.list_builds == list_builds && history.rows.len() == history.keys.len();
        Self { history, walk, cursor: 0, sorted: None }
    }

    fn get(&mut self, row: u32, key: (u32, u32)) -> DVec3 {
        let h = self.history;
        if self.walk {
            while h.rows.get(self.cursor).is_some_and(|&r| r < row) {
                self.cursor += 1;
            }
            let mut k = self.cursor;
            while h.rows.get(k) == Some(&row) {
                if h.keys[k] == key {
                    return h.xi[k];
                }
                k += 1;
            }
            return DVec3::ZERO;
        }
        let sorted = self.sorted.get_or_insert_with(|| {
            let mut idx: Vec<u32> = (0..h.keys.len() as u32).collect();
            idx.sort_unstable_by_key(|&k| h.keys[k as usize]);
            idx
        });
        match sorted.binary_search_by_key(&key, |&k| h.keys[k as usize]) {
            Ok(p) => h.xi[sorted[p] as usize],
            Err(_) => DVec3::ZERO,
        }
    }
}

/// Moment of inertia of a sphere of mass m and radius R.
pub fn inertia(mass: f64, radius: f64) -> f64 {
    INERTIA_FACTOR * mass * radius * radius
}

/// The tangential displacement xi_t of every contact, keyed by (lower id, higher id), in the
/// order the pair loop met them, with the row (slot) it met each in and the list build it
/// ran on: until the next build the rows stay valid, so a lookup is a walk along the rows
/// ([`Lookup`]); after one, a binary search.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ContactHistory {
    pub keys: Vec<(u32, u32)>,
    pub xi: Vec<DVec3>,
    #[serde(default)]
    pub rows: Vec<u32>,
    /// `NeighborList::builds` when it was written.
    #[serde(default)]
    pub list_builds: u64,
}

impl ContactHistory {
    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    pub fn len(&self) -> usize {
        self.keys.len()
    }

    /// The sum over contacts of (k_t / 2) |xi_t|^2 (the tangential springs' energy).
    pub fn energy(&self, stiffness: f64) -> f64 {
        self.xi.iter().map(|x| 0.5 * stiffness * x.length_squared()).sum()
    }
}

/// The mean of a frictional observable over the steady-state window's samples.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WindowMean {
    pub samples: u64,
    pub sum: f64,
}

impl WindowMean {
    pub fn is_empty(&self) -> bool {
        self.samples == 0
    }

    pub fn add(&mut self, x: f64) {
        self.samples += 1;
        self.sum += x;
    }

    pub fn mean(&self) -> f64 {
        self.sum / self.samples as f64
    }
}

/// Forget the rotations and the contact history (after a frictionless relaxation).
pub fn clear(state: &mut State) {
    state.omega.clear();
    state.torque.clear();
    state.history = ContactHistory::default();
}

/// The tangential displacement an affine strain step dgamma (x += dgamma y, AQS) gives each
/// stored contact: the tangential part of dgamma r_y e_x, r the pair's separation now.
pub fn shear_history(state: &mut State, dgamma: f64) {
    if state.history.is_empty() {
        return;
    }
    let mut slot = vec![0usize; state.len()];
    for (k, &id) in state.id.iter().enumerate() {
        slot[id as usize] = k;
    }
    let (pos, space) = (&state.pos, &state.space);
    for (&(a, b), xi) in state.history.keys.iter().zip(state.history.xi.iter_mut()) {
        let d = space.min_image(pos[slot[a as usize]] - pos[slot[b as usize]]);
        let n = d.normalize();
        let step = DVec3::new(dgamma * d.y, 0.0, 0.0);
        *xi += step - n * step.dot(n);
    }
}

/// Start rotations: zero angular velocities and torques, for a state without them.
pub fn enable_rotations(state: &mut State) {
    let n = state.len();
    if state.omega.len() != n {
        state.omega = vec![DVec3::ZERO; n];
    }
    if state.torque.len() != n {
        state.torque = vec![DVec3::ZERO; n];
    }
}

/// The frictional contact forces and torques into `state.force` and `state.torque` (the
/// caller adds the background drag), the history advanced by the field's `dt` (read only at
/// dt = 0); the pair sums and, with
/// `obs`, s_i and z_i as the frictionless loop gives them, with the stress's symmetric part:
/// f_x r_y is (f_x r_y + f_y r_x) / 2, which for central forces is the same number
/// (docs/model.md §6.1).
pub fn evaluate(
    state: &mut State,
    nl: &NeighborList,
    field: &ForceField,
    t: Tangential,
    scratch: &mut Scratch,
    obs: bool,
) -> PairSums {
    let n = state.len();
    enable_rotations(state);
    if obs {
        scratch.s.clear();
        scratch.s.resize(n, 0.0);
        scratch.z.clear();
        scratch.z.resize(n, 0);
    }
    let shifts = ImageShifts::new(&state.space, nl.offset_build, nl.strain_build);
    let law = field.law;
    let damp = field.damped;
    let gd_normal = if law.dashpot_affine { field.shear_rate } else { 0.0 };
    let dt = field.dt;
    let advance = dt > 0.0;
    let eta_t = if damp { t.damping } else { 0.0 };
    let mut force = std::mem::take(&mut state.force);
    force.clear();
    force.resize(n, DVec3::ZERO);
    let mut torque = std::mem::take(&mut state.torque);
    torque.clear();
    torque.resize(n, DVec3::ZERO);
    let history = std::mem::take(&mut state.history);
    let mut lookup = Lookup::new(&history, nl.builds);
    let mut keys = Vec::with_capacity(history.len() + 16);
    let mut xis = Vec::with_capacity(history.len() + 16);
    let mut rows = Vec::with_capacity(history.len() + 16);
    let mut sums = PairSums::default();
    let table = nl.active();
    for i in 0..n {
        let (ri, ui, wi, rad_i) = (state.pos[i], state.vel[i], state.omega[i], state.radius[i]);
        for &e in table.neighbors(i) {
            let (j, code) = unpack(e);
            let d = ri - state.pos[j] - shifts.shift[code];
            let r2 = d.length_squared();
            let c = rad_i + state.radius[j];
            if !(r2 < c * c && r2 > 0.0) {
                continue;
            }
            let r = r2.sqrt();
            let nrm = d / r;
            let overlap = c - r;
            let mut w = ui - state.vel[j];
            let (f_el, f_dis) = if damp {
                let mut wn = w;
                wn.x += gd_normal * d.y;
                law.normal_force(overlap, wn.dot(nrm))
            } else {
                (law.stiffness * overlap, 0.0)
            };
            // The true relative velocity of the contact points (the affine flow included).
            w.x += field.shear_rate * d.y;
            let rad_j = state.radius[j];
            let vc = w - (wi * rad_i + state.omega[j] * rad_j).cross(nrm);
            let vt = vc - nrm * vc.dot(nrm);
            // Stored as the displacement of the lower id's contact point against the other's.
            let (id_i, id_j) = (state.id[i], state.id[j]);
            let sign = if id_i < id_j { 1.0 } else { -1.0 };
            let key = if id_i < id_j { (id_i, id_j) } else { (id_j, id_i) };
            let mut xi = lookup.get(i as u32, key) * sign;
            if advance {
                let before = xi.length();
                xi -= nrm * xi.dot(nrm);
                let after = xi.length();
                if after > 0.0 {
                    xi *= before / after;
                }
                xi += vt * dt;
            }
            let mut ft = -xi * t.stiffness - vt * eta_t;
            let limit = t.friction * (f_el + f_dis).abs();
            let ft_len = ft.length();
            let sliding = ft_len > limit;
            if sliding {
                ft = if ft_len > 0.0 { ft * (limit / ft_len) } else { DVec3::ZERO };
                if advance {
                    xi = -(ft + vt * eta_t) / t.stiffness;
                }
            }
            keys.push(key);
            rows.push(i as u32);
            xis.push(xi * sign);
            // The pressure's virial: the normal forces alone (F_t is normal to r), wanted at
            // every iteration of pressure-controlled FIRE.
            sums.virial_el += f_el * r;
            let f = nrm * (f_el + f_dis) + ft;
            force[i] += f;
            force[j] -= f;
            let arm = nrm.cross(ft);
            torque[i] -= arm * rad_i;
            torque[j] -= arm * rad_j;
            if obs {
                // Elastic: the normal spring and the tangential spring; dissipative: the
                // dashpots (all of F_t beyond the spring when sliding).
                let ft_el = if sliding { ft + vt * eta_t } else { -xi * t.stiffness };
                let fel = nrm * f_el + ft_el;
                let fdis = nrm * f_dis + (ft - ft_el);
                let sym = |f: DVec3| 0.5 * (f.x * d.y + f.y * d.x);
                let s = sym(fel);
                sums.fxry_el += s;
                sums.fxry_dis += sym(fdis);
                sums.virial_dis += f_dis * r;
                sums.energy += law.energy(overlap) + 0.5 * t.stiffness * xi.length_squared();
                sums.max_overlap = sums.max_overlap.max(overlap);
                scratch.s[i] += s;
                scratch.s[j] += s;
                scratch.z[i] += 1;
                scratch.z[j] += 1;
            }
            sums.sliding += sliding as u64;
        }
    }
    if obs {
        for (&s, &z) in scratch.s.iter().zip(&scratch.z) {
            sums.s2 += s * s;
            sums.contacts += z as u64;
            sums.z2 += (z as u64) * (z as u64);
        }
    }
    state.force = force;
    state.torque = torque;
    state.history = if advance {
        ContactHistory { keys, xi: xis, rows, list_builds: nl.builds }
    } else {
        history
    };
    sums
}
