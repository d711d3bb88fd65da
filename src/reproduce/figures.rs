//! Every figure of the report as a specification (name, the report section it belongs to,
//! caption, chart), built from the finished stages of a reproduction and drawn by one loop; the
//! report places each figure in its section from the same table.

use super::data::Data;
use crate::error::Error;
use crate::io::read_rows;
use crate::ising;
use crate::plot::notation as tex;
use crate::plot::{Chart, Series};
use crate::run::jamming;
use crate::stats::Estimate;
use crate::sweep::collect;
use serde::Deserialize;
use std::path::Path;

/// A figure: drawn to `figures/<name>.{png,svg}` and shown in report section `section`.
pub struct Figure {
    pub name: String,
    pub section: &'static str,
    pub caption: String,
    pub chart: Chart,
}

/// A row of the jamming run's `phi_gamma.csv`.
#[derive(Clone, Copy, Debug, Deserialize)]
struct PhiGammaRow {
    sample: f64,
    strain: f64,
    phi: f64,
}

/// The reference's phi_J line: the paper's in 3D, the literature's in 2D.
fn reference_line(d: &Data) -> (f64, String) {
    let r = &d.reference;
    (r.phi_j, format!("φ_J = {} ({})", r.phi_j, r.phi_j_source))
}

/// The dotted phi_J lines: ours (when the reproduction has it) and the reference's.
fn phi_j_lines(d: &Data) -> Vec<(f64, String)> {
    let mut v = Vec::new();
    if let Some(j) = &d.jam {
        v.push((j.phi_j.mean, format!("φ_J = {:.4} (ours)", j.phi_j.mean)));
    }
    v.push(reference_line(d));
    v
}

/// The four ensemble figures: (name, section, caption, y label, log y, statistic).
type StatOf = fn(&collect::EnsembleRow) -> collect::Stat;
const ENSEMBLE: [(&str, &str, &str, &str, bool, StatOf); 4] = [
    (
        "fig1a_sigma",
        "Fig. 1",
        "Fig. 1(a): mean shear stress ⟨σ⟩ vs φ per rate",
        tex::SIGMA_MEAN,
        true,
        |r| r.sigma_el,
    ),
    (
        "fig1b_chi_sigma",
        "Fig. 1",
        "Fig. 1(b): stress susceptibility χ_σ vs φ per rate",
        tex::CHI_SIGMA,
        false,
        |r| r.chi_sigma,
    ),
    (
        "fig4a_z",
        "Fig. 4",
        "Fig. 4(a): mean contact number ⟨z⟩ vs φ per rate",
        tex::Z_MEAN,
        false,
        |r| r.z,
    ),
    (
        "fig4b_chi_z",
        "Fig. 4",
        "Fig. 4(b): contact-number susceptibility χ_z vs φ per rate",
        tex::CHI_Z,
        false,
        |r| r.chi_z,
    ),
];

/// One series per rate of statistic `f` against φ, with standard-error bars, over the rows
/// with φ in `window` (every row when None) where `f` has a value; a rate with fewer than
/// `min_points` such rows is left out.
fn per_rate_series(
    d: &Data,
    f: impl Fn(&collect::EnsembleRow) -> Option<collect::Stat>,
    window: Option<(f64, f64)>,
    min_points: usize,
) -> Vec<Series> {
    let inside = |phi: f64| window.is_none_or(|(a, b)| (a..=b).contains(&phi));
    d.rates
        .iter()
        .filter_map(|&g| {
            let rows: Vec<(f64, collect::Stat)> = d
                .by_rate(g)
                .into_iter()
                .filter(|r| inside(r.phi))
                .filter_map(|r| f(r).map(|s| (r.phi, s)))
                .collect();
            (rows.len() >= min_points).then(|| {
                Series::markers(tex::rate(g), rows.iter().map(|(phi, s)| (*phi, s.mean)).collect())
                    .with_bars(rows.iter().map(|(_, s)| (s.mean - s.se, s.mean + s.se)).collect())
            })
        })
        .collect()
}

pub(super) fn ensemble_figures(d: &Data) -> Vec<Figure> {
    ENSEMBLE
        .iter()
        .map(|&(name, section, caption, ylabel, ylog, f)| Figure {
            name: name.into(),
            section,
            caption: caption.into(),
            chart: Chart::against_phi(
                caption.split(':').next().unwrap_or(caption),
                ylabel,
                ylog,
                per_rate_series(d, |r| Some(f(r)), None, 1),
                phi_j_lines(d),
            ),
        })
        .collect()
}

/// The grid spacing at which a φ grid counts as refined: #33's campaign adds points every
/// 0.001 at the slow-rate peaks, against the coarse grid's 0.003-0.01.
const REFINED_STEP: f64 = 0.001;
/// How far the zoomed susceptibility figures reach beyond the refined span, so that the
/// coarse points on either side frame it.
const ZOOM_MARGIN: f64 = 0.002;

