//! Widom-line points (docs/model.md §6.5): the peak of an ensemble susceptibility chi(phi) at
//! one shear rate, its position and height located off the grid, the continuous phi range
//! where chi stays within 90 % of the peak (the paper's Fig. 3 error bars), and how sure the
//! samples make it: a bootstrap over samples gives intervals for the position and the height
//! and the probability that the peak is interior to the grid at all (the paper's "no peak at
//! 1e-2" must not be decided by noise).
//!
//! The fitted curve is a parabola in log chi through the largest grid value and its two
//! neighbours (the spec's optional refinement), joined to straight lines in log chi between the
//! other grid points. A maximum on the first or last grid point has no interior peak: its
//! position is that grid point and [`WidomPoint::at_edge`] says so. Beside that reading, the
//! other estimators of [`crate::peak`] locate the same peak; their spread and the union of
//! their bootstrap intervals ([`WidomPoint::phi_union`]) are what verdicts compare.

use crate::peak::{self, parabola};
use crate::rng::Stream;
use serde::{Deserialize, Serialize};

/// Fraction of the maximum that delimits the range.
pub const RANGE_FRACTION: f64 = 0.9;
/// Bootstrap probability above which a peak counts as interior.
pub const INTERIOR_PROBABILITY: f64 = 0.9;
/// Bootstrap resamples of the samples at every grid point.
pub const BOOTSTRAP: usize = 1000;
/// The bootstrap intervals are the central 90 %.
const CI_TAIL: f64 = 0.05;

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WidomPoint {
    /// The grid point of the largest mean chi and that value.
    pub phi_max: f64,
    pub chi_max: f64,
    /// The fitted peak: position and height (the grid maximum when it lies on an edge).
    pub phi_peak: f64,
    pub chi_peak: f64,
    /// The continuous phi range where the fitted curve is >= 0.9 of the peak, cut at the grid.
    pub phi_lo: f64,
    pub phi_hi: f64,
    /// The grid maximum sits on the first or last grid point.
    pub at_edge: bool,
    /// The 90 % range covers the whole grid.
    pub flat: bool,
    /// Central 90 % bootstrap intervals of the peak position and height (NaN without samples).
    pub phi_peak_ci: [f64; 2],
    pub chi_peak_ci: [f64; 2],
    /// Fraction of bootstrap resamples whose maximum is interior (NaN without samples).
    pub p_interior: f64,
    /// The peak's position and height by each estimator of [`peak::ESTIMATORS`] (3-point
    /// log-parabola, 5-point log-parabola, cubic spline); absent from tables written before
    /// them (NaN).
    #[serde(default = "nan3")]
    pub phi_estimates: [f64; 3],
    #[serde(default = "nan3")]
    pub chi_estimates: [f64; 3],
    /// The union of the estimators' 90 % bootstrap intervals and their spread: the interval
    /// that verdicts comparing peaks use (without samples, the spread alone).
    #[serde(default = "nan2")]
    pub phi_union: [f64; 2],
    #[serde(default = "nan2")]
    pub chi_union: [f64; 2],
}

fn nan2() -> [f64; 2] {
    [f64::NAN; 2]
}

fn nan3() -> [f64; 3] {
    [f64::NAN; 3]
}

impl WidomPoint {
    /// Interior with bootstrap probability >= [`INTERIOR_PROBABILITY`] (or, without samples,
    /// off the edges).
    pub fn interior(&self) -> bool {
        if self.p_interior.is_nan() {
            !self.at_edge
        } else {
            self.p_interior >= INTERIOR_PROBABILITY
        }
    }
}

/// The fitted peak of a sorted curve with positive finite chi.
#[derive(Clone, Copy, Debug)]
struct Peak {
    k: usize,
    phi: f64,
    log_chi: f64,
    /// ln chi = a x^2 + b x + c over [phi_{k-1}, phi_{k+1}] (interior peaks only).
    cap: Option<[f64; 3]>,
}

