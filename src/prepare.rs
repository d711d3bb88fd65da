//! Sample preparation: random placement at a target volume fraction (docs/model.md §4.1 step 1) and the
//! FIRE relaxation to mechanical equilibrium (step 2) done by the protocols.

use crate::rng::Stream;
use crate::space::LeesEdwardsBox;
use crate::state::{box_length, State};
use glam::DVec3;

/// N particles placed uniformly at random in the cubic box of the mixture at `phi`,
/// drawn x, y, z per particle in id order from the seeded stream.
pub fn random_packing(n: usize, phi: f64, seed: u64) -> State {
    let l = box_length(n, phi);
    let mut rng = Stream::new(seed);
    let pos = (0..n)
        .map(|_| {
            let x = rng.uniform() * l;
            let y = rng.uniform() * l;
            let z = rng.uniform() * l;
            DVec3::new(x, y, z)
        })
        .collect();
    State::new(LeesEdwardsBox::new(l), pos)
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
