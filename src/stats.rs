//! Steady-state statistics of one run: time averages over the strain window with block
//! standard errors, and the susceptibilities chi_sigma and chi_z (paper Eq. 2; docs/model.md §6.4).
//!
//! chi = N (S2 - S1^2) / (Q2 - S1^2) with S1 = mean_t x(t), S2 = mean_t x(t)^2 and
//! Q2 = mean_t (1/N) sum_i x_i(t)^2: numerator and denominator differ only in the order of the
//! particle and time averages. Errors: block means for averages, and a delete-one-block
//! jackknife for chi.

use crate::observe::Observables;
use serde::{Deserialize, Serialize};

/// Blocks over the window for error bars.
pub const BLOCKS: usize = 20;

/// The quantities averaged over the window, by name; each is its slot in the [`Block`]
/// arrays (the order is the serialised layout of checkpoints and summaries: never reorder).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantity {
    SigmaEl,
    SigmaDis,
    SigmaKin,
    PressureEl,
    PressureDis,
    PressureKin,
    Energy,
    Z,
}

/// Every [`Quantity`], in slot order.
pub const QUANTITIES: [Quantity; 8] = [
    Quantity::SigmaEl,
    Quantity::SigmaDis,
    Quantity::SigmaKin,
    Quantity::PressureEl,
    Quantity::PressureDis,
    Quantity::PressureKin,
    Quantity::Energy,
    Quantity::Z,
];

impl Quantity {
    /// Its value in an observation.
    pub fn of(self, o: &Observables) -> f64 {
        match self {
            Quantity::SigmaEl => o.sigma_el,
            Quantity::SigmaDis => o.sigma_dis,
            Quantity::SigmaKin => o.sigma_kin,
            Quantity::PressureEl => o.pressure_el,
            Quantity::PressureDis => o.pressure_dis,
            Quantity::PressureKin => o.pressure_kin,
            Quantity::Energy => o.energy,
            Quantity::Z => o.z,
        }
    }

    fn slot(self) -> usize {
        self as usize
    }
}

/// The two susceptibilities: the global quantity and the particle mean square it is
/// normalised by.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Susceptibility {
    Sigma,
    Z,
}

impl Susceptibility {
    fn quantity(self) -> Quantity {
        match self {
            Susceptibility::Sigma => Quantity::SigmaEl,
            Susceptibility::Z => Quantity::Z,
        }
    }

    fn local(self, b: &Block) -> f64 {
        match self {
            Susceptibility::Sigma => b.local_sigma,
            Susceptibility::Z => b.local_z,
        }
    }
}

/// Sums over the samples of one block.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Block {
    pub n: u64,
    pub sum: [f64; 8],
    pub sum_sq: [f64; 8],
    /// sum_t (1/N) sum_i sigma_i^2 and the same for z_i.
    pub local_sigma: f64,
    pub local_z: f64,
}

impl Block {
    fn merge(&mut self, o: &Block) {
        self.n += o.n;
        for k in 0..8 {
            self.sum[k] += o.sum[k];
            self.sum_sq[k] += o.sum_sq[k];
        }
        self.local_sigma += o.local_sigma;
        self.local_z += o.local_z;
    }

    /// Merge another block's sums into this one.
    pub fn absorb(&mut self, o: &Block) {
        self.merge(o);
    }

    /// chi_sigma and chi_z of the samples summed here.
    pub fn chis(&self, n_particles: usize) -> (f64, f64) {
        (self.chi(n_particles, Susceptibility::Sigma), self.chi(n_particles, Susceptibility::Z))
    }

    /// The mean of `q` over the samples summed here.
    pub fn mean(&self, q: Quantity) -> f64 {
        self.sum[q.slot()] / self.n as f64
    }

    fn chi(&self, n_particles: usize, c: Susceptibility) -> f64 {
        let (t, k) = (self.n as f64, c.quantity().slot());
        susceptibility(n_particles, self.sum[k] / t, self.sum_sq[k] / t, c.local(self) / t)
    }
}

/// chi = N (S2 - S1^2) / (Q2 - S1^2) (paper Eq. 2).
pub fn susceptibility(n_particles: usize, s1: f64, s2: f64, q2: f64) -> f64 {
    n_particles as f64 * (s2 - s1 * s1) / (q2 - s1 * s1)
}

