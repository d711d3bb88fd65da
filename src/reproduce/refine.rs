//! Whether the phi grid resolves each susceptibility peak at the slow rates, and where to add
//! points when it does not (a peak must be interior at every rate <= 1e-4, its
//! position known to better than the grid spacing). The answer is a list of phi values per rate
//! and the `[[extra]]` blocks of a sweep file that add them (the sweep keeps finished tasks).

use super::data::Data;
use crate::widom::WidomPoint;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// The slowest rates are the ones whose peaks the paper's claims rest on.
pub const MAX_RATE: f64 = 1.01e-4;

/// Digits a suggested phi is rounded to.
const PHI_DIGITS: i32 = 4;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Refinement {
    pub rate: f64,
    pub observable: String,
    /// The peak position's 90 % bootstrap interval and the grid spacing around the grid maximum.
    pub interval: [f64; 2],
    pub spacing: f64,
    pub resolved: bool,
    pub why: String,
    /// The phi values to add (none when resolved).
    pub add: Vec<f64>,
}

fn round(phi: f64) -> f64 {
    let s = 10f64.powi(PHI_DIGITS);
    (phi * s).round() / s
}

/// The verdict for one peak on the sorted grid `phis`.
fn judge(rate: f64, observable: &str, p: &WidomPoint, phis: &[f64]) -> Refinement {
    let k = phis.iter().position(|&x| x == p.phi_max).unwrap_or(0);
    let left = (k > 0).then(|| phis[k] - phis[k - 1]);
    let right = phis.get(k + 1).map(|x| x - phis[k]);
    let spacing = match (left, right) {
        (Some(a), Some(b)) => a.max(b),
        (Some(a), None) | (None, Some(a)) => a,
        (None, None) => f64::NAN,
    };
    let width = p.phi_peak_ci[1] - p.phi_peak_ci[0];
    let (resolved, why, add) = if !p.interior() {
        // One grid spacing beyond the edge the maximum sits on.
        let beyond = if k == 0 { phis[0] - spacing } else { phis[phis.len() - 1] + spacing };
        (
            false,
            format!("maximum on the grid edge (P(interior) = {:.2})", p.p_interior),
            vec![beyond],
        )
    } else if width > spacing {
        let mids = [left.map(|a| phis[k] - 0.5 * a), right.map(|b| phis[k] + 0.5 * b)];
        (
            false,
            format!("90 % interval {width:.4} wider than the grid spacing {spacing:.4}"),
            mids.into_iter().flatten().collect(),
        )
    } else {
        (true, format!("90 % interval {width:.4} within the grid spacing {spacing:.4}"), vec![])
    };
    Refinement {
        rate,
        observable: observable.into(),
        interval: p.phi_peak_ci,
        spacing,
        resolved,
        why,
        add: add.into_iter().map(round).collect(),
    }
}

/// Every chi_sigma and chi_z peak at the rates <= [`MAX_RATE`] with a phi grid.
pub fn suggest(d: &Data) -> Vec<Refinement> {
    let mut out = Vec::new();
    for &g in d.rates.iter().filter(|&&g| g <= MAX_RATE) {
        let phis: Vec<f64> = d.by_rate(g).iter().map(|r| r.phi).collect();
        if phis.len() < 3 {
            continue;
        }
        for obs in ["chi_sigma", "chi_z"] {
            if let Some(p) = d.peak(g, obs) {
                out.push(judge(g, obs, p, &phis));
            }
        }
    }
    out
}

/// The `[[extra]]` blocks that add the suggested points, one per rate (empty when every peak
/// is resolved).
pub fn extra_toml(r: &[Refinement]) -> String {
    let mut rates: Vec<f64> = r.iter().filter(|x| !x.resolved).map(|x| x.rate).collect();
    rates.dedup();
    let mut s = String::new();
    for g in rates {
        let mut phis: Vec<f64> =
            r.iter().filter(|x| x.rate == g).flat_map(|x| x.add.clone()).collect();
        phis.sort_by(|a, b| a.total_cmp(b));
        phis.dedup();
        let list = phis.iter().map(|p| format!("{p}")).collect::<Vec<_>>().join(", ");
        let _ = writeln!(s, "[[extra]]\n\"shear.rate\" = [{g:e}]\n\"system.phi\" = [{list}]\n");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(phi_max: f64, ci: [f64; 2], p_interior: f64) -> WidomPoint {
        WidomPoint {
            phi_max,
            chi_max: 1.0,
            phi_peak: 0.5 * (ci[0] + ci[1]),
            chi_peak: 1.0,
            phi_lo: ci[0],
            phi_hi: ci[1],
            at_edge: p_interior == 0.0,
            flat: false,
            phi_peak_ci: ci,
            chi_peak_ci: [1.0, 1.0],
            p_interior,
            phi_estimates: [0.5 * (ci[0] + ci[1]); 3],
            chi_estimates: [1.0; 3],
            phi_union: ci,
            chi_union: [1.0, 1.0],
        }
    }

    #[test]
    fn a_narrow_interior_peak_is_resolved_a_wide_one_gets_midpoints_an_edge_one_a_point_beyond() {
        let phis = [0.62, 0.63, 0.635, 0.64, 0.643, 0.646, 0.65];
        let ok = judge(1e-6, "chi_sigma", &point(0.64, [0.6408, 0.6424], 1.0), &phis);
        assert!(ok.resolved && ok.add.is_empty(), "{ok:?}");
        assert!((ok.spacing - 0.005).abs() < 1e-12);
        let wide = judge(1e-6, "chi_z", &point(0.643, [0.6405, 0.6452], 1.0), &phis);
        assert!(!wide.resolved);
        assert_eq!(wide.add, vec![0.6415, 0.6445]);
        let edge = judge(1e-2, "chi_sigma", &point(0.62, [0.62, 0.62], 0.0), &phis);
        assert_eq!(edge.add, vec![0.61]);
        let toml = extra_toml(&[wide, edge]);
        assert!(
            toml.contains("\"shear.rate\" = [1e-6]\n\"system.phi\" = [0.6415, 0.6445]"),
            "{toml}"
        );
        assert!(toml.contains("\"shear.rate\" = [1e-2]\n\"system.phi\" = [0.61]"), "{toml}");
    }
}
