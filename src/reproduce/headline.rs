//! The headline of a reproduction: its numbers next to the paper's, the scorecard's verdicts
//! and the grid refinements the peaks ask for (`headline.json`).

use super::plan::{Reference, PAPER_HB_N};
use super::{refine, scorecard};
use crate::fit::HerschelBulkley;
use crate::stats::Estimate;
use crate::sweep::collect;
use crate::sweep::finite_size::SizeRow;
use serde::{Deserialize, Serialize};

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
    /// One verdict per claim of the paper.
    pub scorecard: Vec<scorecard::Claim>,
    /// Whether the phi grid resolves each slow-rate peak, and the points that would.
    #[serde(default)]
    pub refinements: Vec<refine::Refinement>,
    /// What the claims were judged against (the paper's in a headline written before 2D).
    #[serde(default = "Reference::paper")]
    pub reference: Reference,
    /// The peaks against N of the finite-size stage (ours; empty, and not written, without one).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub finite_size: Vec<SizeRow>,
}

impl Headline {
    /// The headline as lines for a terminal.
    pub fn lines(&self) -> Vec<String> {
        let e = |x: &Option<Estimate>| x.map_or("n/a".into(), |e| e.show(4));
        let mut v = vec![format!(
            "phi_J = {} ({} {}; isotropic {})",
            e(&self.phi_j),
            self.reference.phi_j_source,
            self.reference.phi_j,
            e(&self.phi_j_isotropic)
        )];
        if let Some(f) = &self.hb_fixed {
            v.push(format!(
                "Herschel-Bulkley n = {:.3} ± {:.3} with sigma_Y = {:.3e} from AQS (paper {PAPER_HB_N})",
                f.n, f.n_err, f.sigma_y
            ));
        }
        v.extend(self.peaks.iter().map(|w| w.to_string()));
        v.extend(
            self.scorecard.iter().map(|c| format!("claim: {}: {}", c.claim, c.verdict.text())),
        );
        v.extend(self.finite_size.iter().map(|r| {
            format!(
                "finite size (ours): {} at {}: height {} (exponent {}) over N = {}",
                r.observable,
                r.curve,
                r.height.text(),
                r.exponent_text(),
                r.peaks.iter().map(|p| p.n.to_string()).collect::<Vec<_>>().join(", ")
            )
        }));
        v
    }
}
