//! The size distribution of the mixture and the particle masses (docs/model.md §1.1).
//!
//! By default the paper's 50:50 mixture of diameters d and 1.4 d (O'Hern et al., PRE 68,
//! 011306 (2003)) with equal masses, in today's bits. `[system]` also takes any bidisperse
//! ratio and number fraction, and continuous distributions of a given polydispersity
//! delta = std(d) / mean(d) (physics spec §16; Desmond & Weeks, PRE 90, 022204 (2014)):
//! uniform, or log-normal. A continuous mixture's length unit is its mean diameter.
//! Its diameters are drawn from the packing's seeded stream after the positions, so a seed
//! places the particles at the same fractional coordinates whatever the sizes.

use crate::rng::Stream;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// The paper's diameter ratio, large / small (docs/model.md §1).
pub const DEFAULT_SIZE_RATIO: f64 = crate::state::LARGE_DIAMETER / crate::state::SMALL_DIAMETER;
/// The paper's number fraction of small particles.
pub const DEFAULT_SMALL_FRACTION: f64 = 0.5;
/// A uniform distribution on [1 - a, 1 + a] has delta = a / sqrt(3); a < 1 keeps d > 0.
pub const UNIFORM_MAX_POLYDISPERSITY: f64 = 0.577_350_269_189_625_7;
/// Log-normal polydispersities above this give a few particles many times the mean size,
/// for which no neighbour grid pays (and which no experiment on emulsions reports).
pub const LOGNORMAL_MAX_POLYDISPERSITY: f64 = 0.5;

/// The family of the size distribution (`system.sizes`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Distribution {
    /// Two sizes, 1 and `size_ratio`, in the number fraction `small_fraction` : rest.
    #[default]
    Bidisperse,
    /// d uniform on [1 - sqrt(3) delta, 1 + sqrt(3) delta].
    Uniform,
    /// ln d normal with variance s^2 = ln(1 + delta^2) and mean -s^2/2, so that <d> = 1.
    Lognormal,
}

impl Distribution {
    pub fn is_bidisperse(&self) -> bool {
        *self == Distribution::Bidisperse
    }
}

/// How particle masses follow from sizes (`system.masses`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Masses {
    /// Every particle has mass `system.mass` (the paper).
    #[default]
    Equal,
    /// m_i = system.mass * v_i / <v>: a uniform mass density whose mean mass is `system.mass`.
    Volume,
}

impl Masses {
    pub fn is_equal(&self) -> bool {
        *self == Masses::Equal
    }
}

/// A size distribution with its parameters, as `[system]` gives it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sizes {
    pub distribution: Distribution,
    pub ratio: f64,
    pub small_fraction: f64,
    pub delta: f64,
    /// The dimension the particles fill (`system.dimension`): 3 for spheres, 2 for disks,
    /// whose measure is the area pi d^2 / 4 (docs/model.md §16).
    pub dimension: u8,
}

impl Sizes {
    /// The paper's 50:50 mixture of d and 1.4 d.
    pub fn paper() -> Self {
        Self {
            distribution: Distribution::Bidisperse,
            ratio: DEFAULT_SIZE_RATIO,
            small_fraction: DEFAULT_SMALL_FRACTION,
            delta: 0.0,
            dimension: crate::space::DEFAULT_DIMENSION,
        }
    }

    /// The paper's mixture as disks in the plane (docs/model.md §16).
    pub fn paper_2d() -> Self {
        Self { dimension: 2, ..Self::paper() }
    }

    fn planar(&self) -> bool {
        self.dimension == 2
    }

    /// The measure of a particle of diameter d: the volume pi d^3 / 6, or the area pi d^2 / 4.
    pub fn measure(&self, d: f64) -> f64 {
        if self.planar() {
            PI / 4.0 * d * d
        } else {
            PI / 6.0 * d * d * d
        }
    }

    /// Whether particle `id` of a bidisperse mixture is small: the small ones are spread
    /// evenly over the ids, id i small when ceil((i + 1) f) > ceil(i f). At f = 1/2 that is
    /// every even id, the paper mixture's rule (`state::radius_of`).
    pub fn is_small(&self, id: usize) -> bool {
        let f = self.small_fraction;
        ((id + 1) as f64 * f).ceil() > (id as f64 * f).ceil()
    }

    /// The n diameters in id order; a continuous distribution draws them from `rng`.
    pub fn diameters(&self, n: usize, rng: &mut Stream) -> Vec<f64> {
        match self.distribution {
            Distribution::Bidisperse => (0..n)
                .map(|i| if self.is_small(i) { crate::state::SMALL_DIAMETER } else { self.ratio })
                .collect(),
            Distribution::Uniform => {
                let a = 3f64.sqrt() * self.delta;
                (0..n).map(|_| 1.0 + a * rng.symmetric()).collect()
            }
            Distribution::Lognormal => {
                let s = (1.0 + self.delta * self.delta).ln().sqrt();
                (0..n).map(|_| (s * standard_normal(rng) - 0.5 * s * s).exp()).collect()
            }
        }
    }

