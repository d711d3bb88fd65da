//! `softshear reproduce`: the paper's study end to end: the phi x rate x seed sweep, the AQS
//! yield stress, the jamming point, the mean-field Ising appendix, every figure (PNG and SVG)
//! and a report (`report.md`, self-contained `report.html`). Every stage is a resumable run
//! directory, so a rerun reuses finished work and a kill loses at most the work since the last
//! checkpoint.

use crate::config::Config;
use crate::error::Error;
use crate::fit::{herschel_bulkley_fixed, herschel_bulkley_free, HerschelBulkley};
use crate::ising;
use crate::plot::{self, Chart, Series};
use crate::run::{self, aqs, jamming, Control, Outcome, SERIES};
use crate::stats::Estimate;
use crate::sweep::{self, collect};
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// The paper's jamming point (for comparison and for the dotted lines before ours exists).
pub const PAPER_PHI_J: f64 = 0.6461;
pub const PAPER_HB_N: f64 = 0.62;

/// The low-rate preset's phi grid: the paper's range, dense between the quick preset's 1e-4
/// peak (about 0.635) and phi_J, where docs/model.md §9 expects the slow-rate peaks.
pub const LOWRATE_PHIS: [f64; 7] = [0.62, 0.63, 0.635, 0.64, 0.643, 0.646, 0.65];

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// About 15 minutes on 2 cores.
    Quick,
    /// Down to the paper's slow rates (1e-6) on a reduced grid: about 11 core-hours, a night on a
    /// 16-core workstation, days on 2 cores.
    Lowrate,
    /// The paper's grid (docs/model.md §8).
    Paper,
    /// Seconds: for tests of the whole chain.
    Tiny,
}

/// What a preset runs.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Plan {
    pub preset: Preset,
    pub sweep_toml: String,
    pub aqs: Config,
    pub jamming: Config,
    /// Every reduction from the paper's protocol, for the report.
    pub reductions: Vec<String>,
}

fn sweep_text(
    n: usize,
    phis: &[f64],
    rates: &[f64],
    seeds: usize,
    strain: f64,
    lo: f64,
    step: f64,
) -> String {
    let list = |v: &[f64]| v.iter().map(|x| format!("{x:e}")).collect::<Vec<_>>().join(", ");
    format!(
        "[set]\n\"system.n\" = {n}\n\"shear.strain\" = {strain:?}\n\"shear.window\" = [{lo:?}, {strain:?}]\n\
         \"shear.max_strain_step\" = {step:e}\n\n[grid]\n\"system.phi\" = [{}]\n\"shear.rate\" = [{}]\n\
         \"system.seed\" = {{ from = 1, count = {seeds} }}\n",
        list(phis),
        list(rates)
    )
}

