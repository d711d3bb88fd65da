//! The microstate of one simulation: particle positions, peculiar velocities, forces, radii,
//! identities, the Lees-Edwards box with its accumulated strain, and the step counter.
//! Nothing else is state: neighbour lists and per-particle observables are workspace.
//!
//! Particles are kept in cell order (re-sorted at each neighbour-list build); `id` maps each
//! slot back to the particle's original index, and the species follows from it.

use crate::friction::ContactHistory;
use crate::space::LeesEdwardsBox;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Small diameter d = 1 (the length unit) and large diameter 1.4 d: the O'Hern et al. (2003)
/// 50:50 mixture used by the paper (docs/model.md §1).
pub const SMALL_DIAMETER: f64 = 1.0;
pub const LARGE_DIAMETER: f64 = 1.4;

/// Mean particle volume of the 50:50 mixture, (pi/12)(d^3 + (1.4 d)^3) = 0.9801769 d^3
/// (docs/model.md §1), so phi = N * MEAN_PARTICLE_VOLUME / L^3.
pub const MEAN_PARTICLE_VOLUME: f64 = std::f64::consts::PI / 12.0
    * (SMALL_DIAMETER * SMALL_DIAMETER * SMALL_DIAMETER
        + LARGE_DIAMETER * LARGE_DIAMETER * LARGE_DIAMETER);

/// Radius of particle `id`: even ids are small, odd ids large (docs/model.md §1, exactly N/2 each).
pub fn radius_of(id: u32) -> f64 {
    if id.is_multiple_of(2) {
        0.5 * SMALL_DIAMETER
    } else {
        0.5 * LARGE_DIAMETER
    }
}

/// Box edge for N particles of the mixture at volume fraction phi.
pub fn box_length(n: usize, phi: f64) -> f64 {
    (n as f64 * MEAN_PARTICLE_VOLUME / phi).cbrt()
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct State {
    pub space: LeesEdwardsBox,
    /// Positions; wrapped into the box at each neighbour-list build, free in between.
    pub pos: Vec<DVec3>,
    /// Peculiar (non-affine) velocities u_i (docs/model.md §3.2).
    pub vel: Vec<DVec3>,
    /// Total contact forces from the last force evaluation.
    pub force: Vec<DVec3>,
    pub radius: Vec<f64>,
    pub id: Vec<u32>,
    /// Time steps taken in the current protocol.
    pub step: u64,
    /// Angular velocities, with friction only (docs/model.md §2.2); empty otherwise.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub omega: Vec<DVec3>,
    /// Torques from the last force evaluation, with friction only.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub torque: Vec<DVec3>,
    /// Per-particle masses, with `system.masses = "volume"` only (docs/model.md §1.1); empty
    /// when every particle has the one mass `system.mass`, the paper's case.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub mass: Vec<f64>,
    /// The frictional contacts' tangential displacements (keyed by particle ids, so the
    /// slot order does not matter); empty without friction.
    #[serde(default, skip_serializing_if = "ContactHistory::is_empty")]
    pub history: ContactHistory,
}

impl State {
    /// A state with the given positions at zero velocity, ids 0..N and radii by id.
    pub fn new(space: LeesEdwardsBox, pos: Vec<DVec3>) -> Self {
        let n = pos.len();
        let id: Vec<u32> = (0..n as u32).collect();
        Self {
            space,
            radius: id.iter().map(|&i| radius_of(i)).collect(),
            vel: vec![DVec3::ZERO; n],
            force: vec![DVec3::ZERO; n],
            pos,
            id,
            step: 0,
            omega: Vec::new(),
            torque: Vec::new(),
            mass: Vec::new(),
            history: ContactHistory::default(),
        }
    }

    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// Forget the rotations and the contact history (after a frictionless relaxation).
    pub fn clear_rotations(&mut self) {
        self.omega.clear();
        self.torque.clear();
        self.history = ContactHistory::default();
    }

    /// Start rotations: zero angular velocities and torques, for a state without them.
    pub fn enable_rotations(&mut self) {
        let n = self.len();
        if self.omega.len() != n {
            self.omega = vec![DVec3::ZERO; n];
        }
        if self.torque.len() != n {
            self.torque = vec![DVec3::ZERO; n];
        }
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Volume fraction sum_i (4/3) pi R_i^3 / V, or the area fraction sum_i pi R_i^2 / A in 2D.
    pub fn phi(&self) -> f64 {
        self.particle_volume() / self.space.volume()
    }

    /// The particles' volume sum_i (4/3) pi R_i^3, or their area sum_i pi R_i^2 in 2D.
    pub fn particle_volume(&self) -> f64 {
        use std::f64::consts::PI;
        if self.space.is_planar() {
            self.radius.iter().map(|r| PI * r * r).sum()
        } else {
            self.radius.iter().map(|r| 4.0 / 3.0 * PI * r * r * r).sum()
        }
    }

    /// Reorder every per-particle array so that slot k holds what slot `perm[k]` held.
    pub fn permute(&mut self, perm: &[u32]) {
        fn apply<T: Copy>(v: &mut Vec<T>, perm: &[u32]) {
            let old = std::mem::take(v);
            *v = perm.iter().map(|&p| old[p as usize]).collect();
        }
        apply(&mut self.pos, perm);
        apply(&mut self.vel, perm);
        apply(&mut self.force, perm);
        apply(&mut self.radius, perm);
        apply(&mut self.id, perm);
        if !self.mass.is_empty() {
            apply(&mut self.mass, perm);
        }
        if !self.omega.is_empty() {
            apply(&mut self.omega, perm);
            apply(&mut self.torque, perm);
        }
    }

    /// The diameter that splits the species columns of XYZ and GSD files: the middle of the
    /// size range, 1.2 d for the paper's mixture (between its two sizes for any bidisperse
    /// one; the smaller and larger halves of the range for a continuous one).
    pub fn species_split(&self) -> f64 {
        let (lo, hi) =
            self.radius.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &r| (lo.min(r), hi.max(r)));
        // (2 r_min + 2 r_max) / 2
        lo + hi
    }

    /// Positions wrapped into the box, in original-id order (for output).
    pub fn wrapped_by_id(&self) -> Vec<(u32, DVec3, DVec3, f64)> {
        let mut rows: Vec<_> = (0..self.len())
            .map(|k| (self.id[k], self.space.wrap(self.pos[k]), self.vel[k], self.radius[k]))
            .collect();
        rows.sort_by_key(|r| r.0);
        rows
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_length_matches_spec_table() {
        // docs/model.md §1 table: N = 1000 at phi = 0.64 gives L = 11.527, at 0.65 L = 11.467.
        assert!((box_length(1000, 0.64) - 11.527).abs() < 5e-4);
        assert!((box_length(1000, 0.65) - 11.467).abs() < 5e-4);
        assert!((MEAN_PARTICLE_VOLUME - 0.9801769).abs() < 1e-7);
    }
}
