//! Ensemble analysis of a finished (or partly finished) sweep (docs/model.md §6.4, §6.5):
//!
//! - `ensemble.csv`/`.json`: per parameter point (all parameters but the seed) the means over
//!   samples of <sigma_el>, <z>, chi_sigma and chi_z (per-sample chi, then the mean, as the
//!   paper does) with standard errors and 95 % bootstrap intervals over samples, and the pooled
//!   chi from all samples' moments together (a diagnostic: it adds between-sample variance).
//! - `pdf.csv`: P(sigma_el) of the steady-state series pooled over the samples of a point,
//!   linear and log bins.
//! - `widom.csv`/`.json`: for each rate (and any other parameter), the peak of chi_sigma and
//!   chi_z over phi with the 90 % range and the edge flag ([`crate::widom`]).
//!
//! Each table ends with one column per swept key (its value, as the task table writes it; the
//! seed aside, and phi aside in `widom.csv`), and `ensemble.csv` with `phi_measured`, the
//! prepared states' volume fraction: a reader selects by column, never by parsing `point`.
//!
//! Output order is fixed (sorted parameters) and the bootstrap is seeded, so the tables are
//! identical whichever machine or scheduler ran the tasks.

use super::{load, state_of, task_dir, Task, TaskState};
use crate::error::Error;
use crate::io;
use crate::io::{csv_err, has_series, read_json, read_series};
use crate::rng::Stream;
use crate::run::Summary;
use crate::stats::{Block, Estimate};
use crate::widom::{widom_bootstrap, WidomPoint};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

pub const OUT: &str = "collect";
/// Bootstrap resamples, and the seed that each point's and each curve's own stream mixes with
/// its name (`Stream::named`; docs/model.md §6.5, "Bootstrap streams").
pub const BOOTSTRAP: usize = 1000;
const BOOTSTRAP_SEED: u64 = 0x5eed;
/// Bins of each PDF.
pub const PDF_BINS: usize = 40;

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Stat {
    pub mean: f64,
    pub se: f64,
    pub ci_lo: f64,
    pub ci_hi: f64,
}

