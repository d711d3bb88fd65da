//! What each preset of `reproduce` runs: the sweep's grid, the AQS and jamming-point configs,
//! and every reduction from the paper's protocol (docs/model.md §8).

use crate::config::Config;
use crate::error::Error;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The paper's jamming point (for comparison and for the dotted lines before ours exists).
pub const PAPER_PHI_J: f64 = 0.6461;
/// The paper's Herschel-Bulkley exponent at phi = 0.65, and the tolerance of docs/model.md §10.
pub const PAPER_HB_N: f64 = 0.62;
pub const PAPER_HB_N_TOL: f64 = 0.08;

/// Samples per point of the quick preset: 3 ran in about 7 of its 15 minutes on 2 cores, and
/// the peak intervals are what more samples narrow (docs/model.md §6.5), so it spends the rest on them.
pub const QUICK_SEEDS: usize = 5;

/// Strain between velocity-correlation samples in the quick preset: 100 samples over its
/// window 1-3, so that the report draws xi(phi) beside the chi_sigma peaks (README, "Does the velocity-correlation length peak where χ_σ does?"), at
/// about a per cent of the shear loop (docs/model.md §6.6).
pub const QUICK_CORRELATION_EVERY: f64 = 0.02;

/// The low-rate preset's phi grid: the paper's range, dense between the quick preset's 1e-4
/// peak (about 0.635) and phi_J, where docs/model.md §9 expects the slow-rate peaks.
pub const LOWRATE_PHIS: [f64; 7] = [0.62, 0.63, 0.635, 0.64, 0.643, 0.646, 0.65];

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// About 15 minutes on 2 cores.
    Quick,
    /// Down to the paper's slow rates (1e-6) on a reduced grid: about 11 core-hours for the sweep,
    /// 1.4 for the AQS stage and 15 for the jamming point's 20 samples (the estimate it prints),
    /// a night on a 16-core workstation, days on 2 cores.
    Lowrate,
    /// The paper's grid (docs/model.md §8): about 350 core-hours (the estimate it prints).
    Paper,
    /// Seconds: for tests of the whole chain.
    Tiny,
}

impl Preset {
    /// Long enough that `reproduce` prints its cost estimate before starting.
    pub fn is_long(self) -> bool {
        matches!(self, Preset::Lowrate | Preset::Paper)
    }
}

/// What a preset runs.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Plan {
    pub preset: Preset,
    pub sweep_toml: String,
    pub aqs: Config,
    pub jamming: Config,
    /// Every reduction from the paper's protocol, for the report.
    pub reductions: Vec<String>,
}

fn sweep_text(
    n: usize,
    phis: &[f64],
    rates: &[f64],
    seeds: usize,
    strain: f64,
    lo: f64,
    step: f64,
) -> String {
    let list = |v: &[f64]| v.iter().map(|x| format!("{x:e}")).collect::<Vec<_>>().join(", ");
    format!(
        "[set]\n\"system.n\" = {n}\n\"shear.strain\" = {strain:?}\n\"shear.window\" = [{lo:?}, {strain:?}]\n\
         \"shear.max_strain_step\" = {step:e}\n\n[grid]\n\"system.phi\" = [{}]\n\"shear.rate\" = [{}]\n\
         \"system.seed\" = {{ from = 1, count = {seeds} }}\n",
        list(phis),
        list(rates)
    )
}

/// `sweep` (a [`sweep_text`]) that also samples the velocity correlations every `every` of
/// strain.
fn with_correlations(sweep: String, every: f64) -> String {
    sweep.replace("\n\n[grid]", &format!("\n\"output.correlation_every\" = {every:e}\n\n[grid]"))
}

