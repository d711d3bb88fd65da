//! Lees-Edwards simple-shear box (Lees & Edwards, J. Phys. C 5, 1921 (1972)), sliding-brick form.
//!
//! Owns the geometry of a cubic box of side `L` sheared along x with gradient along y:
//! the accumulated strain, the image offset, wrapping and the minimum image (docs/model.md §3.3).
//! In two dimensions (docs/model.md §16) the box is the square L x L in the plane z = 0, where
//! every position, velocity and force of a 2D state lies: the 3-vectors' z components are then
//! exactly zero throughout (as LAMMPS's `dimension 2` and HOOMD-blue store disks), so the same
//! engine runs both, and only the box's measure and the stress normalisation know the dimension.
//! It owns no particles; the neighbour list and force loop use it only through
//! [`LeesEdwardsBox::min_image`], [`LeesEdwardsBox::wrap`] and [`ImageShifts`].

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// The sheared periodic box. Flow along +x, gradient along +y, vorticity along z.
///
/// `strain` is the accumulated strain gamma, a state variable of its own (docs/model.md §13): it is never
/// recovered from the wrapped offset.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LeesEdwardsBox {
    /// Box edge L (units of d).
    pub l: f64,
    /// Accumulated shear strain gamma.
    pub strain: f64,
    /// The spatial dimension, 3 or 2 (`system.dimension`); absent from 3D checkpoints, which
    /// so keep their bytes.
    #[serde(default = "three", skip_serializing_if = "is_three")]
    pub dimension: u8,
}

/// The paper's dimension, and the default of `system.dimension`.
pub const DEFAULT_DIMENSION: u8 = 3;

fn three() -> u8 {
    DEFAULT_DIMENSION
}

fn is_three(d: &u8) -> bool {
    *d == DEFAULT_DIMENSION
}

impl LeesEdwardsBox {
    /// The cubic 3D box of edge l.
    pub fn new(l: f64) -> Self {
        Self::of_dimension(l, DEFAULT_DIMENSION)
    }

    /// The box of edge l in `dimension` (2: the square in the plane z = 0).
    pub fn of_dimension(l: f64, dimension: u8) -> Self {
        Self { l, strain: 0.0, dimension }
    }

    /// Whether the box is the 2D square.
    pub fn is_planar(&self) -> bool {
        self.dimension == 2
    }

    /// The dimension d as a number, for the 1/d of pressures and the d of dV/dL.
    pub fn dims(&self) -> f64 {
        self.dimension as f64
    }

    /// The box's measure: the volume L^3, or the area L^2 in 2D, by which stresses are
    /// normalised (docs/model.md §16: stresses per area in 2D).
    pub fn volume(&self) -> f64 {
        if self.is_planar() {
            self.l * self.l
        } else {
            self.l * self.l * self.l
        }
    }

    /// dV/dL = d L^(d-1) (what a box force conjugate to L carries).
    pub fn volume_per_edge(&self) -> f64 {
        if self.is_planar() {
            2.0 * self.l
        } else {
            3.0 * self.l * self.l
        }
    }

    /// Image offset Delta_x = (gamma L) mod L, in [0, L) (docs/model.md §3.3).
    pub fn offset(&self) -> f64 {
        rem_unit(self.strain * self.l, self.l)
    }

    /// Minimum-image separation of d = r_i - r_j: y first, then the offset, then x and z
    /// (docs/model.md §3.3). Used where speed matters less than in the force loop
    /// (brute-force checks, diagnostics). The force loop uses [`ImageShifts`] instead.
    pub fn min_image(&self, d: DVec3) -> DVec3 {
        let (ny, nx, nz) = self.image_of(d);
        d - self.shift(nx, ny, nz, self.offset())
    }

    /// Image indices (n_y, n_x, n_z) such that d - shift(n) is the minimum image, for any d.
    pub fn image_of(&self, d: DVec3) -> (i32, i32, i32) {
        let l = self.l;
        let ny = (d.y / l).round();
        let dx = d.x - ny * self.offset();
        ((ny) as i32, (dx / l).round() as i32, (d.z / l).round() as i32)
    }

    /// [`Self::image_of`] for the separation of two wrapped positions (components in
    /// (-L, L)), by comparisons instead of `round()`: the list build calls it for every
    /// candidate pair. `offset` is [`Self::offset`], passed in so that a loop over pairs
    /// computes it (an fmod) once.
    #[inline(always)]
    pub fn image_of_wrapped(&self, d: DVec3, offset: f64) -> (i32, i32, i32) {
        let l = self.l;
        let ny = nearest(d.y, l);
        let dx = d.x - ny as f64 * offset;
        (ny, nearest(dx, l), nearest(d.z, l))
    }