fn peak_of(x: &[f64], y: &[f64]) -> Peak {
    let k = (0..y.len()).max_by(|&i, &j| y[i].total_cmp(&y[j])).unwrap_or(0);
    if k == 0 || k + 1 == y.len() {
        return Peak { k, phi: x[k], log_chi: y[k], cap: None };
    }
    let p = parabola([x[k - 1], x[k], x[k + 1]], [y[k - 1], y[k], y[k + 1]]);
    let v = if p[0] < 0.0 { (-p[1] / (2.0 * p[0])).clamp(x[k - 1], x[k + 1]) } else { x[k] };
    let at = p[0] * v * v + p[1] * v + p[2];
    Peak { k, phi: v, log_chi: at.max(y[k]), cap: Some(p) }
}

/// Where the fitted curve falls to `cut` going from the peak towards lower (`dir` = -1) or
/// higher phi; the grid end when it never does.
fn crossing(x: &[f64], y: &[f64], pk: &Peak, cut: f64, dir: i32) -> f64 {
    let mut j = pk.k as i64;
    if let Some([a, b, c]) = pk.cap {
        let end = (pk.k as i64 + dir as i64) as usize;
        if y[end] < cut {
            // Solve a x^2 + b x + (c - cut) = 0 on the side of the vertex.
            let disc = (b * b - 4.0 * a * (c - cut)).max(0.0);
            let r = (-b - dir as f64 * disc.sqrt()) / (2.0 * a);
            return if r.is_finite() {
                r.clamp(x[end].min(pk.phi), x[end].max(pk.phi))
            } else {
                x[end]
            };
        }
        j = end as i64;
    }
    loop {
        let next = j + dir as i64;
        if next < 0 || next as usize >= x.len() {
            return x[j as usize];
        }
        let (a, b) = (j as usize, next as usize);
        if y[b] < cut {
            return x[a] + (x[b] - x[a]) * (y[a] - cut) / (y[a] - y[b]);
        }
        j = next;
    }
}

/// The fitted point of the mean curve chi(phi) (any order; non-finite or non-positive chi
/// ignored), without bootstrap. None without a usable point.
pub fn widom_point(phi: &[f64], chi: &[f64]) -> Option<WidomPoint> {
    let mut pts: Vec<(f64, f64)> = phi
        .iter()
        .zip(chi)
        .filter(|(_, c)| c.is_finite() && **c > 0.0)
        .map(|(p, c)| (*p, *c))
        .collect();
    if pts.is_empty() {
        return None;
    }
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let x: Vec<f64> = pts.iter().map(|p| p.0).collect();
    let y: Vec<f64> = pts.iter().map(|p| p.1.ln()).collect();
    let pk = peak_of(&x, &y);
    let all = peak::locate_all(&x, &y);
    let phi_estimates = all.map(|l| l.phi);
    let chi_estimates = all.map(|l| l.log_chi.exp());
    let cut = pk.log_chi + RANGE_FRACTION.ln();
    let (lo, hi) = (crossing(&x, &y, &pk, cut, -1), crossing(&x, &y, &pk, cut, 1));
    Some(WidomPoint {
        phi_max: x[pk.k],
        chi_max: pts[pk.k].1,
        phi_peak: pk.phi,
        chi_peak: pk.log_chi.exp(),
        phi_lo: lo,
        phi_hi: hi,
        at_edge: pk.k == 0 || pk.k + 1 == x.len(),
        flat: lo <= x[0] && hi >= x[x.len() - 1],
        phi_peak_ci: [f64::NAN; 2],
        chi_peak_ci: [f64::NAN; 2],
        p_interior: f64::NAN,
        phi_estimates,
        chi_estimates,
        phi_union: peak::spread(&phi_estimates),
        chi_union: peak::spread(&chi_estimates),
    })
}

