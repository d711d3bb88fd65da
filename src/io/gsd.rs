//! Trajectories in GSD with the HOOMD schema (gsd.readthedocs.io, "HOOMD Schema"), the native
//! format of HOOMD-blue that OVITO, freud and the `gsd` Python package read; the binary layout
//! is hoomd-gsd's file layer (the HOOMD team's Rust implementation).
//!
//! The Lees-Edwards box is the triclinic HOOMD box [L, L, L, xy, 0, 0] with xy = Delta/L, Delta
//! the image offset (the lattice a = (L,0,0), b = (Delta,L,0), c = (0,0,L) of docs/model.md
//! §3.3, exactly as in the extended XYZ). Positions are mapped into that box, centred on the
//! origin as HOOMD requires. Per frame: `configuration/step`, `configuration/dimensions`,
//! `configuration/box`, `particles/N`, `particles/types` (S, L), `particles/typeid`,
//! `particles/diameter`, `particles/position`, `particles/velocity` (the peculiar velocity),
//! and under `log/`: `particles/sigma_i`, `particles/z_i` and `softshear/strain` (the
//! accumulated strain, which the tilt alone loses). The schema stores position, velocity,
//! box and diameter in single precision: GSD is for looking and analysing, extended XYZ for
//! restarting exactly.

use crate::error::Error;
use crate::state::State;
use hoomd_gsd::file_layer::{GsdFile, Mode};
use std::path::{Path, PathBuf};

/// The file's application field.
const APPLICATION: &str = concat!("softshear ", env!("CARGO_PKG_VERSION"));

/// An open trajectory.
pub struct GsdTrajectory {
    file: GsdFile,
    path: PathBuf,
}

fn gsd_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Format { path: path.display().to_string(), what: format!("GSD: {e}") }
}

impl GsdTrajectory {
    /// Create the file, or for a resumed run reopen it holding the first `frames` frames, the
    /// ones its checkpoint counts: a run killed after writing frames past its last checkpoint
    /// writes them again, so those are dropped (by copying the counted frames), and a file
    /// with fewer frames than counted is refused.
    pub fn open(path: &Path, fresh: bool, frames: u64) -> Result<Self, Error> {
        let create = || GsdFile::create(path, APPLICATION, "hoomd", (1, 4));
        if fresh || (frames == 0 && !path.exists()) {
            let file = create().map_err(|e| gsd_err(path, e))?;
            return Ok(Self { file, path: path.into() });
        }
        let file = GsdFile::open(path, Mode::Write).map_err(|e| gsd_err(path, e))?;
        let have = file.n_frames();
        if have < frames {
            return Err(gsd_err(
                path,
                format!("{have} frames, fewer than the {frames} the checkpoint counts"),
            ));
        }
        if have == frames {
            return Ok(Self { file, path: path.into() });
        }
        let tmp = path.with_extension("gsd.tmp");
        let mut out =
            GsdFile::create(&tmp, APPLICATION, "hoomd", (1, 4)).map_err(|e| gsd_err(&tmp, e))?;
        for f in 0..frames {
            copy_frame(&file, &mut out, f).map_err(|e| gsd_err(path, e))?;
        }
        out.sync_all().map_err(|e| gsd_err(&tmp, e))?;
        drop((file, out));
        std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))?;
        let file = GsdFile::open(path, Mode::Write).map_err(|e| gsd_err(path, e))?;
        Ok(Self { file, path: path.into() })
    }

    /// Frames written so far.
    pub fn frames(&self) -> u64 {
        self.file.n_frames()
    }

    /// Append one frame (particles in id order, as in the extended XYZ).
    pub fn frame(&mut self, state: &State, sigma_i: &[f64], z_i: &[u32]) -> Result<(), Error> {
        self.write(state, sigma_i, z_i).map_err(|e| gsd_err(&self.path, e))
    }

    fn write(&mut self, state: &State, sigma_i: &[f64], z_i: &[u32]) -> Result<(), String> {
        let sp = &state.space;
        let l = sp.l;
        let xy = sp.offset() / l;
        let mut order: Vec<usize> = (0..state.len()).collect();
        order.sort_by_key(|&k| state.id[k]);
        let split = state.species_split();
        let large = |k: usize| 2.0 * state.radius[k] >= split;
        let position = order.iter().map(|&k| {
            let r = sp.wrap(state.pos[k]);
            let z = if sp.is_planar() { 0.0 } else { r.z - 0.5 * l };
            let y = r.y - 0.5 * l;
            // Fractional coordinate along a, wrapped into [-1/2, 1/2).
            let mut s1 = (r.x - 0.5 * l - xy * y) / l;
            s1 -= (s1 + 0.5).floor();
            [(s1 * l + xy * y) as f32, y as f32, z as f32]
        });
        let f = &mut self.file;
        let e = |e: hoomd_gsd::file_layer::WriteError| e.to_string();
        f.write_scalars("configuration/step", [state.step]).map_err(e)?;
        // HOOMD-blue's 2D box has Lz = 0 (docs/model.md §16).
        let (dims, lz) = if sp.is_planar() { (2u8, 0.0) } else { (3u8, l as f32) };
        f.write_scalars("configuration/dimensions", [dims]).map_err(e)?;
        let bx = [l as f32, l as f32, lz, xy as f32, 0.0, 0.0];
        f.write_scalars("configuration/box", bx).map_err(e)?;
        f.write_scalars("particles/N", [state.len() as u32]).map_err(e)?;
        let types = ["S", "L"].map(|t| {
            let mut name = [0u8; 2];
            name[0] = t.as_bytes()[0];
            name
        });
        f.write_arrays("particles/types", types).map_err(e)?;
        f.write_scalars("particles/typeid", order.iter().map(|&k| large(k) as u32)).map_err(e)?;
        let diameter = order.iter().map(|&k| (2.0 * state.radius[k]) as f32);
        f.write_scalars("particles/diameter", diameter).map_err(e)?;
        f.write_arrays("particles/position", position).map_err(e)?;
        let velocity = order.iter().map(|&k| state.vel[k].to_array().map(|v| v as f32));
        f.write_arrays("particles/velocity", velocity).map_err(e)?;
        f.write_scalars("log/particles/sigma_i", order.iter().map(|&k| sigma_i[k])).map_err(e)?;
        f.write_scalars("log/particles/z_i", order.iter().map(|&k| z_i[k])).map_err(e)?;
        if !state.mass.is_empty() {
            // HOOMD's particles/mass (default 1) for unequal masses (docs/model.md §1.1).
            let mass = order.iter().map(|&k| state.mass[k] as f32);
            f.write_scalars("particles/mass", mass).map_err(e)?;
        }
        if !state.omega.is_empty() {
            // Spheres carry no orientation, so not HOOMD's quaternion angmom: omega as logged.
            let omega = order.iter().map(|&k| state.omega[k].to_array());
            f.write_arrays("log/particles/omega", omega).map_err(e)?;
        }
        f.write_scalars("log/softshear/strain", [sp.strain]).map_err(e)?;
        f.end_frame().map_err(|e| e.to_string())
    }

    /// Write the buffered frames and sync them to disk (before a checkpoint counts them).
    pub fn sync(&mut self) -> Result<(), Error> {
        self.file.sync_all().map_err(|e| gsd_err(&self.path, e))
    }
}

