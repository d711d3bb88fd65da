//! The flow curve at one volume fraction (`softshear flow-curve`; docs/model.md §6.5, §9): one shear run
//! per rate in `flow_curve.rates` (each a resumable run directory `rate_<r>/`), an AQS run in
//! `aqs/` for sigma_Y, then `flow_curve.csv` and `summary.json` with the Herschel-Bulkley fits,
//! sigma_Y fixed to AQS and all three free. sigma/gammadot and sigma/gammadot^2 are listed per
//! rate so the Newtonian and Bagnold regimes can be told apart.
//!
//! With `shear.pressure` set, every rate runs at constant pressure (docs/model.md §4.4) and
//! the curve is also written as the granular rheology `mu_of_i.csv` (I, mu, phi per rate) with
//! the fits mu = mu_0 + a I^alpha and phi = phi_c - b I^beta (docs/model.md §6.5).

use super::{aqs, read_json, run_shear, Control, Outcome, Summary, SUMMARY};
use crate::config::Config;
use crate::error::Error;
use crate::fit::{herschel_bulkley_fixed, herschel_bulkley_free, HerschelBulkley};
use crate::io;
use crate::io::Table;
use crate::stats::Estimate;
use serde::{Deserialize, Serialize};
use std::path::Path;

pub const TABLE: &str = "flow_curve.csv";
/// The constant-pressure table: one row per rate.
pub const MU_OF_I: &str = "mu_of_i.csv";

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FlowPoint {
    pub rate: f64,
    pub sigma_el: Estimate,
    pub z: Estimate,
    pub pressure_el: Estimate,
    pub sigma_over_rate: f64,
    pub sigma_over_rate2: f64,
    /// phi, mu and I of the rate's run at constant pressure.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub constant_pressure: Option<crate::stats::PistonSummary>,
}

/// The granular rheology of a constant-pressure flow curve (docs/model.md §6.5): the fits
/// mu = mu_0 + a I^alpha and 1 - phi = (1 - phi_c) + b I^beta, each the Herschel-Bulkley form
/// in I, and the quasistatic friction of the AQS run beside them.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Rheology {
    pub pressure: f64,
    /// mu_0 = `sigma_y`, a, alpha = `n` of mu(I).
    pub mu_fit: Option<HerschelBulkley>,
    /// 1 - phi_c = `sigma_y`, b, beta = `n` of 1 - phi(I).
    pub phi_fit: Option<HerschelBulkley>,
    pub mu_0: Option<f64>,
    pub phi_c: Option<f64>,
    /// sigma_el / P_el of the AQS run at `system.phi`, when it ran.
    pub mu_aqs: Option<f64>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FlowCurveSummary {
    pub softshear_version: String,
    pub protocol: String,
    pub config: Config,
    pub phi: f64,
    pub points: Vec<FlowPoint>,
    pub sigma_y_aqs: Option<Estimate>,
    pub hb_fixed: Option<HerschelBulkley>,
    pub hb_free: Option<HerschelBulkley>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rheology: Option<Rheology>,
}

impl super::OneLine for FlowCurveSummary {
    fn headline(&self) -> String {
        let fit = |h: &Option<HerschelBulkley>| {
            h.as_ref().map_or("n/a".to_string(), |h| {
                format!("sigma_Y = {:.3e}, n = {:.3} ± {:.3}", h.sigma_y, h.n, h.n_err)
            })
        };
        if let Some(r) = &self.rheology {
            let show = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{v:.4}"));
            return format!(
                "done: flow curve at P = {:e}: {} rates; mu_0 = {}, phi_c = {}, mu_AQS = {}",
                r.pressure,
                self.points.len(),
                show(r.mu_0),
                show(r.phi_c),
                show(r.mu_aqs)
            );
        }
        format!(
            "done: flow curve at phi = {}: {} rates; HB (sigma_Y from AQS): {}; HB (free): {}",
            self.phi,
            self.points.len(),
            fit(&self.hb_fixed),
            fit(&self.hb_free)
        )
    }
}

pub fn rate_dir(rate: f64) -> String {
    format!("rate_{rate:e}")
}