/// [`widom_point`] of the sample means, with the bootstrap: `samples[k]` are the per-sample
/// chi at `phi[k]`; each resample draws every point's samples with replacement (the points
/// are independent packings) and refits.
pub fn widom_bootstrap(phi: &[f64], samples: &[Vec<f64>], rng: &mut Stream) -> Option<WidomPoint> {
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let means: Vec<f64> = samples.iter().map(|s| mean(s)).collect();
    let mut w = widom_point(phi, &means)?;
    let mut pos = Vec::with_capacity(BOOTSTRAP);
    let mut height = Vec::with_capacity(BOOTSTRAP);
    let mut pos_by: [Vec<f64>; 3] = Default::default();
    let mut height_by: [Vec<f64>; 3] = Default::default();
    let mut interior = 0usize;
    let mut draw = vec![0.0; phi.len()];
    for _ in 0..BOOTSTRAP {
        for (d, s) in draw.iter_mut().zip(samples) {
            *d = if s.is_empty() {
                f64::NAN
            } else {
                (0..s.len()).map(|_| s[(rng.next_u64() % s.len() as u64) as usize]).sum::<f64>()
                    / s.len() as f64
            };
        }
        if let Some(b) = widom_point(phi, &draw) {
            pos.push(b.phi_peak);
            height.push(b.chi_peak);
            for k in 0..3 {
                pos_by[k].push(b.phi_estimates[k]);
                height_by[k].push(b.chi_estimates[k]);
            }
            interior += usize::from(!b.at_edge);
        }
    }
    let mut ci = |v: &mut Vec<f64>| {
        v.sort_by(|a, b| a.total_cmp(b));
        let q = |f: f64| v[((f * v.len() as f64) as usize).min(v.len() - 1)];
        [q(CI_TAIL), q(1.0 - CI_TAIL)]
    };
    if !pos.is_empty() {
        w.phi_peak_ci = ci(&mut pos);
        w.chi_peak_ci = ci(&mut height);
        w.p_interior = interior as f64 / pos.len() as f64;
        let mut with = |by: &mut [Vec<f64>; 3], own: [f64; 2]| {
            let mut all: Vec<[f64; 2]> = by.iter_mut().map(&mut ci).collect();
            all.push(own);
            peak::union(&all)
        };
        w.phi_union = with(&mut pos_by, w.phi_union);
        w.chi_union = with(&mut height_by, w.chi_union);
    }
    Some(w)
}