    /// The n diameters the random packing of `seed` gets (`prepare::random_packing_of`): drawn
    /// from its stream after its d N fractional coordinates, so that a config can be checked
    /// against the very sizes it will run with.
    pub fn packing_diameters(&self, n: usize, seed: u64) -> Vec<f64> {
        let mut rng = Stream::new(seed);
        if !self.distribution.is_bidisperse() {
            for _ in 0..self.dimension as usize * n {
                rng.uniform();
            }
        }
        self.diameters(n, &mut rng)
    }

    /// The edge of the cubic box that holds particles of these diameters at volume fraction
    /// phi, from the actual radii: V = sum_i (pi/6) d_i^3 = N <v>; in 2D the square's edge at
    /// area fraction phi, A = sum_i (pi/4) d_i^2 (docs/model.md §16).
    pub fn box_length(&self, diameters: &[f64], phi: f64) -> f64 {
        let n = diameters.len();
        if self.planar() {
            let area: f64 = match self.distribution {
                // N pi (x_s 2 d^2 + x_l 2 (r d)^2) / 8: the spec's N pi (d1^2 + d2^2) / 8 at 50:50.
                Distribution::Bidisperse => {
                    let (ws, wl) = self.weights(n);
                    n as f64 * (PI / 8.0 * (ws * 1.0 + wl * (self.ratio * self.ratio)))
                }
                _ => diameters.iter().map(|&d| self.measure(d)).sum(),
            };
            return (area / phi).sqrt();
        }
        let volume = match self.distribution {
            // The paper's form, N (pi/12)(x_s 2 d^3 + x_l 2 (1.4 d)^3) with the number
            // fractions x: at 50:50 both weights are exactly 1, which keeps today's bits.
            Distribution::Bidisperse => {
                let (ws, wl) = self.weights(n);
                let r = self.ratio;
                n as f64 * (PI / 12.0 * (ws * 1.0 + wl * (r * r * r)))
            }
            _ => diameters.iter().map(|d| PI / 6.0 * d * d * d).sum(),
        };
        (volume / phi).cbrt()
    }

    /// Twice the number fractions of small and large particles among n.
    fn weights(&self, n: usize) -> (f64, f64) {
        let small = (0..n).filter(|&i| self.is_small(i)).count();
        (2.0 * small as f64 / n as f64, 2.0 * (n - small) as f64 / n as f64)
    }

    /// The mean particle volume <v> (area in 2D) the distribution would have over many draws,
    /// and the range of diameters it gives (the bounds of the uniform, the 1e-9 and 1 - 1e-9
    /// quantiles of the log-normal): the bounds for a start read from a file.
    pub fn expected_volume_and_range(&self) -> (f64, f64, f64) {
        let c = self.measure(1.0);
        let planar = self.planar();
        match self.distribution {
            Distribution::Bidisperse => {
                let f = self.small_fraction;
                let r = self.ratio;
                let large = if f < 1.0 { r } else { 1.0 };
                // (3D in the association of every run so far.)
                let mean = if planar { f + (1.0 - f) * (r * r) } else { f + (1.0 - f) * r * r * r };
                (c * mean, 1.0, large)
            }
            Distribution::Uniform => {
                let a = 3f64.sqrt() * self.delta;
                // <d^3> = 1 + a^2, <d^2> = 1 + a^2 / 3 on [1 - a, 1 + a].
                (c * (1.0 + if planar { a * a / 3.0 } else { a * a }), 1.0 - a, 1.0 + a)
            }
            Distribution::Lognormal => {
                let s2 = (1.0 + self.delta * self.delta).ln();
                let s = s2.sqrt();
                // <d^k> = exp(k mu + k^2 s^2 / 2) with mu = -s^2 / 2: exp(3 s^2) for k = 3,
                // exp(s^2) for k = 2; |z| = 6 is the 1e-9 tail.
                let q = |z: f64| (z * s - 0.5 * s2).exp();
                (c * (if planar { s2 } else { 3.0 * s2 }).exp(), q(-6.0), q(6.0))
            }
        }
    }
}

/// The particle masses of `rule` for these radii: empty for equal masses (the integrator
/// then uses the one mass m), else m_i = m v_i / <v> (v_i the area in 2D).
pub fn masses(rule: Masses, mass: f64, radius: &[f64], dimension: u8) -> Vec<f64> {
    match rule {
        Masses::Equal => Vec::new(),
        Masses::Volume => {
            let n = radius.len() as f64;
            if dimension == 2 {
                let mean = radius.iter().map(|r| r * r).sum::<f64>() / n;
                return radius.iter().map(|r| mass * r * r / mean).collect();
            }
            let mean = radius.iter().map(|r| r * r * r).sum::<f64>() / n;
            radius.iter().map(|r| mass * r * r * r / mean).collect()
        }
    }
}