/// The φ span where some rate's grid is refined (neighbours at most [`REFINED_STEP`] apart),
/// widened by [`ZOOM_MARGIN`] on each side; None when no rate's grid is. `grids` holds each
/// rate's φ values, ascending.
fn refined_window(grids: &[Vec<f64>]) -> Option<(f64, f64)> {
    let mut span: Option<(f64, f64)> = None;
    for w in grids.iter().flat_map(|g| g.windows(2)) {
        if w[1] - w[0] <= REFINED_STEP * (1.0 + 1e-6) {
            let (a, b) = span.unwrap_or((w[0], w[1]));
            span = Some((a.min(w[0]), b.max(w[1])));
        }
    }
    span.map(|(a, b)| (a - ZOOM_MARGIN, b + ZOOM_MARGIN))
}

/// χ_σ and χ_z over the refined span only, where the 0.001 grid would be lost at the full
/// figure's scale: the rates whose fitted peak lies there (with at least three points there),
/// each one's peak (dotted) and φ_J. None of them when the grid is nowhere refined.
pub(super) fn peak_figures(d: &Data) -> Vec<Figure> {
    let grids: Vec<Vec<f64>> =
        d.rates.iter().map(|&g| d.by_rate(g).iter().map(|r| r.phi).collect()).collect();
    let Some((a, b)) = refined_window(&grids) else { return Vec::new() };
    // ENSEMBLE's χ_σ and χ_z rows, with the observable their Widom rows are filed under.
    [(1, "chi_sigma"), (3, "chi_z")]
        .into_iter()
        .map(|(k, observable)| {
            let (name, section, caption, ylabel, ylog, f) = ENSEMBLE[k];
            // The rates whose fitted peak lies in the window: the slow ones the grid refines.
            let peaks: Vec<&collect::WidomRow> = d
                .col
                .widom
                .iter()
                .filter(|w| w.observable == observable && !w.point.at_edge)
                .filter(|w| (a..=b).contains(&w.point.phi_peak))
                .collect();
            let series = per_rate_series(d, |r| Some(f(r)), Some((a, b)), 3)
                .into_iter()
                .filter(|s| peaks.iter().any(|w| s.label == tex::rate(w.rate)))
                .collect();
            let mut vlines: Vec<(f64, String)> = peaks
                .iter()
                .map(|w| (w.point.phi_peak, format!("{ylabel} peak, {}", tex::rate(w.rate))))
                .collect();
            vlines.extend(phi_j_lines(d).into_iter().filter(|(x, _)| (a..=b).contains(x)));
            let title = caption.split(':').next().unwrap_or(caption);
            Figure {
                name: format!("{name}_peak"),
                section,
                caption: format!(
                    "{title}, the refined grid: {ylabel} vs φ over [{a:.3}, {b:.3}] with each \
                     rate's fitted peak (dotted)"
                ),
                chart: Chart::against_phi(
                    format!("{title}, φ in [{a:.3}, {b:.3}]"),
                    ylabel,
                    ylog,
                    series,
                    vlines,
                ),
            }
        })
        .collect()
}

/// xi(phi) per rate beside the chi_sigma peaks, where the sweep sampled the velocity
/// correlations (`output.correlation_every`, docs/model.md §6.6): does xi peak where chi_sigma
/// does?
pub(super) fn xi_figure(d: &Data) -> Option<Figure> {
    if !d.col.ensemble.iter().any(|r| r.xi.is_some()) {
        return None;
    }
    let series = per_rate_series(d, |r| r.xi, None, 1);
    let caption = "ξ vs φ per rate: the first minimum of the transverse velocity \
                   correlation along the flow (dotted: the χ_σ peaks)";
    let peaks = d
        .col
        .widom
        .iter()
        .filter(|w| w.observable == "chi_sigma" && !w.point.at_edge)
        .map(|w| (w.point.phi_peak, format!("χ_σ peak, {}", tex::rate(w.rate))))
        .collect();
    Some(Figure {
        name: "xi".into(),
        section: "Beyond",
        caption: caption.into(),
        chart: Chart::against_phi("velocity-correlation length", tex::XI, false, series, peaks),
    })
}

/// The finite-size stage's peaks against N (height and position), when it has a curve with
/// interior peaks at two N.
pub(super) fn size_figures(d: &Data) -> Vec<Figure> {
    let Some(sizes) = &d.sizes else { return Vec::new() };
    crate::sweep::figures::finite_size(&sizes.widom)
        .into_iter()
        .map(|(stem, chart)| Figure {
            name: stem.into(),
            section: "Finite size",
            caption: format!("{} (the finite-size stage, {}/)", chart.title, super::data::SIZES),
            chart,
        })
        .collect()
}

