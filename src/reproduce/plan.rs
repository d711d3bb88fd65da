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

/// The 2D presets' phi grids: the 3D grids' offsets from the paper's phi_J (0.6461) moved to
/// the 2D one at N = 256 (0.8414, results/jamming2d_n256), rounded to 0.001: the quick grid spans
/// phi_J - 0.026 ... phi_J + 0.009 and the low-rate one is dense in the last 0.011 below phi_J,
/// where the slow-rate peaks sit in 3D (docs/model.md §16).
pub const QUICK_PHIS_2D: [f64; 7] = [0.815, 0.825, 0.83, 0.835, 0.84, 0.845, 0.85];
pub const LOWRATE_PHIS_2D: [f64; 7] = [0.815, 0.825, 0.83, 0.835, 0.838, 0.841, 0.845];
/// The 2D stand-in for the paper's phi = 0.65 (its AQS, flow-curve and z(rate) claims): the
/// same 0.004 above phi_J.
pub const FLOW_PHI_2D: f64 = 0.845;
/// Where the 2D jamming protocol starts (docs/model.md §5.1: a little below phi_J; the results/jamming2d_n256
/// config).
pub const JAMMING_START_PHI_2D: f64 = 0.84;
/// The shear-driven jamming point of the 2D 50:50, 1:1.4 mixture, Vågberg, Olsson & Teitel,
/// PRE 83, 031307 (2011) (arXiv:1007.2595), extrapolated to large N; O'Hern et al. (2003) give
/// 0.84 under compression.
pub const PLANAR_PHI_J: f64 = 0.843;

/// What a preset's claims are judged against: its dimension, the jamming point its figures mark
/// and its phi_J claim compares with, the phi range of the paper's "no peak at 1e-2" claim and
/// the isostatic range of z without rattlers. In 3D the paper's; in 2D the same criteria on the
/// 2D anchors (docs/model.md §16).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Reference {
    pub dimension: u8,
    pub phi_j: f64,
    /// Where `phi_j` comes from, for the figures and the report.
    pub phi_j_source: String,
    pub phi_range: [f64; 2],
    pub z_isostatic: [f64; 2],
    /// The project's own jamming points at small N (20 samples each), what a reproduction's
    /// jamming stage at that N is judged against: small systems jam lower (docs/model.md §10).
    #[serde(default)]
    pub phi_j_at: Vec<FiniteSize>,
}

/// A jamming point measured at one N, and where it is committed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FiniteSize {
    pub n: usize,
    pub phi_j: f64,
    pub se: f64,
    pub source: String,
}

impl FiniteSize {
    fn new(n: usize, phi_j: f64, se: f64, source: &str) -> Self {
        FiniteSize { n, phi_j, se, source: source.into() }
    }
}

impl Reference {
    /// The paper's (3D): phi_J = 0.6461, the range [0.62, 0.65], z_nr in 6.0-6.15
    /// (docs/model.md §10).
    pub fn paper() -> Self {
        Reference {
            dimension: 3,
            phi_j: PAPER_PHI_J,
            phi_j_source: "paper".into(),
            phi_range: [0.62, 0.65],
            z_isostatic: [6.0, 6.15],
            // results/jamming_n256/summary.json: 20 samples of the paper's protocol.
            phi_j_at: vec![FiniteSize::new(256, 0.64330, 0.00023, "results/jamming_n256")],
        }
    }

    /// Two dimensions: phi_J from [`PLANAR_PHI_J`]; the range [0.815, 0.845] (the paper's,
    /// moved as the grids are); z_nr from 3.99, the isostatic count of a periodic packing of
    /// N_nr ~ 230 disks, 2d - 2(d - 1)/N_nr (the 3D lower bound 6.0 sits at its N -> infinity
    /// value instead, since its N is 4x larger), to 4.1, 2.5 % above 2d as 6.15 is above 6.
    pub fn planar() -> Self {
        Reference {
            dimension: 2,
            phi_j: PLANAR_PHI_J,
            phi_j_source: "Vågberg et al. 2011, 2D".into(),
            phi_range: [QUICK_PHIS_2D[0], FLOW_PHI_2D],
            z_isostatic: [3.99, 4.1],
            // results/jamming2d_n256/summary.json: 20 samples.
            phi_j_at: vec![FiniteSize::new(256, 0.84140, 0.00022, "results/jamming2d_n256")],
        }
    }
}

