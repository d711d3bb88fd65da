//! Run configuration: one TOML format for every protocol. Unknown keys are rejected, every key
//! has a documented default (README, "Config reference"), and `--set section.key=value`
//! overrides are applied to the TOML tree before it is read, so scripts need no file edits.
//!
//! Validation happens here, before anything is written: each error is one line naming the
//! field, its value and the allowed range.

use crate::contact::{Law, SpringDashpot, DEFAULT_MASS};
use crate::error::Error;
use crate::integrate::{Dynamics, DEFAULT_MAX_DT, DEFAULT_MAX_STRAIN_STEP};
use crate::minimize::FireParams;
pub use crate::neighbor::NeighborConfig;
use crate::sizes::{Distribution, Masses, Sizes};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Largest volume fraction accepted: below the FCC close packing 0.7405.
pub const PHI_MAX: f64 = 0.74;
/// The densest packing of disks, pi / (2 sqrt 3) = 0.9069 (hexagonal), the 2D bound.
pub const PHI_MAX_2D: f64 = 0.906;

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    pub system: SystemConfig,
    pub contact: SpringDashpot,
    pub shear: ShearConfig,
    pub drag: DragConfig,
    pub neighbor: NeighborConfig,
    pub fire: FireParams,
    pub output: OutputConfig,
    pub run: RunConfig,
    pub aqs: AqsConfig,
    pub jamming: JammingConfig,
    pub flow_curve: FlowCurveConfig,
}

/// A background drag on the peculiar velocity, F_i += -zeta u_i (docs/model.md §3.7): the
/// mean-field ("reservoir", Durian bubble-model) dissipation beside or instead of the dashpot.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DragConfig {
    /// zeta (units of eta_0 = sqrt(2 m k), the paper's dashpot); 0, the default, is the paper.
    pub coefficient: f64,
}

/// Athermal quasistatic shear (docs/model.md §4.2): Delta gamma = 5e-5 per step, FIRE to `fire.force_tol`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AqsConfig {
    pub strain_step: f64,
    pub strain: f64,
    /// Steady-state window (lo, hi] for sigma_Y (docs/model.md §11 A14).
    pub window: [f64; 2],
}

impl Default for AqsConfig {
    fn default() -> Self {
        Self { strain_step: 5e-5, strain: 5.0, window: [1.0, 5.0] }
    }
}

/// The Kawasaki & Miyazaki (2020) jamming-point protocol of the paper's appendix (docs/model.md §4.3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JammingConfig {
    /// Target pressure P_t (k/d).
    pub pressure: f64,
    /// Relative pressure tolerance |P - P_t| < tol P_t.
    pub pressure_tol: f64,
    /// AQS step under pressure control.
    pub strain_step: f64,
    /// Total strain of the pressure-controlled AQS.
    pub strain: f64,
    /// phi_J averages phi(gamma) over gamma >= average_from.
    pub average_from: f64,
    /// Independent samples (seeds system.seed, system.seed + 1, ...).
    pub samples: usize,
    /// Scale of pressure-controlled FIRE's box coordinate, a multiple of sqrt(V)
    /// ([`crate::minimize::DEFAULT_BOX_SCALE`]); 1 is the protocol the committed results used.
    pub box_scale: f64,
    /// The minimiser of the AQS steps (docs/model.md §5.3), one of `fire.variant`'s values;
    /// absent: `fire.variant`, as every run before the key existed. The isotropic start
    /// always uses `fire.variant`: L-BFGS compresses a random packing to a looser isotropic
    /// state than FIRE does (docs/performance.md §5.5).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub step_minimizer: Option<crate::minimize::FireVariant>,
}

impl Default for JammingConfig {
    fn default() -> Self {
        Self {
            pressure: 1e-5,
            pressure_tol: 1e-3,
            strain_step: 1e-3,
            strain: 1.0,
            average_from: 0.5,
            samples: 60,
            box_scale: crate::minimize::DEFAULT_BOX_SCALE,
            step_minimizer: None,
        }
    }
}

/// Flow curve at system.phi: one shear run per rate plus AQS, and the Herschel-Bulkley fits
/// (docs/model.md §6.5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlowCurveConfig {
    pub rates: Vec<f64>,
    /// Also run AQS for sigma_Y (otherwise only the free three-parameter fit is made).
    pub aqs: bool,
}

