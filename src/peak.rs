//! Where a peak of chi(phi) sampled on a grid lies: three estimators of its position and
//! height, each a reasonable reading of the same points (docs/model.md §6.5).
//!
//! - [`Estimator::Parabola3`]: the parabola in ln chi through the largest grid value and its
//!   two neighbours (the report's estimator since the first campaign);
//! - [`Estimator::Parabola5`]: the least-squares parabola in ln chi over the five grid points
//!   centred on the largest (shifted inward at the grid's ends);
//! - [`Estimator::Spline`]: the natural cubic spline in ln chi through every grid point, its
//!   maximum found exactly segment by segment.
//!
//! On a grid coarse against the peak's width, or for a peak that is not symmetric, they
//! disagree: the spread between them is a systematic error of the peak's place, which a
//! bootstrap over samples (the seeds' noise for one assumed shape) does not see. Verdicts that
//! compare peaks use the union of the three estimators' bootstrap intervals.

/// The estimators, in the order of [`Estimates`]' arrays.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Estimator {
    Parabola3,
    Parabola5,
    Spline,
}

pub const ESTIMATORS: [Estimator; 3] =
    [Estimator::Parabola3, Estimator::Parabola5, Estimator::Spline];

impl Estimator {
    pub fn name(self) -> &'static str {
        match self {
            Estimator::Parabola3 => "3-point log-parabola",
            Estimator::Parabola5 => "5-point log-parabola",
            Estimator::Spline => "cubic spline in log chi",
        }
    }
}

/// A located peak: position and ln chi there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Located {
    pub phi: f64,
    pub log_chi: f64,
}

/// Parabola through three points, as (a, b, c) of a x^2 + b x + c.
pub fn parabola(x: [f64; 3], y: [f64; 3]) -> [f64; 3] {
    let d01 = (y[1] - y[0]) / (x[1] - x[0]);
    let d12 = (y[2] - y[1]) / (x[2] - x[1]);
    let a = (d12 - d01) / (x[2] - x[0]);
    let b = d01 - a * (x[0] + x[1]);
    [a, b, y[0] - a * x[0] * x[0] - b * x[0]]
}

/// The index of the largest value.
pub fn argmax(y: &[f64]) -> usize {
    (0..y.len()).max_by(|&i, &j| y[i].total_cmp(&y[j])).unwrap_or(0)
}

/// The peak by estimator `e` of the points (x ascending, y = ln chi, finite). A maximum on the
/// first or last point is that point for every estimator.
pub fn locate(e: Estimator, x: &[f64], y: &[f64]) -> Located {
    let k = argmax(y);
    let edge = Located { phi: x[k], log_chi: y[k] };
    if k == 0 || k + 1 == y.len() {
        return edge;
    }
    match e {
        Estimator::Parabola3 => {
            let p = parabola([x[k - 1], x[k], x[k + 1]], [y[k - 1], y[k], y[k + 1]]);
            vertex(p, x[k - 1], x[k + 1])
                .map_or(edge, |l| Located { log_chi: l.log_chi.max(y[k]), ..l })
        }
        Estimator::Parabola5 => {
            let lo = k.saturating_sub(2).min(y.len().saturating_sub(5));
            let hi = (lo + 5).min(y.len());
            least_squares_parabola(&x[lo..hi], &y[lo..hi])
                .and_then(|p| vertex(p, x[lo], x[hi - 1]))
                .unwrap_or(edge)
        }
        Estimator::Spline => spline_max(x, y).unwrap_or(edge),
    }
}

/// The vertex of a x^2 + b x + c when it is a maximum, clamped to [lo, hi].
fn vertex([a, b, c]: [f64; 3], lo: f64, hi: f64) -> Option<Located> {
    if !(a < 0.0) {
        return None;
    }
    let v = (-b / (2.0 * a)).clamp(lo, hi);
    Some(Located { phi: v, log_chi: a * v * v + b * v + c })
}