    /// Translation of the image (n_x, n_y, n_z) of the lattice with vectors
    /// a = (L,0,0), b = (offset, L, 0), c = (0,0,L).
    pub fn shift(&self, nx: i32, ny: i32, nz: i32, offset: f64) -> DVec3 {
        let l = self.l;
        DVec3::new(nx as f64 * l + ny as f64 * offset, ny as f64 * l, nz as f64 * l)
    }

    /// Wrap a position into [0, L)^3 with the Lees-Edwards rule: crossing y moves x by the
    /// offset (docs/model.md §3.3). Peculiar velocities need no correction. Idempotent.
    pub fn wrap(&self, r: DVec3) -> DVec3 {
        let l = self.l;
        let ny = (r.y / l).floor();
        let y = rem_unit(r.y - ny * l, l);
        let x = rem_unit(r.x - ny * self.offset(), l);
        let z = rem_unit(r.z, l);
        DVec3::new(x, y, z)
    }
}

/// round(a / l) for |a| < 2.5 l by comparisons: `f64::round` is an out-of-line call on the
/// default x86-64 target, and this runs for every candidate pair of every list build.
/// (Exact halves may go either way; both images are then equally near.)
#[inline(always)]
fn nearest(a: f64, l: f64) -> i32 {
    let h = 0.5 * l;
    (a > h) as i32 + (a > 3.0 * h) as i32 - (a < -h) as i32 - (a < -3.0 * h) as i32
}

/// `a mod l` in [0, l), guarding the round-up of tiny negatives to exactly l.
fn rem_unit(a: f64, l: f64) -> f64 {
    let r = a.rem_euclid(l);
    if r >= l {
        0.0
    } else {
        r
    }
}

/// Number of distinct image codes: n_x in -2..=2 (the offset can push the x image one
/// further), n_y and n_z in -1..=1.
pub const IMAGE_CODES: usize = 45;

/// Encode image indices into one small code, so the neighbour list stores one byte per pair.
pub fn image_code(nx: i32, ny: i32, nz: i32) -> u32 {
    debug_assert!((-2..=2).contains(&nx) && (-1..=1).contains(&ny) && (-1..=1).contains(&nz));
    ((nx + 2) * 9 + (ny + 1) * 3 + (nz + 1)) as u32
}

/// Decode an image code.
pub fn image_indices(code: u32) -> (i32, i32, i32) {
    let c = code as i32;
    (c / 9 - 2, (c / 3) % 3 - 1, c % 3 - 1)
}

/// Slots of the shift table: every value the 6 code bits of a list entry can take, so that
/// indexing by an entry's code needs no bounds check (the slots past [`IMAGE_CODES`] stay zero
/// and no list entry names them).
pub const IMAGE_SLOTS: usize = 64;

/// The 45 image translations at the current strain, for a list built at strain `strain_build`
/// with offset `offset_build`. Positions are not wrapped between list builds, so the offset
/// must advance continuously: D = offset_build + (gamma - gamma_build) L. The translation of
/// code(-n) is the exact negation of that of code(n), which keeps pair forces exactly
/// antisymmetric in the full-list loop.
#[derive(Clone, Debug)]
pub struct ImageShifts {
    pub shift: [DVec3; IMAGE_SLOTS],
}

impl ImageShifts {
    pub fn new(space: &LeesEdwardsBox, offset_build: f64, strain_build: f64) -> Self {
        let d = offset_build + (space.strain - strain_build) * space.l;
        let mut shift = [DVec3::ZERO; IMAGE_SLOTS];
        for (code, s) in shift[..IMAGE_CODES].iter_mut().enumerate() {
            let (nx, ny, nz) = image_indices(code as u32);
            *s = space.shift(nx, ny, nz, d);
        }
        Self { shift }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip() {
        for nx in -2..=2 {
            for ny in -1..=1 {
                for nz in -1..=1 {
                    let c = image_code(nx, ny, nz);
                    assert!((c as usize) < IMAGE_CODES);
                    assert_eq!(image_indices(c), (nx, ny, nz));
                }
            }
        }
    }

    #[test]
    fn offset_follows_strain_modulo_l() {
        let mut b = LeesEdwardsBox::new(10.0);
        b.strain = 2.25;
        assert!((b.offset() - 2.5).abs() < 1e-12);
        b.strain = -0.25;
        assert!((b.offset() - 7.5).abs() < 1e-12);
    }
}