/// chi from a sampled global series x(t) and the particle mean square (1/N) sum_i x_i(t)^2.
pub fn susceptibility_of_series(n_particles: usize, x: &[f64], local_sq: &[f64]) -> f64 {
    let t = x.len() as f64;
    let s1 = x.iter().sum::<f64>() / t;
    let s2 = x.iter().map(|v| v * v).sum::<f64>() / t;
    let q2 = local_sq.iter().sum::<f64>() / t;
    susceptibility(n_particles, s1, s2, q2)
}

/// A value with its standard error.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    pub mean: f64,
    pub se: f64,
}

impl Estimate {
    /// Mean over independent samples and its standard error sd / sqrt(n) (NaN for one sample).
    pub fn of_samples(v: &[f64]) -> Self {
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
        Estimate { mean, se: (var / n).sqrt() }
    }

    /// "mean ± se" to `digits` decimals; a missing error (one sample) is said, not printed
    /// as NaN.
    pub fn show(&self, digits: usize) -> String {
        if self.se.is_finite() {
            format!("{:.*} ± {:.*}", digits, self.mean, digits, self.se)
        } else {
            format!("{:.*} (one sample: no error)", digits, self.mean)
        }
    }
}

/// Accumulates samples inside the window lo < gamma <= hi.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WindowStats {
    pub lo: f64,
    pub hi: f64,
    pub n_particles: usize,
    pub blocks: Vec<Block>,
}

/// Summary of a window: means with errors and the two susceptibilities.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WindowSummary {
    pub samples: u64,
    pub sigma_el: Estimate,
    pub sigma_dis: Estimate,
    pub sigma_kin: Estimate,
    pub pressure_el: Estimate,
    pub pressure_dis: Estimate,
    pub pressure_kin: Estimate,
    pub energy: Estimate,
    pub z: Estimate,
    pub chi_sigma: Estimate,
    pub chi_z: Estimate,
}

impl WindowStats {
    pub fn new(lo: f64, hi: f64, n_particles: usize) -> Self {
        Self { lo, hi, n_particles, blocks: vec![Block::default(); BLOCKS] }
    }

    pub fn contains(&self, strain: f64) -> bool {
        strain > self.lo && strain <= self.hi
    }

    /// Add a sample if its strain lies in the window.
    pub fn add(&mut self, o: &Observables) {
        if !self.contains(o.strain) {
            return;
        }
        let b = (((o.strain - self.lo) / (self.hi - self.lo)) * BLOCKS as f64) as usize;
        let blk = &mut self.blocks[b.min(BLOCKS - 1)];
        blk.n += 1;
        for q in QUANTITIES {
            let x = q.of(o);
            blk.sum[q.slot()] += x;
            blk.sum_sq[q.slot()] += x * x;
        }
        blk.local_sigma += o.sigma_local_sq;
        blk.local_z += o.z_local_sq;
    }

    /// All blocks merged: the window's raw moments (for pooling over samples).
    pub fn totals(&self) -> Block {
        self.total(None)
    }

    fn total(&self, skip: Option<usize>) -> Block {
        let mut t = Block::default();
        for (b, blk) in self.blocks.iter().enumerate() {
            if Some(b) != skip {
                t.merge(blk);
            }
        }
        t
    }

    pub fn summary(&self) -> WindowSummary {
        let total = self.total(None);
        let filled: Vec<usize> = (0..BLOCKS).filter(|&b| self.blocks[b].n > 0).collect();
        let nb = filled.len() as f64;
        let mean_of = |q: Quantity| {
            let mean = total.mean(q);
            let ms: Vec<f64> = filled.iter().map(|&b| self.blocks[b].mean(q)).collect();
            let bm = ms.iter().sum::<f64>() / nb;
            let var = ms.iter().map(|m| (m - bm) * (m - bm)).sum::<f64>() / (nb - 1.0);
            Estimate { mean, se: (var / nb).sqrt() }
        };
        let chi_of = |c: Susceptibility| {
            let n = self.n_particles;
            let full = total.chi(n, c);
            let jk: Vec<f64> = filled.iter().map(|&b| self.total(Some(b)).chi(n, c)).collect();
            let jm = jk.iter().sum::<f64>() / nb;
            let var = (nb - 1.0) / nb * jk.iter().map(|c| (c - jm) * (c - jm)).sum::<f64>();
            Estimate { mean: full, se: var.sqrt() }
        };
        WindowSummary {
            samples: total.n,
            sigma_el: mean_of(Quantity::SigmaEl),
            sigma_dis: mean_of(Quantity::SigmaDis),
            sigma_kin: mean_of(Quantity::SigmaKin),
            pressure_el: mean_of(Quantity::PressureEl),
            pressure_dis: mean_of(Quantity::PressureDis),
            pressure_kin: mean_of(Quantity::PressureKin),
            energy: mean_of(Quantity::Energy),
            z: mean_of(Quantity::Z),
            chi_sigma: chi_of(Susceptibility::Sigma),
            chi_z: chi_of(Susceptibility::Z),
        }
    }
}