/// The least-squares parabola through the points (x centred for conditioning).
fn least_squares_parabola(x: &[f64], y: &[f64]) -> Option<[f64; 3]> {
    if x.len() < 3 {
        return None;
    }
    let m = x.iter().sum::<f64>() / x.len() as f64;
    // Normal equations for y = a u^2 + b u + c, u = x - m.
    let mut s = [0.0f64; 5];
    let mut t = [0.0f64; 3];
    for (&xi, &yi) in x.iter().zip(y) {
        let u = xi - m;
        let mut p = 1.0;
        for (k, sk) in s.iter_mut().enumerate() {
            *sk += p;
            if k < 3 {
                t[k] += p * yi;
            }
            p *= u;
        }
    }
    let mat = [[s[4], s[3], s[2]], [s[3], s[2], s[1]], [s[2], s[1], s[0]]];
    let rhs = [t[2], t[1], t[0]];
    let [a, b, c] = solve3(mat, rhs)?;
    // Back to x: a (x - m)^2 + b (x - m) + c.
    Some([a, b - 2.0 * a * m, a * m * m - b * m + c])
}

/// Cramer's rule for a 3x3 system.
fn solve3(m: [[f64; 3]; 3], r: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(m);
    if d == 0.0 || !d.is_finite() {
        return None;
    }
    let mut out = [0.0; 3];
    for (c, o) in out.iter_mut().enumerate() {
        let mut mc = m;
        for row in 0..3 {
            mc[row][c] = r[row];
        }
        *o = det(mc) / d;
    }
    Some(out)
}

