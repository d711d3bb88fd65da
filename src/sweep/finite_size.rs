//! Finite size (#33 item 6; docs/model.md §6.5, "Finite size"): the susceptibility peaks of a
//! sweep over `system.n`, per observable and curve without N, and what they do as N grows.
//! Our own finding, not a claim of the paper: the height grows, saturates, stays or falls; the
//! position moves or stays. Every comparison is of the union intervals over the peak
//! estimators (as the scorecard's), so a difference counts only when they are disjoint.

use super::collect::WidomRow;
use crate::fit::log_slope;
use crate::widom::{interval_order, WidomPoint};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The swept particle number's key.
pub const N_KEY: &str = "system.n";

/// The fewest samples at every point of a curve for its peak to be compared across N: with
/// one, the bootstrap over samples has nothing to resample, so the union interval is the
/// estimators' spread alone and would make any two N look apart (a campaign's interim
/// report meets this at the N whose later seeds have not run yet).
pub const MIN_SAMPLES: usize = 2;

/// A Widom row's N and its (observable, curve without N); None outside a sweep over N.
fn size_of(w: &WidomRow) -> Option<(f64, (String, String))> {
    let n = w.params.iter().find(|(k, _)| k == N_KEY).and_then(|p| p.1.parse().ok())?;
    let rest: Vec<String> =
        w.params.iter().filter(|(k, _)| k != N_KEY).map(|(k, v)| format!("{k}={v}")).collect();
    Some((n, (w.observable.clone(), rest.join(" "))))
}

/// Why a Widom row's N is not compared across N, if it is not: an edge peak is the grid's,
/// not χ's, and a curve with a point of fewer than [`MIN_SAMPLES`] samples has no interval.
fn left_out_because(w: &WidomRow) -> Option<&'static str> {
    if !w.point.interior() {
        Some("maximum on the grid's edge")
    } else if w.samples.is_some_and(|s| s < MIN_SAMPLES) {
        Some("a point of one sample")
    } else {
        None
    }
}

/// The interior peaks of each (observable, curve without N) that has them at two N or more,
/// sorted by N (those [`left_out_because`] names are left out).
pub fn by_size(widom: &[WidomRow]) -> BTreeMap<(String, String), Vec<(f64, &WidomRow)>> {
    let mut series: BTreeMap<(String, String), Vec<(f64, &WidomRow)>> = BTreeMap::new();
    for w in widom.iter().filter(|w| left_out_because(w).is_none()) {
        if let Some((n, key)) = size_of(w) {
            series.entry(key).or_default().push((n, w));
        }
    }
    series.retain(|_, v| v.len() >= 2);
    for v in series.values_mut() {
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    series
}

/// What a peak's height does as N grows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Height {
    /// The largest N's interval lies above the smallest's and above the next largest's, with
    /// no step down between disjoint intervals.
    Grows,
    /// It grew (largest above smallest, no step down) but the two largest N overlap: three N
    /// at least.
    Saturates,
    /// No two of its intervals are disjoint.
    Stays,
    /// The largest N's interval lies below the smallest's.
    Falls,
    /// Disjoint steps both ways, or two N only that neither grow nor stay apart.
    Undecided,
}

impl Height {
    pub fn text(self) -> &'static str {
        match self {
            Height::Grows => "grows with N",
            Height::Saturates => "grows, then saturates",
            Height::Stays => "independent of N within the intervals",
            Height::Falls => "falls with N",
            Height::Undecided => "undecided",
        }
    }
}

/// The height's trend from its union intervals, smallest N first.
pub fn height_trend(unions: &[[f64; 2]]) -> Height {
    let k = unions.len();
    if k < 2 {
        return Height::Undecided;
    }
    let steps: Vec<i32> = unions.windows(2).map(|w| interval_order(w[1], w[0])).collect();
    let ends = interval_order(unions[k - 1], unions[0]);
    let (up, down) = (steps.contains(&1), steps.contains(&-1));
    let disjoint_pair =
        (0..k).any(|a| (a + 1..k).any(|b| interval_order(unions[a], unions[b]) != 0));
    match (ends, up, down) {
        (-1, false, _) => Height::Falls,
        (1, _, false) if steps[k - 2] == 1 => Height::Grows,
        (1, _, false) if k >= 3 => Height::Saturates,
        _ if !disjoint_pair => Height::Stays,
        _ => Height::Undecided,
    }
}

/// The peak of one N.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SizePeak {
    pub n: f64,
    /// The fewest samples at a point of this N's curve.
    #[serde(default)]
    pub samples: Option<usize>,
    pub phi_peak: f64,
    pub phi_union: [f64; 2],
    pub chi_peak: f64,
    pub chi_union: [f64; 2],
}

