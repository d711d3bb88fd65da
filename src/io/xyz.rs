//! Extended XYZ configurations (the format OVITO, ASE and ovito-python read), with the sheared
//! cell as `Lattice`. A Lees-Edwards box of edge L at offset Delta is the periodic lattice
//! a = (L,0,0), b = (Delta,L,0), c = (0,0,L), so the cell is exact, not a drawing aid.
//!
//! Comment line keys: `Lattice`,
//! `Properties=species:S:1:type:S:1:pos:R:3:radius:R:1:velo:R:3[...]`, `strain` (the
//! accumulated strain, which the offset alone loses), `step`, `softshear`. The species are
//! element placeholders, H for the small spheres (d = 1) and He for the large (d = 1.4), because
//! ASE, the common Python reader, takes species as element symbols; the `type` column keeps
//! the names S and L for OVITO and for people. Files of earlier builds (species S or L, no
//! type column) read as before. Frictional states add `omega:R:3` (angular velocities) after
//! `velo`. Per-particle extras (sigma_i, z_i) may follow. Numbers are written in shortest
//! round-trip form, so a configuration read back is bit-identical.
//!
//! A 2D state (docs/model.md §16) writes `pbc="T T F"`: ASE and OVITO then treat the cell as
//! periodic in x and y only, the disks at z = 0; a file so marked reads back as 2D.

use crate::error::Error;
use crate::space::LeesEdwardsBox;
use crate::state::{State, LARGE_DIAMETER, SMALL_DIAMETER};
use glam::DVec3;
use std::fmt::Write as _;
use std::path::Path;

/// The `pbc` of a 2D cell: periodic in the plane, not along z.
const PBC_2D: &str = "T T F";

/// Optional per-particle columns (slot order) written after the standard ones.
pub struct Extras<'a> {
    pub sigma_i: &'a [f64],
    pub z_i: &'a [u32],
}

/// One frame as text, particles in original-id order.
pub fn frame(state: &State, extras: Option<Extras>) -> String {
    let sp = &state.space;
    let l = sp.l;
    let mut s = String::with_capacity(state.len() * 120 + 300);
    let rotating = !state.omega.is_empty();
    let props = format!(
        "species:S:1:type:S:1:pos:R:3:radius:R:1:velo:R:3{}{}",
        if rotating { ":omega:R:3" } else { "" },
        if extras.is_some() { ":sigma_i:R:1:z_i:I:1" } else { "" }
    );
    let _ = writeln!(s, "{}", state.len());
    let _ = writeln!(
        s,
        "Lattice=\"{l} 0 0 {} {l} 0 0 0 {l}\" Properties={props} strain={} step={} pbc=\"{}\" softshear={}",
        sp.offset(),
        sp.strain,
        state.step,
        if sp.is_planar() { PBC_2D } else { "T T T" },
        env!("CARGO_PKG_VERSION")
    );
    let mut order: Vec<usize> = (0..state.len()).collect();
    order.sort_by_key(|&k| state.id[k]);
    let split = state.species_split();
    for k in order {
        let p = sp.wrap(state.pos[k]);
        let u = state.vel[k];
        let r = state.radius[k];
        let (species, kind) = if 2.0 * r < split { ("H", "S") } else { ("He", "L") };
        let _ = write!(s, "{species} {kind} {} {} {} {r} {} {} {}", p.x, p.y, p.z, u.x, u.y, u.z);
        if rotating {
            let w = state.omega[k];
            let _ = write!(s, " {} {} {}", w.x, w.y, w.z);
        }
        if let Some(e) = &extras {
            let _ = write!(s, " {} {}", e.sigma_i[k], e.z_i[k]);
        }
        s.push('\n');
    }
    s
}

/// Read the first frame of an extended XYZ file written by [`frame`] (or any file with a cubic
/// `Lattice` whose b vector may carry an x offset, species and pos, optionally radius and velo).
pub fn read(path: &Path) -> Result<State, Error> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse(&text).map_err(|what| Error::Format { path: path.display().to_string(), what })
}

/// The first frame of `text`. Lines after its particles must start another frame (a lone
/// count line): a header count below the particle lines would otherwise drop the rest silently.
pub fn parse(text: &str) -> Result<State, String> {
    let mut lines = text.lines();
    let frame = parse_frame(&mut lines)?;
    if let Some(next) = lines.find(|l| !l.trim().is_empty()) {
        if next.trim().parse::<usize>().is_err() {
            let n = frame.state.len();
            return Err(format!(
                "line 1: {n} particles, but more particle lines follow line {} (the count is too low)",
                n + 2
            ));
        }
    }
    Ok(frame.state)
}

/// One frame as read back: the state and the per-particle extras when the file has them.
#[derive(Clone, Debug)]
pub struct Frame {
    pub state: State,
    pub sigma_i: Option<Vec<f64>>,
    pub z_i: Option<Vec<u32>>,
}

