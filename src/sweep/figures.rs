//! The collected ensemble of any sweep drawn against φ: ⟨σ⟩, χ_σ, ⟨z⟩ and χ_z
//! (and ξ where the tasks sampled it), one series per curve (every swept key but phi and the
//! seed: the rate, and e.g. `contact.friction` or `shear.dynamics`), with standard-error bars
//! and the fitted chi peaks of [`super::collect`] as dotted lines; where the sweep sweeps N, the
//! fitted peaks against N. `reproduce` draws the
//! paper's figures from the same tables; this is what a sweep over another key needs.

use super::collect::{Collected, EnsembleRow, Stat, WidomRow};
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
    let mut charts = Vec::new();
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
        charts.push((
            stem,
            Chart::against_phi(format!("{ylabel} vs φ"), ylabel, ylog, series, vlines),
        ));
    }
    charts.extend(finite_size(&c.widom));
    let mut drawn = Vec::new();
    for (stem, chart) in charts {
        let path = out.join(stem);
        plot::render(&chart, &path)?;
        drawn.push(path);
    }
    Ok(drawn)
}

/// The peaks against N where the sweep sweeps `system.n` (#33 item 6; docs/model.md §6.5): the
/// fitted peak height (`finite_size_chi`, log-log) and position (`finite_size_phi`, log N), one
/// series per observable and curve without N ([`finite_size::by_size`]: interior peaks at two
/// N or more), with the union of the estimators' intervals as bars. None when no curve has two N.
pub fn finite_size(widom: &[WidomRow]) -> Vec<(&'static str, Chart)> {
    let series = super::finite_size::by_size(widom);
    if series.is_empty() {
        return Vec::new();
    }
    let lines = |value: fn(&WidomRow) -> (f64, [f64; 2])| -> Vec<Series> {
        series
            .iter()
            .map(|((obs, curve), pts)| {
                let label = format!("{}, {}", tex::observable(obs), tex::curve(curve));
                Series::markers(label, pts.iter().map(|(n, w)| (*n, value(w).0)).collect())
                    .with_bars(pts.iter().map(|(_, w)| (value(w).1[0], value(w).1[1])).collect())
            })
            .collect()
    };
    let chart = |ylabel: &str, ylog: bool, series: Vec<Series>| Chart {
        title: format!("fitted peak {ylabel} vs N"),
        xlabel: tex::N.into(),
        ylabel: ylabel.into(),
        xlog: true,
        ylog,
        series,
        ..Default::default()
    };
    vec![
        ("finite_size_chi", chart("χ", true, lines(|w| (w.point.chi_peak, w.point.chi_union)))),
        (
            "finite_size_phi",
            chart(tex::PHI, false, lines(|w| (w.point.phi_peak, w.point.phi_union))),
        ),
    ]
}

#[cfg(test)]
mod tests {
    use super::{curve_of, finite_size};
    use crate::sweep::collect::WidomRow;
    use crate::sweep::finite_size::peak_row as row;

    #[test]
    fn peaks_are_drawn_against_n_per_observable_and_rate() {
        let mut w = Vec::new();
        for (n, chi) in [("2000", 200.0), ("500", 50.0), ("1000", 100.0)] {
            w.push(row(n, "0.00001", "chi_sigma", 0.640, chi, false));
            w.push(row(n, "0.00001", "chi_z", 0.641, 2.0 * chi, false));
        }
        // One N only at 1e-4, and an edge peak (not interior) at 1e-4: no series of their own.
        w.push(row("500", "0.0001", "chi_sigma", 0.635, 40.0, false));
        w.push(row("1000", "0.0001", "chi_sigma", 0.62, 30.0, true));
        let figs = finite_size(&w);
        assert_eq!(
            figs.iter().map(|f| f.0).collect::<Vec<_>>(),
            ["finite_size_chi", "finite_size_phi"]
        );
        let chi = &figs[0].1;
        assert!(chi.xlog && chi.ylog);
        let labels: Vec<&str> = chi.series.iter().map(|s| s.label.as_str()).collect();
        assert_eq!(labels, ["χ_σ, γ\u{307} = 10⁻⁵", "χ_z, γ\u{307} = 10⁻⁵"]);
        // Sorted by N, with the union interval as the bars.
        assert_eq!(chi.series[0].points, [(500.0, 50.0), (1000.0, 100.0), (2000.0, 200.0)]);
        assert_eq!(chi.series[0].bars.as_ref().unwrap()[0], (40.0, 60.0));
        assert_eq!(figs[1].1.series[1].points[2], (2000.0, 0.641));
        // Without a swept N there is no figure.
        let flat: Vec<WidomRow> = w
            .iter()
            .cloned()
            .map(|mut r| {
                r.params.retain(|(k, _)| k != "system.n");
                r
            })
            .collect();
        assert!(finite_size(&flat).is_empty());
    }

    #[test]
    fn a_curve_is_its_point_without_phi() {
        assert_eq!(
            curve_of("contact.friction=0.1 shear.rate=0.0001 system.phi=0.62"),
            "contact.friction=0.1 shear.rate=0.0001"
        );
        assert_eq!(curve_of("system.phi=0.62"), "all");
    }
}