pub fn plan(preset: Preset) -> Plan {
    let mut aqs = Config::default();
    aqs.system.phi = 0.65;
    let mut jam = Config::default();
    jam.system.phi = 0.64;
    match preset {
        Preset::Paper => {
            let mut phis = vec![0.62, 0.625, 0.63];
            phis.extend((1..=20).map(|k| 0.63 + 0.001 * k as f64));
            aqs.system.n = 1000;
            jam.system.n = 1000;
            Plan {
                preset,
                sweep_toml: sweep_text(
                    1000,
                    &phis,
                    &[1e-6, 1e-5, 1e-4, 1e-3, 1e-2],
                    20,
                    5.0,
                    1.0,
                    1e-6,
                ),
                aqs,
                jamming: jam,
                reductions: vec!["one AQS sample for sigma_Y (the paper averages >= 20)".into()],
            }
        }
        Preset::Lowrate => {
            aqs.system.n = 1000;
            aqs.aqs.strain = 3.0;
            aqs.aqs.window = [1.0, 3.0];
            jam.system.n = 1000;
            jam.jamming.samples = 20;
            Plan {
                preset,
                sweep_toml: sweep_text(
                    1000,
                    &LOWRATE_PHIS,
                    &[1e-6, 1e-5, 1e-4, 1e-3, 1e-2],
                    4,
                    3.0,
                    1.0,
                    1e-6,
                ),
                aqs,
                jamming: jam,
                reductions: vec![
                    "N = 1000, 7 phi values in [0.62, 0.65], dense near the peak (paper grid: 23 values, 0.001 apart near the peak)".into(),
                    "4 samples per (phi, rate) point (paper: >= 20)".into(),
                    "strain 3 with the window 1 < gamma <= 3 (paper: 5 and 1 < gamma < 5)".into(),
                    "AQS: strain 3, window 1-3 (docs/model.md §4.2 allows it), one sample (paper: >= 20)".into(),
                    "jamming point: 20 samples (paper 60)".into(),
                ],
            }
        }
        Preset::Quick => {
            aqs.system.n = 500;
            aqs.aqs.strain_step = 5e-4;
            aqs.aqs.strain = 0.6;
            aqs.aqs.window = [0.2, 0.6];
            jam.system.n = 256;
            jam.jamming.samples = 4;
            jam.jamming.strain = 0.2;
            jam.jamming.average_from = 0.1;
            Plan {
                preset,
                sweep_toml: sweep_text(
                    1000,
                    &[0.62, 0.63, 0.635, 0.64, 0.645, 0.65, 0.655],
                    &[1e-4, 1e-3, 1e-2],
                    3,
                    3.0,
                    1.0,
                    1e-4,
                ),
                aqs,
                jamming: jam,
                reductions: vec![
                    "N = 1000, 7 phi values in [0.62, 0.655] (paper grid: 23 values, 0.001 apart near the peak)".into(),
                    "rates 1e-4 ... 1e-2 (paper: down to 1e-6), 3 samples per point (paper: >= 20)".into(),
                    "strain 3 with the window 1 < gamma <= 3 (paper: 5 and 1 < gamma < 5)".into(),
                    "max_strain_step 1e-4 (paper: 1e-6), so Delta t = 0.1 t0 for rates <= 1e-3".into(),
                    "AQS: N = 500, Delta gamma = 5e-4 (paper 5e-5), gamma to 0.6, window 0.2-0.6, one sample".into(),
                    "jamming point: N = 256, 4 samples (paper 60), gamma to 0.2 averaged over gamma >= 0.1 (paper: to 1, over >= 0.5)".into(),
                ],
            }
        }
        Preset::Tiny => {
            aqs.system.n = 64;
            aqs.aqs.strain_step = 2e-3;
            aqs.aqs.strain = 0.06;
            aqs.aqs.window = [0.02, 0.06];
            jam.system.n = 64;
            jam.jamming.samples = 2;
            jam.jamming.strain = 0.01;
            jam.jamming.average_from = 0.0;
            jam.jamming.pressure = 1e-3;
            Plan {
                preset,
                sweep_toml: sweep_text(64, &[0.62, 0.64, 0.66], &[1e-3, 1e-2], 2, 0.3, 0.1, 1e-3),
                aqs,
                jamming: jam,
                reductions: vec!["tiny test preset: N = 64, seconds".into()],
            }
        }
    }
}

/// Headline numbers next to the paper's.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Headline {
    pub phi_j: Option<Estimate>,
    pub phi_j_isotropic: Option<Estimate>,
    pub sigma_y: Option<Estimate>,
    pub hb_fixed: Option<HerschelBulkley>,
    pub hb_free: Option<HerschelBulkley>,
    pub peaks: Vec<collect::WidomRow>,
    /// sigma/rate and sigma/rate^2 at the lowest phi, per rate.
    pub low_phi_scaling: Vec<(f64, f64, f64)>,
}

pub struct Stages<'a> {
    pub jobs: usize,
    pub stop: &'a AtomicBool,
    pub progress: &'a (dyn Fn(&str) + Sync),
}

pub enum Done {
    Finished(Box<Headline>),
    Interrupted,
}

