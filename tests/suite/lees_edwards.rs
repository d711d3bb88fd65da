//! Lees-Edwards geometry against brute force (docs/model.md §10 T2).

use glam::DVec3;
use proptest::prelude::*;
use softshear::space::LeesEdwardsBox;

/// Shortest separation over the images r_j + (n_x L + n_y D, n_y L, n_z L).
fn brute_min(b: &LeesEdwardsBox, ri: DVec3, rj: DVec3) -> f64 {
    let mut best = f64::INFINITY;
    for ny in -1..=1 {
        for nx in -2..=2 {
            for nz in -1..=1 {
                let d = ri - rj - b.shift(nx, ny, nz, b.offset());
                best = best.min(d.length());
            }
        }
    }
    best
}

fn arb_box() -> impl Strategy<Value = LeesEdwardsBox> {
    (3.0f64..20.0, -10.0f64..10.0)
        .prop_map(|(l, g)| LeesEdwardsBox { strain: g, ..LeesEdwardsBox::new(l) })
}

fn arb_unit() -> impl Strategy<Value = DVec3> {
    (0.0f64..1.0, 0.0f64..1.0, 0.0f64..1.0).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn min_image_is_the_shortest_image(b in arb_box(), a in arb_unit(), c in arb_unit()) {
        let (ri, rj) = (a * b.l, c * b.l);
        let d = b.min_image(ri - rj);
        let brute = brute_min(&b, ri, rj);
        // The y-first rule is exact whenever the shortest image is within L/2 (then its y and
        // x components are the unique ones below L/2), which covers every pair the list can
        // hold (L > 2 x cutoff is enforced). Farther pairs may get a longer image, never a
        // shorter one.
        if brute < 0.5 * b.l {
            prop_assert!((d.length() - brute).abs() <= 1e-12 * b.l, "{} vs {}", d.length(), brute);
        } else {
            prop_assert!(d.length() >= brute - 1e-12 * b.l);
        }
    }

    #[test]
    fn min_image_exact_for_close_pairs(b in arb_box(), a in arb_unit(), dir in arb_unit(), f in 0.0f64..0.49) {
        // Pairs placed at separation f L < L/2 across arbitrary boundaries.
        let ri = a * b.l;
        let step = (dir - DVec3::splat(0.5)).normalize_or_zero() * f * b.l;
        let rj = b.wrap(ri + step);
        let d = b.min_image(ri - rj);
        prop_assert!((d.length() - brute_min(&b, ri, rj)).abs() <= 1e-10 * b.l);
        prop_assert!((d.length() - step.length()).abs() <= 1e-10 * b.l);
    }

    #[test]
    fn wrap_is_idempotent_and_preserves_separations(
        b in arb_box(), a in arb_unit(), c in arb_unit(), k in (-1.3f64..1.3, -1.3f64..1.3, -1.3f64..1.3)
    ) {
        // A point outside the box (up to 1.3 L away, as between list builds) wraps inside,
        // wrapping again changes nothing, and its distance to any other point is unchanged.
        let r = a * b.l + DVec3::new(k.0, k.1, k.2) * b.l;
        let q = c * b.l;
        let w = b.wrap(r);
        prop_assert!(w.min_element() >= 0.0 && w.max_element() < b.l);
        prop_assert_eq!(b.wrap(w), w);
        let before = b.min_image(r - q).length();
        let after = b.min_image(w - q).length();
        prop_assert!((before - after).abs() <= 1e-10 * b.l, "{} vs {}", before, after);
    }
}

proptest! {
    #[test]
    fn fast_image_of_wrapped_positions_matches_round(b in arb_box(), a in arb_unit(), c in arb_unit()) {
        let d = a * b.l - c * b.l;
        let (ny, nx, nz) = b.image_of(d);
        let (my, mx, mz) = b.image_of_wrapped(d, b.offset());
        let dr = (d - b.shift(nx, ny, nz, b.offset())).length();
        let dc = (d - b.shift(mx, my, mz, b.offset())).length();
        prop_assert!((dr - dc).abs() <= 1e-12 * b.l);
    }
}

/// The sheared lattice of simple shear by strain g, built from first principles (not from
/// the box's offset or shift code): a1 = (L, 0, 0), a2 = (g L, L, 0), a3 = (0, 0, L).
fn lattice_min(l: f64, g: f64, d: DVec3) -> f64 {
    let reach = g.abs().ceil() as i32 + 2;
    let mut best = f64::INFINITY;
    for ny in -1..=1 {
        for nx in -reach..=reach {
            for nz in -1..=1 {
                let image =
                    DVec3::new(nx as f64 * l + ny as f64 * g * l, ny as f64 * l, nz as f64 * l);
                best = best.min((d - image).length());
            }
        }
    }
    best
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn offset_sign_matches_the_sheared_lattice(b in arb_box(), a in arb_unit(), c in arb_unit()) {
        // Issue 16.10: the sign of the Lees-Edwards offset checked against the lattice of the
        // sheared cell, for strains of either sign and beyond 1.
        let d = b.min_image(a * b.l - c * b.l);
        let want = lattice_min(b.l, b.strain, a * b.l - c * b.l);
        if want < 0.5 * b.l {
            prop_assert!((d.length() - want).abs() <= 1e-10 * b.l, "{} vs {want}", d.length());
        }
    }

    #[test]
    fn crossing_the_top_is_the_sheared_lattice_translation(
        b in arb_box(), a in arb_unit(), up in 0.0f64..0.3
    ) {
        // A particle carried through y = L re-enters at the bottom translated by -a2 =
        // -(g L, L, 0), x taken modulo L: the affine flow is continuous across the boundary.
        let r = DVec3::new(a.x * b.l, b.l * (1.0 + up * 0.99), a.z * b.l);
        let w = b.wrap(r);
        let t = r - DVec3::new(b.strain * b.l, b.l, 0.0);
        let expect = DVec3::new(t.x.rem_euclid(b.l), t.y, t.z.rem_euclid(b.l));
        // (x compared modulo L: a value a rounding step below L and one at 0 are the same.)
        let dx = (w.x - expect.x + 0.5 * b.l).rem_euclid(b.l) - 0.5 * b.l;
        let dyz = DVec3::new(0.0, w.y - expect.y, w.z - expect.z).length();
        prop_assert!(dx.abs() <= 1e-9 * b.l && dyz <= 1e-9 * b.l, "{w} vs {expect}");
    }
}