/// Block sums over the steady-state window of phi, the total shear stress and the total
/// pressure, from which mu = <sigma> / <P> and I follow with block errors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PistonWindow {
    pub lo: f64,
    pub hi: f64,
    /// Per block: samples, sum phi, sum sigma, sum P.
    pub blocks: Vec<(u64, [f64; 3])>,
}

/// The window's constant-pressure observables (`summary.json`, `constant_pressure`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PistonSummary {
    pub target_pressure: f64,
    pub barostat_mass: f64,
    /// The box period estimated with [`crate::barostat::bulk_modulus_estimate`] (t0).
    pub period_estimate: f64,
    pub pressure: Estimate,
    pub phi: Estimate,
    pub mu: Estimate,
    pub inertial_number: Estimate,
}

impl PistonWindow {
    pub fn new([lo, hi]: [f64; 2]) -> Self {
        Self { lo, hi, blocks: vec![(0, [0.0; 3]); BLOCKS] }
    }

    /// Add an observation (strain measured from the run's start) if it lies in the window.
    pub fn add(&mut self, o: &Observables) {
        if !(o.strain > self.lo && o.strain <= self.hi) {
            return;
        }
        let b = (((o.strain - self.lo) / (self.hi - self.lo)) * BLOCKS as f64) as usize;
        let (n, s) = &mut self.blocks[b.min(BLOCKS - 1)];
        *n += 1;
        s[0] += o.phi;
        s[1] += o.sigma_el + o.sigma_dis + o.sigma_kin;
        s[2] += crate::barostat::Piston::pressure_of(o);
    }