/// One observable and curve against N.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SizeRow {
    pub observable: String,
    /// The curve without N ("shear.rate=1e-5").
    pub curve: String,
    pub rate: f64,
    pub peaks: Vec<SizePeak>,
    pub height: Height,
    /// d ln chi_peak / d ln N over the N, with its standard error (NaN with two N).
    pub height_exponent: [f64; 2],
    /// The position's move from the smallest N to the largest: 1 up, -1 down, 0 within the
    /// intervals.
    pub position: i32,
    /// The N of this curve not compared, each with the reason, ascending.
    #[serde(default)]
    pub left_out: Vec<(f64, String)>,
    /// The row's words as the report prints them, for the scripts that read headline.json
    /// (`scripts/campaign.py summary`), so that they hold no copy of the wording.
    #[serde(default)]
    pub text: SizeText,
}

/// A [`SizeRow`]'s verdicts in words.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SizeText {
    pub height: String,
    pub exponent: String,
    pub position: String,
}

impl SizeRow {
    /// The position's move in words.
    pub fn position_text(&self) -> &'static str {
        ["moves down", "stays within the intervals", "moves up"]
            [(self.position.signum() + 1) as usize]
    }

    /// The exponent with its standard error, or the slope alone through two N.
    pub fn exponent_text(&self) -> String {
        let [b, se] = self.height_exponent;
        if se.is_finite() {
            format!("{b:.2} ± {se:.2}")
        } else {
            format!("{b:.2} (two N)")
        }
    }
}