pub(super) fn widom_figure(d: &Data) -> Figure {
    let series = |obs: &str| {
        let pts: Vec<&collect::WidomRow> =
            d.col.widom.iter().filter(|w| w.observable == obs).collect();
        Series::markers(
            tex::observable(obs),
            pts.iter().map(|w| (w.rate, w.point.phi_peak)).collect(),
        )
        .with_bars(pts.iter().map(|w| (w.point.phi_lo, w.point.phi_hi)).collect())
    };
    Figure {
        name: "fig3_widom".into(),
        section: "Fig. 3",
        caption: "Fig. 3: Widom lines, the fitted peak position of χ vs γ̇ with the 90 % range"
            .into(),
        chart: Chart {
            title: "Fig. 3 Widom lines".into(),
            xlabel: tex::RATE.into(),
            ylabel: "φ at the χ maximum".into(),
            xlog: true,
            series: vec![series("chi_sigma"), series("chi_z")],
            hlines: phi_j_lines(d),
            ..Default::default()
        },
    }
}

/// Fig. 2, A3, A4 at each rate: stress-strain curves (log and linear) and P(sigma); none at a
/// rate where no task has its series.
pub(super) fn per_rate_figures(d: &Data) -> Vec<Figure> {
    let mut v = Vec::new();
    for &g in &d.rates {
        let tag = format!("{g:e}");
        let curves: Vec<Series> = d
            .curves
            .iter()
            .filter(|c| c.0 == g)
            .map(|(_, phi, rows)| {
                Series::line(tex::phi(*phi), rows.iter().map(|r| (r.strain, r.sigma_el)).collect())
            })
            .collect();
        // No task of this rate kept its series (results/ may hold summaries only).
        if curves.is_empty() {
            continue;
        }
        let pdfs: Vec<Series> = d
            .curves
            .iter()
            .filter(|c| c.0 == g)
            .map(|(_, phi, _)| {
                let pts = d
                    .pdf
                    .iter()
                    .filter(|r| {
                        r.phi == *phi && r.rate == g && r.log_bins == 1.0 && r.density > 0.0
                    })
                    .map(|r| ((r.sigma_lo * r.sigma_hi).sqrt(), r.density))
                    .collect();
                Series::markers(tex::phi(*phi), pts)
            })
            .collect();
        for (name, section, caption, ylog, series) in [
            (
                "fig2_stress_strain_rate_",
                "Fig. 2",
                "Fig. 2: stress-strain curves σ(γ) (log y)",
                true,
                &curves,
            ),
            (
                "figA3_stress_strain_linear_rate_",
                "Fig. A3",
                "Fig. A3: stress-strain curves σ(γ) (linear)",
                false,
                &curves,
            ),
        ] {
            v.push(Figure {
                name: format!("{name}{tag}"),
                section,
                caption: format!("{caption} at {}", tex::rate(g)),
                chart: Chart {
                    title: format!("{section} σ(γ), {}", tex::rate(g)),
                    xlabel: tex::STRAIN.into(),
                    ylabel: tex::SIGMA.into(),
                    ylog,
                    series: series.clone(),
                    ..Default::default()
                },
            });
        }
        v.push(Figure {
            name: format!("figA4_pdf_rate_{tag}"),
            section: "Fig. A4",
            caption: format!("Fig. A4: P(σ) pooled over samples (log bins) at {}", tex::rate(g)),
            chart: Chart {
                title: format!("Fig. A4 P(σ), {}", tex::rate(g)),
                xlabel: tex::SIGMA.into(),
                ylabel: tex::P_SIGMA.into(),
                xlog: true,
                ylog: true,
                series: pdfs,
                ..Default::default()
            },
        });
    }
    v
}

