//! Least-squares fits: weighted straight lines and a small Levenberg-Marquardt (Marquardt 1963)
//! with a central-difference Jacobian, and the Herschel-Bulkley law
//! sigma = sigma_Y + A gammadot^n built on them (docs/model.md §6.5). Parameter errors are the square
//! roots of the diagonal of (J^T W J)^-1 with W = 1/se^2 (the data's own standard errors).

// Dense little matrices read best with explicit indices.
#![allow(clippy::needless_range_loop)]

use serde::{Deserialize, Serialize};

/// Result of a fit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fit {
    pub params: Vec<f64>,
    pub errors: Vec<f64>,
    pub chi2: f64,
    pub dof: usize,
    /// data - model at each point.
    pub residuals: Vec<f64>,
    pub iterations: usize,
}

/// Solve the small symmetric positive system A x = b by Gaussian elimination with partial
/// pivoting; None if singular.
fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        if a[p][c].abs() < 1e-300 {
            return None;
        }
        a.swap(c, p);
        b.swap(c, p);
        for r in c + 1..n {
            let f = a[r][c] / a[c][c];
            for k in c..n {
                a[r][k] -= f * a[c][k];
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|k| a[r][k] * x[k]).sum();
        x[r] = (b[r] - s) / a[r][r];
    }
    Some(x)
}

fn inverse(a: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let n = a.len();
    let cols: Option<Vec<Vec<f64>>> = (0..n)
        .map(|c| solve(a.to_vec(), (0..n).map(|r| if r == c { 1.0 } else { 0.0 }).collect()))
        .collect();
    let cols = cols?;
    Some((0..n).map(|r| (0..n).map(|c| cols[c][r]).collect()).collect())
}

/// Minimise sum ((y - f(x; p)) / sigma)^2 from `p0`.
pub fn levenberg_marquardt(
    f: impl Fn(f64, &[f64]) -> f64,
    x: &[f64],
    y: &[f64],
    sigma: &[f64],
    p0: &[f64],
    max_iter: usize,
) -> Option<Fit> {
    let m = p0.len();
    let chi2 = |p: &[f64]| -> f64 {
        x.iter().zip(y).zip(sigma).map(|((&xi, &yi), &si)| ((yi - f(xi, p)) / si).powi(2)).sum()
    };
    let jacobian = |p: &[f64]| -> Vec<Vec<f64>> {
        x.iter()
            .map(|&xi| {
                (0..m)
                    .map(|k| {
                        let h = 1e-7 * p[k].abs().max(1e-7);
                        let (mut a, mut b) = (p.to_vec(), p.to_vec());
                        a[k] += h;
                        b[k] -= h;
                        (f(xi, &a) - f(xi, &b)) / (2.0 * h)
                    })
                    .collect()
            })
            .collect()
    };
    let normal = |p: &[f64]| {
        let j = jacobian(p);
        let mut jtj = vec![vec![0.0; m]; m];
        let mut jtr = vec![0.0; m];
        for (i, row) in j.iter().enumerate() {
            let w = 1.0 / (sigma[i] * sigma[i]);
            let r = y[i] - f(x[i], p);
            for a in 0..m {
                jtr[a] += w * row[a] * r;
                for b in 0..m {
                    jtj[a][b] += w * row[a] * row[b];
                }
            }
        }
        (jtj, jtr)
    };
    let mut p = p0.to_vec();
    let mut c = chi2(&p);
    let mut lambda = 1e-3;
    let mut it = 0;
    while it < max_iter {
        it += 1;
        let (jtj, jtr) = normal(&p);
        let mut a = jtj.clone();
        for k in 0..m {
            a[k][k] *= 1.0 + lambda;
        }
        let step = solve(a, jtr)?;
        let trial: Vec<f64> = p.iter().zip(&step).map(|(a, b)| a + b).collect();
        let ct = chi2(&trial);
        if ct.is_finite() && ct <= c {
            let converged = (c - ct) <= 1e-12 * c.max(1e-300);
            p = trial;
            c = ct;
            lambda = (lambda / 10.0).max(1e-12);
            if converged {
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e12 {
                break;
            }
        }
    }
    let (jtj, _) = normal(&p);
    let cov = inverse(&jtj)?;
    Some(Fit {
        errors: (0..m).map(|k| cov[k][k].max(0.0).sqrt()).collect(),
        residuals: x.iter().zip(y).map(|(&xi, &yi)| yi - f(xi, &p)).collect(),
        params: p,
        chi2: c,
        dof: x.len().saturating_sub(m),
        iterations: it,
    })
}

/// Herschel-Bulkley fit results: sigma_Y, A, n with errors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HerschelBulkley {
    pub sigma_y: f64,
    pub sigma_y_err: f64,
    pub a: f64,
    pub a_err: f64,
    pub n: f64,
    pub n_err: f64,
    pub chi2: f64,
    pub dof: usize,
    /// Rates used and the residuals sigma - model there.
    pub rates: Vec<f64>,
    pub residuals: Vec<f64>,
    /// True when sigma_Y was held fixed (to the AQS value).
    pub sigma_y_fixed: bool,
}

