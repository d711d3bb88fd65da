//! What the figures, the scorecard and the report are computed from: the finished stages of a
//! reproduction (its plan, the collected sweep, the AQS and jamming summaries), read once.

use super::plan::{Plan, Reference};
use crate::error::Error;
use crate::fit::{herschel_bulkley_fixed, herschel_bulkley_free, HerschelBulkley};
use crate::io::{read_json, read_rows, read_series, SeriesRow};
use crate::run::{aqs, jamming, SUMMARY};
use crate::sweep::{self, collect};
use serde::Deserialize;
use std::collections::BTreeSet;
use std::path::Path;

/// A row of `pdf.csv` (collect).
#[derive(Clone, Copy, Debug, Deserialize)]
pub struct PdfRow {
    pub phi: f64,
    pub rate: f64,
    /// 1 for log bins, 0 for linear ones (written as numbers, 1e0).
    pub log_bins: f64,
    pub sigma_lo: f64,
    pub sigma_hi: f64,
    pub density: f64,
    pub count: f64,
}

/// What the figures and the scorecard are computed from.
pub struct Data {
    pub plan: Plan,
    /// What the claims are judged against: [`Plan::reference`].
    pub reference: Reference,
    pub col: collect::Collected,
    pub rates: Vec<f64>,
    pub phis: Vec<f64>,
    pub jam: Option<jamming::JammingSummary>,
    pub aqs: Option<aqs::AqsSummary>,
    pub pdf: Vec<PdfRow>,
    /// (rate, phi, first seed's series) of the stress-strain cases: the lowest phi, the
    /// chi_sigma peak's grid point and the highest phi at each rate.
    pub curves: Vec<(f64, f64, Vec<SeriesRow>)>,
    /// The phi of the flow curve (nearest the AQS phi) and its fits.
    pub flow_phi: f64,
    pub hb_fixed: Option<HerschelBulkley>,
    pub hb_free: Option<HerschelBulkley>,
    /// The steady-state window of the sweep's shear runs.
    pub window: [f64; 2],
}

impl Data {
    /// (rate, <sigma_el>) at `phi`, slowest first.
    pub fn by_rate_phi(&self, phi: f64) -> Vec<(f64, f64)> {
        let mut v: Vec<(f64, f64)> = self
            .col
            .ensemble
            .iter()
            .filter(|r| r.phi == phi)
            .map(|r| (r.rate, r.sigma_el.mean))
            .collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v
    }

    pub fn plan_window(&self) -> [f64; 2] {
        self.window
    }

    pub fn by_rate(&self, rate: f64) -> Vec<&collect::EnsembleRow> {
        let mut v: Vec<_> = self.col.ensemble.iter().filter(|r| r.rate == rate).collect();
        v.sort_by(|a, b| a.phi.total_cmp(&b.phi));
        v
    }

    pub fn peak(&self, rate: f64, observable: &str) -> Option<&crate::widom::WidomPoint> {
        self.col
            .widom
            .iter()
            .find(|w| w.rate == rate && w.observable == observable)
            .map(|w| &w.point)
    }

    /// Our phi_J where the reproduction has one, else the reference's (the paper's in 3D).
    pub fn phi_j(&self) -> f64 {
        self.jam.as_ref().map_or(self.reference.phi_j, |j| j.phi_j.mean)
    }
}

fn sorted(v: impl Iterator<Item = f64>) -> Vec<f64> {
    let s: BTreeSet<u64> = v.map(f64::to_bits).collect();
    let mut v: Vec<f64> = s.into_iter().map(f64::from_bits).collect();
    v.sort_by(|a, b| a.total_cmp(b));
    v
}

/// The finished stages of the reproduction in `out`, collected.
pub(super) fn load(out: &Path) -> Result<Data, Error> {
    let plan: Plan = read_json(&out.join("plan.json"))?;
    let sdir = out.join("sweep");
    let col = collect::collect(&sdir)?;
    if col.ensemble.is_empty() {
        return Err(Error::Format {
            path: sdir.display().to_string(),
            what: "no finished sweep task to draw".into(),
        });
    }
    let jam: Option<jamming::JammingSummary> = read_json(&out.join("jamming").join(SUMMARY)).ok();
    let aqs: Option<aqs::AqsSummary> = read_json(&out.join("aqs").join(SUMMARY)).ok();
    let rates = sorted(col.ensemble.iter().map(|r| r.rate));
    let phis = sorted(col.ensemble.iter().map(|r| r.phi));
    let pdf = read_rows(&sdir.join(collect::OUT).join("pdf.csv"))?;
    let table = sweep::load(&sdir)?;
    let mut curves = Vec::new();
    for &g in &rates {
        let peak = col
            .widom
            .iter()
            .find(|w| w.rate == g && w.observable == "chi_sigma")
            .map(|w| w.point.phi_max);
        let cases = sorted([Some(phis[0]), peak, phis.last().copied()].into_iter().flatten());
        for phi in cases {
            let t = table.tasks.iter().find(|t| {
                t.config.system.phi == phi
                    && t.config.shear.rate == g
                    && sweep::state_of(&sdir, t) == sweep::TaskState::Done
            });
            if let Some(t) = t {
                curves.push((g, phi, read_series(&sweep::task_dir(&sdir, t))?));
            }
        }
    }
    let flow_phi = phis
        .iter()
        .cloned()
        .min_by(|a, b| (a - plan.aqs.system.phi).abs().total_cmp(&(b - plan.aqs.system.phi).abs()))
        .unwrap_or(plan.aqs.system.phi);
    let flow: Vec<&collect::EnsembleRow> = {
        let mut v: Vec<_> = col.ensemble.iter().filter(|r| r.phi == flow_phi).collect();
        v.sort_by(|a, b| a.rate.total_cmp(&b.rate));
        v
    };
    let fr: Vec<f64> = flow.iter().map(|r| r.rate).collect();
    let fs: Vec<f64> = flow.iter().map(|r| r.sigma_el.mean).collect();
    let fe: Vec<f64> =
        flow.iter().map(|r| r.sigma_el.se.max(1e-12 * r.sigma_el.mean.abs())).collect();
    let sigma_y = aqs.as_ref().map(|a| a.sigma_y);
    let hb_fixed = sigma_y.and_then(|y| herschel_bulkley_fixed(&fr, &fs, &fe, y.mean, y.se));
    let hb_free = herschel_bulkley_free(&fr, &fs, &fe, sigma_y.map_or(0.5 * fs[0], |y| y.mean));
    let window = table.tasks.first().map_or([0.0, f64::INFINITY], |t| t.config.shear.window);
    let reference = plan.reference();
    Ok(Data {
        plan,
        reference,
        col,
        rates,
        phis,
        jam,
        aqs,
        pdf,
        curves,
        flow_phi,
        hb_fixed,
        hb_free,
        window,
    })
}
