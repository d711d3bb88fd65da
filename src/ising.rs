//! The mean-field Ising model of the paper's appendix (docs/model.md §7): m = tanh(beta (J z_c m + h))
//! on the stable branch (sign m = sign h) and chi = dm/dh = beta (1 - m^2) /
//! (1 - beta J z_c (1 - m^2)). Its chi(beta) peak at fixed h is the analogue the paper draws
//! for the Widom line: beta <-> phi, h <-> gammadot, m <-> <sigma>.

use serde::{Deserialize, Serialize};

/// Coordination z_c = 2d = 6 in three dimensions; J = 1.
pub const Z_C: f64 = 6.0;
pub const J: f64 = 1.0;
/// Fields of the appendix figure (docs/model.md §11 A19).
pub const DEFAULT_FIELDS: [f64; 6] = [1e-4, 1e-3, 1e-2, 0.05, 0.1, 0.2];

/// Magnetisation on the stable branch: Newton on g(m) = m - tanh(beta (J z_c m + h)) from
/// m0 = sign(h) (docs/model.md §7).
pub fn magnetization(beta: f64, h: f64) -> f64 {
    let mut m = if h >= 0.0 { 1.0 } else { -1.0 };
    for _ in 0..200 {
        let t = (beta * (J * Z_C * m + h)).tanh();
        let g = m - t;
        let dg = 1.0 - beta * J * Z_C * (1.0 - t * t);
        let step = g / dg;
        m -= step;
        if step.abs() < 1e-15 {
            break;
        }
    }
    m
}

/// chi = dm/dh by implicit differentiation.
pub fn susceptibility(beta: f64, h: f64) -> f64 {
    let m = magnetization(beta, h);
    beta * (1.0 - m * m) / (1.0 - beta * J * Z_C * (1.0 - m * m))
}

/// The chi(beta) maximum at field h on a beta grid.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Peak {
    pub h: f64,
    pub beta_max: f64,
    pub chi_max: f64,
    pub m_at_max: f64,
    /// m at beta_c = 1/(J z_c).
    pub m_at_beta_c: f64,
}

impl std::fmt::Display for Peak {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(
            f,
            "h = {:e}: chi max {:.4} at beta = {:.5} (m = {:.4}); m(beta_c) = {:.4}",
            self.h, self.chi_max, self.beta_max, self.m_at_max, self.m_at_beta_c
        )
    }
}

pub fn peak(h: f64, beta_min: f64, beta_max: f64, dbeta: f64) -> Peak {
    let steps = ((beta_max - beta_min) / dbeta).round() as usize;
    let (mut best_b, mut best) = (beta_min, f64::MIN);
    for k in 0..=steps {
        let b = beta_min + k as f64 * dbeta;
        let c = susceptibility(b, h);
        if c > best {
            best = c;
            best_b = b;
        }
    }
    Peak {
        h,
        beta_max: best_b,
        chi_max: best,
        m_at_max: magnetization(best_b, h),
        m_at_beta_c: magnetization(1.0 / (J * Z_C), h),
    }
}

/// The beta scan of `ising.csv`: 0.05 to 0.4 in steps of 1e-4.
const TABLE_BETAS: (f64, f64, usize) = (0.05, 1e-4, 3500);

/// Write `ising.csv` (h, beta, m, chi over the scan) and `ising_peaks.csv` (the chi peak per
/// field, located on a 1e-5 grid) into `out`; returns the peaks.
pub fn write_tables(fields: &[f64], out: &std::path::Path) -> Result<Vec<Peak>, crate::Error> {
    use crate::io::Table;
    // Refused before anything is written (NaN printed a 309-digit peak position).
    if let Some(h) = fields.iter().find(|h| !(h.is_finite() && **h > 0.0)) {
        return Err(crate::Error::Config(format!("--h {h}: each field must be finite and > 0")));
    }
    std::fs::create_dir_all(out).map_err(|e| crate::Error::io(out, e))?;
    let mut t = Table::open(out.join("ising.csv"), &["h", "beta", "m", "chi"], true, 0)?;
    let (b0, db, steps) = TABLE_BETAS;
    for &h in fields {
        for k in 0..=steps {
            let b = b0 + db * k as f64;
            t.row(&[h, b, magnetization(b, h), susceptibility(b, h)])?;
        }
    }
    t.flush()?;
    let cols = ["h", "beta_max", "chi_max", "m_at_max", "m_at_beta_c"];
    let mut t = Table::open(out.join("ising_peaks.csv"), &cols, true, 0)?;
    let peaks: Vec<Peak> = fields.iter().map(|&h| peak(h, 0.05, 0.4, 1e-5)).collect();
    for p in &peaks {
        t.row(&[p.h, p.beta_max, p.chi_max, p.m_at_max, p.m_at_beta_c])?;
    }
    t.flush()?;
    Ok(peaks)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// docs/model.md §7 table (beta grid step 1e-5): beta at chi max, chi max, m there, m(beta_c).
    const TABLE: [(f64, f64, f64, f64, f64); 6] = [
        (1e-4, 0.16658, 154.6, 0.0236, 0.0368),
        (1e-3, 0.16625, 33.27, 0.0499, 0.0793),
        (1e-2, 0.16473, 7.121, 0.1067, 0.1700),
        (0.05, 0.16101, 2.396, 0.1794, 0.2874),
        (0.1, 0.15769, 1.488, 0.2225, 0.3585),
        (0.2, 0.15246, 0.9172, 0.2737, 0.4445),
    ];

    #[test]
    fn reproduces_the_spec_table() {
        for (h, b, c, m, mc) in TABLE {
            let p = peak(h, 0.05, 0.4, 1e-5);
            assert!((p.beta_max - b).abs() <= 1e-4, "h = {h}: beta_max {} vs {b}", p.beta_max);
            assert!((p.chi_max / c - 1.0).abs() <= 5e-3, "h = {h}: chi_max {} vs {c}", p.chi_max);
            assert!((p.m_at_max - m).abs() <= 5e-4, "h = {h}: m {} vs {m}", p.m_at_max);
            assert!((p.m_at_beta_c - mc).abs() <= 5e-4, "h = {h}: m(beta_c) {}", p.m_at_beta_c);
        }
    }

    #[test]
    fn chi_is_the_finite_difference_of_m() {
        for &h in &DEFAULT_FIELDS {
            for b in [0.1, 0.16, 0.1666, 0.2, 0.3] {
                let dh = 1e-4 * h;
                let fd = (magnetization(b, h + dh) - magnetization(b, h - dh)) / (2.0 * dh);
                let chi = susceptibility(b, h);
                assert!((fd / chi - 1.0).abs() < 1e-6, "h = {h}, beta = {b}: {fd} vs {chi}");
            }
        }
    }

    #[test]
    fn small_field_critical_magnetization() {
        // m(beta_c) = (h/2)^(1/3) for small h.
        let h = 1e-6;
        let m = magnetization(1.0 / 6.0, h);
        assert!((m / (h / 2.0f64).cbrt() - 1.0).abs() < 1e-3);
    }
}