/// sigma_Y fixed: fit log(sigma - sigma_Y) = log A + n log gammadot over the rates where
/// sigma - sigma_Y exceeds twice its error (docs/model.md §6.5), weights from the propagated errors.
pub fn herschel_bulkley_fixed(
    rates: &[f64],
    sigma: &[f64],
    se: &[f64],
    sigma_y: f64,
    sigma_y_err: f64,
) -> Option<HerschelBulkley> {
    let keep: Vec<usize> = (0..rates.len())
        .filter(|&i| sigma[i] - sigma_y > 2.0 * se[i].hypot(sigma_y_err).max(f64::MIN_POSITIVE))
        .collect();
    if keep.len() < 2 {
        return None;
    }
    let x: Vec<f64> = keep.iter().map(|&i| rates[i].ln()).collect();
    let y: Vec<f64> = keep.iter().map(|&i| (sigma[i] - sigma_y).ln()).collect();
    let s: Vec<f64> =
        keep.iter().map(|&i| se[i].hypot(sigma_y_err).max(1e-300) / (sigma[i] - sigma_y)).collect();
    let fit = levenberg_marquardt(|x, p| p[0] + p[1] * x, &x, &y, &s, &[y[0], 0.5], 100)?;
    let a = fit.params[0].exp();
    let used: Vec<f64> = keep.iter().map(|&i| rates[i]).collect();
    Some(HerschelBulkley {
        sigma_y,
        sigma_y_err,
        a,
        a_err: a * fit.errors[0],
        n: fit.params[1],
        n_err: fit.errors[1],
        chi2: fit.chi2,
        dof: fit.dof,
        residuals: keep
            .iter()
            .map(|&i| sigma[i] - (sigma_y + a * rates[i].powf(fit.params[1])))
            .collect(),
        rates: used,
        sigma_y_fixed: true,
    })
}

/// All three parameters free: LM on sigma = sigma_Y + exp(lnA) gammadot^n.
pub fn herschel_bulkley_free(
    rates: &[f64],
    sigma: &[f64],
    se: &[f64],
    guess_sigma_y: f64,
) -> Option<HerschelBulkley> {
    if rates.len() < 4 {
        return None;
    }
    // Start from the fixed fit about the guess (or a plain power law).
    let start = herschel_bulkley_fixed(rates, sigma, se, guess_sigma_y, 0.0)
        .map(|h| vec![guess_sigma_y, h.a.ln(), h.n])
        .unwrap_or(vec![0.0, sigma[0].ln() - 0.5 * rates[0].ln(), 0.5]);
    let model = |g: f64, p: &[f64]| p[0] + p[1].exp() * g.powf(p[2]);
    let fit = levenberg_marquardt(model, rates, sigma, se, &start, 500)?;
    let a = fit.params[1].exp();
    Some(HerschelBulkley {
        sigma_y: fit.params[0],
        sigma_y_err: fit.errors[0],
        a,
        a_err: a * fit.errors[1],
        n: fit.params[2],
        n_err: fit.errors[2],
        chi2: fit.chi2,
        dof: fit.dof,
        residuals: fit.residuals,
        rates: rates.to_vec(),
        sigma_y_fixed: false,
    })
}

