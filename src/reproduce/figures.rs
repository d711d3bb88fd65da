//! Every figure of the report as a specification (name, the report section it belongs to,
//! caption, chart), built from the finished stages of a reproduction and drawn by one loop; the
//! report places each figure in its section from the same table.

use super::data::Data;
use crate::error::Error;
use crate::io::read_rows;
use crate::ising;
use crate::plot::{self, Chart, Series};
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
    let r = &d.plan.reference;
    (r.phi_j, format!("phi_J = {} ({})", r.phi_j, r.phi_j_source))
}

/// The dotted phi_J lines: ours (when the reproduction has it) and the reference's.
fn phi_j_lines(d: &Data) -> Vec<(f64, String)> {
    let mut v = Vec::new();
    if let Some(j) = &d.jam {
        v.push((j.phi_j.mean, format!("phi_J = {:.4} (ours)", j.phi_j.mean)));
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
        "Fig. 1(a): mean shear stress vs phi per rate",
        "<sigma_el> (k/d)",
        true,
        |r| r.sigma_el,
    ),
    (
        "fig1b_chi_sigma",
        "Fig. 1",
        "Fig. 1(b): stress susceptibility vs phi per rate",
        "chi_sigma",
        false,
        |r| r.chi_sigma,
    ),
    ("fig4a_z", "Fig. 4", "Fig. 4(a): mean contact number vs phi per rate", "<z>", false, |r| r.z),
    (
        "fig4b_chi_z",
        "Fig. 4",
        "Fig. 4(b): contact-number susceptibility vs phi per rate",
        "chi_z",
        false,
        |r| r.chi_z,
    ),
];