impl Default for FlowCurveConfig {
    fn default() -> Self {
        Self { rates: vec![1e-2, 1e-3, 1e-4, 1e-5, 1e-6], aqs: true }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SystemConfig {
    /// Number of particles (even: N/2 of each species).
    pub n: usize,
    /// Volume fraction of the random start.
    pub phi: f64,
    /// Seed of the random initial positions.
    pub seed: u64,
    /// Particle mass; m = eta^2 / (2k) gives zero restitution (docs/model.md §1).
    pub mass: f64,
    /// Start from this extended-XYZ file instead of a random packing (n and phi then come
    /// from the file).
    pub init_file: Option<PathBuf>,
    /// FIRE-relax the start before shearing (docs/model.md §4.1 step 2).
    pub relax: bool,
    /// The size distribution (docs/model.md §1.1): `bidisperse` (the paper's), `uniform` or
    /// `lognormal`. This and the four keys below are written into a config only when they
    /// differ from the paper's mixture, so a config of the paper's keeps its hash.
    #[serde(skip_serializing_if = "Distribution::is_bidisperse")]
    pub sizes: Distribution,
    /// Bidisperse: the diameter ratio, large / small (> 1).
    #[serde(skip_serializing_if = "is_default_ratio")]
    pub size_ratio: f64,
    /// Bidisperse: the number fraction of small particles, in (0, 1).
    #[serde(skip_serializing_if = "is_default_fraction")]
    pub small_fraction: f64,
    /// Uniform or log-normal: the polydispersity delta = std(d) / mean(d).
    #[serde(skip_serializing_if = "crate::contact::is_zero")]
    pub polydispersity: f64,
    /// Particle masses: `equal` (the paper) or `volume` (m_i ∝ d_i^3, mean `mass`).
    #[serde(skip_serializing_if = "Masses::is_equal")]
    pub masses: Masses,
    /// The spatial dimension: 3 (spheres, the paper) or 2 (disks in the plane z = 0, phi the
    /// area fraction; docs/model.md §16). Written only when 2, so a 3D config keeps its hash.
    #[serde(skip_serializing_if = "is_default_dimension")]
    pub dimension: u8,
}

impl Default for SystemConfig {
    fn default() -> Self {
        let paper = Sizes::paper();
        Self {
            n: 1000,
            phi: 0.64,
            seed: 1,
            mass: DEFAULT_MASS,
            init_file: None,
            relax: true,
            sizes: paper.distribution,
            size_ratio: paper.ratio,
            small_fraction: paper.small_fraction,
            polydispersity: paper.delta,
            masses: Masses::Equal,
            dimension: paper.dimension,
        }
    }
}

impl SystemConfig {
    /// The lightest particle's mass, which sets the fastest modes the step must resolve:
    /// `mass`, or with volume masses m d_min^3 / <d^3> of the sizes the start will have (of
    /// the distribution's range for a start read from a file).
    pub fn lightest_mass(&self) -> f64 {
        match self.masses {
            Masses::Equal => self.mass,
            Masses::Volume => {
                let sizes = self.size_distribution();
                // (An N past this machine's memory is refused by `validate_size`, not drawn.)
                let drawn = self.init_file.is_none() && crate::memory::check_size(self.n).is_ok();
                let (mean_d3, dmin) = if drawn {
                    let d = sizes.packing_diameters(self.n, self.seed);
                    let mean = if self.is_planar() {
                        d.iter().map(|d| d * d).sum::<f64>() / d.len() as f64
                    } else {
                        d.iter().map(|d| d * d * d).sum::<f64>() / d.len() as f64
                    };
                    (mean, d.iter().cloned().fold(f64::INFINITY, f64::min))
                } else {
                    // <d^dim> = <v> over the measure of a unit particle (pi/6, or pi/4 in 2D).
                    let (v, dmin, _) = sizes.expected_volume_and_range();
                    (v / sizes.measure(1.0), dmin)
                };
                self.mass * dmin.powi(self.dimension as i32) / mean_d3
            }
        }
    }

    /// The size distribution these keys give.
    pub fn size_distribution(&self) -> Sizes {
        Sizes {
            distribution: self.sizes,
            ratio: self.size_ratio,
            small_fraction: self.small_fraction,
            delta: self.polydispersity,
            dimension: self.dimension,
        }
    }

    /// Whether the particles are disks in the plane (`dimension = 2`).
    pub fn is_planar(&self) -> bool {
        self.dimension == 2
    }
}

fn is_default_dimension(d: &u8) -> bool {
    *d == crate::space::DEFAULT_DIMENSION
}

fn is_default_ratio(v: &f64) -> bool {
    *v == crate::sizes::DEFAULT_SIZE_RATIO
}

fn is_default_fraction(v: &f64) -> bool {
    *v == crate::sizes::DEFAULT_SMALL_FRACTION
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ShearConfig {
    /// Shear rate gammadot in 1/t0.
    pub rate: f64,
    /// Total strain of the run.
    pub strain: f64,
    /// Steady-state window (lo, hi]: statistics use lo < gamma <= hi (paper: 1 < gamma < 5).
    pub window: [f64; 2],
    /// Delta t = min(max_dt, max_strain_step / rate) (docs/model.md §3.6).
    pub max_dt: f64,
    pub max_strain_step: f64,
    /// "paper" (m du/dt = F) or "sllod" (docs/model.md §3.2, A6).
    pub dynamics: Dynamics,
    /// Target pressure P_t (k / d) of shear at constant pressure (docs/model.md §4.4); absent,
    /// the default, shears at constant volume (the paper).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pressure: Option<f64>,
    /// The piston's mass in units of the particles' total mass (docs/model.md §4.4).
    #[serde(skip_serializing_if = "is_default_barostat_mass")]
    pub barostat_mass: f64,
}

fn is_default_barostat_mass(v: &f64) -> bool {
    *v == crate::barostat::DEFAULT_BAROSTAT_MASS
}

impl ShearConfig {
    /// (Delta t, Delta gamma) of the step schedule ([`crate::integrate::step_schedule`]).
    pub fn schedule(&self) -> (f64, f64) {
        crate::integrate::step_schedule(self.rate, self.max_dt, self.max_strain_step)
    }

    /// The piston of shear at constant pressure, when `pressure` is set.
    pub fn piston(&self) -> Option<crate::barostat::PistonSettings> {
        self.pressure.map(|pressure| crate::barostat::PistonSettings {
            pressure,
            mass_ratio: self.barostat_mass,
        })
    }
}

impl Default for ShearConfig {
    fn default() -> Self {
        Self {
            rate: 1e-4,
            strain: 5.0,
            window: [1.0, 5.0],
            max_dt: DEFAULT_MAX_DT,
            max_strain_step: DEFAULT_MAX_STRAIN_STEP,
            dynamics: Dynamics::Paper,
            pressure: None,
            barostat_mass: crate::barostat::DEFAULT_BAROSTAT_MASS,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputConfig {
    /// Observe (and accumulate window statistics) every this many steps (docs/model.md §11 A11: 1–10).
    pub sample_every: u64,
    /// Strain between rows of timeseries.csv (docs/model.md §6.4: 1e-4).
    pub series_every: f64,
    /// Strain between trajectory frames; 0 disables the trajectory.
    pub trajectory_every: f64,
    /// The trajectory's format: "xyz" (extended XYZ, exact) or "gsd" (HOOMD schema).
    pub trajectory_format: TrajectoryFormat,
    /// Strain between samples of the velocity correlations in the window (docs/model.md
    /// §6.6); 0, the default, computes none.
    pub correlation_every: f64,
    /// Wall-clock seconds between checkpoints.
    pub checkpoint_interval: f64,
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            sample_every: 5,
            series_every: 1e-4,
            trajectory_every: 0.0,
            trajectory_format: TrajectoryFormat::Xyz,
            correlation_every: 0.0,
            checkpoint_interval: 300.0,
        }
    }
}

/// Trajectory file formats (`output.trajectory_format`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TrajectoryFormat {
    /// `trajectory.xyz`, extended XYZ (OVITO, ASE), exact.
    #[default]
    Xyz,
    /// `trajectory.gsd`, the HOOMD schema (HOOMD-blue, OVITO, freud, `gsd`), single precision.
    Gsd,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// Worker threads for the force loop; 0 = the cores this process may use (its CPU
    /// affinity and cgroup quota, and at most Slurm's `SLURM_CPUS_PER_TASK`). Results do not
    /// depend on it.
    pub threads: usize,
    /// Most integration steps (shear) or minimisations (AQS and jamming steps) a run may ask
    /// for; a config past it is refused up front. Neither limit changes a run's bits or its
    /// identity.
    pub max_steps: f64,
    /// Most output a run may be expected to write (series, trajectory), in GiB.
    pub max_output_gib: f64,
}

/// Default `run.max_steps`: 1e10 is gamma-dot = 1e-8 to strain 10 at Delta t = 0.1 t0 (the
/// paper's slowest rate, 1e-7 to strain 5, is 5e8); `shear.rate = 1e-300` asked for 1e301.
pub const DEFAULT_MAX_STEPS: f64 = 1e10;
/// Default `run.max_output_gib`: well inside a workstation's disk; `shear.strain = 1e300`
/// wrote 530 MB of series in 25 s before it.
pub const DEFAULT_MAX_OUTPUT_GIB: f64 = 10.0;
/// Fastest shear rate (1/t0). Past it the strain per contact time exceeds 10 and the
/// Delta gamma bound drives Delta t below 1e-7 t0: no dense-flow regime the model describes
/// (the paper: 1e-7 to 1e-2), and `rate = 1e300` "succeeded" with sigma_dis ~ 1e299.
pub const MAX_RATE: f64 = 10.0;

impl Default for RunConfig {
    fn default() -> Self {
        Self { threads: 0, max_steps: DEFAULT_MAX_STEPS, max_output_gib: DEFAULT_MAX_OUTPUT_GIB }
    }
}

/// Bytes per row of `series.csv`, generously.
const SERIES_ROW_BYTES: f64 = 400.0;
/// Bytes per particle of a trajectory frame (extended XYZ with velocities and sigma_i).
const FRAME_BYTES_PER_PARTICLE: f64 = 200.0;

impl Config {
    /// Parse a TOML document, apply `key=value` overrides, and validate.
    pub fn from_toml(text: &str, overrides: &[String]) -> Result<Self, Error> {
        let mut table: toml::Table =
            text.parse().map_err(|e: toml::de::Error| Error::Config(one_line(&e.to_string())))?;
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        let damping_given = table.get("contact").and_then(|c| c.get("damping")).is_some();
        let mut cfg: Config = serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(
            |e: serde_path_to_error::Error<toml::de::Error>| {
                Error::Config(format!("{}: {}", e.path(), one_line(&e.inner().to_string())))
            },
        )?;
        cfg.resolve_restitution(damping_given)?;
        cfg.validate()?;
        cfg.resolve_friction();
        Ok(cfg)
    }

    /// With friction, record the tangential law's defaults (k_t = 2/7 k, eta_t = eta / 2) in
    /// the config, so that every output names the law it ran.
    pub(crate) fn resolve_friction(&mut self) {
        if let Some(t) = self.contact.tangential() {
            self.contact.tangential_stiffness = Some(t.stiffness);
            self.contact.tangential_damping = Some(t.damping);
        }
    }

    /// `contact.restitution` given: set the dashpot that gives it. Given with a
    /// `contact.damping` of another value (a config.toml written by a run holds both, agreeing),
    /// it is an error.
    /// A Hertzian law given neither takes the paper's e = 0 (docs/model.md §2.4): the
    /// harmonic default dashpot would leave it a small rebound (e = 1.9e-3).
    fn resolve_restitution(&mut self, damping_given: bool) -> Result<(), Error> {
        if self.contact.law == Law::Hertz && !damping_given && self.contact.restitution.is_none() {
            self.contact.restitution = Some(0.0);
        }
        let Some(e) = self.contact.restitution else { return Ok(()) };
        if !(0.0..1.0).contains(&e) {
            return Err(Error::Config(format!("contact.restitution = {e}: must be in [0, 1)")));
        }
        let c = &mut self.contact;
        let eta = match c.law {
            Law::Hooke => crate::contact::damping_for_restitution(e, c.stiffness, self.system.mass),
            Law::Hertz => {
                crate::contact::hertz_damping_for_restitution(e, c.stiffness, self.system.mass)
            }
        };
        if damping_given && (c.damping - eta).abs() > 1e-12 * eta {
            return Err(Error::Config(format!(
                "contact.damping = {} and contact.restitution = {e} both given: give one \
                 (restitution {e} means damping {eta:.6})",
                c.damping
            )));
        }
        c.damping = eta;
        Ok(())
    }

    /// Read a config file (see [`Config::from_toml`]).
    pub fn load(path: &std::path::Path, overrides: &[String]) -> Result<Self, Error> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let table: Result<toml::Table, _> = text.parse();
        if let Err(e) = table {
            // A syntax error names the file; errors of values name their field.
            return Err(Error::Config(format!("{}: {}", path.display(), one_line(&e.to_string()))));
        }
        Self::from_toml(&text, overrides)
    }

    /// The resolved config as TOML (written beside every output).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("config serialises")
    }

    /// Refuse a config any field of which is out of range, naming the field and the allowed
    /// range (README, exit status), section by section, then the checks that join sections.
    pub fn validate(&self) -> Result<(), Error> {
        self.validate_system()?;
        self.validate_contact()?;
        self.validate_shear()?;
        self.validate_neighbor()?;
        self.validate_fire()?;
        self.validate_output()?;
        self.validate_aqs()?;
        self.validate_jamming()?;
        self.validate_flow_curve()?;
        self.validate_size()?;
        self.validate_windows()?;
        self.validate_stability()?;
        self.validate_barostat()?;
        self.validate_work()
    }

    /// `[system]`: N, phi, the size distribution and the mass.
    fn validate_system(&self) -> Result<(), Error> {
        let s = &self.system;
        self.validate_sizes()?;
        self.validate_dimension()?;
        if s.init_file.is_none() {
            let halves = s.sizes.is_bidisperse() && s.small_fraction == 0.5;
            if halves && (s.n < 2 || !s.n.is_multiple_of(2)) {
                return bad("system.n", s.n.to_string(), "an even number >= 2 (N/2 per species)");
            }
            if s.n < 2 {
                return bad("system.n", s.n.to_string(), ">= 2");
            }
            let (max, allowed) = if s.is_planar() {
                (PHI_MAX_2D, "in (0, 0.906) for disks (the area fraction)")
            } else {
                (PHI_MAX, "in (0, 0.74)")
            };
            if !(s.phi > 0.0 && s.phi < max) {
                return bad("system.phi", s.phi.to_string(), allowed);
            }
        }
        if !(s.mass > 0.0 && s.mass.is_finite()) {
            return bad("system.mass", s.mass.to_string(), "> 0");
        }
        Ok(())
    }

    /// `system.dimension` (docs/model.md §16): 3 or 2.
    fn validate_dimension(&self) -> Result<(), Error> {
        let s = &self.system;
        if !(s.dimension == 2 || s.dimension == 3) {
            return bad("system.dimension", s.dimension.to_string(), "2 (disks) or 3 (spheres)");
        }
        Ok(())
    }

    /// The size keys of `[system]` (docs/model.md §1.1): each family's own keys in range, and
    /// the other family's left at their defaults (a ratio given to a log-normal mixture would
    /// otherwise be ignored without a word).
    fn validate_sizes(&self) -> Result<(), Error> {
        use crate::sizes::{LOGNORMAL_MAX_POLYDISPERSITY, UNIFORM_MAX_POLYDISPERSITY};
        let s = &self.system;
        let paper = Sizes::paper();
        let d = s.polydispersity;
        match s.sizes {
            Distribution::Bidisperse => {
                if !(s.size_ratio >= 1.0 && s.size_ratio.is_finite()) {
                    return bad("system.size_ratio", show(s.size_ratio), ">= 1 (large / small)");
                }
                if !(s.small_fraction > 0.0 && s.small_fraction <= 1.0) {
                    return bad("system.small_fraction", show(s.small_fraction), "in (0, 1]");
                }
                if d != 0.0 {
                    let why =
                        "0 for sizes = \"bidisperse\" (polydispersity is for uniform or lognormal)";
                    return bad("system.polydispersity", show(d), why);
                }
            }
            Distribution::Uniform | Distribution::Lognormal => {
                let (name, max, open) = match s.sizes {
                    Distribution::Uniform => ("uniform", UNIFORM_MAX_POLYDISPERSITY, true),
                    _ => ("lognormal", LOGNORMAL_MAX_POLYDISPERSITY, false),
                };
                let inside = d >= 0.0 && if open { d < max } else { d <= max };
                if !inside {
                    let allowed = format!(
                        "in [0, {max:.3}{} for sizes = \"{name}\"",
                        if open { ")" } else { "]" }
                    );
                    return bad("system.polydispersity", show(d), &allowed);
                }
                for (key, v, default) in [
                    ("system.size_ratio", s.size_ratio, paper.ratio),
                    ("system.small_fraction", s.small_fraction, paper.small_fraction),
                ] {
                    if v != default {
                        let why =
                            format!("left out for sizes = \"{name}\" (it is a bidisperse key)");
                        return bad(key, show(v), &why);
                    }
                }
            }
        }
        Ok(())
    }

    /// `[contact]`: the normal law and, with friction only, the tangential one.
    fn validate_contact(&self) -> Result<(), Error> {
        let c = &self.contact;
        if !(c.stiffness > 0.0 && c.stiffness.is_finite()) {
            return bad("contact.stiffness", c.stiffness.to_string(), "> 0");
        }
        if !(c.damping >= 0.0 && c.damping.is_finite()) {
            return bad("contact.damping", c.damping.to_string(), ">= 0");
        }
        if !(c.friction >= 0.0 && c.friction.is_finite()) {
            return bad("contact.friction", c.friction.to_string(), ">= 0 (0: frictionless)");
        }
        for (key, v, allowed) in [
            ("contact.tangential_stiffness", c.tangential_stiffness, "> 0"),
            ("contact.tangential_damping", c.tangential_damping, ">= 0"),
        ] {
            let Some(v) = v else { continue };
            let ok = v.is_finite() && if allowed == "> 0" { v > 0.0 } else { v >= 0.0 };
            if !ok {
                return bad(key, v.to_string(), allowed);
            }
            if c.friction == 0.0 {
                return bad(key, v.to_string(), "given only with contact.friction > 0");
            }
        }
        Ok(())
    }

    /// `[shear]` and `[drag]`, whose explicit step must stay below m / dt.
    fn validate_shear(&self) -> Result<(), Error> {
        let s = &self.system;
        let zeta = self.drag.coefficient;
        if !(zeta >= 0.0 && zeta.is_finite()) {
            return bad("drag.coefficient", zeta.to_string(), ">= 0");
        }
        let sh = &self.shear;
        if !(sh.rate > 0.0 && sh.rate.is_finite()) {
            return bad("shear.rate", sh.rate.to_string(), "> 0 (1/t0)");
        }
        if !(sh.strain > 0.0 && sh.strain.is_finite()) {
            return bad("shear.strain", sh.strain.to_string(), "> 0");
        }
        let [lo, hi] = sh.window;
        if !(lo >= 0.0 && lo < hi && hi <= sh.strain) {
            return bad(
                "shear.window",
                format!("[{lo}, {hi}]"),
                &format!("[lo, hi] with 0 <= lo < hi <= shear.strain = {}", sh.strain),
            );
        }
        if !(sh.max_dt > 0.0 && sh.max_dt <= 0.5) {
            return bad("shear.max_dt", sh.max_dt.to_string(), "in (0, 0.5] t0");
        }
        if !(sh.max_strain_step > 0.0 && sh.max_strain_step <= 1e-2) {
            return bad("shear.max_strain_step", sh.max_strain_step.to_string(), "in (0, 1e-2]");
        }
        let (dt, _) = sh.schedule();
        let zeta_max = s.lightest_mass() / dt;
        if !(zeta < zeta_max) {
            let allowed =
                format!("< m / dt = {zeta_max} (the explicit drag step is unstable past it)");
            return bad("drag.coefficient", zeta.to_string(), &allowed);
        }
        Ok(())
    }

    /// `[neighbor]`: the skin and the inner list's margin.
    fn validate_neighbor(&self) -> Result<(), Error> {
        if !(self.neighbor.skin > 0.0 && self.neighbor.skin <= 2.0) {
            return bad("neighbor.skin", self.neighbor.skin.to_string(), "in (0, 2] d");
        }
        if !(self.neighbor.margin >= 0.0 && self.neighbor.margin <= self.neighbor.skin) {
            let m = self.neighbor.margin.to_string();
            return bad("neighbor.margin", m, "in [0, neighbor.skin] d");
        }
        Ok(())
    }

    /// `[fire]`.
    fn validate_fire(&self) -> Result<(), Error> {
        let f = &self.fire;
        if !(f.force_tol > 0.0) {
            return bad("fire.force_tol", f.force_tol.to_string(), "finite and > 0");
        }
        if !(f.dt_start > 0.0 && f.dt_start <= f.dt_max && f.dt_max <= 1.0) {
            return bad(
                "fire.dt_start",
                format!("{} (dt_max {})", f.dt_start, f.dt_max),
                "0 < dt_start <= dt_max <= 1",
            );
        }
        if f.max_iter == 0 {
            return bad("fire.max_iter", "0".into(), ">= 1");
        }
        Ok(())
    }

    /// `[output]`.
    fn validate_output(&self) -> Result<(), Error> {
        let o = &self.output;
        if o.sample_every == 0 {
            return bad("output.sample_every", "0".into(), ">= 1 step");
        }
        if !(o.series_every > 0.0) {
            return bad("output.series_every", o.series_every.to_string(), "> 0 (strain)");
        }
        if !(o.correlation_every >= 0.0 && o.correlation_every.is_finite()) {
            let c = o.correlation_every.to_string();
            return bad("output.correlation_every", c, ">= 0 (strain; 0 = none)");
        }
        if !(o.trajectory_every >= 0.0) {
            return bad(
                "output.trajectory_every",
                o.trajectory_every.to_string(),
                ">= 0 (0 = off)",
            );
        }
        if !(o.checkpoint_interval > 0.0) {
            return bad("output.checkpoint_interval", o.checkpoint_interval.to_string(), "> 0 s");
        }
        Ok(())
    }

    /// `[aqs]`.
    fn validate_aqs(&self) -> Result<(), Error> {
        let a = &self.aqs;
        if !(a.strain_step > 0.0 && a.strain_step <= 0.1) {
            return bad("aqs.strain_step", a.strain_step.to_string(), "in (0, 0.1]");
        }
        let [alo, ahi] = a.window;
        if !(a.strain > 0.0 && alo >= 0.0 && alo < ahi && ahi <= a.strain) {
            return bad(
                "aqs.window",
                format!("[{alo}, {ahi}]"),
                &format!("[lo, hi] with 0 <= lo < hi <= aqs.strain = {}", a.strain),
            );
        }
        Ok(())
    }

    /// `[jamming]`, and its minimisers with friction.
    fn validate_jamming(&self) -> Result<(), Error> {
        let j = &self.jamming;
        if !(j.pressure > 0.0 && j.pressure.is_finite()) {
            return bad("jamming.pressure", j.pressure.to_string(), "> 0 (k/d)");
        }
        if !(j.box_scale > 0.0 && j.box_scale.is_finite()) {
            return bad("jamming.box_scale", j.box_scale.to_string(), "> 0 (1: c = sqrt(V))");
        }
        if self.contact.is_frictional() {
            let minimisers = [
                ("fire.variant", Some(self.fire.variant)),
                ("jamming.step_minimizer", j.step_minimizer),
            ];
            for (field, v) in minimisers {
                if let Some(v) = v.filter(|&v| v != crate::minimize::FireVariant::Fire) {
                    let v = format!("{v:?}").to_lowercase();
                    return bad(field, v, "fire with contact.friction > 0");
                }
            }
        }
        if !(j.pressure_tol > 0.0 && j.pressure_tol < 1.0) {
            return bad("jamming.pressure_tol", j.pressure_tol.to_string(), "in (0, 1)");
        }
        if !(j.strain_step > 0.0 && j.strain_step <= 0.1) {
            return bad("jamming.strain_step", j.strain_step.to_string(), "in (0, 0.1]");
        }
        if !(j.strain >= j.strain_step && j.average_from >= 0.0 && j.average_from <= j.strain) {
            return bad(
                "jamming.average_from",
                j.average_from.to_string(),
                &format!("in [0, jamming.strain = {}]", j.strain),
            );
        }
        if j.samples == 0 {
            return bad("jamming.samples", "0".into(), ">= 1");
        }
        Ok(())
    }

    /// `[flow_curve]`.
    fn validate_flow_curve(&self) -> Result<(), Error> {
        let rates = &self.flow_curve.rates;
        if let Some(r) = rates.iter().find(|r| !(**r > 0.0 && r.is_finite())) {
            return bad("flow_curve.rates", r.to_string(), "a list of rates > 0");
        }
        // Empty, there is nothing to fit (a panic once the AQS stage had run); a repeated rate
        // is a point counted twice, which makes the fit's errors meaningless.
        let repeated = rates.iter().enumerate().any(|(k, r)| rates[..k].contains(r));
        if rates.is_empty() || repeated {
            let v = format!("{rates:?}");
            return bad("flow_curve.rates", v, "a non-empty list of distinct rates > 0");
        }
        Ok(())
    }

    /// A generated packing's box must hold the neighbour cutoff, and its N this machine's memory.
    fn validate_size(&self) -> Result<(), Error> {
        let s = &self.system;
        if s.init_file.is_none() {
            crate::memory::check_size(s.n)?;
            // The very sizes and box the start will have (a continuous distribution's draw).
            let sizes = s.size_distribution();
            let d = sizes.packing_diameters(s.n, s.seed);
            let dmax = d.iter().cloned().fold(0.0, f64::max);
            crate::neighbor::check_box(sizes.box_length(&d, s.phi), dmax + self.neighbor.skin)?;
        }
        Ok(())
    }

    /// The explicit step of the shear integrator must resolve the fastest two-body mode of
    /// each contact spring and dashpot (docs/model.md §3.5): the normal law, and with friction
    /// the tangential one, whose reduced mass is m/7 (translation and rolling). A law past it
    /// runs without error to nonsense (tangential damping 1e6 gave sigma_el = +681, sigma_dis
    /// = -681) or makes every contact slide.
    fn validate_stability(&self) -> Result<(), Error> {
        let sh = &self.shear;
        let (dt, _) = sh.schedule();
        let (m, c) = (self.system.lightest_mass(), &self.contact);
        // A Hertzian contact's spring and dashpot stiffen with the overlap, as (3/2) k xi^(1/2)
        // and eta xi^(1/4): bounded here at an overlap of one diameter, which no packing
        // reaches (docs/model.md §2.4).
        let stiffening = match c.law {
            Law::Hooke => 1.0,
            Law::Hertz => 1.5,
        };
        let mut modes = vec![("contact", c.stiffness, stiffening, c.damping, m / 2.0)];
        if let Some(t) = c.tangential() {
            let mt = m * crate::friction::tangential_reduced_mass(self.system.dimension);
            modes.push(("contact.tangential", t.stiffness, 1.0, t.damping, mt));
        }
        for (law, k, stiffening, eta, mu) in modes {
            let rate = crate::contact::fastest_rate(stiffening * k, eta, mu);
            if !(rate * dt < crate::contact::EXPLICIT_STABILITY) {
                // Name what sets the fast mode: the dashpot when overdamped, else the spring.
                let overdamped = eta * eta > 4.0 * stiffening * k * mu;
                let (key, v) = if overdamped { ("damping", eta) } else { ("stiffness", k) };
                let field = if law == "contact" {
                    format!("contact.{key}")
                } else {
                    format!("{law}_{key}")
                };
                return Err(Error::Config(format!(
                    "{field} = {}: with shear.max_dt = {} the step is past the explicit \
                     integrator's stability bound (the pair's fastest mode times dt = {:.3}, \
                     must be < 2); lower shear.max_dt or the stiffness and damping",
                    show(v),
                    sh.max_dt,
                    rate * dt
                )));
            }
        }
        Ok(())
    }

    /// Shear at constant pressure: P_t > 0, and a piston whose estimated box period
    /// (docs/model.md Eq. 4.4d) lies between the contact time and 1/gammadot, so that the box
    /// follows the flow but not each collision.
    fn validate_barostat(&self) -> Result<(), Error> {
        let sh = &self.shear;
        let w = sh.barostat_mass;
        if !(w > 0.0 && w.is_finite()) {
            return bad("shear.barostat_mass", show(w), "> 0 (units of the total particle mass)");
        }
        let Some(p) = sh.pressure else { return Ok(()) };
        if !(p > 0.0 && p.is_finite()) {
            return bad("shear.pressure", show(p), "> 0 (k / d), or absent for constant volume");
        }
        let s = &self.system;
        let c = &self.contact;
        let sizes = s.size_distribution();
        let d = sizes.packing_diameters(s.n, s.seed);
        let l = sizes.box_length(&d, s.phi);
        let k_bulk = crate::barostat::bulk_modulus_estimate(c.law, c.stiffness, p);
        // Per unit of W / (N m): the period scales as sqrt(W).
        let unit = crate::barostat::period(s.n as f64 * s.mass, l, k_bulk);
        let k_contact = crate::barostat::contact_stiffness(c.law, c.stiffness, p);
        let t_contact = std::f64::consts::PI * (0.5 * s.mass / k_contact).sqrt();
        let t_flow = 1.0 / sh.rate;
        let (lo, hi) = ((t_contact / unit).powi(2), (t_flow / unit).powi(2));
        if !(w > lo && w < hi) {
            return Err(Error::Config(format!(
                "shear.barostat_mass = {}: the box period would be {:.3} t0, which must lie \
                 between the contact time {:.3} t0 and 1/shear.rate = {} t0; allowed range \
                 ({lo:.3e}, {hi:.3e})",
                show(w),
                unit * w.sqrt(),
                t_contact,
                show(t_flow)
            )));
        }
        Ok(())
    }

    /// The work and output a config asks for, bounded by `run.max_steps` and
    /// `run.max_output_gib` (each may be raised), and the shear rate by [`MAX_RATE`].
    fn validate_work(&self) -> Result<(), Error> {
        let r = &self.run;
        if !(r.max_steps >= 1.0) {
            let v = show(r.max_steps);
            return Err(Error::Config(format!("run.max_steps = {v}: must be >= 1")));
        }
        if !(r.max_output_gib > 0.0) {
            let v = r.max_output_gib;
            return Err(Error::Config(format!("run.max_output_gib = {}: must be > 0", show(v))));
        }
        let sh = &self.shear;
        if sh.rate > MAX_RATE {
            return Err(Error::Config(format!(
                "shear.rate = {}: must be in (0, {MAX_RATE}] (1/t0)",
                show(sh.rate)
            )));
        }
        let (_, dgamma) = sh.schedule();
        let j = &self.jamming;
        let counts = [
            ("shear.strain", sh.strain, sh.strain / dgamma, "steps"),
            ("aqs.strain", self.aqs.strain, self.aqs.strain / self.aqs.strain_step, "AQS steps"),
            ("jamming.strain", j.strain, j.samples as f64 * j.strain / j.strain_step, "AQS steps"),
        ];
        for (field, v, steps, what) in counts {
            if steps > r.max_steps {
                return Err(Error::Config(format!(
                    "{field} = {}: asks for {steps:.3e} {what}, more than run.max_steps = {:e} \
                     (raise it with --set run.max_steps=... if that is meant)",
                    show(v),
                    r.max_steps
                )));
            }
        }
        let o = &self.output;
        let n = self.system.n as f64;
        let mut bytes = sh.strain / o.series_every * SERIES_ROW_BYTES;
        if o.trajectory_every > 0.0 {
            bytes += sh.strain / o.trajectory_every * n * FRAME_BYTES_PER_PARTICLE;
        }
        let gib = bytes / (1u64 << 30) as f64;
        if gib > r.max_output_gib {
            return Err(Error::Config(format!(
                "output.series_every = {}, output.trajectory_every = {}: about {gib:.3e} GiB of \
                 output over shear.strain = {}, more than run.max_output_gib = {} (raise it \
                 with --set run.max_output_gib=... if that is meant)",
                show(o.series_every),
                show(o.trajectory_every),
                show(sh.strain),
                r.max_output_gib
            )));
        }
        Ok(())
    }

    /// Values that are each in range but together leave a run without data or without end:
    /// infinite strains and tolerances, and statistics windows that would hold fewer than
    /// [`MIN_WINDOW_SAMPLES`] observations (their means and chi would be NaN).
    fn validate_windows(&self) -> Result<(), Error> {
        if !self.fire.force_tol.is_finite() {
            return bad("fire.force_tol", self.fire.force_tol.to_string(), "finite and > 0");
        }
        for (field, v) in [("aqs.strain", self.aqs.strain), ("jamming.strain", self.jamming.strain)]
        {
            if !v.is_finite() {
                return bad(field, v.to_string(), "finite");
            }
        }
        let sh = &self.shear;
        let (_, dgamma) = sh.schedule();
        let samples = ((sh.window[1] - sh.window[0]) / dgamma) / self.output.sample_every as f64;
        if samples < MIN_WINDOW_SAMPLES {
            return bad(
                "output.sample_every",
                self.output.sample_every.to_string(),
                &format!(
                    "small enough that shear.window holds >= {MIN_WINDOW_SAMPLES} observations \
                     (it holds {samples:.1} at Delta gamma = {dgamma:e})"
                ),
            );
        }
        let a = &self.aqs;
        let steps = (a.window[1] - a.window[0]) / a.strain_step;
        if steps < MIN_WINDOW_SAMPLES {
            return bad(
                "aqs.window",
                format!("[{}, {}]", a.window[0], a.window[1]),
                &format!(
                    "at least {MIN_WINDOW_SAMPLES} AQS steps of aqs.strain_step = {} wide",
                    a.strain_step
                ),
            );
        }
        Ok(())
    }
}

/// The refusal of one field: its name, its value and what it must be (one line).
fn bad(field: &str, value: String, allowed: &str) -> Result<(), Error> {
    Err(Error::Config(format!("{field} = {value}: must be {allowed}")))
}

/// A number as a person reads it in an error: plain where short, else in e-notation (1e300,
/// not 301 digits).
fn show(v: f64) -> String {
    let plain = v.to_string();
    if plain.len() > 12 {
        format!("{v:e}")
    } else {
        plain
    }
}

/// The fewest observations a statistics window may hold (a variance needs two).
pub const MIN_WINDOW_SAMPLES: f64 = 2.0;

/// Apply one `a.b.c=value` override; the value is read as TOML (number, bool, array, quoted
/// string) and, failing that, as a bare string.
pub fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<(), Error> {
    let (key, raw) = assignment
        .split_once('=')
        .ok_or_else(|| Error::Config(format!("--set {assignment}: expected section.key=value")))?;
    let key = key.trim();
    let value = match format!("v = {}", raw.trim()).parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").expect("parsed key"),
        Err(_) => toml::Value::String(raw.trim().to_string()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    let mut node = table;
    for p in &parts[..parts.len() - 1] {
        node = node
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| Error::Config(format!("--set {key}: {p} is not a section")))?;
    }
    node.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}
