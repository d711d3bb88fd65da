//! Widom-line points: the peak of an ensemble susceptibility chi(phi) at one shear rate, with
//! the range of phi where chi stays within 90 % of its maximum (the paper's Fig. 3 error bars;
//! spec §6.5), and flags for a maximum on the edge of the grid (no interior peak, as for
//! gammadot = 1e-2 in the paper) and for a curve flat within 10 %.

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WidomPoint {
    pub phi_max: f64,
    pub chi_max: f64,
    /// Contiguous phi range around the maximum where chi >= 0.9 chi_max.
    pub phi_lo: f64,
    pub phi_hi: f64,
    /// The maximum sits on the first or last grid point.
    pub at_edge: bool,
    /// chi >= 0.9 chi_max over the whole grid.
    pub flat: bool,
}

/// Fraction of the maximum that delimits the error range.
pub const RANGE_FRACTION: f64 = 0.9;

/// Peak of chi over phi (any order; NaN values ignored). None for fewer than one finite point.
pub fn widom_point(phi: &[f64], chi: &[f64]) -> Option<WidomPoint> {
    let mut pts: Vec<(f64, f64)> =
        phi.iter().zip(chi).filter(|(_, c)| c.is_finite()).map(|(p, c)| (*p, *c)).collect();
    if pts.is_empty() {
        return None;
    }
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (k, &(phi_max, chi_max)) =
        pts.iter().enumerate().max_by(|a, b| a.1 .1.total_cmp(&b.1 .1))?;
    let cut = RANGE_FRACTION * chi_max;
    let mut lo = k;
    while lo > 0 && pts[lo - 1].1 >= cut {
        lo -= 1;
    }
    let mut hi = k;
    while hi + 1 < pts.len() && pts[hi + 1].1 >= cut {
        hi += 1;
    }
    Some(WidomPoint {
        phi_max,
        chi_max,
        phi_lo: pts[lo].0,
        phi_hi: pts[hi].0,
        at_edge: k == 0 || k == pts.len() - 1,
        flat: lo == 0 && hi == pts.len() - 1,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> Vec<f64> {
        (0..31).map(|k| 0.62 + 0.001 * k as f64).collect()
    }

    #[test]
    fn interior_peak_and_its_90_percent_range() {
        // Gaussian peak at 0.641 of width 0.003: chi >= 0.9 max within |dphi| <= 0.0014,
        // i.e. the grid points 0.640 ... 0.642.
        let phi = grid();
        let chi: Vec<f64> = phi
            .iter()
            .map(|p| 10.0 * (-(p - 0.641f64).powi(2) / (2.0 * 0.003f64.powi(2))).exp() + 1.0)
            .collect();
        let w = widom_point(&phi, &chi).unwrap();
        assert!((w.phi_max - 0.641).abs() < 1e-9);
        assert!((w.phi_lo - 0.640).abs() < 1e-9 && (w.phi_hi - 0.642).abs() < 1e-9, "{w:?}");
        assert!(!w.at_edge && !w.flat);
    }

    #[test]
    fn monotone_curve_has_its_maximum_on_the_edge() {
        let phi = grid();
        let chi: Vec<f64> = phi.iter().map(|p| 2.0 - 10.0 * (p - 0.62)).collect();
        let w = widom_point(&phi, &chi).unwrap();
        assert!(w.at_edge && (w.phi_max - 0.62).abs() < 1e-12);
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
        let w = widom_point(&phi, &chi).unwrap();
        assert_eq!((w.phi_max, w.phi_lo, w.phi_hi), (0.64, 0.63, 0.64));
    }
}
