//! Shear at constant pressure (docs/model.md §4.4): an isotropic piston on the box edge L
//! beside the Lees-Edwards shear, and the observables of granular rheology it makes
//! measurable, mu = sigma / P, phi and the inertial number I (GDR MiDi 2004; da Cruz et al.
//! 2005; Peyneau & Roux 2008).
//!
//! The piston obeys W L'' = 3 L^2 (P - P_t) (docs/model.md Eq. 4.4a), the force on L of the
//! enthalpy U + K + P_t V. It is integrated with the particles' velocity Verlet: half kicks
//! of L' with the particles' half kicks, and after their drift an affine dilation of the box
//! and of every position by lambda = 1 + dt L' / L (the "affine shift, then integrate" scheme
//! of the shear, applied to the dilation). The dashpots see the dilation's affine relative
//! velocity (L'/L) r_ij beside the shear's (Eq. 4.4b), so the breathing of the box is damped
//! by the contacts themselves and needs no parameter of its own.

use crate::neighbor::NeighborList;
use crate::observe::Observables;
use crate::state::State;
use serde::{Deserialize, Serialize};

/// Default piston mass W in units of the particles' total mass: the box period of
/// [`Piston::period`] is then about 5–10 t0 for N = 256–1000, between the contact time
/// (about 1.6 t0) and 1/gammadot at I <= 0.1 (docs/model.md §4.4).
pub const DEFAULT_BAROSTAT_MASS: f64 = 0.1;

/// The order of the bulk modulus K = -V dP/dV of a harmonic packing near jamming, in k / d
/// (O'Hern et al. 2003: K stays finite at phi_J). Used only to estimate the box period for
/// validation and the record, never in the dynamics.
pub const HARMONIC_BULK_MODULUS: f64 = 0.3;

/// The stiffness of one contact of a packing at pressure P: k for the harmonic law; for
/// Hertz (3/2) k xi^(1/2) at the overlap xi ~ (P / k)^(2/3). Sets both ends of the piston's
/// window (docs/model.md Eq. 4.4d): the contact time and, through K, the box period.
pub fn contact_stiffness(law: crate::contact::Law, stiffness: f64, pressure: f64) -> f64 {
    match law {
        crate::contact::Law::Hooke => stiffness,
        crate::contact::Law::Hertz => 1.5 * stiffness * (pressure / stiffness).cbrt(),
    }
}

/// The bulk modulus K used for the period estimate: [`HARMONIC_BULK_MODULUS`] times the
/// contact stiffness of [`contact_stiffness`].
pub fn bulk_modulus_estimate(law: crate::contact::Law, stiffness: f64, pressure: f64) -> f64 {
    HARMONIC_BULK_MODULUS * contact_stiffness(law, stiffness, pressure)
}

/// What a constant-pressure run is asked for (`shear.pressure`, `shear.barostat_mass`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PistonSettings {
    /// The target pressure P_t (units k / d), compared with the total P = P_el + P_dis + P_kin.
    pub pressure: f64,
    /// W in units of the particles' total mass.
    pub mass_ratio: f64,
}

/// The estimated box period 2 pi sqrt(W / (9 L K)) of a piston of mass `w` on a box of
/// edge `l` with bulk modulus `k_bulk` (the linearised Eq. 4.4a, dP/dL = -3 K / L).
pub fn period(w: f64, l: f64, k_bulk: f64) -> f64 {
    2.0 * std::f64::consts::PI * (w / (9.0 * l * k_bulk)).sqrt()
}

/// The piston in flight, with what the observables need of the particles.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Piston {
    pub settings: PistonSettings,
    /// W (units of m).
    pub mass: f64,
    /// dL/dt.
    pub l_dot: f64,
    /// 3 L^2 (P - P_t) at the last evaluation.
    pub force: f64,
    /// sum of the particle volumes (fixed).
    pub particle_volume: f64,
    /// The mean diameter d and the density rho = <m> / (pi d^3 / 6) of
    /// I = gammadot d sqrt(rho / P) (docs/model.md Eq. 4.4c).
    pub diameter: f64,
    pub density: f64,
}

impl Piston {
    pub fn new(settings: PistonSettings, state: &State, mass: f64) -> Self {
        let n = state.len() as f64;
        let particle_volume = state.particle_volume();
        let total_mass =
            if state.mass.is_empty() { n * mass } else { state.mass.iter().sum::<f64>() };
        let diameter = 2.0 * state.radius.iter().sum::<f64>() / n;
        Self {
            settings,
            mass: settings.mass_ratio * total_mass,
            l_dot: 0.0,
            force: 0.0,
            particle_volume,
            diameter,
            density: total_mass / n / mean_particle_measure(diameter, state.space.dimension),
        }
    }

    /// The total pressure the piston compares with its target.
    pub fn pressure_of(o: &Observables) -> f64 {
        o.pressure_el + o.pressure_dis + o.pressure_kin
    }

    /// The piston's force after an evaluation of the observables `o` (Eq. 4.4a).
    pub fn set_force(&mut self, state: &State, o: &Observables) {
        self.force =
            state.space.volume_per_edge() * (Self::pressure_of(o) - self.settings.pressure);
    }

    /// Half kick of L'.
    pub fn kick(&mut self, h: f64) {
        self.l_dot += h * self.force / self.mass;
    }

    /// The affine dilation of the box and the positions over a step dt (after the particles'
    /// drift); the neighbour list records it.
    pub fn drift(&self, state: &mut State, nl: &mut NeighborList, dt: f64) {
        let lambda = 1.0 + dt * self.l_dot / state.space.l;
        crate::minimize::rescale(state, nl, lambda);
    }

    /// The dilation rate L'/L the dashpots see (Eq. 4.4b).
    pub fn dilation_rate(&self, state: &State) -> f64 {
        self.l_dot / state.space.l
    }

    /// Fill in phi, mu and I of an observation (Eq. 4.4c).
    pub fn observe(&self, state: &State, rate: f64, o: &mut Observables) {
        let p = Self::pressure_of(o);
        o.phi = self.particle_volume / state.space.volume();
        o.mu = (o.sigma_el + o.sigma_dis + o.sigma_kin) / p;
        o.inertial_number = self.inertial_number(rate, p);
    }

    /// I = gammadot d sqrt(rho / P).
    pub fn inertial_number(&self, rate: f64, p: f64) -> f64 {
        rate * self.diameter * (self.density / p).sqrt()
    }
}

/// The volume pi d^3 / 6 of a sphere of diameter d, or the area pi d^2 / 4 of a disk in 2D:
/// rho = <m> / this (docs/model.md Eq. 4.4c, §16).
fn mean_particle_measure(diameter: f64, dimension: u8) -> f64 {
    if dimension == 2 {
        std::f64::consts::PI / 4.0 * diameter * diameter
    } else {
        std::f64::consts::PI / 6.0 * diameter.powi(3)
    }
}