/// Least-squares slope of log y against log x (a power law's exponent), with its standard
/// error (NaN with two points); None with fewer than two positive points.
pub fn log_slope(pts: &[(f64, f64)]) -> Option<(f64, f64)> {
    let v: Vec<(f64, f64)> =
        pts.iter().filter(|p| p.1 > 0.0).map(|p| (p.0.log10(), p.1.log10())).collect();
    if v.len() < 2 {
        return None;
    }
    let n = v.len() as f64;
    let (mx, my) = (v.iter().map(|p| p.0).sum::<f64>() / n, v.iter().map(|p| p.1).sum::<f64>() / n);
    let sxx: f64 = v.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let b = v.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>() / sxx;
    let res: f64 = v.iter().map(|p| (p.1 - my - b * (p.0 - mx)).powi(2)).sum();
    let se = if v.len() > 2 { (res / (n - 2.0) / sxx).sqrt() } else { f64::NAN };
    Some((b, se))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Stream;

    /// Gaussian noise by Box-Muller from our stream.
    fn gauss(rng: &mut Stream) -> f64 {
        let u = rng.uniform().max(1e-300);
        let v = rng.uniform();
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }

    fn synthetic(seed: u64, rel: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        // sigma_Y = 1e-4, A = 3e-2, n = 0.62 (the paper's exponent) over 1e-7..1e-2.
        let mut rng = Stream::new(seed);
        let rates: Vec<f64> = (0..11).map(|k| 10f64.powf(-7.0 + 0.5 * k as f64)).collect();
        let truth: Vec<f64> = rates.iter().map(|g| 1e-4 + 3e-2 * g.powf(0.62)).collect();
        let se: Vec<f64> = truth.iter().map(|s| rel * s).collect();
        let sigma = truth.iter().zip(&se).map(|(t, e)| t + e * gauss(&mut rng)).collect();
        (rates, sigma, se)
    }

    #[test]
    fn straight_line_is_exact_on_exact_data() {
        let x = [0.0, 1.0, 2.0, 3.0];
        let y: Vec<f64> = x.iter().map(|x| 2.0 - 0.5 * x).collect();
        let f = levenberg_marquardt(|x, p| p[0] + p[1] * x, &x, &y, &[1.0; 4], &[0.0, 0.0], 50)
            .unwrap();
        assert!((f.params[0] - 2.0).abs() < 1e-9 && (f.params[1] + 0.5).abs() < 1e-9);
    }

    #[test]
    fn herschel_bulkley_recovers_known_parameters_within_errors() {
        // Over 20 noisy data sets the fitted n lies within 3 stated errors of 0.62 every time,
        // and within 1 error about two thirds of the time (a calibrated error bar).
        let mut within1 = 0;
        for seed in 0..20 {
            let (rates, sigma, se) = synthetic(seed, 0.02);
            let fixed = herschel_bulkley_fixed(&rates, &sigma, &se, 1e-4, 0.0).unwrap();
            assert!(
                (fixed.n - 0.62).abs() < 3.0 * fixed.n_err,
                "fixed: n = {} ± {}",
                fixed.n,
                fixed.n_err
            );
            assert!((fixed.a - 3e-2).abs() < 3.0 * fixed.a_err);
            if (fixed.n - 0.62).abs() < fixed.n_err {
                within1 += 1;
            }
            let free = herschel_bulkley_free(&rates, &sigma, &se, 0.8e-4).unwrap();
            assert!(
                (free.n - 0.62).abs() < 3.0 * free.n_err,
                "free: n = {} ± {}",
                free.n,
                free.n_err
            );
            assert!((free.sigma_y - 1e-4).abs() < 3.0 * free.sigma_y_err);
        }
        assert!((8..=19).contains(&within1), "{within1}/20 within one error");
    }
}