/// A standard normal deviate by the Box-Muller transform, our own so that a seed's sizes
/// never change with a crate upgrade (like the uniform sampler of `rng`).
fn standard_normal(rng: &mut Stream) -> f64 {
    // 1 - u lies in (0, 1], so the logarithm is finite.
    let u1 = 1.0 - rng.uniform();
    let u2 = rng.uniform();
    (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mean_std(d: &[f64]) -> (f64, f64) {
        let n = d.len() as f64;
        let m = d.iter().sum::<f64>() / n;
        let v = d.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n;
        (m, v.sqrt())
    }

    #[test]
    fn paper_mixture_is_even_small_odd_large() {
        let s = Sizes::paper();
        let d = s.diameters(10, &mut Stream::new(1));
        for (i, d) in d.iter().enumerate() {
            assert_eq!(*d, 2.0 * crate::state::radius_of(i as u32));
        }
        // The paper's box, bit for bit (the golden runs depend on it).
        let old = (1000.0 * crate::state::MEAN_PARTICLE_VOLUME / 0.64f64).cbrt();
        assert_eq!(
            s.box_length(&s.diameters(1000, &mut Stream::new(1)), 0.64).to_bits(),
            old.to_bits()
        );
    }

    #[test]
    fn bidisperse_fraction_spreads_small_ids_and_sets_phi() {
        let s = Sizes { small_fraction: 0.3, ratio: 1.25, ..Sizes::paper() };
        let d = s.diameters(1000, &mut Stream::new(1));
        assert_eq!(d.iter().filter(|&&x| x == 1.0).count(), 300);
        // Every run of 10 ids holds 3 small ones.
        for w in d.chunks(10) {
            assert_eq!(w.iter().filter(|&&x| x == 1.0).count(), 3);
        }
        let l = s.box_length(&d, 0.6);
        let v: f64 = d.iter().map(|d| PI / 6.0 * d * d * d).sum();
        assert!((v / (l * l * l) - 0.6).abs() < 1e-12);
    }

    #[test]
    fn continuous_distributions_have_their_mean_and_delta() {
        // 2e5 draws: the standard error of the mean is delta / 450, of delta about 0.2 %.
        for dist in [Distribution::Uniform, Distribution::Lognormal] {
            for delta in [0.1, 0.3] {
                let s = Sizes { distribution: dist, delta, ..Sizes::paper() };
                let d = s.diameters(200_000, &mut Stream::new(5));
                let (m, sd) = mean_std(&d);
                assert!((m - 1.0).abs() < 5.0 * delta / 450.0, "{dist:?} {delta}: mean {m}");
                assert!((sd / m / delta - 1.0).abs() < 0.02, "{dist:?} {delta}: delta {}", sd / m);
                let (v, dmin, dmax) = s.expected_volume_and_range();
                let vd = d.iter().map(|d| PI / 6.0 * d * d * d).sum::<f64>() / d.len() as f64;
                assert!((vd / v - 1.0).abs() < 0.01, "{dist:?} {delta}: <v> {vd} vs {v}");
                assert!(d.iter().all(|&x| x >= dmin && x <= dmax && dmin > 0.0));
            }
        }
        // The log-normal is skewed (third moment > 0), the uniform symmetric.
        let skew = |dist| {
            let s = Sizes { distribution: dist, delta: 0.3, ..Sizes::paper() };
            let d = s.diameters(200_000, &mut Stream::new(6));
            let (m, sd) = mean_std(&d);
            d.iter().map(|x| ((x - m) / sd).powi(3)).sum::<f64>() / d.len() as f64
        };
        assert!(skew(Distribution::Uniform).abs() < 0.03);
        // ln-normal skewness (e^{s^2} + 2) sqrt(e^{s^2} - 1) = 0.927 at delta = 0.3.
        assert!((skew(Distribution::Lognormal) - 0.927).abs() < 0.1);
    }

    #[test]
    fn volume_masses_have_the_mean_mass_and_a_uniform_density() {
        let r = [0.5, 0.7, 0.6];
        let m = masses(Masses::Volume, 2.0, &r, 3);
        assert!((m.iter().sum::<f64>() / 3.0 - 2.0).abs() < 1e-14);
        for k in 0..3 {
            assert!((m[k] / (r[k] * r[k] * r[k]) - m[0] / (r[0] * r[0] * r[0])).abs() < 1e-12);
        }
        assert!(masses(Masses::Equal, 2.0, &r, 3).is_empty());
    }
}
