//! GSD trajectories (HOOMD schema, docs/model.md §6.7): the frames hold the run's states in the
//! sheared triclinic box, and a run killed after writing frames its checkpoint does not count
//! resumes to the frames of an uninterrupted run.

use crate::common::small_config;
use hoomd_gsd::file_layer::{GsdFile, Mode};
use softshear::config::{Config, TrajectoryFormat};
use softshear::io::{gsd::GsdTrajectory, xyz};
use softshear::run::{self, Outcome};
use std::path::Path;

use crate::common::shear as go;

fn config() -> Config {
    let mut c = small_config(128, 0.62, 1e-2, 0.2);
    c.shear.max_strain_step = 1e-3;
    c.output.trajectory_every = 0.02;
    c.output.trajectory_format = TrajectoryFormat::Gsd;
    c
}

/// (step, positions, names of the chunks present) of every frame.
type FrameSummary = (u64, Vec<[f32; 3]>, Vec<String>);

fn frames(path: &Path) -> Vec<FrameSummary> {
    let f = GsdFile::open(path, Mode::Read).unwrap();
    let mut names: Vec<String> = f.name_id().keys().cloned().collect();
    names.sort();
    (0..f.n_frames())
        .map(|k| {
            let step = f.iter_scalars::<u64>(k, "configuration/step").unwrap().next().unwrap();
            let present = names.iter().filter(|n| f.find_chunk(k, n).is_some()).cloned().collect();
            (step, f.iter_arrays::<f32, 3>(k, "particles/position").unwrap().collect(), present)
        })
        .collect()
}

#[test]
fn the_last_frame_is_the_final_state_in_the_sheared_box() {
    let tmp = tempfile::tempdir().unwrap();
    let c = config();
    go(&c, tmp.path(), None);
    let path = tmp.path().join(run::TRAJECTORY_GSD);
    let all = frames(&path);
    assert_eq!(all.len(), 11, "strain 0, 0.02, ..., 0.2");
    assert_eq!(all.last().unwrap().0, 200);
    let f = GsdFile::open(&path, Mode::Read).unwrap();
    let last = f.n_frames() - 1;
    let bx: Vec<f32> = f.iter_scalars(last, "configuration/box").unwrap().collect();
    let fin = xyz::read(&tmp.path().join(run::FINAL)).unwrap();
    let l = fin.space.l;
    assert!(
        (bx[0] as f64 - l).abs() < 1e-5 && (bx[3] as f64 - fin.space.offset() / l).abs() < 1e-6
    );
    // Each position is the final one up to a vector of the sheared lattice, inside the box.
    let xy = bx[3] as f64;
    for (p, q) in all.last().unwrap().1.iter().zip(&fin.pos) {
        let (x, y, z) = (p[0] as f64, p[1] as f64, p[2] as f64);
        assert!(y.abs() <= 0.5 * l && z.abs() <= 0.5 * l && (x - xy * y).abs() <= 0.5 * l + 1e-4);
        let d = [x + 0.5 * l - q.x, y + 0.5 * l - q.y, z + 0.5 * l - q.z];
        let ny = (d[1] / l).round();
        let dx = d[0] - ny * xy * l;
        let off = [dx - (dx / l).round() * l, d[1] - ny * l, d[2] - (d[2] / l).round() * l];
        assert!(off.iter().all(|o| o.abs() < 1e-4), "{p:?} against {q:?}");
    }
    let types: Vec<u32> = f.iter_scalars(last, "particles/typeid").unwrap().collect();
    assert_eq!(&types[..4], &[0, 1, 0, 1], "even ids small");
}

#[test]
fn frames_past_the_checkpoint_are_dropped_on_resume() {
    resumes_to_the_uninterrupted_frames(&config(), 12);
}

#[test]
fn frictional_volume_mass_frames_keep_omega_and_mass_on_resume() {
    // Friction logs omega and volume masses write particles/mass: the copy on resume must
    // carry both (it once dropped them, and the resumed file lost two chunks per frame).
    let mut c = config();
    c.contact.friction = 0.5;
    // Built in code, the tangential law's defaults are unresolved (config.toml records them
    // resolved): the resume must see the same law (it once refused, "a different config").
    c.system.masses = softshear::sizes::Masses::Volume;
    resumes_to_the_uninterrupted_frames(&c, 14);
    let tmp = tempfile::tempdir().unwrap();
    go(&c, tmp.path(), None);
    let f = GsdFile::open(tmp.path().join(run::TRAJECTORY_GSD), Mode::Read).unwrap();
    let mass: Vec<f32> = f.iter_scalars::<f32>(0, "particles/mass").unwrap().collect();
    let d: Vec<f32> = f.iter_scalars::<f32>(0, "particles/diameter").unwrap().collect();
    // m ∝ d^3 with the mean mass system.mass: the large/small ratio 1.4^3.
    let (lo, hi) = mass.iter().fold((f32::MAX, f32::MIN), |(a, b), &m| (a.min(m), b.max(m)));
    assert!((hi / lo - 1.4f32.powi(3)).abs() < 1e-4, "{lo} {hi}");
    let mean = mass.iter().map(|&m| m as f64).sum::<f64>() / mass.len() as f64;
    assert!((mean - c.system.mass).abs() < 1e-6, "mean mass {mean}");
    let density = mass[0] / d[0].powi(3);
    assert!(mass.iter().zip(&d).all(|(m, di)| (m / di.powi(3) - density).abs() < 1e-5));
}

fn resumes_to_the_uninterrupted_frames(c: &Config, chunks: usize) {
    let tmp = tempfile::tempdir().unwrap();
    let (whole, part) = (tmp.path().join("whole"), tmp.path().join("part"));
    let c = c.clone();
    go(&c, &whole, None);
    assert!(matches!(go(&c, &part, Some(100)), Outcome::Interrupted { .. }));
    // As if killed after writing a frame the checkpoint does not count.
    let path = part.join(run::TRAJECTORY_GSD);
    let counted = frames(&path).len() as u64;
    let mut t = GsdTrajectory::open(&path, false, counted).unwrap();
    let junk = xyz::read(&whole.join(run::FINAL)).unwrap();
    t.frame(&junk, &vec![0.0; junk.len()], &vec![0; junk.len()]).unwrap();
    t.sync().unwrap();
    drop(t);
    assert_eq!(frames(&path).len() as u64, counted + 1);
    assert!(matches!(go(&c, &part, None), Outcome::Completed(_)));
    // The same frames with the same chunks: the copy on resume keeps every chunk written.
    let (resumed, uninterrupted) = (frames(&path), frames(&whole.join(run::TRAJECTORY_GSD)));
    assert_eq!(resumed, uninterrupted);
    assert_eq!(resumed[0].2.len(), chunks, "{:?}", resumed[0].2);
    assert!(resumed.iter().all(|f| f.2.len() == chunks), "a frame lost chunks");
    // Fewer frames than counted is refused.
    assert!(GsdTrajectory::open(&path, false, 12).is_err());
}