/// Copy frame `f` of our own schema from `from` to `to`.
fn copy_frame(from: &GsdFile, to: &mut GsdFile, f: u64) -> Result<(), String> {
    fn scalars<T: hoomd_gsd::file_layer::Type + Copy>(
        from: &GsdFile,
        to: &mut GsdFile,
        f: u64,
        name: &str,
    ) -> Result<(), String> {
        let v: Vec<T> = from.iter_scalars::<T>(f, name).map_err(|e| e.to_string())?.collect();
        to.write_scalars(name, v).map_err(|e| e.to_string())
    }
    fn arrays<T: hoomd_gsd::file_layer::Type + Copy, const M: usize>(
        from: &GsdFile,
        to: &mut GsdFile,
        f: u64,
        name: &str,
    ) -> Result<(), String> {
        let v: Vec<[T; M]> =
            from.iter_arrays::<T, M>(f, name).map_err(|e| e.to_string())?.collect();
        to.write_arrays(name, v).map_err(|e| e.to_string())
    }
    scalars::<u64>(from, to, f, "configuration/step")?;
    scalars::<u8>(from, to, f, "configuration/dimensions")?;
    scalars::<f32>(from, to, f, "configuration/box")?;
    scalars::<u32>(from, to, f, "particles/N")?;
    arrays::<u8, 2>(from, to, f, "particles/types")?;
    scalars::<u32>(from, to, f, "particles/typeid")?;
    scalars::<f32>(from, to, f, "particles/diameter")?;
    arrays::<f32, 3>(from, to, f, "particles/position")?;
    arrays::<f32, 3>(from, to, f, "particles/velocity")?;
    scalars::<f64>(from, to, f, "log/particles/sigma_i")?;
    scalars::<u32>(from, to, f, "log/particles/z_i")?;
    // The chunks only some runs write: unequal masses and frictional rotations.
    if from.find_chunk(f, "particles/mass").is_some() {
        scalars::<f32>(from, to, f, "particles/mass")?;
    }
    if from.find_chunk(f, "log/particles/omega").is_some() {
        arrays::<f64, 3>(from, to, f, "log/particles/omega")?;
    }
    scalars::<f64>(from, to, f, "log/softshear/strain")?;
    to.end_frame().map_err(|e| e.to_string())
}
