//! The claims scorecard: one row per qualitative claim of the paper (docs/model.md §9 and the
//! physics rows of §10), each with the numbers it rests on, the criterion, and a verdict
//! computed from the data. Peak claims use the fitted peaks and their bootstrap intervals
//! ([`crate::widom`]): a difference counts only when the 90 % intervals are disjoint.

use super::data::Data;
use super::plan::{FiniteSize, Reference, PAPER_HB_N, PAPER_HB_N_TOL};
use crate::fit::log_slope;
use crate::stats::Estimate;
use crate::widom::{interval_order as order, WidomPoint};
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    Reproduced,
    NotReproduced,
    Inconclusive,
    /// The preset does not run what the claim needs.
    NotRun,
}

impl Verdict {
    pub fn text(self) -> &'static str {
        match self {
            Verdict::Reproduced => "reproduced",
            Verdict::NotReproduced => "not reproduced",
            Verdict::Inconclusive => "inconclusive",
            Verdict::NotRun => "not run at this preset",
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Claim {
    /// Which claim (the same in 2D and 3D, whose texts differ in their phi values), to set the
    /// verdicts of two reproductions side by side; empty in a headline written before keys.
    #[serde(default)]
    pub key: String,
    pub claim: String,
    pub measured: String,
    pub criterion: String,
    pub verdict: Verdict,
    pub reason: String,
}

fn claim(claim: &str, criterion: &str, measured: String, verdict: Verdict, reason: &str) -> Claim {
    Claim {
        key: String::new(),
        claim: claim.into(),
        measured,
        criterion: criterion.into(),
        verdict,
        reason: reason.into(),
    }
}

/// Points a curve needs before its maximum says anything about a peak.
const MIN_GRID: usize = 3;

/// The rates whose phi grid has at least [`MIN_GRID`] finished points.
fn gridded(d: &Data) -> Vec<f64> {
    d.rates.iter().copied().filter(|&g| d.by_rate(g).len() >= MIN_GRID).collect()
}

/// The rate closest to `target` among those run, if within a factor 2.
fn rate_near(d: &Data, target: f64) -> Option<f64> {
    d.rates.iter().copied().find(|&g| (g / target).log10().abs() < 0.3)
}

/// A peak's position with its bootstrap interval and the union over the estimators (what the
/// verdicts compare).
fn show_peak(g: f64, p: &WidomPoint) -> String {
    let (c, u) = (p.phi_peak_ci, p.phi_union);
    format!("{g:e}: {:.4} [{:.4}, {:.4}; union {:.4}, {:.4}]", p.phi_peak, c[0], c[1], u[0], u[1])
}

fn show_height(g: f64, p: &WidomPoint) -> String {
    let (c, u) = (p.chi_peak_ci, p.chi_union);
    format!("{g:e}: {:.2} [{:.2}, {:.2}; union {:.2}, {:.2}]", p.chi_peak, c[0], c[1], u[0], u[1])
}

fn low_phi_rate_law(d: &Data) -> Claim {
    let c = "Low phi: Newtonian, sigma ∝ rate (the model's normal-only damping suggests Bagnold, sigma ∝ rate²)";
    let crit = "log-log slope of ⟨sigma⟩ vs rate at the lowest phi over rates <= 1e-4 (all rates if fewer than two): 1 ± 0.15 Newtonian, 2 ± 0.15 Bagnold";
    let rows = d.by_rate_phi(d.phis[0]);
    let slow: Vec<(f64, f64)> = rows.iter().filter(|r| r.0 <= 1.01e-4).copied().collect();
    let use_rows = if slow.len() >= 2 { slow } else { rows.clone() };
    let Some((b, se)) = log_slope(&use_rows) else {
        return claim(c, crit, "fewer than two rates".into(), Verdict::NotRun, "");
    };
    let ratios: Vec<String> =
        rows.iter().map(|(g, s)| format!("{g:e}: {:.2e} / {:.2e}", s / g, s / (g * g))).collect();
    let measured = format!(
        "phi = {}: slope {b:.2} ± {se:.2} over {} rates; sigma/rate / sigma/rate² = {}",
        d.phis[0],
        use_rows.len(),
        ratios.join("; ")
    );
    let (v, why) = rate_law_verdict(b);
    claim(c, crit, measured, v, why)
}

/// Slope tolerance of the low-phi rate law: 1 (Newtonian) or 2 (Bagnold) within it.
const SLOPE_TOL: f64 = 0.15;

/// The low-phi rate law from the log-log slope of sigma against the rate.
fn rate_law_verdict(slope: f64) -> (Verdict, &'static str) {
    if (slope - 1.0).abs() <= SLOPE_TOL {
        (Verdict::Reproduced, "Newtonian")
    } else if (slope - 2.0).abs() <= SLOPE_TOL {
        (Verdict::NotReproduced, "Bagnold: sigma/rate² is the constant one")
    } else {
        (Verdict::Inconclusive, "slope neither 1 nor 2 within 0.15")
    }
}

fn peaks_interior(d: &Data) -> Claim {
    let c = "chi_sigma has a peak inside the phi range for every rate <= 1e-3";
    let crit = "bootstrap probability that the maximum is interior >= 0.9 at each rate (<= 0.1: on the edge)";
    let pts: Vec<(f64, &WidomPoint)> = gridded(d)
        .iter()
        .filter(|&&g| g <= 1.01e-3)
        .filter_map(|&g| d.peak(g, "chi_sigma").map(|p| (g, p)))
        .collect();
    if pts.is_empty() {
        return claim(c, crit, "no rate <= 1e-3 with 3 finished phi".into(), Verdict::NotRun, "");
    }
    let measured = pts
        .iter()
        .map(|(g, p)| format!("{g:e}: P = {:.2}", p.p_interior))
        .collect::<Vec<_>>()
        .join("; ");
    let ps: Vec<(bool, f64)> = pts.iter().map(|(_, p)| (p.interior(), p.p_interior)).collect();
    let (v, why) = interior_verdict(&ps);
    claim(c, crit, measured, v, why)
}

/// Bootstrap probability of an interior maximum at or below which it sits on the edge.
const EDGE_PROBABILITY: f64 = 0.1;

/// Peaks at every rate from (interior, P(interior)) per rate.
fn interior_verdict(ps: &[(bool, f64)]) -> (Verdict, &'static str) {
    if ps.iter().all(|p| p.0) {
        (Verdict::Reproduced, "")
    } else if ps.iter().any(|p| p.1 <= EDGE_PROBABILITY) {
        (Verdict::NotReproduced, "a maximum sits on the grid edge")
    } else {
        (Verdict::Inconclusive, "the bootstrap puts some maxima on the edge too often")
    }
}

fn no_peak_fast(d: &Data) -> Claim {
    let [lo, hi] = d.reference.phi_range;
    let c = &format!("No chi_sigma peak in [{lo}, {hi}] at rate 1e-2");
    let crit = "bootstrap probability of an interior maximum <= 0.1 (>= 0.9: a peak)";
    let Some(g) = rate_near(d, 1e-2).filter(|g| gridded(d).contains(g)) else {
        return claim(c, crit, "rate 1e-2 not run".into(), Verdict::NotRun, "");
    };
    let Some(p) = peak_in_range(d, g, [lo, hi]) else {
        let m = format!("fewer than three grid points in [{lo}, {hi}] at rate 1e-2");
        return claim(c, crit, m, Verdict::NotRun, "");
    };
    let measured = format!(
        "P(interior) = {:.2} over the grid in [{lo}, {hi}], its maximum at phi = {}",
        p.p_interior, p.phi_max
    );
    let v = no_peak_verdict(p.p_interior);
    claim(
        c,
        crit,
        measured,
        v,
        if v == Verdict::Inconclusive { "decided by noise at these samples" } else { "" },
    )
}

/// The bootstrap stream of [`peak_in_range`].
const RANGE_BOOTSTRAP_SEED: u64 = 0x5eed_0002;

/// The chi_sigma peak at rate `g` over the grid points in `[lo, hi]` only: a claim about that
/// range is not decided by points outside it (#33 item 5 added phi = 0.60-0.615 below the
/// paper's range, where the fast-rate maxima are). Where the grid lies inside the range it is
/// the collected peak itself; None with fewer than three points inside (docs/model.md §9).
fn peak_in_range(d: &Data, g: f64, [lo, hi]: [f64; 2]) -> Option<WidomPoint> {
    let rows = d.by_rate(g);
    let inside = |phi: f64| phi >= lo - 1e-9 && phi <= hi + 1e-9;
    if rows.iter().all(|r| inside(r.phi)) {
        return d.peak(g, "chi_sigma").copied();
    }
    let rows: Vec<_> = rows.into_iter().filter(|r| inside(r.phi)).collect();
    if rows.len() < 3 {
        return None; // an interior maximum needs three points
    }
    let phi: Vec<f64> = rows.iter().map(|r| r.phi).collect();
    let chi: Vec<Vec<f64>> = rows.iter().map(|r| r.chi_sigma_samples.clone()).collect();
    crate::widom::widom_bootstrap(&phi, &chi, &mut crate::rng::Stream::new(RANGE_BOOTSTRAP_SEED))
}

/// No peak at the fastest rate, from the bootstrap probability of an interior maximum.
fn no_peak_verdict(p_interior: f64) -> Verdict {
    if p_interior <= EDGE_PROBABILITY {
        Verdict::Reproduced
    } else if p_interior >= crate::widom::INTERIOR_PROBABILITY {
        Verdict::NotReproduced
    } else {
        Verdict::Inconclusive
    }
}

/// The interior peaks of `obs`, slowest rate first.
fn interior_peaks<'a>(d: &'a Data, obs: &str) -> Vec<(f64, &'a WidomPoint)> {
    d.rates
        .iter()
        .filter_map(|&g| d.peak(g, obs).filter(|p| p.interior()).map(|p| (g, p)))
        .collect()
}

fn peak_moves(d: &Data, obs: &str, name: &str) -> Claim {
    let c = format!("{name} peak moves to higher phi as the rate falls, staying below phi_J");
    let crit = "consecutive rates: no reversal with disjoint 90 % intervals, slowest and fastest interior peaks disjoint; every upper bound < phi_J";
    let pts = interior_peaks(d, obs);
    if pts.len() < 2 {
        return claim(
            &c,
            crit,
            format!("{} interior peaks", pts.len()),
            Verdict::NotRun,
            "needs two rates with interior peaks",
        );
    }
    let measured = pts.iter().map(|(g, p)| show_peak(*g, p)).collect::<Vec<_>>().join("; ");
    let unions: Vec<[f64; 2]> = pts.iter().map(|(_, p)| p.phi_union).collect();
    let (v, why) = moves_verdict(&unions, d.phi_j());
    claim(&c, crit, measured, v, why)
}

/// The peak's move with the rate from its position intervals, slowest rate first (a falling
/// rate goes from `unions[k + 1]` to `unions[k]`), all of them below `phi_j`.
/// How intervals ordered from the slowest rate to the fastest move: whether any neighbouring
/// pair is disjoint the wrong way (the slower below), and the [`order`] of the two ends
/// (1: the slowest above the fastest).
fn trend(unions: &[[f64; 2]]) -> (bool, i32) {
    let reversed = unions.windows(2).any(|w| order(w[0], w[1]) < 0);
    (reversed, order(unions[0], unions[unions.len() - 1]))
}

fn moves_verdict(unions: &[[f64; 2]], phi_j: f64) -> (Verdict, &'static str) {
    let (reversed, ends) = trend(unions);
    let below = unions.iter().all(|u| u[1] < phi_j);
    if reversed || ends < 0 {
        (Verdict::NotReproduced, "the peak moves down as the rate falls")
    } else if !below {
        (Verdict::NotReproduced, "a peak reaches phi_J")
    } else if ends > 0 {
        (Verdict::Reproduced, "")
    } else {
        (Verdict::Inconclusive, "the intervals of the slowest and fastest peaks overlap")
    }
}

fn peak_grows(d: &Data) -> Claim {
    let c = "chi_sigma peak height grows as the rate falls";
    let crit = "no reversal with disjoint 90 % intervals; slowest and fastest heights disjoint";
    let pts = interior_peaks(d, "chi_sigma");
    if pts.len() < 2 {
        return claim(
            c,
            crit,
            format!("{} interior peaks", pts.len()),
            Verdict::NotRun,
            "needs two rates with interior peaks",
        );
    }
    let measured = pts.iter().map(|(g, p)| show_height(*g, p)).collect::<Vec<_>>().join("; ");
    let unions: Vec<[f64; 2]> = pts.iter().map(|(_, p)| p.chi_union).collect();
    let v = grows_verdict(&unions);
    claim(
        c,
        crit,
        measured,
        v,
        if v == Verdict::Inconclusive { "the intervals overlap" } else { "" },
    )
}

/// The peak's growth as the rate falls from its height intervals, slowest rate first.
fn grows_verdict(unions: &[[f64; 2]]) -> Verdict {
    let (reversed, ends) = trend(unions);
    match ends {
        _ if reversed => Verdict::NotReproduced,
        e if e < 0 => Verdict::NotReproduced,
        e if e > 0 => Verdict::Reproduced,
        _ => Verdict::Inconclusive,
    }
}

/// Saturation below 1e-6 (chi_sigma) or its absence (chi_z): `saturates` says which the paper
/// claims. The claim is about rates <= 1e-6, so 1e-7 against 1e-6 decides it; without 1e-7 the
/// step from 1e-5 to 1e-6 is shown but not judged (not tested, rather than a verdict on a
/// proxy).
fn slow_step(d: &Data, obs: &str, saturates: bool) -> Claim {
    let (c, crit) = if saturates {
        ("chi_sigma peak position and height almost constant for rates <= 1e-6", "between 1e-6 and 1e-7 the 90 % intervals of position and height overlap (without 1e-7: not tested)")
    } else {
        (
            "chi_z peak still moves below 1e-6",
            "between 1e-6 and 1e-7 the 90 % position intervals are disjoint (without 1e-7: not tested)",
        )
    };
    let near = |t: f64| rate_near(d, t).filter(|g| gridded(d).contains(g));
    let (a, b, decisive) = match (near(1e-7), near(1e-6), near(1e-5)) {
        (Some(a), Some(b), _) => (a, b, true),
        (None, Some(a), Some(b)) => (a, b, false),
        _ => return claim(c, crit, "rates 1e-6 and 1e-5 not both run".into(), Verdict::NotRun, ""),
    };
    let (Some(slow), Some(fast)) = (d.peak(a, obs), d.peak(b, obs)) else {
        return claim(c, crit, "no peak".into(), Verdict::Inconclusive, "");
    };
    let moved = order(slow.phi_union, fast.phi_union) != 0;
    let grew = order(slow.chi_union, fast.chi_union) != 0;
    let measured = format!(
        "{}; {}; {}; {}",
        show_peak(a, slow),
        show_peak(b, fast),
        show_height(a, slow),
        show_height(b, fast)
    );
    if !decisive {
        let shown = if moved || grew { "moves" } else { "stays" };
        let why = format!("1e-7 not run; between 1e-5 and 1e-6 the peak {shown}");
        return claim(c, crit, measured, Verdict::NotRun, &why);
    }
    let v = slow_step_verdict(saturates, moved, grew);
    let why = if v == Verdict::Inconclusive { "no resolved move" } else { "" };
    claim(c, crit, measured, v, why)
}

/// Between the two slowest rates: the peak `moved` (disjoint position intervals) or `grew`
/// (disjoint heights); `saturates`: the claim is that neither happens (else that it moves).
fn slow_step_verdict(saturates: bool, moved: bool, grew: bool) -> Verdict {
    match (saturates, moved || (saturates && grew)) {
        (true, false) => Verdict::Reproduced,
        (true, true) => Verdict::NotReproduced,
        (false, true) => Verdict::Reproduced,
        (false, false) => Verdict::Inconclusive,
    }
}

fn widom_distinct(d: &Data) -> Claim {
    let c = "The Widom lines of sigma and z follow different paths";
    let crit = "at one or more rates the 90 % intervals of the chi_sigma and chi_z peak positions are disjoint";
    let both: Vec<(f64, &WidomPoint, &WidomPoint)> = gridded(d)
        .into_iter()
        .filter_map(|g| Some((g, d.peak(g, "chi_sigma")?, d.peak(g, "chi_z")?)))
        .filter(|(_, s, z)| s.interior() && z.interior())
        .collect();
    if both.is_empty() {
        return claim(
            c,
            crit,
            "no rate with both peaks interior".into(),
            Verdict::Inconclusive,
            "",
        );
    }
    let measured = both
        .iter()
        .map(|(g, s, z)| format!("{g:e}: sigma {:.4}, z {:.4}", s.phi_peak, z.phi_peak))
        .collect::<Vec<_>>()
        .join("; ");
    let distinct = both.iter().filter(|(_, s, z)| order(s.phi_union, z.phi_union) != 0).count();
    let v = distinct_verdict(distinct);
    claim(c, crit, format!("{measured} ({distinct} of {} rates distinct)", both.len()), v, "")
}

/// The two Widom lines part where `distinct` rates have disjoint position intervals.
fn distinct_verdict(distinct: usize) -> Verdict {
    if distinct > 0 {
        Verdict::Reproduced
    } else {
        Verdict::Inconclusive
    }
}

fn aqs_limit(d: &Data) -> Claim {
    let c =
        &format!("⟨sigma⟩ at phi = {} meets the AQS yield stress for rates <= 1e-6", d.flow_phi);
    let crit = "⟨sigma⟩(1e-6) within 10 % of sigma_Y (docs/model.md §10)";
    let Some(a) = &d.aqs else {
        return claim(c, crit, "no AQS run".into(), Verdict::NotRun, "");
    };
    let Some(g) = rate_near(d, 1e-6) else {
        return claim(
            c,
            crit,
            format!("sigma_Y = {:.3e}; rate 1e-6 not run", a.sigma_y.mean),
            Verdict::NotRun,
            "",
        );
    };
    let Some(r) = d.by_rate(g).into_iter().find(|r| r.phi == d.flow_phi) else {
        return claim(c, crit, "no point at the AQS phi".into(), Verdict::NotRun, "");
    };
    let rel = (r.sigma_el.mean - a.sigma_y.mean) / a.sigma_y.mean;
    let over = if d.aqs_samples > 1 {
        format!(" over {} AQS samples", d.aqs_samples)
    } else {
        String::new()
    };
    let measured = format!(
        "phi = {}: ⟨sigma⟩(1e-6) = {:.3e} ± {:.1e}, sigma_Y = {:.3e} ± {:.1e}{over} ({:+.1} %)",
        d.flow_phi,
        r.sigma_el.mean,
        r.sigma_el.se,
        a.sigma_y.mean,
        a.sigma_y.se,
        100.0 * rel
    );
    claim(c, crit, measured, aqs_verdict(rel), "")
}

/// How close ⟨sigma⟩ at the slowest rate must come to sigma_Y (docs/model.md §10).
const AQS_TOL: f64 = 0.1;

/// The AQS limit from the relative difference (⟨sigma⟩ - sigma_Y) / sigma_Y.
fn aqs_verdict(rel: f64) -> Verdict {
    if rel.abs() <= AQS_TOL {
        Verdict::Reproduced
    } else {
        Verdict::NotReproduced
    }
}

fn hb_exponent(d: &Data) -> Claim {
    let c = format!("Herschel-Bulkley exponent n ≈ {PAPER_HB_N} at phi = {}", d.flow_phi);
    let crit = format!(
        "n (sigma_Y fixed to AQS) within {PAPER_HB_N} ± {PAPER_HB_N_TOL}; outside by more than 2 errors: not reproduced"
    );
    let (c, crit) = (c.as_str(), crit.as_str());
    let Some(h) = &d.hb_fixed else {
        return claim(c, crit, "no fit (needs AQS and two rates)".into(), Verdict::NotRun, "");
    };
    let v = hb_verdict(h.n, h.n_err);
    claim(c, crit, format!("n = {:.3} ± {:.3} over {} rates", h.n, h.n_err, h.rates.len()), v, "")
}

/// The Herschel-Bulkley exponent n ± n_err against the paper's.
fn hb_verdict(n: f64, n_err: f64) -> Verdict {
    let off = (n - PAPER_HB_N).abs();
    if off <= PAPER_HB_N_TOL {
        Verdict::Reproduced
    } else if off > PAPER_HB_N_TOL + 2.0 * n_err {
        Verdict::NotReproduced
    } else {
        Verdict::Inconclusive
    }
}

/// The documented tolerance of phi_J (docs/model.md §10).
const PHI_J_TOL: f64 = 0.001;

/// What a jamming point `phi_j` measured at `n` is judged against: the project's own value at
/// that N where it has one (small systems jam lower; the tolerance widened to two combined
/// standard errors where those exceed it), else the reference's large-N value within the
/// documented tolerance. Returns (target, tolerance, the finite-size value used).
fn phi_j_expectation(r: &Reference, n: usize, phi_j: Estimate) -> (f64, f64, Option<&FiniteSize>) {
    match r.phi_j_at.iter().find(|f| f.n == n) {
        Some(f) => (f.phi_j, PHI_J_TOL.max(2.0 * phi_j.se.hypot(f.se)), Some(f)),
        None => (r.phi_j, PHI_J_TOL, None),
    }
}

/// phi_J off its expectation by `dphi`, within `tol` of it.
fn phi_j_verdict(dphi: f64, tol: f64) -> Verdict {
    if dphi.abs() <= tol {
        Verdict::Reproduced
    } else {
        Verdict::NotReproduced
    }
}

/// The isotropic jamming point below the sheared one, each with two standard errors.
fn isotropic_verdict(iso: Estimate, sheared: Estimate) -> Verdict {
    if iso.mean + 2.0 * iso.se < sheared.mean - 2.0 * sheared.se {
        Verdict::Reproduced
    } else {
        Verdict::Inconclusive
    }
}

/// z without rattlers at phi_J against the reference's isostatic range (docs/model.md §10,
/// §16).
fn isostatic_verdict(z_nr: f64, r: &Reference) -> Verdict {
    if (r.z_isostatic[0]..=r.z_isostatic[1]).contains(&z_nr) {
        Verdict::Reproduced
    } else {
        Verdict::NotReproduced
    }
}

fn jamming_claims(d: &Data) -> Vec<Claim> {
    let r = &d.reference;
    let c = &format!("phi_J ≈ {} (pressure-controlled AQS)", r.phi_j);
    let Some(j) = &d.jam else {
        return vec![claim(c, "", "no jamming run".into(), Verdict::NotRun, "")];
    };
    let n = j.n;
    let [z_lo, z_hi] = r.z_isostatic;
    let (target, tol, at_n) = phi_j_expectation(r, n, j.phi_j);
    let crit = match at_n {
        Some(f) => format!(
                "at N = {n}: within ± max(0.001, 2 combined se) of the project's N = {n} value {:.4} ± {:.4} ({}), small N jamming lower; at other N within ± 0.001 of the {} value (docs/model.md §10)",
                f.phi_j, f.se, f.source, r.phi_j_source
            ),
        None => format!(
            "within ± 0.001 of the {} value (docs/model.md §10; small N jams lower)",
            r.phi_j_source
        ),
    };
    let dphi = j.phi_j.mean - target;
    let measured = if at_n.is_none() {
        format!("{} at N = {n} ({:+.5})", j.phi_j.show(5), dphi)
    } else {
        format!(
            "{} at N = {n} ({:+.5} from the N = {n} value, {:+.5} from {})",
            j.phi_j.show(5),
            dphi,
            j.phi_j.mean - r.phi_j,
            r.phi_j
        )
    };
    vec![
        claim(c, &crit, measured, phi_j_verdict(dphi, tol), ""),
        claim(
            "The isotropic (unsheared) jamming point lies below the sheared one",
            "phi_iso + 2 se < phi_J - 2 se",
            format!("{} vs {}", j.phi_isotropic.show(5), j.phi_j.show(5)),
            isotropic_verdict(j.phi_isotropic, j.phi_j),
            "",
        ),
        claim(
            "Isostatic contact network at phi_J",
            &format!("z without rattlers in {z_lo}–{z_hi}"),
            j.z_nr_final.show(3),
            isostatic_verdict(j.z_nr_final.mean, r),
            "",
        ),
    ]
}

fn pdf_broad(d: &Data) -> Claim {
    let c = "P(sigma) at phi_chimax is broad (power-law-like) for rates <= 1e-5, narrow at 1e-4";
    let crit = "ratio of the 95th to the 5th percentile of sigma at the chi_sigma grid maximum: >= 10 (a decade) at the slowest rate, and larger than at 1e-4";
    let spread = |g: f64| -> Option<(f64, f64)> {
        let phi = d.peak(g, "chi_sigma")?.phi_max;
        let bins: Vec<_> =
            d.pdf.iter().filter(|r| r.rate == g && r.phi == phi && r.log_bins == 1.0).collect();
        let total: f64 = bins.iter().map(|b| b.count).sum();
        if total <= 0.0 {
            return None;
        }
        let q = |f: f64| {
            let mut acc = 0.0;
            for b in &bins {
                acc += b.count;
                if acc >= f * total {
                    return (b.sigma_lo * b.sigma_hi).sqrt();
                }
            }
            bins.last().map_or(f64::NAN, |b| b.sigma_hi)
        };
        Some((phi, q(0.95) / q(0.05)))
    };
    let slow = gridded(d).first().copied().filter(|&g| g <= 1.01e-5);
    let Some(g) = slow else {
        return claim(c, crit, "no rate <= 1e-5".into(), Verdict::NotRun, "");
    };
    let fast = rate_near(d, 1e-4).filter(|g| gridded(d).contains(g)).and_then(spread);
    let (Some((phi, r)), fast) = (spread(g), fast) else {
        return claim(c, crit, "no distribution".into(), Verdict::Inconclusive, "");
    };
    let measured = format!(
        "rate {g:e}, phi {phi}: {r:.1}{}",
        fast.map_or(String::new(), |(p, f)| format!("; rate 1e-4, phi {p}: {f:.1}"))
    );
    claim(c, crit, measured, broad_verdict(r, fast.map(|f| f.1)), "")
}

/// A ratio (95th / 5th percentile, max / median) of at least this is broad or spiky ...
const BROAD: f64 = 10.0;
/// ... and below this narrow or smooth.
const NARROW: f64 = 3.0;

/// A broad P(sigma) at the slowest rate, `slow` its percentile ratio, broader than at 1e-4
/// (`fast`, when run).
fn broad_verdict(slow: f64, fast: Option<f64>) -> Verdict {
    if slow >= BROAD && fast.is_none_or(|f| f < slow) {
        Verdict::Reproduced
    } else if slow < NARROW {
        Verdict::NotReproduced
    } else {
        Verdict::Inconclusive
    }
}

fn spikes(d: &Data) -> Claim {
    let c = "Stress-strain at phi_chimax: intermittent spikes at 1e-6 (up to ~100x the baseline), fewer at 1e-5";
    let crit = "max / median of sigma over the window of one sample at the chi_sigma grid maximum: >= 10 at the slowest rate, decreasing with rate";
    let ratio = |g: f64| -> Option<f64> {
        let phi = d.peak(g, "chi_sigma")?.phi_max;
        let (_, _, rows) = d.curves.iter().find(|c| c.0 == g && c.1 == phi)?;
        let w = d.plan_window();
        let mut v: Vec<f64> = rows
            .iter()
            .filter(|r| r.strain > w[0] && r.strain <= w[1])
            .map(|r| r.sigma_el)
            .collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(|a, b| a.total_cmp(b));
        Some(v[v.len() - 1] / v[v.len() / 2])
    };
    let Some(g) = gridded(d).first().copied().filter(|&g| g <= 1.01e-6) else {
        return claim(c, crit, "rate 1e-6 not run".into(), Verdict::NotRun, "");
    };
    let rs: Vec<(f64, f64)> = gridded(d).iter().filter_map(|&r| ratio(r).map(|x| (r, x))).collect();
    let Some(&(_, slow)) = rs.iter().find(|x| x.0 == g) else {
        return claim(c, crit, "no series".into(), Verdict::Inconclusive, "");
    };
    let measured = rs.iter().map(|(r, x)| format!("{r:e}: {x:.1}")).collect::<Vec<_>>().join("; ");
    let ratios: Vec<f64> = rs.iter().map(|x| x.1).collect();
    claim(c, crit, measured, spikes_verdict(slow, &ratios), "one sample per rate")
}

/// Spikes at the slowest rate (`slow`, its max / median) that fall off with the rate
/// (`ratios`, slowest first).
fn spikes_verdict(slow: f64, ratios: &[f64]) -> Verdict {
    let decreasing = ratios.windows(2).all(|w| w[0] >= w[1]);
    if slow >= BROAD && decreasing {
        Verdict::Reproduced
    } else if slow < NARROW {
        Verdict::NotReproduced
    } else {
        Verdict::Inconclusive
    }
}

fn z_high_phi(d: &Data) -> Claim {
    let c = &format!("⟨z⟩ at phi = {} almost independent of the rate", d.flow_phi);
    let crit = "(max - min) / mean of ⟨z⟩ over the rates run: < 5 % reproduced, > 15 % not";
    let z: Vec<(f64, f64)> = d
        .rates
        .iter()
        .filter_map(|&g| {
            d.by_rate(g).into_iter().find(|r| r.phi == d.flow_phi).map(|r| (g, r.z.mean))
        })
        .collect();
    if z.len() < 2 {
        return claim(c, crit, "fewer than two rates".into(), Verdict::NotRun, "");
    }
    let (lo, hi) =
        z.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let mean = z.iter().map(|p| p.1).sum::<f64>() / z.len() as f64;
    let spread = (hi - lo) / mean;
    let measured = format!(
        "phi = {}: {} (spread {:.1} %)",
        d.flow_phi,
        z.iter().map(|(g, v)| format!("{g:e}: {v:.3}")).collect::<Vec<_>>().join("; "),
        100.0 * spread
    );
    claim(c, crit, measured, z_spread_verdict(spread), "")
}

/// ⟨z⟩ independent of the rate from its relative spread (max - min) / mean.
fn z_spread_verdict(spread: f64) -> Verdict {
    if spread < 0.05 {
        Verdict::Reproduced
    } else if spread > 0.15 {
        Verdict::NotReproduced
    } else {
        Verdict::Inconclusive
    }
}

/// The claims' keys, in the order [`score`] returns them.
pub const KEYS: [&str; 17] = [
    "low_phi_rate_law",
    "peaks_interior",
    "no_peak_fast",
    "chi_sigma_moves",
    "chi_sigma_grows",
    "chi_sigma_saturates",
    "spikes",
    "pdf_broad",
    "aqs_limit",
    "hb_exponent",
    "z_rate_independent",
    "chi_z_moves",
    "chi_z_still_moves",
    "widom_distinct",
    "phi_j",
    "isotropic_below",
    "isostatic",
];

/// Key the claims of a headline written before keys existed: [`score`] has returned all of
/// them in [`KEYS`]' order since the scorecard had its 17 rows (results/quick, session 10), so a
/// full unkeyed list is keyed by position; any other is left as it is.
pub fn key_unkeyed(claims: &mut [Claim]) {
    if claims.len() == KEYS.len() && claims.iter().all(|c| c.key.is_empty()) {
        for (c, k) in claims.iter_mut().zip(KEYS) {
            c.key = k.into();
        }
    }
}

/// Every claim, in the order of docs/model.md §9.
pub fn score(d: &Data) -> Vec<Claim> {
    let mut v = vec![
        low_phi_rate_law(d),
        peaks_interior(d),
        no_peak_fast(d),
        peak_moves(d, "chi_sigma", "chi_sigma"),
        peak_grows(d),
        slow_step(d, "chi_sigma", true),
        spikes(d),
        pdf_broad(d),
        aqs_limit(d),
        hb_exponent(d),
        z_high_phi(d),
        peak_moves(d, "chi_z", "chi_z"),
        slow_step(d, "chi_z", false),
        widom_distinct(d),
    ];
    v.extend(jamming_claims(d));
    // Without a jamming run its three claims are one row.
    for (c, k) in v.iter_mut().zip(KEYS) {
        c.key = k.into();
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slope_of_a_power_law_and_interval_order() {
        let pts: Vec<(f64, f64)> = [1e-6, 1e-5, 1e-4].iter().map(|&g| (g, 5.0 * g * g)).collect();
        let (b, _) = log_slope(&pts).unwrap();
        assert!((b - 2.0).abs() < 1e-12);
        assert_eq!(order([0.64, 0.645], [0.63, 0.635]), 1);
        assert_eq!(order([0.63, 0.635], [0.64, 0.645]), -1);
        assert_eq!(order([0.63, 0.641], [0.64, 0.645]), 0);
    }

    // Each verdict on both sides of its criterion (and at its boundary where the criterion
    // says which side the boundary is on), so that a flipped or shifted comparison fails.
    use Verdict::{Inconclusive, NotReproduced, Reproduced};

    #[test]
    fn rate_law_is_newtonian_near_one_and_bagnold_near_two() {
        assert_eq!(rate_law_verdict(1.0).0, Reproduced);
        assert_eq!(rate_law_verdict(1.15).0, Reproduced);
        assert_eq!(rate_law_verdict(0.84).0, Inconclusive);
        assert_eq!(rate_law_verdict(1.2).0, Inconclusive);
        assert_eq!(rate_law_verdict(1.9).0, NotReproduced);
        assert_eq!(rate_law_verdict(2.16).0, Inconclusive);
    }

    #[test]
    fn interior_peaks_need_every_rate_and_an_edge_refutes() {
        assert_eq!(interior_verdict(&[(true, 0.95), (true, 0.9)]).0, Reproduced);
        assert_eq!(interior_verdict(&[(true, 0.95), (false, 0.5)]).0, Inconclusive);
        assert_eq!(interior_verdict(&[(true, 0.95), (false, 0.1)]).0, NotReproduced);
        assert_eq!(interior_verdict(&[(false, 0.11)]).0, Inconclusive);
        assert_eq!(no_peak_verdict(0.05), Reproduced);
        assert_eq!(no_peak_verdict(0.1), Reproduced);
        assert_eq!(no_peak_verdict(0.5), Inconclusive);
        assert_eq!(no_peak_verdict(0.9), NotReproduced);
    }

    #[test]
    fn a_peak_moves_up_as_the_rate_falls_only_with_disjoint_ends_below_phi_j() {
        // Slowest first.
        let up = [[0.643, 0.645], [0.640, 0.642], [0.636, 0.638]];
        assert_eq!(moves_verdict(&up, 0.6461).0, Reproduced);
        // The slowest interval reaching phi_J.
        assert_eq!(moves_verdict(&up, 0.6449).0, NotReproduced);
        let down: Vec<[f64; 2]> = up.iter().rev().copied().collect();
        assert_eq!(moves_verdict(&down, 0.6461).0, NotReproduced);
        let overlap = [[0.640, 0.643], [0.639, 0.641]];
        assert_eq!(moves_verdict(&overlap, 0.6461).0, Inconclusive);
        // A reversal in the middle refutes even with the ends in order.
        let reversal = [[0.643, 0.645], [0.636, 0.637], [0.639, 0.640], [0.630, 0.631]];
        assert_eq!(moves_verdict(&reversal, 0.6461).0, NotReproduced);
    }

    #[test]
    fn a_peak_grows_as_the_rate_falls_only_with_disjoint_heights() {
        assert_eq!(grows_verdict(&[[90.0, 100.0], [40.0, 50.0]]), Reproduced);
        assert_eq!(grows_verdict(&[[40.0, 50.0], [90.0, 100.0]]), NotReproduced);
        assert_eq!(grows_verdict(&[[45.0, 60.0], [40.0, 50.0]]), Inconclusive);
        let reversal = [[90.0, 100.0], [20.0, 30.0], [40.0, 50.0], [10.0, 15.0]];
        assert_eq!(grows_verdict(&reversal), NotReproduced);
    }

    #[test]
    fn saturation_and_its_absence_between_the_two_slowest_rates() {
        assert_eq!(slow_step_verdict(true, false, false), Reproduced);
        assert_eq!(slow_step_verdict(true, true, false), NotReproduced);
        assert_eq!(slow_step_verdict(true, false, true), NotReproduced);
        assert_eq!(slow_step_verdict(false, true, false), Reproduced);
        // chi_z's claim is about its place: a height change alone does not decide it.
        assert_eq!(slow_step_verdict(false, false, true), Inconclusive);
        assert_eq!(distinct_verdict(1), Reproduced);
        assert_eq!(distinct_verdict(0), Inconclusive);
    }

    #[test]
    fn aqs_limit_hb_exponent_and_jamming_tolerances() {
        assert_eq!(aqs_verdict(0.099), Reproduced);
        assert_eq!(aqs_verdict(-0.099), Reproduced);
        assert_eq!(aqs_verdict(0.147), NotReproduced);
        assert_eq!(aqs_verdict(-0.11), NotReproduced);
        assert_eq!(hb_verdict(PAPER_HB_N + 0.079, 0.01), Reproduced);
        assert_eq!(hb_verdict(PAPER_HB_N - 0.079, 0.01), Reproduced);
        assert_eq!(hb_verdict(PAPER_HB_N + 0.09, 0.01), Inconclusive);
        assert_eq!(hb_verdict(PAPER_HB_N + 0.11, 0.01), NotReproduced);
        assert_eq!(hb_verdict(PAPER_HB_N - 0.11, 0.01), NotReproduced);
        assert_eq!(phi_j_verdict(0.0009, PHI_J_TOL), Reproduced);
        assert_eq!(phi_j_verdict(-0.0009, PHI_J_TOL), Reproduced);
        assert_eq!(phi_j_verdict(0.0011, PHI_J_TOL), NotReproduced);
        assert_eq!(phi_j_verdict(-0.0011, PHI_J_TOL), NotReproduced);
        assert_eq!(phi_j_verdict(0.0012, 0.0016), Reproduced);
        let e = |mean, se| Estimate { mean, se };
        // Small N against the project's own value at that N (results/quick: 0.6429 ± 0.0009
        // at N = 256, 0.0032 below the paper; results/quick2d: 0.8426 ± 0.0008), else against
        // the large-N value.
        let judge = |r: &Reference, n, m, se| {
            let (t, tol, _) = phi_j_expectation(r, n, e(m, se));
            phi_j_verdict(m - t, tol)
        };
        let (r3, r2) = (Reference::paper(), Reference::planar());
        assert_eq!(judge(&r3, 256, 0.6429, 0.0009), Reproduced);
        assert_eq!(judge(&r3, 1000, 0.6429, 0.0009), NotReproduced);
        assert_eq!(judge(&r3, 1000, 0.64608, 0.00013), Reproduced);
        assert_eq!(judge(&r3, 256, 0.6461, 0.0002), NotReproduced);
        assert_eq!(judge(&r2, 256, 0.8426, 0.0008), Reproduced);
        assert_eq!(judge(&r2, 256, 0.8450, 0.0008), NotReproduced);
        assert_eq!(phi_j_expectation(&r2, 256, e(0.84, 0.0)).2.unwrap().n, 256);
        assert_eq!(isotropic_verdict(e(0.640, 0.001), e(0.646, 0.001)), Reproduced);
        assert_eq!(isotropic_verdict(e(0.643, 0.001), e(0.646, 0.001)), Inconclusive);
        assert_eq!(isotropic_verdict(e(0.650, 0.001), e(0.646, 0.001)), Inconclusive);
        assert_eq!(isostatic_verdict(6.05, &r3), Reproduced);
        assert_eq!(isostatic_verdict(6.15, &r3), Reproduced);
        assert_eq!(isostatic_verdict(5.99, &r3), NotReproduced);
        assert_eq!(isostatic_verdict(6.2, &r3), NotReproduced);
        // In 2D, 2d = 4 (results/jamming2d_n256 measured 3.999 at N = 256); 3D's 6 is not.
        assert_eq!(isostatic_verdict(3.999, &r2), Reproduced);
        assert_eq!(isostatic_verdict(3.98, &r2), NotReproduced);
        assert_eq!(isostatic_verdict(4.2, &r2), NotReproduced);
        assert_eq!(isostatic_verdict(6.05, &r2), NotReproduced);
    }

    #[test]
    fn broad_distributions_spikes_and_a_flat_z() {
        assert_eq!(broad_verdict(12.0, Some(4.0)), Reproduced);
        assert_eq!(broad_verdict(12.0, None), Reproduced);
        assert_eq!(broad_verdict(12.0, Some(15.0)), Inconclusive);
        assert_eq!(broad_verdict(5.0, Some(2.0)), Inconclusive);
        assert_eq!(broad_verdict(2.0, None), NotReproduced);
        assert_eq!(spikes_verdict(50.0, &[50.0, 20.0, 3.0]), Reproduced);
        assert_eq!(spikes_verdict(50.0, &[50.0, 60.0]), Inconclusive);
        assert_eq!(spikes_verdict(5.0, &[5.0, 2.0]), Inconclusive);
        assert_eq!(spikes_verdict(2.0, &[2.0, 1.5]), NotReproduced);
        assert_eq!(z_spread_verdict(0.04), Reproduced);
        assert_eq!(z_spread_verdict(0.10), Inconclusive);
        assert_eq!(z_spread_verdict(0.16), NotReproduced);
    }
}