pub(super) fn ensemble_figures(d: &Data) -> Vec<Figure> {
    ENSEMBLE
        .iter()
        .map(|&(name, section, caption, ylabel, ylog, f)| Figure {
            name: name.into(),
            section,
            caption: caption.into(),
            chart: Chart {
                title: caption.split(':').next().unwrap_or(caption).to_string(),
                xlabel: "phi".into(),
                ylabel: ylabel.into(),
                ylog,
                series: d
                    .rates
                    .iter()
                    .map(|&g| {
                        let rows = d.by_rate(g);
                        Series::markers(
                            format!("rate {}", plot::decade(g.log10().round() as i32)),
                            rows.iter().map(|r| (r.phi, f(r).mean)).collect(),
                        )
                        .with_bars(
                            rows.iter()
                                .map(|r| (f(r).mean - f(r).se, f(r).mean + f(r).se))
                                .collect(),
                        )
                    })
                    .collect(),
                vlines: phi_j_lines(d),
                ..Default::default()
            },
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
    let series = d
        .rates
        .iter()
        .map(|&g| {
            let rows: Vec<(f64, collect::Stat)> =
                d.by_rate(g).iter().filter_map(|r| r.xi.map(|x| (r.phi, x))).collect();
            Series::markers(
                format!("rate {}", plot::decade(g.log10().round() as i32)),
                rows.iter().map(|(phi, x)| (*phi, x.mean)).collect(),
            )
            .with_bars(rows.iter().map(|(_, x)| (x.mean - x.se, x.mean + x.se)).collect())
        })
        .collect();
    let caption = "xi vs phi per rate: the first minimum of the transverse velocity \
                   correlation along the flow (dotted: the chi_sigma peaks)";
    let peaks = d
        .col
        .widom
        .iter()
        .filter(|w| w.observable == "chi_sigma" && !w.point.at_edge)
        .map(|w| (w.point.phi_peak, format!("chi_sigma peak, rate {:e}", w.rate)))
        .collect();
    Some(Figure {
        name: "xi".into(),
        section: "Beyond",
        caption: caption.into(),
        chart: Chart {
            title: "velocity-correlation length".into(),
            xlabel: "phi".into(),
            ylabel: "xi (d)".into(),
            series,
            vlines: peaks,
            ..Default::default()
        },
    })
}

pub(super) fn widom_figure(d: &Data) -> Figure {
    let series = |obs: &str, label: &str| {
        let pts: Vec<&collect::WidomRow> =
            d.col.widom.iter().filter(|w| w.observable == obs).collect();
        Series::markers(label, pts.iter().map(|w| (w.rate, w.point.phi_peak)).collect())
            .with_bars(pts.iter().map(|w| (w.point.phi_lo, w.point.phi_hi)).collect())
    };
    Figure {
        name: "fig3_widom".into(),
        section: "Fig. 3",
        caption: "Fig. 3: Widom lines, fitted peak position of chi vs rate with the 90 % range"
            .into(),
        chart: Chart {
            title: "Fig. 3 Widom lines".into(),
            xlabel: "shear rate (1/t0)".into(),
            ylabel: "phi at chi max".into(),
            xlog: true,
            series: vec![series("chi_sigma", "chi_sigma"), series("chi_z", "chi_z")],
            hlines: phi_j_lines(d),
            ..Default::default()
        },
    }
}

/// Fig. 2, A3, A4 at each rate: stress-strain curves (log and linear) and P(sigma).
pub(super) fn per_rate_figures(d: &Data) -> Vec<Figure> {
    let mut v = Vec::new();
    for &g in &d.rates {
        let tag = format!("{g:e}");
        let curves: Vec<Series> = d
            .curves
            .iter()
            .filter(|c| c.0 == g)
            .map(|(_, phi, rows)| {
                Series::line(
                    format!("phi {phi}"),
                    rows.iter().map(|r| (r.strain, r.sigma_el)).collect(),
                )
            })
            .collect();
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
                Series::markers(format!("phi {phi}"), pts)
            })
            .collect();
        for (name, section, caption, ylog, series) in [
            (
                "fig2_stress_strain_rate_",
                "Fig. 2",
                "Fig. 2: stress-strain curves (log y)",
                true,
                &curves,
            ),
            (
                "figA3_stress_strain_linear_rate_",
                "Fig. A3",
                "Fig. A3: stress-strain curves (linear)",
                false,
                &curves,
            ),
        ] {
            v.push(Figure {
                name: format!("{name}{tag}"),
                section,
                caption: format!("{caption} at rate {tag}"),
                chart: Chart {
                    title: format!("{} sigma(gamma), rate {tag}", section),
                    xlabel: "strain".into(),
                    ylabel: "sigma_el (k/d)".into(),
                    ylog,
                    series: series.clone(),
                    ..Default::default()
                },
            });
        }
        v.push(Figure {
            name: format!("figA4_pdf_rate_{tag}"),
            section: "Fig. A4",
            caption: format!("Fig. A4: P(sigma) pooled over samples (log bins) at rate {tag}"),
            chart: Chart {
                title: format!("Fig. A4 P(sigma), rate {tag}"),
                xlabel: "sigma_el (k/d)".into(),
                ylabel: "P(sigma)".into(),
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
        format!("MD, phi {}", d.flow_phi),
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
        series
            .push(Series::line(format!("HB, sigma_Y fixed: n = {:.3} ± {:.3}", h.n, h.n_err), pts));
    }
    let hlines = d
        .aqs
        .as_ref()
        .map(|a| vec![(a.sigma_y.mean, format!("AQS sigma_Y = {:.3e}", a.sigma_y.mean))])
        .unwrap_or_default();
    Figure {
        name: "figA1_flow_curve".into(),
        section: "Fig. A1",
        caption: "Fig. A1: flow curve at the AQS phi with the AQS yield stress and the HB fit"
            .into(),
        chart: Chart {
            title: format!("Fig. A1 flow curve, phi {}", d.flow_phi),
            xlabel: "shear rate (1/t0)".into(),
            ylabel: "<sigma_el> (k/d)".into(),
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
        caption: "Fig. A2: phi(gamma) of the pressure-controlled AQS protocol with phi_J".into(),
        chart: Chart {
            title: "Fig. A2 phi(gamma) at P = P_t".into(),
            xlabel: "strain".into(),
            ylabel: "phi".into(),
            series,
            hlines: vec![
                (j.phi_j.mean, format!("phi_J = {:.4} (ours)", j.phi_j.mean)),
                reference_line(d),
            ],
            ..Default::default()
        },
    }))
}

pub(super) fn ising_figures() -> Vec<Figure> {
    let betas: Vec<f64> = (0..=700).map(|k| 0.05 + 0.0005 * k as f64).collect();
    let bc = vec![(1.0 / (ising::J * ising::Z_C), "beta_c = 1/6".to_string())];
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
            "Fig. A5(a): mean-field magnetisation m(beta)",
            "m",
            false,
            curves(ising::magnetization),
        ),
        (
            "figA5b_ising_chi",
            "Fig. A5(b): mean-field susceptibility chi(beta)",
            "chi",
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
            xlabel: "beta".into(),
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