/// Every (observable, curve) of `widom` with interior peaks at two N or more.
pub fn rows(widom: &[WidomRow]) -> Vec<SizeRow> {
    let mut left_out: BTreeMap<(String, String), Vec<(f64, String)>> = BTreeMap::new();
    for w in widom {
        if let (Some(why), Some((n, key))) = (left_out_because(w), size_of(w)) {
            left_out.entry(key).or_default().push((n, why.into()));
        }
    }
    for v in left_out.values_mut() {
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    by_size(widom)
        .into_iter()
        .map(|(key, pts)| {
            let left_out = left_out.remove(&key).unwrap_or_default();
            let (observable, curve) = key;
            let p: Vec<&WidomPoint> = pts.iter().map(|(_, w)| &w.point).collect();
            let unions: Vec<[f64; 2]> = p.iter().map(|p| p.chi_union).collect();
            let xy: Vec<(f64, f64)> = pts.iter().map(|(n, w)| (*n, w.point.chi_peak)).collect();
            let (b, se) = log_slope(&xy).unwrap_or((f64::NAN, f64::NAN));
            let mut row = SizeRow {
                observable,
                curve,
                rate: pts[0].1.rate,
                peaks: pts
                    .iter()
                    .map(|(n, w)| SizePeak {
                        n: *n,
                        samples: w.samples,
                        phi_peak: w.point.phi_peak,
                        phi_union: w.point.phi_union,
                        chi_peak: w.point.chi_peak,
                        chi_union: w.point.chi_union,
                    })
                    .collect(),
                height: height_trend(&unions),
                height_exponent: [b, se],
                position: interval_order(p[p.len() - 1].phi_union, p[0].phi_union),
                left_out,
                text: SizeText::default(),
            };
            row.text = SizeText {
                height: row.height.text().into(),
                exponent: row.exponent_text(),
                position: row.position_text().into(),
            };
            row
        })
        .collect()
}

/// A Widom row of a sweep over N for tests: the peak at (phi, chi) of N = `n` at `rate`, its
/// position's union interval phi ± 0.001 and its height's chi ± 20 %; an edge peak is not
/// interior.
#[cfg(test)]
pub(crate) fn peak_row(
    n: &str,
    rate: &str,
    obs: &str,
    phi: f64,
    chi: f64,
    at_edge: bool,
) -> WidomRow {
    let params = vec![("shear.rate".to_string(), rate.to_string()), (N_KEY.into(), n.into())];
    let point = WidomPoint {
        phi_max: phi,
        chi_max: chi,
        phi_peak: phi,
        chi_peak: chi,
        phi_lo: phi - 0.002,
        phi_hi: phi + 0.002,
        at_edge,
        flat: false,
        phi_peak_ci: [phi - 0.001, phi + 0.001],
        chi_peak_ci: [0.9 * chi, 1.1 * chi],
        p_interior: if at_edge { 0.0 } else { 1.0 },
        phi_estimates: [phi; 3],
        chi_estimates: [chi; 3],
        phi_union: [phi - 0.001, phi + 0.001],
        chi_union: [0.8 * chi, 1.2 * chi],
    };
    let curve = params.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(" ");
    WidomRow {
        curve,
        params,
        rate: rate.parse().unwrap(),
        observable: obs.into(),
        point,
        samples: Some(4),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn u(lo: f64, hi: f64) -> [f64; 2] {
        [lo, hi]
    }

    #[test]
    fn height_trends_on_both_sides_of_their_criteria() {
        // Growing at every step, and still at the last one.
        assert_eq!(height_trend(&[u(40., 60.), u(70., 90.), u(100., 120.)]), Height::Grows);
        // Two N, disjoint and up: grows.
        assert_eq!(height_trend(&[u(40., 60.), u(70., 90.)]), Height::Grows);
        // Grew, but the last two overlap: saturates (three N at least) ...
        assert_eq!(height_trend(&[u(40., 60.), u(70., 90.), u(85., 100.)]), Height::Saturates);
        // ... and a step down between disjoint intervals breaks both.
        assert_eq!(
            height_trend(&[u(40., 60.), u(100., 120.), u(70., 90.), u(130., 140.)]),
            Height::Undecided
        );
        // All overlapping: stays; largest below smallest: falls.
        assert_eq!(height_trend(&[u(40., 60.), u(50., 70.), u(55., 65.)]), Height::Stays);
        assert_eq!(height_trend(&[u(70., 90.), u(55., 75.), u(40., 60.)]), Height::Falls);
        // Up then back down to overlap the first: no trend, though two are disjoint.
        assert_eq!(height_trend(&[u(40., 60.), u(70., 90.), u(50., 65.)]), Height::Undecided);
        assert_eq!(height_trend(&[u(40., 60.)]), Height::Undecided);
    }

    #[test]
    fn rows_follow_each_observable_against_n_and_fit_the_exponent() {
        // chi_sigma ~ N with its peak moving up; chi_z flat; an edge peak left out.
        let mut w = Vec::new();
        for (n, k) in [("2000", 2.0), ("500", 0.0), ("1000", 1.0), ("4000", 3.0)] {
            let chi = 50.0 * 2f64.powf(k);
            w.push(peak_row(n, "0.00001", "chi_sigma", 0.638 + 0.002 * k, chi, false));
            w.push(peak_row(n, "0.00001", "chi_z", 0.641, 100.0, n == "4000"));
        }
        let r = rows(&w);
        assert_eq!(r.len(), 2);
        let (s, z) = (&r[0], &r[1]);
        assert_eq!((s.observable.as_str(), s.curve.as_str()), ("chi_sigma", "shear.rate=0.00001"));
        assert_eq!(
            s.peaks.iter().map(|p| p.n).collect::<Vec<_>>(),
            [500.0, 1000.0, 2000.0, 4000.0]
        );
        assert_eq!((s.height, s.position), (Height::Grows, 1));
        assert!((s.height_exponent[0] - 1.0).abs() < 1e-12, "{:?}", s.height_exponent);
        assert!(s.height_exponent[1] < 1e-9);
        assert_eq!(s.exponent_text(), "1.00 ± 0.00");
        // The words the scripts read are the report's.
        let words = (s.text.height.as_str(), s.text.exponent.as_str(), s.text.position.as_str());
        assert_eq!(words, ("grows with N", "1.00 ± 0.00", "moves up"));
        assert_eq!(z.text.position, "stays within the intervals");
        assert_eq!((z.height, z.position, z.peaks.len()), (Height::Stays, 0, 3));
        assert_eq!(z.left_out, [(4000.0, "maximum on the grid's edge".to_string())]);
        assert!(s.left_out.is_empty());
        // A curve whose points have one sample each has no interval over samples: its N is
        // left out (here N = 4000 of chi_sigma, so the fit runs over the other three).
        let mut thin = w.clone();
        thin.iter_mut().filter(|r| r.params[1].1 == "4000").for_each(|r| r.samples = Some(1));
        let t = rows(&thin);
        assert_eq!(t[0].peaks.iter().map(|p| p.n).collect::<Vec<_>>(), [500.0, 1000.0, 2000.0]);
        assert_eq!(t[0].peaks[0].samples, Some(4));
        assert_eq!(t[0].left_out, [(4000.0, "a point of one sample".to_string())]);
        // A row written before samples were recorded counts.
        thin.iter_mut().for_each(|r| r.samples = None);
        assert_eq!(rows(&thin)[0].peaks.len(), 4);
        // One N left per curve: nothing to say.
        let one: Vec<WidomRow> = w.into_iter().filter(|r| r.params[1].1 == "500").collect();
        assert!(rows(&one).is_empty());
    }
}