/// Run every stage of `plan` in `out` (reusing finished work), then draw and report.
pub fn reproduce(p: &Plan, out: &Path, st: &Stages) -> Result<Done, Error> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    crate::io::write_json(&out.join("plan.json"), p)?;
    let sweep_file = out.join("sweep_input.toml");
    crate::io::write_atomic(&sweep_file, p.sweep_toml.as_bytes())?;
    let sdir = out.join("sweep");
    let table = sweep::create(&sweep_file, &sdir)?;
    (st.progress)(&format!("sweep: {} tasks", table.tasks.len()));
    let report = |q: sweep::SweepProgress| {
        (st.progress)(&format!(
            "sweep: {}/{} done, {} running, {} failed",
            q.done, q.total, q.running, q.failed
        ))
    };
    let r = sweep::run_local(&sdir, st.jobs, st.stop, &report)?;
    if r.failed > 0 {
        return Err(Error::Config(format!(
            "{} sweep tasks failed; see softshear sweep status {}",
            r.failed,
            sdir.display()
        )));
    }
    if r.done < r.total {
        return Ok(Done::Interrupted);
    }
    let mut noop = |_p: run::Progress| {};
    let mut ctl = Control { stop: st.stop, progress: &mut noop, halt_after_steps: None };
    (st.progress)("AQS");
    let mut acfg = p.aqs.clone();
    acfg.run.threads = 1;
    if let Outcome::Interrupted { .. } = aqs::run_aqs(&acfg, &out.join("aqs"), &mut ctl)? {
        return Ok(Done::Interrupted);
    }
    (st.progress)("jamming point");
    let mut jcfg = p.jamming.clone();
    jcfg.run.threads = st.jobs;
    // Partial: some sample is being computed by another process in the same directory.
    if let Outcome::Interrupted { .. } | Outcome::Partial { .. } =
        jamming::run_jamming_point(&jcfg, &out.join("jamming"), &mut ctl)?
    {
        return Ok(Done::Interrupted);
    }
    (st.progress)("figures and report");
    Ok(Done::Finished(Box::new(figures_and_report(out)?)))
}

fn fnum(v: f64) -> String {
    format!("{v:.4e}")
}