/// Every frame of a trajectory file written by [`frame`] (for the Python package's loader).
pub fn parse_frames(text: &str) -> Result<Vec<Frame>, String> {
    let mut lines = text.lines().peekable();
    let mut frames = Vec::new();
    while lines.peek().is_some_and(|l| !l.trim().is_empty()) {
        let f = parse_frame(&mut lines).map_err(|e| format!("frame {}: {e}", frames.len()))?;
        frames.push(f);
    }
    Ok(frames)
}

fn parse_frame<'a>(lines: &mut impl Iterator<Item = &'a str>) -> Result<Frame, String> {
    let n: usize = lines
        .next()
        .and_then(|l| l.trim().parse().ok())
        .ok_or("line 1: expected the particle count")?;
    let comment = lines.next().ok_or("line 2: missing comment line")?;
    let lattice: Vec<f64> = quoted(comment, "Lattice")
        .ok_or("line 2: missing Lattice=\"...\"")?
        .split_whitespace()
        .map(|v| v.parse::<f64>().map_err(|_| format!("line 2: bad Lattice number {v}")))
        .collect::<Result<_, _>>()?;
    if lattice.len() != 9 {
        return Err("line 2: Lattice needs 9 numbers".into());
    }
    let l = lattice[0];
    let cubic = lattice[1] == 0.0
        && lattice[2] == 0.0
        && lattice[4] == l
        && lattice[5] == 0.0
        && lattice[6] == 0.0
        && lattice[7] == 0.0
        && lattice[8] == l;
    if !(cubic && l > 0.0 && l.is_finite()) {
        return Err(
            "line 2: Lattice must be a cubic box sheared along x: \"L 0 0 D L 0 0 0 L\"".into()
        );
    }
    let strain = match value(comment, "strain") {
        Some(v) => v.parse::<f64>().map_err(|_| "line 2: bad strain".to_string())?,
        None => lattice[3] / l,
    };
    let props = value(comment, "Properties").unwrap_or("species:S:1:pos:R:3");
    let cols = columns(props)?;
    let col = |name: &str| cols.iter().find(|c| c.0 == name).map(|c| c.1);
    let pos_c = col("pos").ok_or("Properties: no pos column")?;
    let rad_c = col("radius");
    let vel_c = col("velo");
    let spec_c = col("species");
    let omega_c = col("omega");
    let mut omega = Vec::new();
    let sigma_c = col("sigma_i");
    let z_c = col("z_i");
    let mut sigma_i = Vec::new();
    let mut z_i = Vec::new();
    // Before any allocation: a header claiming 1e12 particles is refused, not an abort.
    crate::memory::check_size(n).map_err(|e| e.to_string())?;
    let planar =
        quoted(comment, "pbc").is_some_and(|p| p.split_whitespace().eq(PBC_2D.split_whitespace()));
    let mut space = LeesEdwardsBox::of_dimension(l, if planar { 2 } else { 3 });
    space.strain = strain;
    let mut pos = Vec::with_capacity(n);
    let mut vel = Vec::with_capacity(n);
    let mut radius = Vec::with_capacity(n);
    for k in 0..n {
        let line = lines.next().ok_or_else(|| format!("expected {n} particles, found {k}"))?;
        let f: Vec<&str> = line.split_whitespace().collect();
        let num = |c: usize| -> Result<f64, String> {
            f.get(c)
                .and_then(|v| v.parse().ok())
                .ok_or_else(|| format!("particle line {}: bad or missing column {}", k + 1, c + 1))
        };
        pos.push(DVec3::new(num(pos_c)?, num(pos_c + 1)?, num(pos_c + 2)?));
        if let Some(c) = omega_c {
            omega.push(DVec3::new(num(c)?, num(c + 1)?, num(c + 2)?));
        }
        if let Some(c) = sigma_c {
            sigma_i.push(num(c)?);
        }
        if let Some(c) = z_c {
            z_i.push(num(c)? as u32);
        }
        vel.push(match vel_c {
            Some(c) => DVec3::new(num(c)?, num(c + 1)?, num(c + 2)?),
            None => DVec3::ZERO,
        });
        radius.push(match (rad_c, spec_c) {
            (Some(c), _) => num(c)?,
            (None, Some(c)) => match f.get(c) {
                Some(&"S") | Some(&"H") => 0.5 * SMALL_DIAMETER,
                Some(&"L") | Some(&"He") => 0.5 * LARGE_DIAMETER,
                other => {
                    return Err(format!(
                    "particle line {}: species {other:?} is not S or H (small), L or He (large)",
                    k + 1
                ))
                }
            },
            (None, None) => return Err("Properties: need radius or species".into()),
        });
    }
    // Every line gives its particle's size, so any count of two or more is a mixture (an odd
    // one too: a polydisperse run of odd N writes such files).
    if n < 2 {
        return Err(format!("line 1: {n} particles; at least 2 are needed"));
    }
    if let Some(k) = radius.iter().position(|r| !(*r > 0.0 && r.is_finite())) {
        return Err(format!(
            "particle line {}: radius {} must be finite and > 0",
            k + 1,
            radius[k]
        ));
    }
    let bad = |v: &[DVec3]| v.iter().position(|p| !p.is_finite());
    if let Some(k) = bad(&pos).or(bad(&vel)).or(bad(&omega)) {
        return Err(format!("particle line {}: a position or velocity is not finite", k + 1));
    }
    let mut state = State::new(space, pos);
    state.vel = vel;
    state.radius = radius;
    state.step = value(comment, "step").and_then(|v| v.parse().ok()).unwrap_or(0);
    if !omega.is_empty() {
        state.torque = vec![DVec3::ZERO; n];
        state.omega = omega;
    }
    Ok(Frame { state, sigma_i: sigma_c.map(|_| sigma_i), z_i: z_c.map(|_| z_i) })
}