impl Reference {
    /// The reference of a preset's dimension.
    pub fn of(dimension: u8) -> Self {
        if dimension == 2 {
            Reference::planar()
        } else {
            Reference::paper()
        }
    }
}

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
    /// The quick preset for disks (docs/model.md §16): N = 1024 on [`QUICK_PHIS_2D`].
    Quick2d,
    /// The low-rate preset for disks: N = 1024 on [`LOWRATE_PHIS_2D`], rates 1e-6 ... 1e-2.
    Lowrate2d,
    /// The tiny preset for disks.
    Tiny2d,
}

impl Preset {
    /// Long enough that `reproduce` prints its cost estimate before starting.
    pub fn is_long(self) -> bool {
        matches!(self, Preset::Lowrate | Preset::Paper | Preset::Lowrate2d)
    }

    /// The spatial dimension of its runs.
    pub fn dimension(self) -> u8 {
        if matches!(self, Preset::Quick2d | Preset::Lowrate2d | Preset::Tiny2d) {
            2
        } else {
            3
        }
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

impl Plan {
    /// What the claims are judged against: derived from the preset, not stored, so a plan.json
    /// written by an older build (with a `reference` of its own, or none) is judged by this
    /// build's reference.
    pub fn reference(&self) -> Reference {
        Reference::of(self.preset.dimension())
    }
}

/// A preset's sweep before it is written as a sweep file.
struct Grid {
    n: usize,
    phis: Vec<f64>,
    rates: Vec<f64>,
    seeds: usize,
    strain: f64,
    /// The window's start (it ends at `strain`).
    lo: f64,
    step: f64,
    /// Strain between velocity-correlation samples (none: not sampled).
    correlation_every: Option<f64>,
    dimension: u8,
}

impl Grid {
    fn new(n: usize, phis: &[f64], rates: &[f64], seeds: usize, strain: f64, lo: f64) -> Self {
        Grid {
            n,
            phis: phis.to_vec(),
            rates: rates.to_vec(),
            seeds,
            strain,
            lo,
            step: 1e-6,
            correlation_every: None,
            dimension: 3,
        }
    }

    /// The sweep file. A 3D grid writes no dimension key, so the 3D presets' task configs (and
    /// their run identities) are the ones they had before 2D existed.
    fn toml(&self) -> String {
        let list = |v: &[f64]| v.iter().map(|x| format!("{x:e}")).collect::<Vec<_>>().join(", ");
        let (n, strain, lo, step, seeds) = (self.n, self.strain, self.lo, self.step, self.seeds);
        let mut set = vec![
            format!("\"system.n\" = {n}"),
            format!("\"shear.strain\" = {strain:?}"),
            format!("\"shear.window\" = [{lo:?}, {strain:?}]"),
            format!("\"shear.max_strain_step\" = {step:e}"),
        ];
        if let Some(every) = self.correlation_every {
            set.push(format!("\"output.correlation_every\" = {every:e}"));
        }
        if self.dimension != 3 {
            set.push(format!("\"system.dimension\" = {}", self.dimension));
        }
        format!(
            "[set]\n{}\n\n[grid]\n\"system.phi\" = [{}]\n\"shear.rate\" = [{}]\n\
             \"system.seed\" = {{ from = 1, count = {seeds} }}\n",
            set.join("\n"),
            list(&self.phis),
            list(&self.rates)
        )
    }
}

/// What a preset runs, before the sweep is written.
struct Parts {
    grid: Grid,
    aqs: Config,
    jamming: Config,
    /// The reduction of N and the phi grid (none where the grid is the paper's): the report's
    /// first, and the one the 2D form rewrites.
    grid_note: Option<String>,
    /// The other reductions, in the report's order.
    reductions: Vec<String>,
}

pub fn plan(preset: Preset) -> Plan {
    let p = match preset {
        Preset::Quick2d => planar(Preset::Quick, &QUICK_PHIS_2D, 1024),
        Preset::Lowrate2d => planar(Preset::Lowrate, &LOWRATE_PHIS_2D, 1024),
        Preset::Tiny2d => planar(Preset::Tiny, &[0.80, 0.83, 0.86], 64),
        _ => spatial(preset),
    };
    Plan {
        preset,
        sweep_toml: p.grid.toml(),
        aqs: p.aqs,
        jamming: p.jamming,
        reductions: p.grid_note.into_iter().chain(p.reductions).collect(),
    }
}

/// The 2D form of a 3D preset (docs/model.md §16): the same rates, seeds, strains, steps and
/// stage settings for disks, on `phis` with `n` disks in the sweep; the AQS stage at
/// [`FLOW_PHI_2D`] and the jamming protocol from [`JAMMING_START_PHI_2D`], both at the 3D
/// stages' N.
fn planar(base: Preset, phis: &[f64], n: usize) -> Parts {
    let mut p = spatial(base);
    p.grid.phis = phis.to_vec();
    p.grid.n = n;
    p.grid.dimension = 2;
    for (c, phi) in [(&mut p.aqs, FLOW_PHI_2D), (&mut p.jamming, JAMMING_START_PHI_2D)] {
        c.system.dimension = 2;
        c.system.phi = phi;
    }
    let first = format!(
        "two dimensions (disks, docs/model.md §16): N = {n}, {} phi values in [{}, {}] around the 2D phi_J; the paper is 3D",
        phis.len(),
        phis[0],
        phis[phis.len() - 1]
    );
    p.grid_note = Some(first);
    p
}

fn spatial(preset: Preset) -> Parts {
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
            Parts {
                grid: Grid::new(1000, &phis, &[1e-6, 1e-5, 1e-4, 1e-3, 1e-2], 20, 5.0, 1.0),
                aqs,
                jamming: jam,
                grid_note: None,
                reductions: vec!["one AQS sample for sigma_Y (the paper averages >= 20)".into()],
            }
        }
        Preset::Lowrate => {
            aqs.system.n = 1000;
            aqs.aqs.strain = 3.0;
            aqs.aqs.window = [1.0, 3.0];
            jam.system.n = 1000;
            jam.jamming.samples = 20;
            Parts {
                grid: Grid::new(1000, &LOWRATE_PHIS, &[1e-6, 1e-5, 1e-4, 1e-3, 1e-2], 4, 3.0, 1.0),
                aqs,
                jamming: jam,
                grid_note: Some("N = 1000, 7 phi values in [0.62, 0.65], dense near the peak (paper grid: 23 values, 0.001 apart near the peak)".into()),
                reductions: vec![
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
            let phis = [0.62, 0.63, 0.635, 0.64, 0.645, 0.65, 0.655];
            let mut grid = Grid::new(1000, &phis, &[1e-4, 1e-3, 1e-2], QUICK_SEEDS, 3.0, 1.0);
            grid.step = 1e-4;
            grid.correlation_every = Some(QUICK_CORRELATION_EVERY);
            Parts {
                grid,
                aqs,
                jamming: jam,
                grid_note: Some("N = 1000, 7 phi values in [0.62, 0.655] (paper grid: 23 values, 0.001 apart near the peak)".into()),
                reductions: vec![
                    "rates 1e-4 ... 1e-2 (paper: down to 1e-6), 5 samples per point (paper: >= 20)".into(),
                    "strain 3 with the window 1 < gamma <= 3 (paper: 5 and 1 < gamma < 5)".into(),
                    "max_strain_step 1e-4 (paper: 1e-6), so Delta t = 0.1 t0 for rates <= 1e-3".into(),
                    "AQS: N = 500, Delta gamma = 5e-4 (paper 5e-5), gamma to 0.6, window 0.2-0.6, one sample".into(),
                    "jamming point: N = 256, 4 samples (paper 60), gamma to 0.2 averaged over gamma >= 0.1 (paper: to 1, over >= 0.5)".into(),
                ],
            }
        }
        _ => {
            aqs.system.n = 64;
            aqs.aqs.strain_step = 2e-3;
            aqs.aqs.strain = 0.06;
            aqs.aqs.window = [0.02, 0.06];
            jam.system.n = 64;
            jam.jamming.samples = 2;
            jam.jamming.strain = 0.01;
            jam.jamming.average_from = 0.0;
            jam.jamming.pressure = 1e-3;
            let mut grid = Grid::new(64, &[0.62, 0.64, 0.66], &[1e-3, 1e-2], 2, 0.3, 0.1);
            grid.step = 1e-3;
            // With the velocity correlations, so that the test walks their figure too.
            grid.correlation_every = Some(1e-2);
            Parts {
                grid,
                aqs,
                jamming: jam,
                grid_note: Some("tiny test preset: N = 64, seconds".into()),
                reductions: Vec::new(),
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The 3D presets write the sweep files their committed campaigns ran from
    /// (results/quick and results/lowrate), so a rerun finds their tasks finished.
    #[test]
    fn the_3d_presets_write_the_committed_campaigns_sweep_files() {
        assert_eq!(
            plan(Preset::Quick).sweep_toml,
            include_str!("../../results/quick/sweep_input.toml")
        );
        assert_eq!(
            plan(Preset::Lowrate).sweep_toml,
            include_str!("../../results/lowrate/sweep_input.toml")
        );
        assert_eq!(plan(Preset::Quick).reference(), Reference::paper());
        // And the reductions their reports list, in the same order.
        for (p, json) in [
            (Preset::Quick, include_str!("../../results/quick/plan.json")),
            (Preset::Lowrate, include_str!("../../results/lowrate/plan.json")),
        ] {
            let committed: Plan = serde_json::from_str(json).unwrap();
            assert_eq!(plan(p).reductions, committed.reductions, "{p:?}");
        }
    }

    #[test]
    fn the_2d_presets_plan_disks_on_the_2d_grid_with_the_3d_rates_and_stages() {
        for (p2, p3, phis) in [
            (Preset::Quick2d, Preset::Quick, &QUICK_PHIS_2D),
            (Preset::Lowrate2d, Preset::Lowrate, &LOWRATE_PHIS_2D),
        ] {
            let (a, b) = (plan(p2), plan(p3));
            assert_eq!(p2.dimension(), 2);
            assert_eq!(a.reference().dimension, 2);
            let dir = tempfile::tempdir().unwrap();
            let f = dir.path().join("s.toml");
            std::fs::write(&f, &a.sweep_toml).unwrap();
            let t = crate::sweep::plan(&f).unwrap();
            std::fs::write(&f, &b.sweep_toml).unwrap();
            let t3 = crate::sweep::plan(&f).unwrap();
            assert_eq!(t.tasks.len(), t3.tasks.len());
            for (x, y) in t.tasks.iter().zip(&t3.tasks) {
                let (c, c3) = (&x.config, &y.config);
                assert_eq!((c.system.dimension, c.system.n), (2, 1024));
                assert!(phis.contains(&c.system.phi), "{}", c.system.phi);
                assert_eq!(c.shear.rate, c3.shear.rate);
                assert_eq!(c.system.seed, c3.system.seed);
                assert_eq!(c.shear.max_strain_step, c3.shear.max_strain_step);
                assert_eq!(c.output.correlation_every, c3.output.correlation_every);
                c.validate().unwrap();
            }
            for (c, c3) in [(&a.aqs, &b.aqs), (&a.jamming, &b.jamming)] {
                assert_eq!(c.system.dimension, 2);
                assert_eq!(c.system.n, c3.system.n);
                assert_eq!(c.aqs.strain, c3.aqs.strain);
                assert_eq!(c.jamming.samples, c3.jamming.samples);
                c.validate().unwrap();
            }
            assert_eq!(a.aqs.system.phi, FLOW_PHI_2D);
            assert!(a.reductions[0].starts_with("two dimensions"));
            assert_eq!(a.reductions.len(), b.reductions.len());
        }
    }

    /// A plan.json of session 24 stored its reference, and one written mid-session had no
    /// `phi_j_at`: it reads, and is judged by this build's reference for its preset.
    #[test]
    fn a_stored_reference_is_ignored_for_the_presets() {
        let mut v = serde_json::to_value(plan(Preset::Tiny2d)).unwrap();
        let mut stale = serde_json::to_value(Reference::planar()).unwrap();
        stale.as_object_mut().unwrap().remove("phi_j_at");
        v.as_object_mut().unwrap().insert("reference".into(), stale);
        let q: Plan = serde_json::from_value(v).unwrap();
        assert_eq!(q.preset, Preset::Tiny2d);
        assert_eq!(q.reference(), Reference::planar());
        assert_eq!(q.reference().phi_j_at.len(), 1);
        let p: Plan =
            serde_json::from_value(serde_json::to_value(plan(Preset::Tiny)).unwrap()).unwrap();
        assert_eq!(p.reference(), Reference::paper());
    }
}
