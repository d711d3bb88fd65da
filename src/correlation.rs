//! Spatial correlations of the non-affine (peculiar) velocities over the steady state, and the
//! length they give (docs/model.md §6.6; Olsson & Teitel, PRL 99, 178001 (2007)).
//!
//! Two functions of the separation, both normalised by the mean square at the same samples:
//! - the full one, C(r) = <u_i . u_j>_{|r_ij| = r} / <u^2>;
//! - the transverse one along the flow, C_perp(x) = <u_{y,i} u_{y,j}> / <u_y^2> over pairs
//!   separated along the flow direction x (|dy|, |dz| < [`TUBE`]), binned in |dx|: the
//!   function Olsson & Teitel read their length from. Its first minimum, negative where the
//!   flow is organised in counter-rotating swirls, is at xi.
//!
//! In 2D (docs/model.md §16) every dz is 0, so the tube is the strip |dy| < [`TUBE`] along the
//! flow: Olsson & Teitel's own 2D definition, C(x) = <u_y(0) u_y(x)>.
//!
//! Separations are Lees-Edwards minimum images, up to L/2. Each sample takes every particle
//! against at most [`MAX_PROBES`] probe particles (O(MAX_PROBES N)); runs sample it every
//! `output.correlation_every` of strain in the window, sparsely enough that it costs about a
//! per cent of the shear loop.

use crate::state::State;
use serde::{Deserialize, Serialize};

/// Bin width in d.
pub const BIN: f64 = 0.1;
/// Half-width (d) of the square tube around the flow axis that the transverse function uses.
pub const TUBE: f64 = 0.5;
/// At most this many probe particles per sample (evenly strided over the particles).
pub const MAX_PROBES: usize = 256;

/// Running sums over samples.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct VelocityCorrelation {
    /// Sum of u_i . u_j per bin of r, and the pair counts.
    full: Vec<f64>,
    full_pairs: Vec<u64>,
    /// Sum of u_{y,i} u_{y,j} per bin of |dx| over pairs in the tube, and the pair counts.
    transverse: Vec<f64>,
    transverse_pairs: Vec<u64>,
    /// Sums of u^2 and u_y^2 over the probes of all samples, and their number.
    u2: f64,
    uy2: f64,
    probes: u64,
    pub samples: u64,
}

/// One bin of the two functions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CorrelationRow {
    /// Bin centre (d).
    pub r: f64,
    pub full: f64,
    pub transverse: f64,
    pub full_pairs: u64,
    pub transverse_pairs: u64,
}

/// What a run reports of its correlations (`summary.json`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CorrelationSummary {
    pub samples: u64,
    /// Position of the first minimum of C_perp after it turns negative (NaN if it never does).
    pub xi: f64,
    /// First r where C(r) falls below 1/e (NaN if it does not within L/2).
    pub decay_length: f64,
}

impl VelocityCorrelation {
    /// Add the velocities of `state` as one sample.
    pub fn add(&mut self, state: &State) {
        let (n, space) = (state.len(), &state.space);
        let r_max = 0.5 * space.l;
        // The last bin may be partial: it ends at L/2.
        let bins = (r_max / BIN).ceil() as usize;
        for v in [&mut self.full, &mut self.transverse] {
            v.resize(bins, 0.0);
        }
        for v in [&mut self.full_pairs, &mut self.transverse_pairs] {
            v.resize(bins, 0);
        }
        // Wrapped positions: their separations lie in (-L, L), where the minimum image is
        // found by comparisons (the list builder's rule) instead of rounding.
        let pos: Vec<_> = state.pos.iter().map(|&p| space.wrap(p)).collect();
        let (vel, offset) = (&state.vel, space.offset());
        for i in (0..n).step_by(n.div_ceil(MAX_PROBES).max(1)) {
            let ui = vel[i];
            self.u2 += ui.length_squared();
            self.uy2 += ui.y * ui.y;
            self.probes += 1;
            for j in (0..n).filter(|&j| j != i) {
                let d = pos[i] - pos[j];
                let (ny, nx, nz) = space.image_of_wrapped(d, offset);
                let d = d - space.shift(nx, ny, nz, offset);
                let r = d.length();
                if r < r_max {
                    let b = ((r / BIN) as usize).min(bins - 1);
                    self.full[b] += ui.dot(vel[j]);
                    self.full_pairs[b] += 1;
                }
                if d.y.abs() < TUBE && d.z.abs() < TUBE && d.x.abs() < r_max {
                    let b = ((d.x.abs() / BIN) as usize).min(bins - 1);
                    self.transverse[b] += ui.y * vel[j].y;
                    self.transverse_pairs[b] += 1;
                }
            }
        }
        self.samples += 1;
    }

    /// The two functions per bin (NaN in a bin without pairs).
    pub fn rows(&self) -> Vec<CorrelationRow> {
        let probes = self.probes.max(1) as f64;
        let (u2, uy2) = (self.u2 / probes, self.uy2 / probes);
        let mean = |s: f64, c: u64, norm: f64| if c > 0 { s / c as f64 / norm } else { f64::NAN };
        (0..self.full.len())
            .map(|b| CorrelationRow {
                r: (b as f64 + 0.5) * BIN,
                full: mean(self.full[b], self.full_pairs[b], u2),
                transverse: mean(self.transverse[b], self.transverse_pairs[b], uy2),
                full_pairs: self.full_pairs[b],
                transverse_pairs: self.transverse_pairs[b],
            })
            .collect()
    }

