//! The flow curve at one volume fraction (`softshear flow-curve`; docs/model.md §6.5, §9): one shear run
//! per rate in `flow_curve.rates` (each a resumable run directory `rate_<r>/`), an AQS run in
//! `aqs/` for sigma_Y, then `flow_curve.csv` and `summary.json` with the Herschel-Bulkley fits,
//! sigma_Y fixed to AQS and all three free. sigma/gammadot and sigma/gammadot^2 are listed per
//! rate so the Newtonian and Bagnold regimes can be told apart.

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

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FlowPoint {
    pub rate: f64,
    pub sigma_el: Estimate,
    pub z: Estimate,
    pub pressure_el: Estimate,
    pub sigma_over_rate: f64,
    pub sigma_over_rate2: f64,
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
}

impl super::OneLine for FlowCurveSummary {
    fn headline(&self) -> String {
        let fit = |h: &Option<HerschelBulkley>| {
            h.as_ref().map_or("n/a".to_string(), |h| {
                format!("sigma_Y = {:.3e}, n = {:.3} ± {:.3}", h.sigma_y, h.n, h.n_err)
            })
        };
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
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut points = Vec::new();
    for &rate in &cfg.flow_curve.rates {
        let mut c = cfg.clone();
        c.shear.rate = rate;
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
        });
    }
    let sigma_y_aqs = if cfg.flow_curve.aqs {
        let sub = dir.join("aqs");
        if let Outcome::Interrupted { step } = aqs::run_aqs(cfg, &sub, ctl)? {
            return Ok(Outcome::Interrupted { step });
        }
        let s: aqs::AqsSummary = read_json(&sub.join(SUMMARY))?;
        Some(s.sigma_y)
    } else {
        None
    };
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
    let summary = FlowCurveSummary {
        softshear_version: env!("CARGO_PKG_VERSION").into(),
        protocol: "flow-curve".into(),
        config: cfg.clone(),
        phi: cfg.system.phi,
        points,
        sigma_y_aqs,
        hb_fixed,
        hb_free,
    };
    io::write_json(&dir.join(SUMMARY), &summary)?;
    Ok(Outcome::Completed(Box::new(summary)))
}
