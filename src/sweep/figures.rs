//! The collected ensemble of any sweep drawn against φ: ⟨σ⟩, χ_σ, ⟨z⟩ and χ_z
//! (and ξ where the tasks sampled it), one series per curve (every swept key but phi and the
//! seed: the rate, and e.g. `contact.friction` or `shear.dynamics`), with standard-error bars
//! and the fitted chi peaks of [`super::collect`] as dotted lines. `reproduce` draws the
//! paper's figures from the same tables; this is what a sweep over another key needs.

use super::collect::{Collected, EnsembleRow, Stat};
use crate::error::Error;
use crate::plot::notation as tex;
use crate::plot::{self, Chart, Series};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Where the figures go, under the sweep's `collect/`.
pub const DIR: &str = "figures";

/// The curve a point belongs to: its parameters without phi.
fn curve_of(point: &str) -> String {
    let rest: Vec<&str> = point.split(' ').filter(|kv| !kv.starts_with("system.phi=")).collect();
    if rest.is_empty() {
        "all".into()
    } else {
        rest.join(" ")
    }
}

type StatOf = fn(&EnsembleRow) -> Option<Stat>;

/// (file stem, y label, log y, the statistic, the observable whose peaks are drawn).
const FIGURES: [(&str, &str, bool, StatOf, Option<&str>); 5] = [
    ("sigma", tex::SIGMA_MEAN, true, |r| Some(r.sigma_el), None),
    ("chi_sigma", tex::CHI_SIGMA, false, |r| Some(r.chi_sigma), Some("chi_sigma")),
    ("z", tex::Z_MEAN, false, |r| Some(r.z), None),
    ("chi_z", tex::CHI_Z, false, |r| Some(r.chi_z), Some("chi_z")),
    ("xi", tex::XI, false, |r| r.xi, None),
];

/// Draw the figures of `c` into `out` (PNG and SVG each); returns the stems drawn. A figure
/// without data (xi where no task sampled the correlations) is left out.
pub fn draw(c: &Collected, out: &Path) -> Result<Vec<PathBuf>, Error> {
    let mut curves: BTreeMap<String, Vec<&EnsembleRow>> = BTreeMap::new();
    for r in &c.ensemble {
        curves.entry(curve_of(&r.point)).or_default().push(r);
    }
    for rows in curves.values_mut() {
        rows.sort_by(|a, b| a.phi.total_cmp(&b.phi));
    }
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let mut drawn = Vec::new();
    for (stem, ylabel, ylog, f, peaks) in FIGURES {
        let series: Vec<Series> = curves
            .iter()
            .filter_map(|(curve, rows)| {
                let pts: Vec<(f64, Stat)> =
                    rows.iter().filter_map(|r| f(r).map(|s| (r.phi, s))).collect();
                (!pts.is_empty()).then(|| {
                    Series::markers(
                        tex::curve(curve),
                        pts.iter().map(|(x, s)| (*x, s.mean)).collect(),
                    )
                    .with_bars(pts.iter().map(|(_, s)| (s.mean - s.se, s.mean + s.se)).collect())
                })
            })
            .collect();
        if series.is_empty() {
            continue;
        }
        let vlines = peaks.map_or_else(Vec::new, |obs| {
            c.widom
                .iter()
                .filter(|w| w.observable == obs && !w.point.at_edge)
                .map(|w| (w.point.phi_peak, format!("peak, {}", tex::curve(&w.curve))))
                .collect()
        });
        let chart = Chart {
            title: format!("{ylabel} vs φ"),
            xlabel: tex::PHI.into(),
            ylabel: ylabel.into(),
            ylog,
            series,
            vlines,
            ..Default::default()
        };
        let path = out.join(stem);
        plot::render(&chart, &path)?;
        drawn.push(path);
    }
    Ok(drawn)
}

#[cfg(test)]
mod tests {
    use super::curve_of;

    #[test]
    fn a_curve_is_its_point_without_phi() {
        assert_eq!(
            curve_of("contact.friction=0.1 shear.rate=0.0001 system.phi=0.62"),
            "contact.friction=0.1 shear.rate=0.0001"
        );
        assert_eq!(curve_of("system.phi=0.62"), "all");
    }
}