/// (name, first column) of each property.
fn columns(props: &str) -> Result<Vec<(String, usize)>, String> {
    let parts: Vec<&str> = props.split(':').collect();
    if !parts.len().is_multiple_of(3) {
        return Err(format!("Properties={props}: expected name:type:count triples"));
    }
    let mut out = Vec::new();
    let mut c = 0;
    for t in parts.chunks(3) {
        let count: usize = t[2].parse().map_err(|_| format!("Properties: bad count {}", t[2]))?;
        out.push((t[0].to_string(), c));
        c += count;
    }
    Ok(out)
}

fn quoted<'a>(comment: &'a str, key: &str) -> Option<&'a str> {
    let start = comment.find(&format!("{key}=\""))? + key.len() + 2;
    let end = comment[start..].find('"')? + start;
    Some(&comment[start..end])
}

fn value<'a>(comment: &'a str, key: &str) -> Option<&'a str> {
    comment.split_whitespace().find_map(|kv| kv.strip_prefix(&format!("{key}=")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::prepare::random_packing;

    #[test]
    fn round_trip_is_bit_exact() {
        let mut s = random_packing(20, 0.5, 9);
        s.space.strain = 1.37;
        s.vel[3] = DVec3::new(1e-7, -3.5e-9, 0.25);
        s.step = 42;
        let back = parse(&frame(&s, None)).unwrap();
        assert_eq!(back.space, s.space);
        assert_eq!(back.step, 42);
        for k in 0..s.len() {
            assert_eq!(back.pos[k], s.space.wrap(s.pos[k]));
            assert_eq!(back.vel[k], s.vel[k]);
            assert_eq!(back.radius[k], s.radius[k]);
        }
    }

    #[test]
    fn species_are_elements_for_ase_and_files_of_earlier_builds_still_read() {
        let s = random_packing(4, 0.3, 2);
        let text = frame(&s, None);
        let mut lines = text.lines().skip(2);
        let small = lines.next().unwrap();
        assert!(small.starts_with("H S "), "{small}");
        // The form earlier builds wrote: species S/L and no type column, radius from species.
        let old = "2\nLattice=\"5 0 0 0 5 0 0 0 5\" Properties=species:S:1:pos:R:3\n\
                   S 1 1 1\nL 3 3 3\n";
        let back = parse(old).unwrap();
        assert_eq!(back.radius, vec![0.5 * SMALL_DIAMETER, 0.5 * LARGE_DIAMETER]);
        let new = old.replace("\nS ", "\nH ").replace("\nL ", "\nHe ");
        assert_eq!(parse(&new).unwrap().radius, back.radius);
    }

    #[test]
    fn trajectory_frames_read_back_with_their_extras_in_id_order() {
        let mut s = random_packing(6, 0.4, 3);
        s.permute(&[5, 3, 1, 0, 2, 4]);
        let sigma: Vec<f64> = s.id.iter().map(|&i| 0.1 * i as f64 - 0.2).collect();
        let z: Vec<u32> = s.id.iter().map(|&i| i + 1).collect();
        let mut text = frame(&s, Some(Extras { sigma_i: &sigma, z_i: &z }));
        s.space.strain = 0.5;
        s.step = 7;
        text += &frame(&s, None);
        let frames = parse_frames(&text).unwrap();
        assert_eq!(frames.len(), 2);
        let by_id: Vec<f64> = (0..6).map(|i| 0.1 * i as f64 - 0.2).collect();
        assert_eq!(frames[0].sigma_i, Some(by_id));
        assert_eq!(frames[0].z_i.as_deref(), Some(&[1, 2, 3, 4, 5, 6][..]));
        assert!(frames[1].sigma_i.is_none() && frames[1].z_i.is_none());
        assert_eq!((frames[1].state.step, frames[1].state.space.strain), (7, 0.5));
        let slot_of_id_2 = s.id.iter().position(|&i| i == 2).unwrap();
        assert_eq!(frames[1].state.pos[2], s.space.wrap(s.pos[slot_of_id_2]));
        let cut = &text[..text.len() - 10];
        assert!(parse_frames(cut).unwrap_err().starts_with("frame 1: "));
    }

    #[test]
    fn rejects_non_cubic_lattice() {
        let bad = "1\nLattice=\"2 0 0 0 3 0 0 0 2\" Properties=species:S:1:pos:R:3\nS 0 0 0\n";
        assert!(parse(bad).unwrap_err().contains("cubic"));
    }
}