pub fn plan(preset: Preset) -> Plan {
    let mut aqs = Config::default();
    aqs.system.phi = 0.65;
    let mut jam = Config::default();
    jam.system.phi = 0.64;
    match preset {
        Preset::Paper => {
            let mut phis = vec![0.62, 0.625, 0.63];
            phis.extend((1..=20).map(|k| 0.63 + 0.001 * k as f64));
            aqs.system.n = 1000;
            jam.system.n = 1000;
            Plan {
                preset,
                sweep_toml: sweep_text(
                    1000,
                    &phis,
                    &[1e-6, 1e-5, 1e-4, 1e-3, 1e-2],
                    20,
                    5.0,
                    1.0,
                    1e-6,
                ),
                aqs,
                jamming: jam,
                reductions: vec!["one AQS sample for sigma_Y (the paper averages >= 20)".into()],
            }
        }
        Preset::Lowrate => {
            aqs.system.n = 1000;
            aqs.aqs.strain = 3.0;
            aqs.aqs.window = [1.0, 3.0];
            jam.system.n = 1000;
            jam.jamming.samples = 20;
            Plan {
                preset,
                sweep_toml: sweep_text(
                    1000,
                    &LOWRATE_PHIS,
                    &[1e-6, 1e-5, 1e-4, 1e-3, 1e-2],
                    4,
                    3.0,
                    1.0,
                    1e-6,
                ),
                aqs,
                jamming: jam,
                reductions: vec![
                    "N = 1000, 7 phi values in [0.62, 0.65], dense near the peak (paper grid: 23 values, 0.001 apart near the peak)".into(),
                    "4 samples per (phi, rate) point (paper: >= 20)".into(),
                    "strain 3 with the window 1 < gamma <= 3 (paper: 5 and 1 < gamma < 5)".into(),
                    "AQS: strain 3, window 1-3 (docs/model.md §4.2 allows it), one sample (paper: >= 20)".into(),
                    "jamming point: 20 samples (paper 60)".into(),
                ],
            }
        }
        Preset::Quick => {
            aqs.system.n = 500;
            aqs.aqs.strain_step = 5e-4;
            aqs.aqs.strain = 0.6;
            aqs.aqs.window = [0.2, 0.6];
            jam.system.n = 256;
            jam.jamming.samples = 4;
            jam.jamming.strain = 0.2;
            jam.jamming.average_from = 0.1;
            Plan {
                preset,
                sweep_toml: with_correlations(
                    sweep_text(
                        1000,
                        &[0.62, 0.63, 0.635, 0.64, 0.645, 0.65, 0.655],
                        &[1e-4, 1e-3, 1e-2],
                        QUICK_SEEDS,
                        3.0,
                        1.0,
                        1e-4,
                    ),
                    QUICK_CORRELATION_EVERY,
                ),
                aqs,
                jamming: jam,
                reductions: vec![
                    "N = 1000, 7 phi values in [0.62, 0.655] (paper grid: 23 values, 0.001 apart near the peak)".into(),
                    "rates 1e-4 ... 1e-2 (paper: down to 1e-6), 5 samples per point (paper: >= 20)".into(),
                    "strain 3 with the window 1 < gamma <= 3 (paper: 5 and 1 < gamma < 5)".into(),
                    "max_strain_step 1e-4 (paper: 1e-6), so Delta t = 0.1 t0 for rates <= 1e-3".into(),
                    "AQS: N = 500, Delta gamma = 5e-4 (paper 5e-5), gamma to 0.6, window 0.2-0.6, one sample".into(),
                    "jamming point: N = 256, 4 samples (paper 60), gamma to 0.2 averaged over gamma >= 0.1 (paper: to 1, over >= 0.5)".into(),
                ],
            }
        }
        Preset::Tiny => {
            aqs.system.n = 64;
            aqs.aqs.strain_step = 2e-3;
            aqs.aqs.strain = 0.06;
            aqs.aqs.window = [0.02, 0.06];
            jam.system.n = 64;
            jam.jamming.samples = 2;
            jam.jamming.strain = 0.01;
            jam.jamming.average_from = 0.0;
            jam.jamming.pressure = 1e-3;
            Plan {
                preset,
                // With the velocity correlations, so that the test walks their figure too.
                sweep_toml: with_correlations(
                    sweep_text(64, &[0.62, 0.64, 0.66], &[1e-3, 1e-2], 2, 0.3, 0.1, 1e-3),
                    1e-2,
                ),
                aqs,
                jamming: jam,
                reductions: vec!["tiny test preset: N = 64, seconds".into()],
            }
        }
    }
}

/// The sweep file a reproduction writes for its sweep stage.
pub const SWEEP_INPUT: &str = "sweep_input.toml";
/// Extra points for a reproduction's sweep (`[[extra]]` blocks, what the report's peak
/// resolution suggests), kept beside it and appended to the preset's sweep on every run.
pub const REFINE: &str = "refine.toml";

/// Write the sweep file of `plan` in `out`: the preset's grid, then `out/refine.toml` when
/// there is one. Returns its path.
pub fn write_sweep_input(plan: &Plan, out: &Path) -> Result<std::path::PathBuf, Error> {
    let mut text = plan.sweep_toml.clone();
    let refine = out.join(REFINE);
    if refine.exists() {
        let extra = std::fs::read_to_string(&refine).map_err(|e| Error::io(&refine, e))?;
        text.push_str(&format!("\n# from {REFINE}\n{extra}"));
    }
    let sweep_file = out.join(SWEEP_INPUT);
    crate::io::write_atomic(&sweep_file, text.as_bytes())?;
    Ok(sweep_file)
}