/// Build every figure and the report from the finished stages in `out` (no simulation).
pub fn figures_and_report(out: &Path) -> Result<Headline, Error> {
    let plan: Plan = run::read_json(&out.join("plan.json"))?;
    let sdir = out.join("sweep");
    let col = collect::collect(&sdir)?;
    let figs = out.join("figures");
    std::fs::create_dir_all(&figs).map_err(|e| Error::io(&figs, e))?;
    let jam: Option<jamming::JammingSummary> =
        run::read_json(&out.join("jamming").join(run::SUMMARY)).ok();
    let aqs_s: Option<aqs::AqsSummary> = run::read_json(&out.join("aqs").join(run::SUMMARY)).ok();
    let phi_j = jam.as_ref().map(|j| j.phi_j);
    let phi_j_line = vec![(
        phi_j.map_or(PAPER_PHI_J, |e| e.mean),
        match phi_j {
            Some(e) => format!("phi_J = {:.4} (ours)", e.mean),
            None => format!("phi_J = {PAPER_PHI_J} (paper)"),
        },
    )];
    let rates: BTreeSet<u64> = col.ensemble.iter().map(|r| r.rate.to_bits()).collect();
    let mut rates: Vec<f64> = rates.into_iter().map(f64::from_bits).collect();
    rates.sort_by(|a, b| a.total_cmp(b));
    let by_rate = |rate: f64| {
        let mut v: Vec<&collect::EnsembleRow> =
            col.ensemble.iter().filter(|r| r.rate == rate).collect();
        v.sort_by(|a, b| a.phi.total_cmp(&b.phi));
        v
    };
    let stat_series = |f: fn(&collect::EnsembleRow) -> collect::Stat| {
        rates
            .iter()
            .map(|&g| {
                let rows = by_rate(g);
                Series::markers(
                    format!("rate {g:e}"),
                    rows.iter().map(|r| (r.phi, f(r).mean)).collect(),
                )
                .with_bars(
                    rows.iter().map(|r| (f(r).mean - f(r).se, f(r).mean + f(r).se)).collect(),
                )
            })
            .collect::<Vec<_>>()
    };
    let mut files: Vec<(String, String)> = Vec::new();
    let mut draw = |name: &str, caption: &str, c: Chart| -> Result<(), Error> {
        plot::render(&c, &figs.join(name))?;
        files.push((name.to_string(), caption.to_string()));
        Ok(())
    };
    // Fig. 1: <sigma>(phi) and chi_sigma(phi).
    draw(
        "fig1a_sigma",
        "Fig. 1(a): mean shear stress vs phi per rate",
        Chart {
            title: "Fig. 1(a) <sigma>(phi)".into(),
            xlabel: "phi".into(),
            ylabel: "<sigma_el> (k/d)".into(),
            ylog: true,
            series: stat_series(|r| r.sigma_el),
            vlines: phi_j_line.clone(),
            ..Default::default()
        },
    )?;
    draw(
        "fig1b_chi_sigma",
        "Fig. 1(b): stress susceptibility vs phi per rate",
        Chart {
            title: "Fig. 1(b) chi_sigma(phi)".into(),
            xlabel: "phi".into(),
            ylabel: "chi_sigma".into(),
            series: stat_series(|r| r.chi_sigma),
            vlines: phi_j_line.clone(),
            ..Default::default()
        },
    )?;
    // Fig. 4: <z>(phi) and chi_z(phi).
    draw(
        "fig4a_z",
        "Fig. 4(a): mean contact number vs phi per rate",
        Chart {
            title: "Fig. 4(a) <z>(phi)".into(),
            xlabel: "phi".into(),
            ylabel: "<z>".into(),
            series: stat_series(|r| r.z),
            vlines: phi_j_line.clone(),
            ..Default::default()
        },
    )?;
    draw(
        "fig4b_chi_z",
        "Fig. 4(b): contact-number susceptibility vs phi per rate",
        Chart {
            title: "Fig. 4(b) chi_z(phi)".into(),
            xlabel: "phi".into(),
            ylabel: "chi_z".into(),
            series: stat_series(|r| r.chi_z),
            vlines: phi_j_line.clone(),
            ..Default::default()
        },
    )?;
    // Fig. 3: Widom lines.
    let widom_series = |obs: &str| {
        let pts: Vec<&collect::WidomRow> =
            col.widom.iter().filter(|w| w.observable == obs).collect();
        Series::markers(obs.to_string(), pts.iter().map(|w| (w.rate, w.point.phi_max)).collect())
            .with_bars(pts.iter().map(|w| (w.point.phi_lo, w.point.phi_hi)).collect())
    };
    draw(
        "fig3_widom",
        "Fig. 3: Widom lines, peak position of chi vs rate with the 90 % range",
        Chart {
            title: "Fig. 3 Widom lines".into(),
            xlabel: "shear rate (1/t0)".into(),
            ylabel: "phi at chi max".into(),
            xlog: true,
            series: vec![widom_series("chi_sigma"), widom_series("chi_z")],
            hlines: phi_j_line.clone(),
            ..Default::default()
        },
    )?;
    // Fig. 2 / A3 / A4: stress-strain curves and PDFs at phi = lowest, phi_chimax, highest.
    let table = sweep::load(&sdir)?;
    let phis: Vec<f64> = {
        let s: BTreeSet<u64> = col.ensemble.iter().map(|r| r.phi.to_bits()).collect();
        let mut v: Vec<f64> = s.into_iter().map(f64::from_bits).collect();
        v.sort_by(|a, b| a.total_cmp(b));
        v
    };
    let pdf_text = std::fs::read_to_string(sdir.join(collect::OUT).join("pdf.csv"))
        .map_err(|e| Error::io(&sdir, e))?;
    let pdf_rows: Vec<Vec<f64>> = pdf_text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect())
        .collect();
    for &g in &rates {
        let peak = col
            .widom
            .iter()
            .find(|w| w.rate == g && w.observable == "chi_sigma")
            .map(|w| w.point.phi_max);
        let mut cases = vec![phis[0]];
        if let Some(p) = peak {
            if !cases.contains(&p) {
                cases.push(p);
            }
        }
        if !cases.contains(phis.last().unwrap()) {
            cases.push(*phis.last().unwrap());
        }
        let mut curves = Vec::new();
        let mut pdfs = Vec::new();
        for &phi in &cases {
            let t =
                table.tasks.iter().find(|t| t.config.system.phi == phi && t.config.shear.rate == g);
            if let Some(t) = t {
                let text = std::fs::read_to_string(sweep::task_dir(&sdir, t).join(SERIES))
                    .map_err(|e| Error::io(&sdir, e))?;
                let pts: Vec<(f64, f64)> = text
                    .lines()
                    .skip(1)
                    .filter_map(|l| {
                        let mut it = l.split(',').map(|v| v.parse::<f64>().ok());
                        Some((it.next()??, it.next()??))
                    })
                    .collect();
                curves.push(Series::line(format!("phi {phi}"), pts));
            }
            let pts: Vec<(f64, f64)> = pdf_rows
                .iter()
                .filter(|r| r.len() >= 6 && r[0] == phi && r[1] == g && r[2] == 1.0 && r[5] > 0.0)
                .map(|r| ((r[3] * r[4]).sqrt(), r[5]))
                .collect();
            pdfs.push(Series::markers(format!("phi {phi}"), pts));
        }
        let tag = format!("{g:e}");
        draw(
            &format!("fig2_stress_strain_rate_{tag}"),
            &format!("Fig. 2: stress-strain curves (log y) at rate {tag}"),
            Chart {
                title: format!("Fig. 2 sigma(gamma), rate {tag}"),
                xlabel: "strain".into(),
                ylabel: "sigma_el (k/d)".into(),
                ylog: true,
                series: curves.clone(),
                ..Default::default()
            },
        )?;
        draw(
            &format!("figA3_stress_strain_linear_rate_{tag}"),
            &format!("Fig. A3: stress-strain curves (linear) at rate {tag}"),
            Chart {
                title: format!("Fig. A3 sigma(gamma), rate {tag}"),
                xlabel: "strain".into(),
                ylabel: "sigma_el (k/d)".into(),
                series: curves,
                ..Default::default()
            },
        )?;
        draw(
            &format!("figA4_pdf_rate_{tag}"),
            &format!("Fig. A4: P(sigma) pooled over samples (log bins) at rate {tag}"),
            Chart {
                title: format!("Fig. A4 P(sigma), rate {tag}"),
                xlabel: "sigma_el (k/d)".into(),
                ylabel: "P(sigma)".into(),
                xlog: true,
                ylog: true,
                series: pdfs,
                ..Default::default()
            },
        )?;
    }
    // Fig. A1: flow curve at the AQS volume fraction (paper: 0.65) with the AQS line and the
    // Herschel-Bulkley fits.
    let top = phis
        .iter()
        .cloned()
        .min_by(|a, b| (a - plan.aqs.system.phi).abs().total_cmp(&(b - plan.aqs.system.phi).abs()))
        .unwrap();
    let flow: Vec<&collect::EnsembleRow> = {
        let mut v: Vec<_> = col.ensemble.iter().filter(|r| r.phi == top).collect();
        v.sort_by(|a, b| a.rate.total_cmp(&b.rate));
        v
    };
    let fr: Vec<f64> = flow.iter().map(|r| r.rate).collect();
    let fs: Vec<f64> = flow.iter().map(|r| r.sigma_el.mean).collect();
    let fe: Vec<f64> =
        flow.iter().map(|r| r.sigma_el.se.max(1e-12 * r.sigma_el.mean.abs())).collect();
    let sigma_y = aqs_s.as_ref().map(|a| a.sigma_y);
    let hb_fixed = sigma_y.and_then(|y| herschel_bulkley_fixed(&fr, &fs, &fe, y.mean, y.se));
    let hb_free = herschel_bulkley_free(&fr, &fs, &fe, sigma_y.map_or(0.5 * fs[0], |y| y.mean));
    let mut series = vec![Series::markers(
        format!("MD, phi {top}"),
        fr.iter().cloned().zip(fs.iter().cloned()).collect(),
    )
    .with_bars(fs.iter().zip(&fe).map(|(s, e)| (s - e, s + e)).collect())];
    if let Some(h) = &hb_fixed {
        let (a, b) = (fr[0].log10() - 1.0, fr[fr.len() - 1].log10() + 0.3);
        let pts = (0..=60)
            .map(|k| 10f64.powf(a + (b - a) * k as f64 / 60.0))
            .map(|g| (g, h.sigma_y + h.a * g.powf(h.n)))
            .collect();
        series
            .push(Series::line(format!("HB, sigma_Y fixed: n = {:.3} ± {:.3}", h.n, h.n_err), pts));
    }
    let hl = sigma_y
        .map(|y| vec![(y.mean, format!("AQS sigma_Y = {:.3e}", y.mean))])
        .unwrap_or_default();
    draw(
        "figA1_flow_curve",
        "Fig. A1: flow curve at the AQS phi with the AQS yield stress and the HB fit",
        Chart {
            title: format!("Fig. A1 flow curve, phi {top}"),
            xlabel: "shear rate (1/t0)".into(),
            ylabel: "<sigma_el> (k/d)".into(),
            xlog: true,
            ylog: true,
            series,
            hlines: hl,
            ..Default::default()
        },
    )?;
    // Fig. A2: phi(gamma) of the jamming protocol.
    if let Some(j) = &jam {
        let text = std::fs::read_to_string(out.join("jamming").join(jamming::TABLE))
            .map_err(|e| Error::io(out, e))?;
        let rows: Vec<Vec<f64>> = text
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect())
            .collect();
        let series = (0..j.samples.len())
            .map(|k| {
                Series::line(
                    format!("sample {k}"),
                    rows.iter().filter(|r| r[0] == k as f64).map(|r| (r[2], r[7])).collect(),
                )
            })
            .collect();
        draw(
            "figA2_jamming",
            "Fig. A2: phi(gamma) of the pressure-controlled AQS protocol with phi_J",
            Chart {
                title: "Fig. A2 phi(gamma) at P = P_t".into(),
                xlabel: "strain".into(),
                ylabel: "phi".into(),
                series,
                hlines: vec![
                    (j.phi_j.mean, format!("phi_J = {:.4}", j.phi_j.mean)),
                    (PAPER_PHI_J, "paper 0.6461".into()),
                ],
                ..Default::default()
            },
        )?;
    }
    // Fig. A5: mean-field Ising.
    let betas: Vec<f64> = (0..=700).map(|k| 0.05 + 0.0005 * k as f64).collect();
    let ising_series = |f: fn(f64, f64) -> f64| {
        ising::DEFAULT_FIELDS
            .iter()
            .map(|&h| {
                Series::line(format!("h = {h}"), betas.iter().map(|&b| (b, f(b, h))).collect())
            })
            .collect::<Vec<_>>()
    };
    let bc = vec![(1.0 / (ising::J * ising::Z_C), "beta_c = 1/6".to_string())];
    draw(
        "figA5a_ising_m",
        "Fig. A5(a): mean-field magnetisation m(beta)",
        Chart {
            title: "Fig. A5(a) m(beta)".into(),
            xlabel: "beta".into(),
            ylabel: "m".into(),
            series: ising_series(ising::magnetization),
            vlines: bc.clone(),
            ..Default::default()
        },
    )?;
    draw(
        "figA5b_ising_chi",
        "Fig. A5(b): mean-field susceptibility chi(beta)",
        Chart {
            title: "Fig. A5(b) chi(beta)".into(),
            xlabel: "beta".into(),
            ylabel: "chi".into(),
            ylog: true,
            series: ising_series(ising::susceptibility),
            vlines: bc,
            ..Default::default()
        },
    )?;
    // Headline numbers.
    let low = phis[0];
    let low_phi_scaling: Vec<(f64, f64, f64)> = col
        .ensemble
        .iter()
        .filter(|r| r.phi == low)
        .map(|r| (r.rate, r.sigma_el.mean / r.rate, r.sigma_el.mean / (r.rate * r.rate)))
        .collect();
    let h = Headline {
        phi_j,
        phi_j_isotropic: jam.as_ref().map(|j| j.phi_isotropic),
        sigma_y,
        hb_fixed,
        hb_free,
        peaks: col.widom.clone(),
        low_phi_scaling,
    };
    crate::io::write_json(&out.join("headline.json"), &h)?;
    write_report(out, &plan, &h, &files, &col)?;
    Ok(h)
}