pub fn run_flow_curve(
    cfg: &Config,
    dir: &Path,
    ctl: &mut Control,
) -> Result<Outcome<FlowCurveSummary>, Error> {
    if dir.join(SUMMARY).exists() {
        let s: FlowCurveSummary = read_json(&dir.join(SUMMARY))?;
        if s.config == *cfg {
            return Ok(Outcome::AlreadyDone);
        }
        return Err(Error::Mismatch(format!(
            "{} holds a finished flow curve with a different config",
            dir.display()
        )));
    }
    // Each rate's run is validated before anything is written: the piston's window of
    // docs/model.md Eq. 4.4d depends on the rate.
    let at_rate = |rate: f64| {
        let mut c = cfg.clone();
        c.shear.rate = rate;
        c
    };
    for &rate in &cfg.flow_curve.rates {
        at_rate(rate).validate()?;
    }
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut points = Vec::new();
    for &rate in &cfg.flow_curve.rates {
        let c = at_rate(rate);
        let sub = dir.join(rate_dir(rate));
        if let Outcome::Interrupted { step } = run_shear(&c, &sub, ctl)? {
            return Ok(Outcome::Interrupted { step });
        }
        let s: Summary = read_json(&sub.join(SUMMARY))?;
        let ss = s.steady_state;
        points.push(FlowPoint {
            rate,
            sigma_over_rate: ss.sigma_el.mean / rate,
            sigma_over_rate2: ss.sigma_el.mean / (rate * rate),
            sigma_el: ss.sigma_el,
            z: ss.z,
            pressure_el: ss.pressure_el,
            constant_pressure: s.constant_pressure,
        });
    }
    let aqs_run = if cfg.flow_curve.aqs {
        let sub = dir.join("aqs");
        if let Outcome::Interrupted { step } = aqs::run_aqs(cfg, &sub, ctl)? {
            return Ok(Outcome::Interrupted { step });
        }
        let s: aqs::AqsSummary = read_json(&sub.join(SUMMARY))?;
        Some(s)
    } else {
        None
    };
    let sigma_y_aqs = aqs_run.as_ref().map(|s| s.sigma_y);
    points.sort_by(|a, b| a.rate.total_cmp(&b.rate));
    let rates: Vec<f64> = points.iter().map(|p| p.rate).collect();
    let sigma: Vec<f64> = points.iter().map(|p| p.sigma_el.mean).collect();
    let se: Vec<f64> = points.iter().map(|p| p.sigma_el.se).collect();
    let hb_fixed =
        sigma_y_aqs.and_then(|y| herschel_bulkley_fixed(&rates, &sigma, &se, y.mean, y.se));
    let guess = sigma_y_aqs.map_or(0.5 * sigma[0], |y| y.mean);
    let hb_free = herschel_bulkley_free(&rates, &sigma, &se, guess);
    let mut table = Table::open(
        dir.join(TABLE),
        &[
            "rate",
            "sigma_el",
            "sigma_el_se",
            "z",
            "pressure_el",
            "sigma_over_rate",
            "sigma_over_rate2",
        ],
        true,
        0,
    )?;
    for p in &points {
        table.row(&[
            p.rate,
            p.sigma_el.mean,
            p.sigma_el.se,
            p.z.mean,
            p.pressure_el.mean,
            p.sigma_over_rate,
            p.sigma_over_rate2,
        ])?;
    }
    table.flush()?;
    let rheology = match cfg.shear.pressure {
        Some(pressure) => {
            write_mu_of_i(dir, &points)?;
            Some(rheology(pressure, &points, aqs_run.map(|s| s.friction)))
        }
        None => None,
    };
    let summary = FlowCurveSummary {
        softshear_version: env!("CARGO_PKG_VERSION").into(),
        protocol: "flow-curve".into(),
        config: cfg.clone(),
        phi: cfg.system.phi,
        points,
        sigma_y_aqs,
        hb_fixed,
        hb_free,
        rheology,
    };
    io::write_json(&dir.join(SUMMARY), &summary)?;
    Ok(Outcome::Completed(Box::new(summary)))
}

/// `mu_of_i.csv`: I, mu and phi with their errors, per rate.
fn write_mu_of_i(dir: &Path, points: &[FlowPoint]) -> Result<(), Error> {
    let columns =
        ["rate", "inertial_number", "mu", "mu_se", "phi", "phi_se", "pressure", "pressure_se"];
    let mut table = Table::open(dir.join(MU_OF_I), &columns, true, 0)?;
    for (p, c) in points.iter().filter_map(|p| p.constant_pressure.as_ref().map(|c| (p, c))) {
        table.row(&[
            p.rate,
            c.inertial_number.mean,
            c.mu.mean,
            c.mu.se,
            c.phi.mean,
            c.phi.se,
            c.pressure.mean,
            c.pressure.se,
        ])?;
    }
    table.flush().map(|_| ())
}

/// The fits of mu(I) and phi(I) (docs/model.md §6.5), each the free Herschel-Bulkley form in I.
pub fn rheology(pressure: f64, points: &[FlowPoint], mu_aqs: Option<f64>) -> Rheology {
    let cp: Vec<&crate::stats::PistonSummary> =
        points.iter().filter_map(|p| p.constant_pressure.as_ref()).collect();
    let i: Vec<f64> = cp.iter().map(|c| c.inertial_number.mean).collect();
    // A block error of zero (one filled block) would give the point infinite weight.
    let floor = |se: f64, v: f64| se.max(1e-9 * v.abs()).max(f64::MIN_POSITIVE);
    let mu: Vec<f64> = cp.iter().map(|c| c.mu.mean).collect();
    let mu_se: Vec<f64> = cp.iter().map(|c| floor(c.mu.se, c.mu.mean)).collect();
    let free: Vec<f64> = cp.iter().map(|c| 1.0 - c.phi.mean).collect();
    let free_se: Vec<f64> = cp.iter().map(|c| floor(c.phi.se, c.phi.mean)).collect();
    // Start each fit below its slowest point.
    let slowest = |v: &[f64]| v.iter().cloned().fold(f64::INFINITY, f64::min);
    let mu_fit = herschel_bulkley_free(&i, &mu, &mu_se, mu_aqs.unwrap_or(0.9 * slowest(&mu)));
    let phi_fit = herschel_bulkley_free(&i, &free, &free_se, 0.99 * slowest(&free));
    Rheology {
        pressure,
        mu_0: mu_fit.as_ref().map(|f| f.sigma_y),
        phi_c: phi_fit.as_ref().map(|f| 1.0 - f.sigma_y),
        mu_fit,
        phi_fit,
        mu_aqs,
    }
}