    pub fn summary(&self) -> CorrelationSummary {
        let rows = self.rows();
        CorrelationSummary {
            samples: self.samples,
            xi: first_negative_minimum(&rows),
            decay_length: rows.iter().find(|r| r.full < (-1.0f64).exp()).map_or(f64::NAN, |r| r.r),
        }
    }
}

/// The first local minimum of C_perp (smoothed over three bins) once it has turned negative.
fn first_negative_minimum(rows: &[CorrelationRow]) -> f64 {
    let c: Vec<f64> = rows.iter().map(|r| r.transverse).collect();
    let smooth: Vec<f64> = (0..c.len())
        .map(|k| {
            let w: Vec<f64> = c[k.saturating_sub(1)..(k + 2).min(c.len())]
                .iter()
                .copied()
                .filter(|v| v.is_finite())
                .collect();
            if w.is_empty() {
                f64::NAN
            } else {
                w.iter().sum::<f64>() / w.len() as f64
            }
        })
        .collect();
    let Some(start) = smooth.iter().position(|&v| v < 0.0) else { return f64::NAN };
    (start..smooth.len())
        .find(|&k| smooth.get(k + 1).is_none_or(|&next| !(next < smooth[k])))
        .map_or(f64::NAN, |k| rows[k].r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::space::LeesEdwardsBox;
    use glam::DVec3;

    #[test]
    fn the_minimum_is_read_after_the_function_turns_negative() {
        let row = |r: f64, t: f64| CorrelationRow {
            r,
            full: 0.0,
            transverse: t,
            full_pairs: 1,
            transverse_pairs: 1,
        };
        let c = [1.0, 0.6, 0.2, -0.1, -0.3, -0.4, -0.3, -0.1, 0.0, 0.05];
        let rows: Vec<_> = c.iter().enumerate().map(|(k, &t)| row(k as f64, t)).collect();
        assert_eq!(first_negative_minimum(&rows), 5.0);
        let positive: Vec<_> = (0..10).map(|k| row(k as f64, 1.0 / (1.0 + k as f64))).collect();
        assert!(first_negative_minimum(&positive).is_nan());
    }

    #[test]
    fn a_uniform_flow_is_perfectly_correlated_and_a_staggered_one_anticorrelated() {
        // A simple cubic lattice of spacing 1 in a box of 8.
        let l = 8.0;
        let mut pos = Vec::new();
        for x in 0..8 {
            for y in 0..8 {
                for z in 0..8 {
                    pos.push(DVec3::new(x as f64, y as f64, z as f64) + 0.5);
                }
            }
        }
        let mut s = State::new(LeesEdwardsBox::new(l), pos);
        for u in s.vel.iter_mut() {
            *u = DVec3::new(0.3, -0.2, 0.1);
        }
        let mut c = VelocityCorrelation::default();
        c.add(&s);
        for r in c.rows().iter().filter(|r| r.full_pairs > 0) {
            assert!((r.full - 1.0).abs() < 1e-12, "{r:?}");
        }
        // u_y alternating in sign along x: C_perp(x) = (-1)^x at the lattice distances.
        let n_x: Vec<i64> = s.pos.iter().map(|p| (p.x - 0.5).round() as i64).collect();
        for (u, nx) in s.vel.iter_mut().zip(&n_x) {
            *u = DVec3::new(0.0, if nx % 2 == 0 { 1.0 } else { -1.0 }, 0.0);
        }
        let mut c = VelocityCorrelation::default();
        c.add(&s);
        let rows = c.rows();
        let at = |x: f64| rows.iter().find(|r| (r.r - x).abs() < 0.06).unwrap().transverse;
        assert!((at(1.05) + 1.0).abs() < 1e-12 && (at(2.05) - 1.0).abs() < 1e-12);
        let xi = c.summary().xi;
        assert!((xi - 1.0).abs() <= BIN, "first minimum at x = 1, not {xi}");
    }

    #[test]
    fn in_2d_the_strip_along_the_flow_carries_the_transverse_function() {
        // A square lattice of disks, spacing 1, box 8: u_y in stripes of period 4 along x
        // (+, +, -, -) gives C_perp(x) = 1, 0, -1, 0 at x = 0..3 and its minimum at 2.
        let mut pos = Vec::new();
        for x in 0..8 {
            for y in 0..8 {
                pos.push(DVec3::new(x as f64 + 0.5, y as f64 + 0.5, 0.0));
            }
        }
        let mut s = State::new(LeesEdwardsBox::of_dimension(8.0, 2), pos);
        for (u, p) in s.vel.iter_mut().zip(&s.pos) {
            let k = (p.x - 0.5).round() as i64;
            *u = DVec3::new(0.0, if k % 4 < 2 { 1.0 } else { -1.0 }, 0.0);
        }
        let mut c = VelocityCorrelation::default();
        c.add(&s);
        let rows = c.rows();
        let at = |x: f64| rows.iter().find(|r| (r.r - x).abs() < 0.06).unwrap().transverse;
        assert!(at(1.05).abs() < 1e-12 && (at(2.05) + 1.0).abs() < 1e-12, "{}", at(2.05));
        // Only the pairs in the strip: a probe's row (dy = 0) at |dx| = 1, 2, 3 (< L/2), six.
        let strip: u64 = rows.iter().map(|r| r.transverse_pairs).sum();
        assert_eq!(strip, 64 * 6);
        assert!((c.summary().xi - 2.0).abs() <= BIN);
    }
}