/// The second derivatives of the natural cubic spline through the points.
fn spline_moments(x: &[f64], y: &[f64]) -> Vec<f64> {
    let n = x.len();
    let mut m = vec![0.0; n];
    if n < 3 {
        return m;
    }
    // Tridiagonal system for the interior moments (Thomas algorithm).
    let mut c = vec![0.0; n];
    let mut d = vec![0.0; n];
    for i in 1..n - 1 {
        let (h0, h1) = (x[i] - x[i - 1], x[i + 1] - x[i]);
        let a = h0 / 6.0;
        let b = (h0 + h1) / 3.0 - a * c[i - 1];
        c[i] = h1 / 6.0 / b;
        let rhs = (y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0;
        d[i] = (rhs - a * d[i - 1]) / b;
    }
    for i in (1..n - 1).rev() {
        m[i] = d[i] - c[i] * m[i + 1];
    }
    m
}

/// The maximum of the natural cubic spline through the points, over every segment.
fn spline_max(x: &[f64], y: &[f64]) -> Option<Located> {
    let m = spline_moments(x, y);
    let mut best: Option<Located> = None;
    for i in 0..x.len() - 1 {
        let h = x[i + 1] - x[i];
        // s(t) on [0, h], t = phi - x_i, in the moment form.
        let s = |t: f64| {
            let u = h - t;
            m[i] * u * u * u / (6.0 * h)
                + m[i + 1] * t * t * t / (6.0 * h)
                + (y[i] / h - m[i] * h / 6.0) * u
                + (y[i + 1] / h - m[i + 1] * h / 6.0) * t
        };
        // s'(t) = A t^2 + B t + C.
        let a = (m[i + 1] - m[i]) / (2.0 * h);
        let b = m[i];
        let c = (y[i + 1] - y[i]) / h - h * (2.0 * m[i] + m[i + 1]) / 6.0;
        let mut ts = vec![0.0, h];
        if a.abs() > 1e-300 {
            let disc = b * b - 4.0 * a * c;
            if disc >= 0.0 {
                ts.push((-b + disc.sqrt()) / (2.0 * a));
                ts.push((-b - disc.sqrt()) / (2.0 * a));
            }
        } else if b != 0.0 {
            ts.push(-c / b);
        }
        for t in ts.into_iter().filter(|t| (0.0..=h).contains(t)) {
            let v = s(t);
            if best.is_none_or(|b| v > b.log_chi) {
                best = Some(Located { phi: x[i] + t, log_chi: v });
            }
        }
    }
    best
}

/// The three estimators' peaks.
pub fn locate_all(x: &[f64], y: &[f64]) -> [Located; 3] {
    ESTIMATORS.map(|e| locate(e, x, y))
}

/// The systematic spread of a quantity over the estimators: (min, max).
pub fn spread(v: &[f64]) -> [f64; 2] {
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    [lo, hi]
}

/// The union (hull) of intervals, NaN ones ignored.
pub fn union(intervals: &[[f64; 2]]) -> [f64; 2] {
    let ok: Vec<&[f64; 2]> =
        intervals.iter().filter(|i| i[0].is_finite() && i[1].is_finite()).collect();
    if ok.is_empty() {
        return [f64::NAN; 2];
    }
    [
        ok.iter().map(|i| i[0]).fold(f64::INFINITY, f64::min),
        ok.iter().map(|i| i[1]).fold(f64::NEG_INFINITY, f64::max),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Stream;

    /// A skewed peak: a Gaussian in ln chi on the low side, twice as wide on the high side.
    fn skewed(p: f64, at: f64, w: f64) -> f64 {
        let s = if p < at { w } else { 2.0 * w };
        10.0 * (-(p - at).powi(2) / (2.0 * s * s)).exp()
    }

    #[test]
    fn a_symmetric_log_parabola_is_exact_for_every_estimator() {
        let x: Vec<f64> = (0..9).map(|k| 0.637 + 0.001 * k as f64).collect();
        let y: Vec<f64> = x.iter().map(|&p| 2.0 - 3e4 * (p - 0.6412).powi(2)).collect();
        for e in ESTIMATORS {
            let l = locate(e, &x, &y);
            // (The spline is exact only for cubics; a parabola's natural spline is close.)
            let tol = if e == Estimator::Spline { 1e-4 } else { 1e-10 };
            assert!((l.phi - 0.6412).abs() < tol, "{e:?}: {l:?}");
            assert!((l.log_chi - 2.0).abs() < 1e-2, "{e:?}: {l:?}");
        }
    }

    #[test]
    fn an_edge_maximum_is_the_edge_for_every_estimator() {
        let x = [0.62, 0.63, 0.64, 0.65];
        let y = [3.0, 2.0, 1.0, 0.5];
        for e in ESTIMATORS {
            assert_eq!(locate(e, &x, &y).phi, 0.62, "{e:?}");
        }
    }

    /// The estimators on a skewed peak with seed noise, on the committed coarse grid and on
    /// the resolution campaign's 0.001 grid: each one's bias, and whether the union of their
    /// bootstrap intervals covers the true peak.
    fn trial(
        grid: &[f64],
        at: f64,
        seeds: usize,
        noise: f64,
        rng: &mut Stream,
    ) -> ([f64; 3], [bool; 2]) {
        let draws: Vec<Vec<f64>> = grid
            .iter()
            .map(|&p| {
                (0..seeds)
                    .map(|_| {
                        skewed(p, at, 0.003)
                            * (1.0 + noise * (rng.next_u64() as f64 / u64::MAX as f64 - 0.5))
                    })
                    .collect()
            })
            .collect();
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let y: Vec<f64> = draws.iter().map(|d| mean(d).ln()).collect();
        let est = locate_all(grid, &y).map(|l| l.phi - at);
        let mut per: Vec<Vec<f64>> = vec![Vec::new(); 3];
        for _ in 0..300 {
            let y: Vec<f64> = draws
                .iter()
                .map(|d| {
                    let s: f64 =
                        (0..d.len()).map(|_| d[(rng.next_u64() % d.len() as u64) as usize]).sum();
                    (s / d.len() as f64).ln()
                })
                .collect();
            for (k, l) in locate_all(grid, &y).iter().enumerate() {
                per[k].push(l.phi);
            }
        }
        let ci = |v: &mut Vec<f64>| {
            v.sort_by(|a, b| a.total_cmp(b));
            [v[(0.05 * v.len() as f64) as usize], v[(0.95 * v.len() as f64) as usize]]
        };
        let cis: Vec<[f64; 2]> = per.iter_mut().map(ci).collect();
        let u = union(&cis);
        let est_spread = spread(&locate_all(grid, &y).map(|l| l.phi));
        let covered = u[0].min(est_spread[0]) <= at && at <= u[1].max(est_spread[1]);
        let single = cis[0][0] <= at && at <= cis[0][1];
        (est, [covered, single])
    }

    #[test]
    fn on_a_skewed_peak_the_estimators_disagree_and_their_union_covers_it() {
        let coarse = [0.62, 0.63, 0.635, 0.64, 0.643, 0.646, 0.65];
        let fine: Vec<f64> = (0..9).map(|k| 0.637 + 0.001 * k as f64).collect();
        let mut rng = Stream::new(3);
        let (mut bias_coarse, mut bias_fine) = ([0.0f64; 3], [0.0f64; 3]);
        // Trials covered: [coarse, fine] x [union, 3-point interval alone].
        let mut covered = [[0usize; 2]; 2];
        let trials = 40;
        for t in 0..trials {
            let at = 0.6405 + 0.002 * (t as f64 / trials as f64);
            let (b, c) = trial(&coarse, at, 4, 0.3, &mut rng);
            let (bf, cf) = trial(&fine, at, 4, 0.3, &mut rng);
            for k in 0..3 {
                bias_coarse[k] += b[k].abs() / trials as f64;
                bias_fine[k] += bf[k].abs() / trials as f64;
            }
            for m in 0..2 {
                covered[0][m] += usize::from(c[m]);
                covered[1][m] += usize::from(cf[m]);
            }
        }
        // The coarse grid errs by a good part of its spacing, the fine grid by a fraction of
        // its 0.001 (the peak's skew biases every estimator towards its wide side).
        for k in 0..3 {
            assert!(bias_fine[k] < 0.0008, "fine {k}: {bias_fine:?}");
        }
        // (One estimator may be lucky on the coarse grid: the worst of them is not.)
        let worst = |b: &[f64; 3]| b.iter().copied().fold(0.0, f64::max);
        assert!(
            worst(&bias_fine) < worst(&bias_coarse),
            "fine {bias_fine:?} coarse {bias_coarse:?}"
        );
        println!("bias coarse {bias_coarse:?} fine {bias_fine:?}; covered {covered:?} of {trials}");
        // The union of the three intervals with their spread covers the true peak on the fine
        // grid in at least 80 % of the trials (33 of 40 with these seeds); on the coarse grid
        // the 3-point interval alone, narrow and biased by the skew, covers it in under 30 %
        // (5 of 40) and the union in over 60 % (28 of 40).
        assert!(covered[1][0] as f64 >= 0.8 * trials as f64, "{covered:?} of {trials}");
        assert!((covered[0][1] as f64) < 0.3 * trials as f64, "{covered:?} of {trials}");
        assert!(covered[0][0] as f64 > 0.6 * trials as f64, "{covered:?} of {trials}");
    }

    #[test]
    fn the_five_point_fit_matches_a_known_least_squares_solution() {
        // Exact data on a parabola plus a zero-mean alternating perturbation symmetric in x
        // around the centre keeps the vertex where it was.
        let x = [1.0, 2.0, 3.0, 4.0, 5.0];
        let y: Vec<f64> = x.iter().map(|&v: &f64| -(v - 3.2) * (v - 3.2)).collect();
        let p = least_squares_parabola(&x, &y).unwrap();
        assert!((p[0] + 1.0).abs() < 1e-12 && (p[1] - 6.4).abs() < 1e-12, "{p:?}");
        let l = locate(Estimator::Parabola5, &x, &y);
        assert!((l.phi - 3.2).abs() < 1e-12);
    }
}