/// Two 90 % intervals compared: a above b (1), below (-1), or overlapping (0). A difference
/// of peaks counts only when their intervals are disjoint (docs/model.md §6.5).
pub fn interval_order(a: [f64; 2], b: [f64; 2]) -> i32 {
    if a[0] > b[1] {
        1
    } else if a[1] < b[0] {
        -1
    } else {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> Vec<f64> {
        (0..31).map(|k| 0.62 + 0.001 * k as f64).collect()
    }

    fn gaussian(p: f64, at: f64, width: f64) -> f64 {
        10.0 * (-(p - at).powi(2) / (2.0 * width * width)).exp()
    }

    #[test]
    fn log_gaussian_peak_is_found_off_the_grid_exactly() {
        // ln chi of a Gaussian is a parabola, so the fit recovers the peak between grid points,
        // and the 90 % range is at |dphi| = width sqrt(2 ln(1/0.9)).
        let phi = grid();
        let (at, width) = (0.6413, 0.003);
        let chi: Vec<f64> = phi.iter().map(|&p| gaussian(p, at, width)).collect();
        let w = widom_point(&phi, &chi).unwrap();
        assert!((w.phi_peak - at).abs() < 1e-12, "{w:?}");
        assert!((w.chi_peak - 10.0).abs() < 1e-9);
        assert!((w.phi_max - 0.641).abs() < 1e-12);
        let half = width * (2.0 * (1.0f64 / 0.9).ln()).sqrt();
        // The half width, 0.00138, reaches past the cap (the grid points next to the maximum),
        // so the crossings fall on the straight pieces: right to their interpolation error,
        // (grid step)^2 / (8 width^2) in ln chi, about 1e-4 in phi here.
        assert!((w.phi_lo - (at - half)).abs() < 1.5e-4, "{w:?}");
        assert!((w.phi_hi - (at + half)).abs() < 1.5e-4, "{w:?}");
        assert!(!w.at_edge && !w.flat && w.interior());
    }

    #[test]
    fn coarse_grid_peak_lies_between_points_and_its_range_is_continuous() {
        let phi = [0.62, 0.63, 0.635, 0.64, 0.643, 0.646, 0.65];
        let chi: Vec<f64> = phi.iter().map(|&p| gaussian(p, 0.6415, 0.004)).collect();
        let w = widom_point(&phi, &chi).unwrap();
        assert!((w.phi_peak - 0.6415).abs() < 1e-12, "{w:?}");
        assert!(w.phi_lo < w.phi_peak && w.phi_hi > w.phi_peak);
        assert!(w.phi_lo > 0.635 && w.phi_hi < 0.646, "{w:?}");
    }

    #[test]
    fn monotone_curve_has_its_maximum_on_the_edge() {
        let phi = grid();
        let chi: Vec<f64> = phi.iter().map(|p| 2.0 - 10.0 * (p - 0.62)).collect();
        let w = widom_point(&phi, &chi).unwrap();
        assert!(w.at_edge && (w.phi_peak - 0.62).abs() < 1e-12 && !w.interior());
        // 2 - 10 dphi >= 1.8 up to dphi = 0.02.
        assert!((w.phi_hi - 0.64).abs() < 1e-9, "{w:?}");
    }

    #[test]
    fn flat_curve_is_flagged() {
        let phi = grid();
        let chi: Vec<f64> =
            phi.iter().enumerate().map(|(k, _)| 5.0 + 0.01 * (k % 3) as f64).collect();
        let w = widom_point(&phi, &chi).unwrap();
        assert!(w.flat);
        assert_eq!((w.phi_lo, w.phi_hi), (phi[0], phi[30]));
    }

    #[test]
    fn input_order_does_not_matter() {
        let phi = vec![0.65, 0.62, 0.64, 0.63];
        let chi = vec![1.0, 2.0, 5.0, 4.8];
        let a = widom_point(&phi, &chi).unwrap();
        let b = widom_point(&[0.62, 0.63, 0.64, 0.65], &[2.0, 4.8, 5.0, 1.0]).unwrap();
        // (Debug text: the bootstrap fields are NaN, and NaN != NaN.)
        assert_eq!(format!("{a:?}"), format!("{b:?}"));
        assert!(a.phi_peak > 0.63 && a.phi_peak < 0.64);
    }

    #[test]
    fn bootstrap_separates_a_clear_peak_from_noise() {
        let phi = [0.62, 0.63, 0.635, 0.64, 0.645, 0.65];
        let mut rng = Stream::new(7);
        let mut noise = Stream::new(11);
        let mut jitter = |scale: f64| (noise.next_u64() as f64 / u64::MAX as f64 - 0.5) * scale;
        // A clear interior peak with small sample scatter: interior with certainty, and the
        // interval brackets the true position.
        let clear: Vec<Vec<f64>> = phi
            .iter()
            .map(|&p| (0..4).map(|_| gaussian(p, 0.638, 0.005) + 1.0 + jitter(0.2)).collect())
            .collect();
        let w = widom_bootstrap(&phi, &clear, &mut rng).unwrap();
        assert!(w.p_interior > 0.99 && w.interior(), "{w:?}");
        assert!(w.phi_peak_ci[0] < 0.638 && w.phi_peak_ci[1] > 0.638, "{w:?}");
        // A flat curve with large scatter: the maximum wanders, onto the edges too.
        let noisy: Vec<Vec<f64>> =
            phi.iter().map(|_| (0..4).map(|_| 3.0 + jitter(2.0)).collect()).collect();
        let w = widom_bootstrap(&phi, &noisy, &mut rng).unwrap();
        assert!(w.p_interior < INTERIOR_PROBABILITY && !w.interior(), "{w:?}");
        assert!(w.phi_peak_ci[1] - w.phi_peak_ci[0] > 0.01, "{w:?}");
    }
}
