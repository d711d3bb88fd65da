//! Sample preparation, the start of every protocol (docs/model.md §4.1): random placement at a
//! target volume fraction or an init file (step 1), the FIRE relaxation to mechanical
//! equilibrium (step 2), and the start at rest. `run/` and the Python package call it.

use crate::config::Config;
use crate::contact::SpringDashpot;
use crate::error::Error;
use crate::io::xyz;
use crate::minimize::{self, FireParams, FireReport, Watch};
use crate::neighbor::NeighborList;
use crate::rng::Stream;
use crate::sizes::{self, Sizes};
use crate::space::LeesEdwardsBox;
use crate::state::State;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// N particles of the paper's mixture placed uniformly at random in the cubic box at `phi`,
/// drawn x, y, z per particle in id order from the seeded stream.
pub fn random_packing(n: usize, phi: f64, seed: u64) -> State {
    random_packing_of(&Sizes::paper(), n, phi, seed)
}

/// N particles of the size distribution `sizes` placed uniformly at random in the cubic box
/// at `phi` (docs/model.md §1.1): the fractional coordinates x, y, z per particle in id order
/// from the seeded stream, then the diameters (a continuous distribution's) from the same
/// stream, then the box from the actual radii. Disks (docs/model.md §16) draw x, y only and
/// lie in the plane z = 0 of the square box at area fraction phi.
pub fn random_packing_of(sizes: &Sizes, n: usize, phi: f64, seed: u64) -> State {
    let mut rng = Stream::new(seed);
    let planar = sizes.dimension == 2;
    let frac: Vec<[f64; 3]> = (0..n)
        .map(|_| {
            let (x, y) = (rng.uniform(), rng.uniform());
            [x, y, if planar { 0.0 } else { rng.uniform() }]
        })
        .collect();
    let diameters = sizes.diameters(n, &mut rng);
    let l = sizes.box_length(&diameters, phi);
    let pos = frac.iter().map(|&[x, y, z]| DVec3::new(x * l, y * l, z * l)).collect();
    let mut state = State::new(LeesEdwardsBox::of_dimension(l, sizes.dimension), pos);
    for (r, d) in state.radius.iter_mut().zip(&diameters) {
        *r = 0.5 * d;
    }
    state
}
/// How the start was prepared.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Preparation {
    pub source: String,
    pub n: usize,
    pub phi: f64,
    pub l: f64,
    pub fire: Option<FireReport>,
    pub wall_s: f64,
}

/// The initial configuration of `cfg`: a random packing (from `seed`) or the init file.
pub fn initial_state(cfg: &Config, seed: u64) -> Result<(State, String), Error> {
    match &cfg.system.init_file {
        Some(p) => {
            let s = xyz::read(p)?;
            let (file, run) = (s.space.dimension, cfg.system.dimension);
            if file != run {
                return Err(Error::Config(format!(
                    "system.init_file = {}: a {file}D configuration (pbc), but system.dimension = {run}",
                    p.display()
                )));
            }
            Ok((s, p.display().to_string()))
        }
        None => Ok((
            random_packing_of(&cfg.system.size_distribution(), cfg.system.n, cfg.system.phi, seed),
            format!("random packing, seed {seed}"),
        )),
    }
    .map(|(mut state, source)| {
        state.mass =
            sizes::masses(cfg.system.masses, cfg.system.mass, &state.radius, cfg.system.dimension);
        (state, source)
    })
}

/// docs/model.md §4.1 step 2: FIRE at fixed volume and strain with the frictionless law of
/// `law`, as the paper prepares it (friction enters with the dynamics; docs/model.md §2.2),
/// watched (progress, a stop flag) when `watch` is given.
pub fn relax(
    state: &mut State,
    nl: &mut NeighborList,
    law: &SpringDashpot,
    fire: &FireParams,
    watch: Option<Watch>,
) -> Result<FireReport, Error> {
    let law = law.frictionless();
    match watch {
        Some(w) => minimize::fire_watched(state, nl, &law, fire, w),
        None => minimize::fire(state, nl, &law, fire),
    }
}

/// The start at rest: u = 0 and, with friction, no rotation and no contact history either.
pub fn at_rest(state: &mut State) {
    for u in state.vel.iter_mut() {
        *u = DVec3::ZERO;
    }
    state.clear_rotations();
}

/// docs/model.md §4.1 steps 1–2: place (or read) the start of `cfg`, relax it with FIRE at
/// fixed volume unless `system.relax` is false, and leave it at rest.
pub fn start(cfg: &Config, watch: Watch) -> Result<(State, NeighborList, Preparation), Error> {
    let t = Instant::now();
    let (mut state, source) = initial_state(cfg, cfg.system.seed)?;
    let mut nl = NeighborList::with(&mut state, &cfg.neighbor)?;
    let fire = if cfg.system.relax {
        Some(relax(&mut state, &mut nl, &cfg.contact, &cfg.fire, Some(watch))?)
    } else {
        None
    };
    at_rest(&mut state);
    let preparation = Preparation {
        source,
        n: state.len(),
        phi: state.phi(),
        l: state.space.l,
        fire,
        wall_s: t.elapsed().as_secs_f64(),
    };
    Ok((state, nl, preparation))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packing_has_requested_phi_and_species() {
        let s = random_packing(100, 0.64, 7);
        assert!((s.phi() - 0.64).abs() < 1e-12);
        let small = s.radius.iter().filter(|&&r| r == 0.5).count();
        assert_eq!(small, 50);
        assert!(s.pos.iter().all(|p| p.min_element() >= 0.0 && p.max_element() < s.space.l));
    }

    #[test]
    fn same_seed_same_packing() {
        assert_eq!(random_packing(10, 0.6, 3).pos, random_packing(10, 0.6, 3).pos);
        assert_ne!(random_packing(10, 0.6, 3).pos, random_packing(10, 0.6, 4).pos);
    }
}