fn write_report(
    out: &Path,
    plan: &Plan,
    h: &Headline,
    files: &[(String, String)],
    col: &collect::Collected,
) -> Result<(), Error> {
    let mut md = String::new();
    let est = |e: &Option<Estimate>| e.map_or("n/a".to_string(), |e| e.show(4));
    let _ = writeln!(md, "# softshear reproduction report ({:?} preset)\n", plan.preset);
    let _ = writeln!(
        md,
        "Oyama, Kawasaki & Saitoh, Front. Phys. 9, 667103 (2021). softshear {}.\n",
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(md, "## Reductions from the paper's protocol\n");
    for r in &plan.reductions {
        let _ = writeln!(md, "- {r}");
    }
    let _ = writeln!(md, "\n## Headline numbers\n\n| quantity | measured | paper |\n|---|---|---|");
    let _ =
        writeln!(md, "| phi_J (sheared, pressure-controlled AQS) | {} | 0.6461 |", est(&h.phi_j));
    let _ = writeln!(
        md,
        "| phi_J isotropic (no shear) | {} | below the sheared value (O'Hern: 0.639) |",
        est(&h.phi_j_isotropic)
    );
    let _ = writeln!(
        md,
        "| sigma_Y (AQS, phi = 0.65) | {} | ~1e-4 (order of magnitude) |",
        h.sigma_y.map_or("n/a".into(), |e| format!("{:.3e} ± {:.1e}", e.mean, e.se))
    );
    for (name, f) in
        [("HB exponent n, sigma_Y from AQS", &h.hb_fixed), ("HB exponent n, all free", &h.hb_free)]
    {
        let _ = writeln!(
            md,
            "| {name} | {} | 0.62 |",
            f.as_ref().map_or("n/a".into(), |f| format!(
                "{:.3} ± {:.3} (chi2/dof {:.1}/{})",
                f.n, f.n_err, f.chi2, f.dof
            ))
        );
    }
    for w in &h.peaks {
        let _ = writeln!(md, "| {} peak at rate {:e} | phi = {} (90 % range {}..{}), chi = {:.3}{} | peak below phi_J, moving up as the rate falls; none in [0.62, 0.65] at 1e-2 |",
            w.observable, w.rate, w.point.phi_max, w.point.phi_lo, w.point.phi_hi, w.point.chi_max, if w.point.at_edge { ", on the grid edge (no interior peak)" } else { "" });
    }
    let _ = writeln!(md, "\nLowest phi, Newtonian (sigma/rate constant) vs Bagnold (sigma/rate^2 constant):\n\n| rate | sigma/rate | sigma/rate^2 |\n|---|---|---|");
    for (g, a, b) in &h.low_phi_scaling {
        let _ = writeln!(md, "| {g:e} | {} | {} |", fnum(*a), fnum(*b));
    }
    let _ = writeln!(md, "\n## Figures\n");
    for (f, cap) in files {
        let _ = writeln!(md, "### {cap}\n\n![{cap}](figures/{f}.png)\n\n[SVG](figures/{f}.svg)\n");
    }
    let _ = writeln!(md, "## Tables\n\n- [ensemble.csv](sweep/collect/ensemble.csv): {} points\n- [widom.csv](sweep/collect/widom.csv)\n- [pdf.csv](sweep/collect/pdf.csv)\n- [aqs.csv](aqs/aqs.csv), [phi_gamma.csv](jamming/phi_gamma.csv)\n- [plan.json](plan.json) and each task's `config.toml`/`summary.json` under `sweep/tasks/`\n", col.ensemble.len());
    let _ = writeln!(md, "## Ensemble table\n\n| phi | rate | samples | <sigma_el> | chi_sigma | <z> | chi_z |\n|---|---|---|---|---|---|---|");
    for r in &col.ensemble {
        let _ = writeln!(
            md,
            "| {} | {:e} | {} | {} ± {:.1e} | {:.3} ± {:.3} | {:.4} ± {:.4} | {:.3} ± {:.3} |",
            r.phi,
            r.rate,
            r.samples,
            fnum(r.sigma_el.mean),
            r.sigma_el.se,
            r.chi_sigma.mean,
            r.chi_sigma.se,
            r.z.mean,
            r.z.se,
            r.chi_z.mean,
            r.chi_z.se
        );
    }
    crate::io::write_atomic(&out.join("report.md"), md.as_bytes())?;
    // Self-contained HTML: the markdown as preformatted text plus every PNG inlined.
    use base64::Engine as _;
    let mut html = String::from("<!doctype html><html><head><meta charset=\"utf-8\"><title>softshear report</title><style>body{font-family:sans-serif;max-width:900px;margin:auto}pre{white-space:pre-wrap}</style></head><body>");
    let esc = |s: &str| s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;");
    let body: String = md
        .lines()
        .filter(|l| !l.starts_with("![") && !l.starts_with("[SVG]"))
        .collect::<Vec<_>>()
        .join("\n");
    let _ = write!(html, "<pre>{}</pre>", esc(&body));
    for (f, cap) in files {
        let png = std::fs::read(out.join("figures").join(format!("{f}.png")))
            .map_err(|e| Error::io(out, e))?;
        let _ = write!(
            html,
            "<h3>{}</h3><img alt=\"{}\" src=\"data:image/png;base64,{}\">",
            esc(cap),
            esc(cap),
            base64::engine::general_purpose::STANDARD.encode(png)
        );
    }
    html.push_str("</body></html>");
    crate::io::write_atomic(&out.join("report.html"), html.as_bytes())
}
