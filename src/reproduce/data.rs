//! What the figures, the scorecard and the report are computed from: the finished stages of a
//! reproduction (its plan, the collected sweep, the AQS and jamming summaries), read once.

use super::plan::{Plan, Reference};
use crate::error::Error;
use crate::fit::{herschel_bulkley_fixed, herschel_bulkley_free, HerschelBulkley};
use crate::io::{has_series, read_json, read_rows, read_series, SeriesRow};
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
    /// How many AQS samples `aqs.sigma_y` is the mean of (see [`read_aqs`]).
    pub aqs_samples: usize,
    pub pdf: Vec<PdfRow>,
    /// (rate, phi, first seed's series) of the stress-strain cases: the lowest phi, the
    /// chi_sigma peak's grid point and the highest phi at each rate, from the first finished
    /// task there that kept its series (a case without one is left out).
    pub curves: Vec<(f64, f64, Vec<SeriesRow>)>,
    /// The phi of the flow curve (nearest the AQS phi) and its fits.
    pub flow_phi: f64,
    pub hb_fixed: Option<HerschelBulkley>,
    pub hb_free: Option<HerschelBulkley>,
    /// The steady-state window of the sweep's shear runs.
    pub window: [f64; 2],
    /// The finite-size stage ([`SIZES`]): a sweep over N, collected; None without one.
    pub sizes: Option<collect::Collected>,
}

/// The directory of the finite-size stage, a sweep over `system.n` at some rates (#33 item 6;
/// the resolution campaign's `resolution_n`): its peaks against N are our own finding, beside
/// the paper's claims (docs/model.md §6.5, "Finite size").
pub const SIZES: &str = "sizes";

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

/// The AQS stage in `dir` and its number of samples: its `summary.json`, or where the stage
/// holds several finished samples, one directory each (the resolution campaign's
/// `aqs/seed=K`, #33 item 4), the first one's summary (by directory name) with sigma_Y the
/// mean over the samples and its standard error sd / sqrt(n) (docs/model.md §4.2). None
/// without a finished sample.
fn read_aqs(dir: &Path) -> Result<(Option<aqs::AqsSummary>, usize), Error> {
    if let Ok(s) = read_json::<aqs::AqsSummary>(&dir.join(SUMMARY)) {
        return Ok((Some(s), 1));
    }
    let Ok(entries) = std::fs::read_dir(dir) else { return Ok((None, 0)) };
    let mut samples: Vec<std::path::PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path().join(SUMMARY)))
        .filter(|p| p.exists())
        .collect();
    samples.sort();
    let all: Vec<aqs::AqsSummary> =
        samples.iter().map(|p| read_json(p)).collect::<Result<_, _>>()?;
    let Some(first) = all.first() else { return Ok((None, 0)) };
    let mut s = first.clone();
    if all.len() > 1 {
        let v: Vec<f64> = all.iter().map(|a| a.sigma_y.mean).collect();
        s.sigma_y = crate::stats::Estimate::of_samples(&v);
    }
    Ok((Some(s), all.len()))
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
    let (aqs, aqs_samples) = read_aqs(&out.join("aqs"))?;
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
                    && has_series(&sweep::task_dir(&sdir, t))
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
    let ndir = out.join(SIZES);
    let sizes = match ndir.join(sweep::TASKS).exists() {
        true => Some(collect::collect(&ndir)?),
        false => None,
    };
    Ok(Data {
        plan,
        reference,
        col,
        rates,
        phis,
        jam,
        aqs,
        aqs_samples,
        pdf,
        curves,
        flow_phi,
        hb_fixed,
        hb_free,
        window,
        sizes,
    })
}

#[cfg(test)]
mod tests {
    use super::read_aqs;

    /// The resolution campaign's AQS stage: the committed samples of seeds 1 and 2 (results/
    /// lowrate/aqs, results/resolution/aqs/seed=2) as one stage of two samples.
    #[test]
    fn several_aqs_samples_give_their_mean_and_its_standard_error() {
        let tmp = tempfile::tempdir().unwrap();
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("results");
        let mut y = Vec::new();
        for (k, dir) in ["lowrate/aqs", "resolution/aqs/seed=2"].iter().enumerate() {
            let d = tmp.path().join(format!("sample={}", k + 1));
            std::fs::create_dir_all(&d).unwrap();
            std::fs::copy(root.join(dir).join("summary.json"), d.join("summary.json")).unwrap();
            let s: crate::run::aqs::AqsSummary =
                crate::io::read_json(&d.join("summary.json")).unwrap();
            y.push(s.sigma_y.mean);
        }
        let (s, n) = read_aqs(tmp.path()).unwrap();
        let s = s.unwrap();
        assert_eq!((n, s.seed), (2, 1));
        assert!((s.sigma_y.mean - 0.5 * (y[0] + y[1])).abs() < 1e-18);
        // Two samples: sd / sqrt(2) = |y1 - y2| / 2.
        assert!((s.sigma_y.se - 0.5 * (y[0] - y[1]).abs()).abs() < 1e-18);
        // One stage summary is read as it is; no sample at all is no stage.
        let (one, n1) = read_aqs(&root.join("lowrate/aqs")).unwrap();
        assert_eq!((n1, one.unwrap().sigma_y.mean), (1, y[0]));
        assert_eq!(read_aqs(&tmp.path().join("none")).unwrap().1, 0);
    }
}
