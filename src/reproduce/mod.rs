//! `softshear reproduce`: the paper's study end to end: the phi x rate x seed sweep, the AQS
//! yield stress, the jamming point, the mean-field Ising appendix, every figure (PNG and SVG)
//! and a report (`report.md`, self-contained `report.html`). Every stage is a resumable run
//! directory, so a rerun reuses finished work and a kill loses at most the work since the last
//! checkpoint.

mod data;
mod figures;
mod headline;
mod plan;
pub mod refine;
mod report;
pub mod scorecard;
mod stage;

pub use data::SIZES;
pub use headline::Headline;
pub use plan::{
    plan, Plan, Preset, Reference, FLOW_PHI_2D, LOWRATE_PHIS, LOWRATE_PHIS_2D, PAPER_HB_N,
    PAPER_HB_N_TOL, PAPER_PHI_J, PLANAR_PHI_J, QUICK_CORRELATION_EVERY, QUICK_PHIS_2D, QUICK_SEEDS,
};
pub use plan::{write_sweep_input, REFINE, SWEEP_INPUT};
pub use report::Beside;
pub use stage::{estimate_cost, stage_slurm, CostEstimate};

use crate::error::Error;
use crate::run::{self, aqs, jamming, Control, Outcome};
use crate::sweep::{self, finite_size};
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// A reproduction's headline numbers and verdicts, in its directory.
pub const HEADLINE: &str = "headline.json";

pub struct Stages<'a> {
    pub jobs: usize,
    pub stop: &'a AtomicBool,
    pub progress: &'a (dyn Fn(&str) + Sync),
    /// Another finished reproduction whose verdicts the report sets beside this one's.
    pub beside: Option<&'a Path>,
}

pub enum Done {
    Finished(Box<Headline>),
    Interrupted,
}

/// Run every stage of `plan` in `out` (reusing finished work), then draw and report.
pub fn reproduce(p: &Plan, out: &Path, st: &Stages) -> Result<Done, Error> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    crate::io::write_json(&out.join("plan.json"), p)?;
    let sweep_file = write_sweep_input(p, out)?;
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
        return Err(Error::TasksFailed { failed: r.failed, dir: sdir.display().to_string() });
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
    Ok(Done::Finished(Box::new(figures_and_report(out, st.beside)?)))
}

/// The committed campaign's headline, built into the binary: the combined report of the
/// low-rate reproduction and the resolution campaign (`softshear plot results/resolution/report`;
/// docs/model.md §10), the project's final verdict on each claim. The quick presets' reports
/// set its verdicts beside their own, so that a newcomer's first report says what the project
/// has found, not only what 15 minutes can show.
const COMMITTED_CAMPAIGN: &str = include_str!("../../results/resolution/report/headline.json");
pub const COMMITTED_CAMPAIGN_LABEL: &str = "the committed campaign (results/resolution/report)";

/// What a preset's report sets beside its verdicts when no `--beside` is given: the committed
/// campaign for the quick presets (in 2D, the 3D campaign), nothing for the others.
pub fn default_beside(preset: Preset) -> Option<report::Beside> {
    if !matches!(preset, Preset::Quick | Preset::Quick2d) {
        return None;
    }
    let headline: Headline = serde_json::from_str(COMMITTED_CAMPAIGN).ok()?;
    Some(report::Beside::new(COMMITTED_CAMPAIGN_LABEL, headline))
}

/// Build every figure and the report from the finished stages in `out` (no simulation); with
/// `beside`, the report's scorecard also shows the verdicts of the reproduction there (its
/// `headline.json`), else those of [`default_beside`].
pub fn figures_and_report(out: &Path, beside: Option<&Path>) -> Result<Headline, Error> {
    let d = data::load(out)?;
    let beside = match beside {
        Some(dir) => Some(report::Beside::new(
            dir.display().to_string(),
            crate::io::read_json(&dir.join(HEADLINE))?,
        )),
        None => default_beside(d.plan.preset),
    };
    let mut figs = figures::ensemble_figures(&d);
    figs.extend(figures::peak_figures(&d));
    figs.push(figures::widom_figure(&d));
    figs.extend(figures::per_rate_figures(&d));
    figs.push(figures::flow_curve_figure(&d));
    figs.extend(figures::jamming_figure(&d, out)?);
    figs.extend(figures::ising_figures());
    figs.extend(figures::xi_figure(&d));
    figs.extend(figures::size_figures(&d));
    let dir = out.join("figures");
    std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
    for f in &figs {
        crate::plot::render(&f.chart, &dir.join(&f.name))?;
    }
    let low = d.phis[0];
    let low_phi_scaling: Vec<(f64, f64, f64)> = d
        .col
        .ensemble
        .iter()
        .filter(|r| r.phi == low)
        .map(|r| (r.rate, r.sigma_el.mean / r.rate, r.sigma_el.mean / (r.rate * r.rate)))
        .collect();
    let h = Headline {
        phi_j: d.jam.as_ref().map(|j| j.phi_j),
        phi_j_isotropic: d.jam.as_ref().map(|j| j.phi_isotropic),
        sigma_y: d.aqs.as_ref().map(|a| a.sigma_y),
        hb_fixed: d.hb_fixed.clone(),
        hb_free: d.hb_free.clone(),
        peaks: d.col.widom.clone(),
        low_phi_scaling,
        scorecard: scorecard::score(&d),
        refinements: refine::suggest(&d),
        reference: d.reference.clone(),
        finite_size: d.sizes.as_ref().map_or_else(Vec::new, |c| finite_size::rows(&c.widom)),
    };
    crate::io::write_json(&out.join(HEADLINE), &h)?;
    report::write(out, &d, &h, beside.as_ref(), &figs)?;
    Ok(h)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The built-in campaign headline parses, has every claim keyed, and is the one committed
    /// (its phi_J is results/jamming_n1000's, the campaigns' jamming stage, and its sigma_Y the
    /// mean of the resolution campaign's four AQS samples, not results/lowrate's one).
    #[test]
    fn the_quick_presets_set_the_committed_campaign_beside_and_the_others_nothing() {
        for p in [Preset::Quick, Preset::Quick2d] {
            let b = default_beside(p).unwrap();
            assert_eq!(b.headline.reference.dimension, 3);
            let keys: Vec<&str> = b.headline.scorecard.iter().map(|c| c.key.as_str()).collect();
            assert_eq!(keys, scorecard::KEYS.to_vec());
            assert!((b.headline.phi_j.unwrap().mean - 0.64608).abs() < 1e-5);
            assert!((b.headline.sigma_y.unwrap().mean - 8.961e-5).abs() < 1e-8);
        }
        for p in [Preset::Tiny, Preset::Tiny2d, Preset::Lowrate, Preset::Lowrate2d, Preset::Paper] {
            assert!(default_beside(p).is_none(), "{p:?}");
        }
    }
}