pub(super) fn flow_curve_figure(d: &Data) -> Figure {
    let flow: Vec<&collect::EnsembleRow> = {
        let mut v: Vec<_> = d.col.ensemble.iter().filter(|r| r.phi == d.flow_phi).collect();
        v.sort_by(|a, b| a.rate.total_cmp(&b.rate));
        v
    };
    let mut series = vec![Series::markers(
        format!("MD, {}", tex::phi(d.flow_phi)),
        flow.iter().map(|r| (r.rate, r.sigma_el.mean)).collect(),
    )
    .with_bars(
        flow.iter()
            .map(|r| (r.sigma_el.mean - r.sigma_el.se, r.sigma_el.mean + r.sigma_el.se))
            .collect(),
    )];
    if let (Some(h), Some(first), Some(last)) = (&d.hb_fixed, flow.first(), flow.last()) {
        let (a, b) = (first.rate.log10() - 1.0, last.rate.log10() + 0.3);
        let pts = (0..=60)
            .map(|k| 10f64.powf(a + (b - a) * k as f64 / 60.0))
            .map(|g| (g, h.sigma_y + h.a * g.powf(h.n)))
            .collect();
        series.push(Series::line(format!("HB, σ_Y fixed: n = {:.3} ± {:.3}", h.n, h.n_err), pts));
    }
    let hlines = d
        .aqs
        .as_ref()
        .map(|a| vec![(a.sigma_y.mean, format!("AQS σ_Y = {:.3e}", a.sigma_y.mean))])
        .unwrap_or_default();
    Figure {
        name: "figA1_flow_curve".into(),
        section: "Fig. A1",
        caption:
            "Fig. A1: flow curve ⟨σ⟩(γ̇) at the AQS φ with the AQS yield stress σ_Y and the HB fit"
                .into(),
        chart: Chart {
            title: format!("Fig. A1 flow curve, {}", tex::phi(d.flow_phi)),
            xlabel: tex::RATE.into(),
            ylabel: tex::SIGMA_MEAN.into(),
            xlog: true,
            ylog: true,
            series,
            hlines,
            ..Default::default()
        },
    }
}

pub(super) fn jamming_figure(d: &Data, out: &Path) -> Result<Option<Figure>, Error> {
    let Some(j) = &d.jam else { return Ok(None) };
    let rows: Vec<PhiGammaRow> = read_rows(&out.join("jamming").join(jamming::TABLE))?;
    let series = (0..j.samples.len())
        .map(|k| {
            Series::line(
                format!("sample {k}"),
                rows.iter().filter(|r| r.sample == k as f64).map(|r| (r.strain, r.phi)).collect(),
            )
        })
        .collect();
    Ok(Some(Figure {
        name: "figA2_jamming".into(),
        section: "Fig. A2",
        caption: "Fig. A2: φ(γ) of the pressure-controlled AQS protocol with φ_J".into(),
        chart: Chart {
            title: "Fig. A2 φ(γ) at P = P_t".into(),
            xlabel: tex::STRAIN.into(),
            ylabel: tex::PHI.into(),
            series,
            hlines: vec![
                (j.phi_j.mean, format!("φ_J = {:.4} (ours)", j.phi_j.mean)),
                reference_line(d),
            ],
            ..Default::default()
        },
    }))
}

pub(super) fn ising_figures() -> Vec<Figure> {
    let betas: Vec<f64> = (0..=700).map(|k| 0.05 + 0.0005 * k as f64).collect();
    let bc = vec![(1.0 / (ising::J * ising::Z_C), "β_c = 1/6".to_string())];
    let curves = |f: fn(f64, f64) -> f64| {
        ising::DEFAULT_FIELDS
            .iter()
            .map(|&h| {
                Series::line(format!("h = {h}"), betas.iter().map(|&b| (b, f(b, h))).collect())
            })
            .collect::<Vec<_>>()
    };
    [
        (
            "figA5a_ising_m",
            "Fig. A5(a): mean-field magnetisation m(β)",
            "m",
            false,
            curves(ising::magnetization),
        ),
        (
            "figA5b_ising_chi",
            "Fig. A5(b): mean-field susceptibility χ(β)",
            "χ",
            true,
            curves(ising::susceptibility),
        ),
    ]
    .into_iter()
    .map(|(name, caption, ylabel, ylog, series)| Figure {
        name: name.into(),
        section: "Fig. A5",
        caption: caption.into(),
        chart: Chart {
            title: caption.split(':').next().unwrap_or(caption).to_string(),
            xlabel: "β".into(),
            ylabel: ylabel.into(),
            ylog,
            series,
            vlines: bc.clone(),
            ..Default::default()
        },
    })
    .collect()
}

/// (Estimate for `report`.)
pub(super) fn est(e: &Option<Estimate>) -> String {
    e.map_or("n/a".to_string(), |e| e.show(4))
}

#[cfg(test)]
mod tests {
    use super::refined_window;

    #[test]
    fn the_zoom_spans_the_refined_points_of_every_rate() {
        // results/lowrate's grid alone is nowhere refined (0.640, 0.643, 0.646: 0.003 apart).
        let coarse = vec![0.62, 0.63, 0.635, 0.64, 0.643, 0.646, 0.65];
        assert_eq!(refined_window(std::slice::from_ref(&coarse)), None);
        // The resolution grid at one rate (0.637 ... 0.645 every 0.001, beside 0.646).
        let mut fine = coarse.clone();
        fine.extend((637..=645).map(|k| k as f64 / 1000.0));
        fine.sort_by(f64::total_cmp);
        fine.dedup();
        let (a, b) = refined_window(&[coarse, fine]).unwrap();
        assert!((a - 0.635).abs() < 1e-12 && (b - 0.648).abs() < 1e-12, "{a} {b}");
    }
}