/// Mean, standard error and 95 % bootstrap interval of the mean of `v`.
pub fn stat(v: &[f64], rng: &mut Stream) -> Stat {
    let n = v.len();
    let Estimate { mean, se } = Estimate::of_samples(v);
    let mut means: Vec<f64> = (0..BOOTSTRAP)
        .map(|_| (0..n).map(|_| v[(rng.next_u64() % n as u64) as usize]).sum::<f64>() / n as f64)
        .collect();
    means.sort_by(|a, b| a.total_cmp(b));
    let q = |f: f64| means[((f * BOOTSTRAP as f64) as usize).min(BOOTSTRAP - 1)];
    Stat { mean, se, ci_lo: q(0.025), ci_hi: q(0.975) }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnsembleRow {
    /// The parameters of the point (without the seed), as "key=value" pairs.
    pub point: String,
    pub n: usize,
    pub phi: f64,
    pub rate: f64,
    pub samples: usize,
    pub sigma_el: Stat,
    pub z: Stat,
    pub chi_sigma: Stat,
    pub chi_z: Stat,
    pub chi_sigma_pooled: f64,
    pub chi_z_pooled: f64,
    /// The per-sample values behind chi_sigma and chi_z (in seed order), for the peak bootstrap.
    pub chi_sigma_samples: Vec<f64>,
    pub chi_z_samples: Vec<f64>,
    /// The velocity-correlation length xi over the samples that found one (docs/model.md
    /// §6.6); absent where no task sampled the correlations.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub xi: Option<Stat>,
    /// The swept parameters of the point (without the seed), each (key, value): what `point`
    /// says, one value per key, so that no reader parses it back out of the string.
    #[serde(default)]
    pub params: Vec<(String, String)>,
    /// The volume fraction of the prepared states, mean over the samples (the configured one is
    /// `phi`; an init file or a rescaled box can differ). NaN in tables of earlier builds.
    #[serde(default = "nan")]
    pub phi_measured: f64,
}

fn nan() -> f64 {
    f64::NAN
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WidomRow {
    /// The curve: all parameters but phi and the seed.
    pub curve: String,
    /// The same, each (key, value).
    #[serde(default)]
    pub params: Vec<(String, String)>,
    pub rate: f64,
    pub observable: String,
    pub point: WidomPoint,
    /// The fewest finished samples at any point of the curve (None in a file written before
    /// it was recorded). With one, the bootstrap over samples has nothing to resample and the
    /// union interval is the estimators' spread alone.
    #[serde(default)]
    pub samples: Option<usize>,
}

impl std::fmt::Display for WidomRow {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        let p = &self.point;
        write!(
            f,
            "rate {:e} {}: peak at phi = {:.4} [90 % bootstrap {:.4}, {:.4}; over the \
             estimators {:.4}, {:.4}], chi = {:.3}, 90 % range {:.4}..{:.4}, P(interior) = {:.2}{}",
            self.rate,
            self.observable,
            p.phi_peak,
            p.phi_peak_ci[0],
            p.phi_peak_ci[1],
            p.phi_union[0],
            p.phi_union[1],
            p.chi_peak,
            p.phi_lo,
            p.phi_hi,
            p.p_interior,
            if p.at_edge { " [grid maximum on the edge: no interior peak]" } else { "" }
        )
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Collected {
    pub tasks_done: usize,
    pub tasks_total: usize,
    pub ensemble: Vec<EnsembleRow>,
    pub widom: Vec<WidomRow>,
    /// Finished tasks left out, with the reason (an unreadable summary, or a window without
    /// finite statistics): reported, never fatal to the rest.
    #[serde(default)]
    pub skipped: Vec<(String, String)>,
    /// Finished tasks kept without their time series (a campaign commits only the summaries of
    /// a series no figure draws, results/README.md): in the ensemble and the Widom points, left
    /// out of P(sigma).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub without_series: Vec<String>,
}

/// Whether a finished task has the statistics an ensemble needs.
fn usable(s: &Summary) -> bool {
    let ss = &s.steady_state;
    ss.samples > 0
        && [ss.sigma_el.mean, ss.z.mean, ss.chi_sigma.mean, ss.chi_z.mean]
            .iter()
            .all(|v| v.is_finite())
}

fn point_key(t: &Task, skip: &[&str]) -> String {
    point_params(t, skip).iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(" ")
}

/// The swept parameters of task `t` but those in `skip`.
fn point_params(t: &Task, skip: &[&str]) -> Vec<(String, String)> {
    t.params.iter().filter(|(k, _)| !skip.contains(&k.as_str())).cloned().collect()
}

/// Every swept key of the sweep but the seed, in the order the tasks name them: one column
/// each in the tables.
fn swept_keys(tasks: &[Task]) -> Vec<String> {
    let mut keys: Vec<String> = Vec::new();
    for (k, _) in tasks.iter().flat_map(|t| &t.params) {
        if k != "system.seed" && !keys.contains(k) {
            keys.push(k.clone());
        }
    }
    keys
}

/// The value of each of `keys` in `params` (empty where a task does not sweep it).
fn values_of(keys: &[String], params: &[(String, String)]) -> Vec<String> {
    keys.iter()
        .map(|k| params.iter().find(|(pk, _)| pk == k).map(|p| p.1.clone()).unwrap_or_default())
        .collect()
}

/// The ensemble row of one point from its finished samples: bootstrap statistics over the
/// samples (drawn in a fixed order from the point's own stream) and chi of the pooled windows.
fn ensemble_row(point: &str, members: &[(&Task, Summary)]) -> EnsembleRow {
    let rng = &mut Stream::named(BOOTSTRAP_SEED, point);
    let cfg = &members[0].1.config;
    let n = members[0].1.preparation.n;
    let col = |f: fn(&Summary) -> f64| members.iter().map(|(_, s)| f(s)).collect::<Vec<f64>>();
    let mut pooled = Block::default();
    for (_, s) in members {
        pooled.absorb(&s.window_totals);
    }
    let (cs, cz) = pooled.chis(n);
    EnsembleRow {
        point: point.to_string(),
        n,
        phi: cfg.system.phi,
        rate: cfg.shear.rate,
        samples: members.len(),
        sigma_el: stat(&col(|s| s.steady_state.sigma_el.mean), rng),
        z: stat(&col(|s| s.steady_state.z.mean), rng),
        chi_sigma: stat(&col(|s| s.steady_state.chi_sigma.mean), rng),
        chi_z: stat(&col(|s| s.steady_state.chi_z.mean), rng),
        chi_sigma_pooled: cs,
        chi_z_pooled: cz,
        chi_sigma_samples: col(|s| s.steady_state.chi_sigma.mean),
        chi_z_samples: col(|s| s.steady_state.chi_z.mean),
        xi: {
            let xi: Vec<f64> = members
                .iter()
                .filter_map(|(_, s)| s.velocity_correlation.map(|c| c.xi))
                .filter(|x| x.is_finite())
                .collect();
            (!xi.is_empty()).then(|| stat(&xi, rng))
        },
        params: point_params(members[0].0, &["system.seed"]),
        phi_measured: col(|s| s.preparation.phi).iter().sum::<f64>() / members.len() as f64,
    }
}

/// The Widom points (docs/model.md §6.5): one curve per everything-but-phi, a peak per
/// susceptibility with its own bootstrap stream, named by the curve and the observable.
fn widom_rows(
    rows: &[EnsembleRow],
    groups: &BTreeMap<String, Vec<(&Task, Summary)>>,
) -> Vec<WidomRow> {
    let mut curves: BTreeMap<String, Vec<&EnsembleRow>> = BTreeMap::new();
    for (r, (_, members)) in rows.iter().zip(groups) {
        curves.entry(point_key(members[0].0, &["system.seed", "system.phi"])).or_default().push(r);
    }
    let mut widom = Vec::new();
    for (curve, pts) in &curves {
        let phi: Vec<f64> = pts.iter().map(|r| r.phi).collect();
        for (name, chi) in [
            ("chi_sigma", pts.iter().map(|r| r.chi_sigma_samples.clone()).collect::<Vec<_>>()),
            ("chi_z", pts.iter().map(|r| r.chi_z_samples.clone()).collect::<Vec<_>>()),
        ] {
            let mut rng = Stream::named(BOOTSTRAP_SEED, &format!("{curve}/{name}"));
            if let Some(point) = widom_bootstrap(&phi, &chi, &mut rng) {
                widom.push(WidomRow {
                    curve: curve.clone(),
                    params: pts[0]
                        .params
                        .iter()
                        .filter(|(k, _)| k != "system.phi")
                        .cloned()
                        .collect(),
                    rate: pts[0].rate,
                    observable: name.into(),
                    point,
                    samples: pts.iter().map(|r| r.samples).min(),
                });
            }
        }
    }
    widom
}

/// Analyse the finished tasks of the sweep in `dir` and write the tables into `dir/collect`.
pub fn collect(dir: &Path) -> Result<Collected, Error> {
    let table = load(dir)?;
    let out = dir.join(OUT);
    std::fs::create_dir_all(&out).map_err(|e| Error::io(&out, e))?;
    let mut groups: BTreeMap<String, Vec<(&Task, Summary)>> = BTreeMap::new();
    let mut done = 0;
    let mut skipped = Vec::new();
    let mut without_series = Vec::new();
    for t in &table.tasks {
        if state_of(dir, t) != TaskState::Done {
            continue;
        }
        done += 1;
        match read_json::<Summary>(&task_dir(dir, t).join(crate::run::SUMMARY)) {
            Ok(s) if usable(&s) => {
                groups.entry(point_key(t, &["system.seed"])).or_default().push((t, s));
            }
            Ok(_) => skipped.push((t.name.clone(), "no finite statistics in its window".into())),
            Err(e) => skipped.push((t.name.clone(), e.to_string())),
        }
    }
    let mut rows = Vec::new();
    let keys = swept_keys(&table.tasks);
    // pdf.csv is keyed by every swept key: keyed by (phi, rate) alone, a sweep over another
    // parameter (friction, dynamics) put the distributions of different models under one key.
    let pdf_path = out.join("pdf.csv");
    let mut pdf = csv::Writer::from_path(&pdf_path).map_err(|e| csv_err(&out, e))?;
    let pdf_header =
        ["point", "phi", "rate", "log_bins", "sigma_lo", "sigma_hi", "density", "count"];
    pdf.write_record(pdf_header.iter().map(|h| h.to_string()).chain(keys.iter().cloned()))
        .map_err(|e| csv_err(&out, e))?;
    for (point, members) in &groups {
        let cfg = &members[0].1.config;
        rows.push(ensemble_row(point, members));
        // Steady-state sigma_el series of all samples of this point.
        let mut sig = Vec::new();
        for (t, s) in members {
            let [lo, hi] = s.config.shear.window;
            if !has_series(&task_dir(dir, t)) {
                without_series.push(t.name.clone());
                continue;
            }
            let rows = read_series(&task_dir(dir, t))?;
            sig.extend(
                rows.iter()
                    .filter(|r| r.strain > lo && r.strain <= hi && r.sigma_el.is_finite())
                    .map(|r| r.sigma_el),
            );
        }
        let values = values_of(&keys, &rows.last().expect("pushed above").params);
        for (log, bins) in [(false, histogram(&sig, false)), (true, histogram(&sig, true))] {
            for (a, b, d, c) in bins {
                let nums = [cfg.system.phi, cfg.shear.rate, log as u8 as f64, a, b, d, c as f64];
                let rec = std::iter::once(point.clone())
                    .chain(nums.iter().map(|v| format!("{v:e}")))
                    .chain(values.iter().cloned());
                pdf.write_record(rec).map_err(|e| csv_err(&out, e))?;
            }
        }
    }
    pdf.flush().map_err(|e| Error::io(&pdf_path, e))?;
    let widom = widom_rows(&rows, &groups);
    write_tables(&out, &keys, &rows, &widom)?;
    let c = Collected {
        tasks_done: done,
        tasks_total: table.tasks.len(),
        ensemble: rows,
        widom,
        skipped,
        without_series,
    };
    io::write_json(&out.join("ensemble.json"), &c)?;
    Ok(c)
}

/// `ensemble.csv` and `widom.csv`: after the fixed columns, `phi_measured` (ensemble) and
/// one column per swept key (`keys`; the widom curves' keys without phi).
fn write_tables(
    out: &Path,
    keys: &[String],
    rows: &[EnsembleRow],
    widom: &[WidomRow],
) -> Result<(), Error> {
    let mut w = csv::Writer::from_path(out.join("ensemble.csv")).map_err(|e| csv_err(out, e))?;
    let header = [
        "point",
        "n",
        "phi",
        "rate",
        "samples",
        "sigma_el",
        "sigma_el_se",
        "sigma_el_lo",
        "sigma_el_hi",
        "z",
        "z_se",
        "z_lo",
        "z_hi",
        "chi_sigma",
        "chi_sigma_se",
        "chi_sigma_lo",
        "chi_sigma_hi",
        "chi_z",
        "chi_z_se",
        "chi_z_lo",
        "chi_z_hi",
        "chi_sigma_pooled",
        "chi_z_pooled",
    ];
    // The correlation length's columns only where some task sampled it.
    let with_xi = rows.iter().any(|r| r.xi.is_some());
    let xi_header = ["xi", "xi_se", "xi_lo", "xi_hi"];
    let header = header.iter().chain(xi_header.iter().filter(|_| with_xi)).map(|h| h.to_string());
    let header = header.chain(["phi_measured".to_string()]).chain(keys.iter().cloned());
    w.write_record(header).map_err(|e| csv_err(out, e))?;
    for r in rows {
        let mut rec = vec![
            r.point.clone(),
            r.n.to_string(),
            format!("{:e}", r.phi),
            format!("{:e}", r.rate),
            r.samples.to_string(),
        ];
        for s in [r.sigma_el, r.z, r.chi_sigma, r.chi_z] {
            rec.extend([s.mean, s.se, s.ci_lo, s.ci_hi].iter().map(|v| format!("{v:e}")));
        }
        rec.push(format!("{:e}", r.chi_sigma_pooled));
        rec.push(format!("{:e}", r.chi_z_pooled));
        if with_xi {
            let x = r.xi.unwrap_or(Stat {
                mean: f64::NAN,
                se: f64::NAN,
                ci_lo: f64::NAN,
                ci_hi: f64::NAN,
            });
            rec.extend([x.mean, x.se, x.ci_lo, x.ci_hi].iter().map(|v| format!("{v:e}")));
        }
        rec.push(format!("{:e}", r.phi_measured));
        rec.extend(values_of(keys, &r.params));
        w.write_record(&rec).map_err(|e| csv_err(out, e))?;
    }
    w.flush().map_err(|e| Error::io(out, e))?;
    write_widom(out, keys, widom)
}

/// `widom.csv`: the peaks and their estimators, then the curve's swept keys (without phi).
fn write_widom(out: &Path, keys: &[String], widom: &[WidomRow]) -> Result<(), Error> {
    let mut w = csv::Writer::from_path(out.join("widom.csv")).map_err(|e| csv_err(out, e))?;
    let curve_keys: Vec<String> = keys.iter().filter(|k| *k != "system.phi").cloned().collect();
    let fixed = [
        "curve",
        "rate",
        "observable",
        "phi_max",
        "chi_max",
        "phi_peak",
        "chi_peak",
        "phi_lo90",
        "phi_hi90",
        "phi_peak_lo",
        "phi_peak_hi",
        "chi_peak_lo",
        "chi_peak_hi",
        "p_interior",
        "at_edge",
        "flat",
        "phi_peak_parabola5",
        "phi_peak_spline",
        "phi_union_lo",
        "phi_union_hi",
        "chi_union_lo",
        "chi_union_hi",
    ];
    let header = fixed.iter().map(|h| h.to_string()).chain(curve_keys.iter().cloned());
    w.write_record(header).map_err(|e| csv_err(out, e))?;
    for r in widom {
        let p = r.point;
        let fixed = [
            r.curve.clone(),
            format!("{:e}", r.rate),
            r.observable.clone(),
            format!("{:e}", p.phi_max),
            format!("{:e}", p.chi_max),
            format!("{:e}", p.phi_peak),
            format!("{:e}", p.chi_peak),
            format!("{:e}", p.phi_lo),
            format!("{:e}", p.phi_hi),
            format!("{:e}", p.phi_peak_ci[0]),
            format!("{:e}", p.phi_peak_ci[1]),
            format!("{:e}", p.chi_peak_ci[0]),
            format!("{:e}", p.chi_peak_ci[1]),
            format!("{:e}", p.p_interior),
            p.at_edge.to_string(),
            p.flat.to_string(),
            format!("{:e}", p.phi_estimates[1]),
            format!("{:e}", p.phi_estimates[2]),
            format!("{:e}", p.phi_union[0]),
            format!("{:e}", p.phi_union[1]),
            format!("{:e}", p.chi_union[0]),
            format!("{:e}", p.chi_union[1]),
        ];
        let values = values_of(&curve_keys, &r.params);
        w.write_record(fixed.into_iter().chain(values)).map_err(|e| csv_err(out, e))?;
    }
    w.flush().map_err(|e| Error::io(out, e))
}

/// (lo, hi, density, count) over PDF_BINS bins spanning the data; log bins use the positive
/// values only. Density is count / (total * width), so it integrates to the fraction covered.
pub fn histogram(v: &[f64], log: bool) -> Vec<(f64, f64, f64, usize)> {
    let data: Vec<f64> =
        if log { v.iter().cloned().filter(|x| *x > 0.0).collect() } else { v.to_vec() };
    if data.is_empty() {
        return Vec::new();
    }
    let (mut lo, mut hi) =
        data.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
    if hi <= lo {
        hi = lo + lo.abs().max(1e-300);
    }
    let map = |x: f64| if log { x.ln() } else { x };
    let (a, b) = (map(lo), map(hi));
    let width = (b - a) / PDF_BINS as f64;
    let mut counts = vec![0usize; PDF_BINS];
    for &x in &data {
        let k = (((map(x) - a) / width) as usize).min(PDF_BINS - 1);
        counts[k] += 1;
    }
    let total = v.len() as f64;
    lo = a;
    (0..PDF_BINS)
        .map(|k| {
            let (e0, e1) = (lo + k as f64 * width, lo + (k + 1) as f64 * width);
            let (x0, x1) = if log { (e0.exp(), e1.exp()) } else { (e0, e1) };
            (x0, x1, counts[k] as f64 / (total * (x1 - x0)), counts[k])
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_bins_count_what_falls_in_them() {
        // 1000 evenly spaced values fill 40 equal linear bins with 25 each, and 1000 values
        // evenly spaced in log fill 40 equal log bins with 25 each; the density is
        // count / (total * width) in each bin (an independent count, not the area).
        let lin: Vec<f64> = (0..1000).map(|k| (k as f64 + 0.5) * 1e-3).collect();
        let logs: Vec<f64> =
            (0..1000).map(|k| 10f64.powf(-6.0 + 4.0 * (k as f64 + 0.5) / 1000.0)).collect();
        for (v, log) in [(&lin, false), (&logs, true)] {
            let h = histogram(v, log);
            assert_eq!(h.len(), PDF_BINS);
            for (a, b, d, c) in &h {
                assert_eq!(*c, 25, "log = {log}: bin [{a}, {b}]");
                let inside = v
                    .iter()
                    .filter(|x| **x >= *a * (1.0 - 1e-12) && **x < *b * (1.0 + 1e-12))
                    .count();
                assert_eq!(inside, 25, "log = {log}: bin [{a}, {b}] holds {inside}");
                assert!((d - 25.0 / (1000.0 * (b - a))).abs() < 1e-9 * d);
            }
            if log {
                let ratio = h[0].1 / h[0].0;
                assert!(h.iter().all(|(a, b, _, _)| ((b / a) / ratio - 1.0).abs() < 1e-9));
            }
        }
        // Log bins leave out the non-positive values, and the density still divides by all.
        let mixed = [-1.0, 0.0, 1.0, 10.0];
        let h = histogram(&mixed, true);
        assert_eq!(h.iter().map(|x| x.3).sum::<usize>(), 2);
    }

    #[test]
    fn bootstrap_interval_brackets_the_mean() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let s = stat(&v, &mut Stream::new(1));
        assert_eq!(s.mean, 3.5);
        assert!(s.ci_lo < 3.5 && s.ci_hi > 3.5 && s.ci_lo >= 1.0 && s.ci_hi <= 6.0);
        assert!((s.se - (17.5f64 / 5.0 / 6.0).sqrt()).abs() < 1e-12);
    }
}