    /// Means over the window with the spread of the block values as their error.
    pub fn summary(
        &self,
        piston: &crate::barostat::Piston,
        rate: f64,
        l: f64,
        k_bulk: f64,
    ) -> PistonSummary {
        let filled: Vec<&(u64, [f64; 3])> = self.blocks.iter().filter(|b| b.0 > 0).collect();
        let total = filled.iter().fold((0u64, [0.0; 3]), |(n, a), (m, b)| {
            (n + m, [a[0] + b[0], a[1] + b[1], a[2] + b[2]])
        });
        let of = |f: &dyn Fn(u64, &[f64; 3]) -> f64| {
            let blocks: Vec<f64> = filled.iter().map(|(n, s)| f(*n, s)).collect();
            let mut e = Estimate::of_samples(&blocks);
            e.mean = f(total.0, &total.1);
            e
        };
        PistonSummary {
            target_pressure: piston.settings.pressure,
            barostat_mass: piston.mass,
            period_estimate: crate::barostat::period(piston.mass, l, k_bulk),
            pressure: of(&|n, s| s[2] / n as f64),
            phi: of(&|n, s| s[0] / n as f64),
            mu: of(&|_, s| s[1] / s[2]),
            inertial_number: of(&|n, s| piston.inertial_number(rate, s[2] / n as f64)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_sample_has_no_error_to_print() {
        assert_eq!(Estimate::of_samples(&[1.0, 3.0]).show(2), "2.00 ± 1.00");
        assert_eq!(Estimate::of_samples(&[0.5]).show(3), "0.500 (one sample: no error)");
    }

    #[test]
    fn independent_particles_give_chi_one() {
        // x_i(t) iid with mean mu and variance s^2: Var_t(x) = s^2 / N and
        // Q2 - S1^2 = s^2, so chi = 1. Deterministic LCG noise, N = 50, T = 20000.
        let n = 50;
        let mut seed = 12345u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let (mut xs, mut qs) = (Vec::new(), Vec::new());
        for _ in 0..20000 {
            let xi: Vec<f64> = (0..n).map(|_| 2.0 + next()).collect();
            xs.push(xi.iter().sum::<f64>() / n as f64);
            qs.push(xi.iter().map(|v| v * v).sum::<f64>() / n as f64);
        }
        let chi = susceptibility_of_series(n, &xs, &qs);
        assert!((chi - 1.0).abs() < 0.05, "chi = {chi}");
    }

    /// R realisations of an AR(1) series x_t = a x_(t-1) + u_t (u uniform on [-1/2, 1/2]) of
    /// T samples through a window: per realisation (the mean of x, its block error, chi_sigma,
    /// its jackknife error), with the particle mean square x^2 + 1.
    fn ar1_windows(a: f64, r: usize, t: usize) -> Vec<[f64; 4]> {
        let mut seed = 987654321u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        (0..r)
            .map(|_| {
                let mut w = WindowStats::new(0.0, 1.0, 100);
                // Start in the stationary state: burn in 50 correlation times.
                let mut x = 0.0;
                for _ in 0..1000 {
                    x = a * x + next();
                }
                for k in 0..t {
                    x = a * x + next();
                    let o = Observables {
                        strain: (k + 1) as f64 / t as f64,
                        sigma_el: x,
                        sigma_local_sq: x * x + 1.0,
                        ..Default::default()
                    };
                    w.add(&o);
                }
                let s = w.summary();
                [s.sigma_el.mean, s.sigma_el.se, s.chi_sigma.mean, s.chi_sigma.se]
            })
            .collect()
    }

    /// Mean and variance (n - 1) of `v`.
    fn mean_var(v: &[f64]) -> (f64, f64) {
        let n = v.len() as f64;
        let m = v.iter().sum::<f64>() / n;
        (m, v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0))
    }

    #[test]
    fn block_and_jackknife_errors_match_a_correlated_series_within_their_uncertainty() {
        // a = 0.9: integrated correlation time tau = (1 + a) / (1 - a) = 19 samples, so errors
        // that ignored the correlation would be sqrt(19) = 4.4x too small. T = 20000 gives
        // blocks of 1000 samples (bias of the block variance about tau / 1000 = 2 %).
        let (a, r, t) = (0.9, 400, 20_000);
        let w = ar1_windows(a, r, t);
        let col = |c: usize| w.iter().map(|x| x[c]).collect::<Vec<f64>>();
        // The mean: exact variance of the mean of a stationary AR(1) series, to O(tau / T).
        let var_x = (1.0 / 12.0) / (1.0 - a * a);
        let tau = (1.0 + a) / (1.0 - a);
        let exact = var_x * tau / t as f64;
        let (_, spread) = mean_var(&col(0));
        let se2: Vec<f64> = col(1).iter().map(|s| s * s).collect();
        let (m_se2, v_se2) = mean_var(&se2);
        // The realisations' own spread agrees with the formula (the generator is right)...
        let sigma_spread = (2.0 / (r as f64 - 1.0)).sqrt();
        assert!((spread / exact - 1.0).abs() < 4.0 * sigma_spread, "{spread} vs {exact}");
        // ...and so does the mean squared block error, within 4 of its own standard errors
        // and the block bias.
        let sigma_blocks = (v_se2 / r as f64).sqrt() / m_se2;
        let bias = tau / (t / BLOCKS) as f64;
        let ratio = m_se2 / exact;
        assert!((ratio - 1.0).abs() < 4.0 * sigma_blocks + 2.0 * bias, "block: {ratio}");
        // chi's jackknife error against the spread of chi over the realisations.
        let (_, chi_spread) = mean_var(&col(2));
        let jk2: Vec<f64> = col(3).iter().map(|s| s * s).collect();
        let (m_jk2, v_jk2) = mean_var(&jk2);
        let ratio = m_jk2 / chi_spread;
        let sigma = ((v_jk2 / r as f64).sqrt() / m_jk2).hypot(sigma_spread);
        assert!((ratio - 1.0).abs() < 4.0 * sigma + 2.0 * bias, "jackknife: {ratio} +- {sigma}");
    }

    #[test]
    fn coherent_signal_gives_chi_n() {
        // Every particle carries the same fluctuating value: Var_t(x) = Q2 - S1^2, chi = N.
        let n = 100;
        let xs: Vec<f64> = (0..1000).map(|t| 1.0 + (t as f64 * 0.37).sin()).collect();
        let qs: Vec<f64> = xs.iter().map(|x| x * x).collect();
        let chi = susceptibility_of_series(n, &xs, &qs);
        assert!((chi - n as f64).abs() < 1e-9 * n as f64, "chi = {chi}");
    }
}
