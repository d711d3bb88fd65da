//! Instantaneous observables from one observing force evaluation (paper Eq. 1; docs/model.md §6.1–§6.3).
//!
//! Conventions (docs/model.md §13): sigma = -P_xy, positive for flow along +x increasing with +y;
//! pressure positive for repulsion. Stresses in k/d, energies in k d^2.

use crate::contact::SpringDashpot;
use crate::forces::{PairSums, Scratch};
use crate::state::State;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Observables {
    pub strain: f64,
    /// Elastic shear stress sigma = -(1/V) sum_{i<j} f^el_x r_y (paper Eq. 1, contacts once).
    pub sigma_el: f64,
    /// Dashpot part, same form with f^dis.
    pub sigma_dis: f64,
    /// Kinetic part -(1/V) sum_i m u_x u_y from peculiar velocities.
    pub sigma_kin: f64,
    /// P_el = (1/3V) sum_{i<j} f^el . r.
    pub pressure_el: f64,
    pub pressure_dis: f64,
    /// (1/3V) sum_i m |u_i|^2.
    pub pressure_kin: f64,
    /// Potential energy per particle U/N, U = sum_{i<j} (k/2) xi^2.
    pub energy: f64,
    /// Mean contact number z = (1/N) sum_i z_i, rattlers included (docs/model.md §6.3).
    pub z: f64,
    /// (1/N) sum_i sigma_i^2 with sigma_i = -(N/2V) sum_j f^el_x r_y (paper, per-particle stress).
    pub sigma_local_sq: f64,
    /// (1/N) sum_i z_i^2.
    pub z_local_sq: f64,
    /// Largest overlap xi.
    pub max_overlap: f64,
    /// Fraction of the contacts at the Coulomb limit (frictional contacts, docs/model.md
    /// §2.2); 0 without friction (and then absent from checkpoints).
    #[serde(default, skip_serializing_if = "crate::contact::is_zero")]
    pub sliding: f64,
    /// Under constant pressure only (docs/model.md §4.4; 0 otherwise, and then absent from
    /// checkpoints): the volume fraction, mu = sigma / P of the total stresses and the
    /// inertial number.
    #[serde(default, skip_serializing_if = "crate::contact::is_zero")]
    pub phi: f64,
    #[serde(default, skip_serializing_if = "crate::contact::is_zero")]
    pub mu: f64,
    #[serde(default, skip_serializing_if = "crate::contact::is_zero")]
    pub inertial_number: f64,
}

impl Observables {
    pub fn from_sums(state: &State, sums: &PairSums, mass: f64) -> Self {
        let n = state.len() as f64;
        // Stresses per volume, per area in 2D; P is the trace over d (docs/model.md §16).
        let (v, d) = (state.space.volume(), state.space.dims());
        let (mut kxy, mut k2) = (0.0, 0.0);
        // With a mass per particle the sums carry the masses and the common factor is 1.
        let mass = if state.mass.is_empty() {
            for u in &state.vel {
                kxy += u.x * u.y;
                k2 += u.length_squared();
            }
            mass
        } else {
            for (u, m) in state.vel.iter().zip(&state.mass) {
                kxy += m * u.x * u.y;
                k2 += m * u.length_squared();
            }
            1.0
        };
        let local = n / (2.0 * v);
        Self {
            strain: state.space.strain,
            sigma_el: -sums.fxry_el / v,
            sigma_dis: -sums.fxry_dis / v,
            sigma_kin: -mass * kxy / v,
            pressure_el: sums.virial_el / (d * v),
            pressure_dis: sums.virial_dis / (d * v),
            pressure_kin: mass * k2 / (d * v),
            energy: sums.energy / n,
            z: sums.contacts as f64 / n,
            sigma_local_sq: local * local * sums.s2 / n,
            z_local_sq: sums.z2 as f64 / n,
            max_overlap: sums.max_overlap,
            sliding: if sums.sliding > 0 {
                2.0 * sums.sliding as f64 / sums.contacts as f64
            } else {
                0.0
            },
            phi: 0.0,
            mu: 0.0,
            inertial_number: 0.0,
        }
    }

    /// Per-particle stresses sigma_i in slot order.
    pub fn sigma_i(state: &State, per: &Scratch) -> Vec<f64> {
        let scale = -(state.len() as f64) / (2.0 * state.space.volume());
        per.s.iter().map(|s| scale * s).collect()
    }
}

/// Fewest contacts of a particle that is not a rattler: d + 1 = 4 without friction, where
/// normal forces alone must balance (3 for disks); 2 with friction, where tangential forces
/// can hold a sphere (or a disk) between two contacts (docs/model.md §6.3).
pub const RATTLER_BELOW: usize = 4;
pub const RATTLER_BELOW_2D: usize = 3;
pub const RATTLER_BELOW_FRICTIONAL: usize = 2;

/// Mean contact number without rattlers, z_nr (docs/model.md §6.3, diagnostic): particles with
/// fewer than [`RATTLER_BELOW`] contacts ([`RATTLER_BELOW_FRICTIONAL`] with friction) are removed repeatedly until none is left, then z is taken over the
/// remaining particles and their remaining contacts. Returns (z_nr, number of rattlers).
pub fn z_without_rattlers(
    state: &State,
    nl: &crate::neighbor::NeighborList,
    law: &SpringDashpot,
) -> (f64, usize) {
    let fewest = match (law.is_frictional(), state.space.is_planar()) {
        (true, _) => RATTLER_BELOW_FRICTIONAL,
        (false, false) => RATTLER_BELOW,
        (false, true) => RATTLER_BELOW_2D,
    };
    let shifts = crate::space::ImageShifts::new(&state.space, nl.offset_build, nl.strain_build);
    let n = state.len();
    let mut contacts: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (i, j, code) in nl.pairs() {
        let d = state.pos[i] - state.pos[j] - shifts.shift[code];
        let c = state.radius[i] + state.radius[j];
        if d.length_squared() < c * c {
            contacts[i].push(j);
            contacts[j].push(i);
        }
    }
    let mut alive = vec![true; n];
    let mut degree: Vec<usize> = contacts.iter().map(|c| c.len()).collect();
    loop {
        let mut removed = false;
        for i in 0..n {
            if alive[i] && degree[i] < fewest {
                alive[i] = false;
                removed = true;
                for &j in &contacts[i] {
                    if alive[j] {
                        degree[j] -= 1;
                    }
                }
            }
        }
        if !removed {
            break;
        }
    }
    let kept = alive.iter().filter(|&&a| a).count();
    let total: usize = (0..n).filter(|&i| alive[i]).map(|i| degree[i]).sum();
    let z = if kept > 0 { total as f64 / kept as f64 } else { 0.0 };
    (z, n - kept)
}
