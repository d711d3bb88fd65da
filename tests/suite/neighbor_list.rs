//! The neighbour list never misses a contact: checked against brute force at every step of
//! sheared runs, through many list rebuilds and many wraps of the Lees-Edwards offset.

use crate::common::{brute_contacts, small_config};
use softshear::forces::{self, Scratch};
use softshear::minimize;
use softshear::neighbor::{unpack, NeighborList, PairTable};
use softshear::prepare::{random_packing, random_packing_of};
use softshear::protocol::shear::{Discard, ShearRun, ShearSettings};
use softshear::space::ImageShifts;

/// The cross pairs of a few block layouts against their definition: for each particle p
/// after the first block, the pairs (pair index, row) in which p is the second member and the
/// row lies in an earlier block, in pair order; for each block, all of its particles' cross
/// pairs in pair order, and where each particle's lie among them.
fn check_cross_pairs(table: &PairTable, n: usize) {
    for bounds in [vec![0, n / 2, n], vec![0, n / 5, n / 2 + 3, n - 7, n]] {
        let block = |p: usize| bounds.partition_point(|&b| b <= p) - 1;
        let mut expect = vec![Vec::new(); n];
        let mut of_block = vec![Vec::new(); bounds.len() - 1];
        for (k, (i, j, _)) in table.pairs().enumerate() {
            if block(i) < block(j) {
                expect[j].push((k as u32, i as u32));
                of_block[block(j)].push((k as u32, i as u32));
            }
        }
        let cross = table.cross_pairs(&bounds);
        for (b, want) in of_block.iter().enumerate().skip(1) {
            assert_eq!(cross.of_block(b), &want[..], "cross pairs of block {b}, {bounds:?}");
        }
        for (p, want) in expect.iter().enumerate().skip(bounds[1]) {
            assert_eq!(cross.of(p), *want, "cross pairs of particle {p}, blocks {bounds:?}");
            let listed = cross.of_block(block(p));
            let placed: Vec<_> = cross.places_of(p).iter().map(|&m| listed[m as usize]).collect();
            assert_eq!(placed, *want, "places of particle {p}'s cross pairs, {bounds:?}");
        }
    }
}

/// Shear in `dimension` (2: disks, the one-layer cell grid) with the given skin and inner-list
/// margin, checking both levels of the list against brute force at every step; returns (list
/// builds, inner refreshes, final strain).
fn check_run_in(
    dimension: u8,
    n: usize,
    phi: f64,
    rate: f64,
    strain: f64,
    skin: f64,
    margin: f64,
) -> (u64, u64, f64) {
    let mut cfg = small_config(n, phi, rate, strain);
    cfg.system.dimension = dimension;
    // Large strain steps: the offset wraps strain times, and lists age quickly.
    cfg.shear.max_strain_step = 2e-3;
    cfg.neighbor.skin = skin;
    let mut state = random_packing_of(&cfg.system.size_distribution(), n, phi, 5);
    let mut nl = NeighborList::new(&mut state, skin).unwrap();
    nl.set_margin(margin);
    minimize::fire(&mut state, &mut nl, &cfg.contact, &cfg.fire).unwrap();
    let settings = ShearSettings::from_config(&cfg, 0.0);
    let mut run = ShearRun::new(state, nl, settings, cfg.shear.window);
    let mut per = Scratch::default();
    let field = settings.field;
    while !run.done() {
        let next = run.state.step + 1;
        run.advance(next, &mut Discard).unwrap();
        let s = &run.state;
        let shifts = ImageShifts::new(&s.space, run.nl.offset_build, run.nl.strain_build);
        let near = run.nl.active();
        assert!(std::ptr::eq(near, &run.nl.table) == (margin == 0.0), "inner list in use");
        for table in [&run.nl.table, near] {
            let inc = table.incidence();
            for (i, j, d) in brute_contacts(s) {
                let hit = table.neighbors(i).iter().map(|&e| unpack(e)).find(|&(k, _)| k == j);
                let (_, code) = hit.unwrap_or_else(|| {
                    panic!("step {}: contact ({i},{j}) missing from the list", s.step)
                });
                // The stored image gives the minimum-image separation.
                let dl = s.pos[i] - s.pos[j] - shifts.shift[code];
                assert!((dl - d).length() < 1e-9, "step {}: wrong image for ({i},{j})", s.step);
                // ... and the second member finds the pair in its incidence list.
                let k = (table.start[i] as usize
                    + table.neighbors(i).iter().position(|&e| unpack(e).0 == j).unwrap())
                    as u32;
                assert!(inc.of(j).contains(&k));
            }
            check_cross_pairs(table, s.len());
        }
        // The inner rows are ordered subsets of the list's rows (what keeps the bits).
        for i in 0..s.len() {
            let mut outer = run.nl.neighbors(i).iter();
            assert!(near.neighbors(i).iter().all(|e| outer.any(|o| o == e)), "row {i} reordered");
        }
        // Forces from the list equal brute-force forces.
        let mut s2 = run.state.clone();
        forces::compute::<false>(&mut s2, &run.nl, &field, &mut per);
        let mut brute = vec![glam::DVec3::ZERO; s2.len()];
        for (i, j, d) in brute_contacts(&s2) {
            let r = d.length();
            let nrm = d / r;
            let mut w = s2.vel[i] - s2.vel[j];
            w.x += rate * d.y;
            let (fe, fd) = field.law.normal_force(s2.radius[i] + s2.radius[j] - r, w.dot(nrm));
            brute[i] += nrm * (fe + fd);
            brute[j] -= nrm * (fe + fd);
        }
        for (f, b) in s2.force.iter().zip(&brute) {
            assert!((*f - *b).length() < 1e-12, "force mismatch at step {}", s2.step);
        }
    }
    (run.nl.builds, run.nl.near_refreshes(), run.state.space.strain)
}

#[test]
fn list_matches_brute_force_through_many_wraps_cell_path() {
    // N = 300 at phi = 0.64: L = 7.7, three or more cells per edge.
    let (builds, refreshes, strain) = check_run_in(3, 300, 0.64, 1e-2, 3.0, 0.3, 0.05);
    assert!(builds > 20, "only {builds} rebuilds");
    assert!(refreshes > 3 * builds, "only {refreshes} inner refreshes for {builds} builds");
    assert!(strain >= 3.0 - 1e-9);
    // Without the inner level the force loop visits the whole list.
    check_run_in(3, 300, 0.64, 1e-2, 0.5, 0.3, 0.0);
}

#[test]
fn list_matches_brute_force_in_two_dimensions() {
    // N = 400 disks at phi = 0.84: L = 23.5, a 13 x 13 grid of one layer.
    let (builds, refreshes, _) = check_run_in(2, 400, 0.84, 1e-2, 2.0, 0.3, 0.05);
    assert!(builds > 10 && refreshes > builds, "{builds} builds, {refreshes} refreshes");
    // Fewer than 3 cells per edge: the O(N^2) builder in the plane.
    check_run_in(2, 16, 0.8, 1e-2, 1.0, 0.3, 0.05);
}

#[test]
fn list_matches_brute_force_small_box_path() {
    // N = 64: fewer than 3 cells per edge, so the O(N^2) builder is used.
    let (builds, _, _) = check_run_in(3, 64, 0.62, 1e-2, 2.0, 0.2, 0.02);
    assert!(builds > 10, "only {builds} rebuilds");
}

#[test]
fn list_follows_affine_drift() {
    // Two particles at rest, outside each other's list range, that the affine flow alone brings
    // into contact at strain ~2 (dx = -2 + gamma * dy with dy = 1). Without the affine term of
    // the rebuild criterion nothing would move non-affinely, the list would never be rebuilt,
    // and the contact would be missed.
    use glam::DVec3;
    use softshear::space::LeesEdwardsBox;
    use softshear::state::State;
    let mut cfg = small_config(2, 0.1, 1e-2, 2.6);
    cfg.shear.max_strain_step = 1e-3;
    let mut state = State::new(
        LeesEdwardsBox::new(10.0),
        vec![DVec3::new(5.0, 5.0, 5.0), DVec3::new(3.0, 6.0, 5.0)],
    );
    let nl = NeighborList::new(&mut state, 0.3).unwrap();
    assert!(nl.neighbors(0).is_empty(), "pair must start outside the list");
    let settings = ShearSettings::from_config(&cfg, 0.0);
    let mut run = ShearRun::new(state, nl, settings, cfg.shear.window);
    let mut touched = false;
    while !run.done() {
        let next = run.state.step + 1;
        run.advance(next, &mut Discard).unwrap();
        for (i, j, _) in brute_contacts(&run.state) {
            touched = true;
            assert!(
                run.nl.active().neighbors(i).iter().any(|&e| unpack(e).0 == j),
                "step {}: affine contact missed",
                run.state.step
            );
        }
    }
    assert!(touched, "the flow never brought the pair into contact");
    assert!(run.nl.builds >= 2);
}

#[test]
fn the_list_built_in_blocks_is_the_serial_list() {
    // Above the parallel threshold each thread builds its block's rows; joined in row order,
    // they must give the list of one thread, entry for entry (rows sorted, images coded).
    let n = 3 * softshear::parallel::PARALLEL_MIN_PARTICLES;
    let build = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut state = random_packing(n, 0.64, 3);
            state.space.strain = 0.3;
            let nl = NeighborList::new(&mut state, 0.3).unwrap();
            (nl.table.start, nl.table.entries, state.pos)
        })
    };
    let serial = build(1);
    assert!(serial.1.len() > 4 * n, "too few pairs: {}", serial.1.len());
    for threads in [2, 3] {
        assert!(build(threads) == serial, "{threads} threads built another list");
    }
}

#[test]
fn the_cell_list_is_every_pair_within_the_cutoff_in_canonical_order() {
    // The cell path (the stencil's cells, each candidate's image taken from its cell) must give
    // the list of the definition: every j > i with a minimum-image separation below
    // R_i + R_j + skin, in the order of the gap r - R_i - R_j, in 3D and 2D, at
    // strains that put the Lees-Edwards offset anywhere along the edge.
    let skin = 0.3;
    for (dimension, n, phi) in [(3u8, 400, 0.62), (3, 1000, 0.645), (2, 600, 0.84)] {
        let mut cfg = small_config(n, phi, 1e-3, 1.0);
        cfg.system.dimension = dimension;
        let dist = cfg.system.size_distribution();
        for (k, strain) in [0.0, 0.137, 0.5, 0.861, 1.999].into_iter().enumerate() {
            let mut state = random_packing_of(&dist, n, phi, 11 + k as u64);
            state.space.strain = strain;
            let nl = NeighborList::new(&mut state, skin).unwrap();
            let s = &state;
            let mut pairs = 0;
            for i in 0..n {
                let want: Vec<(f64, usize)> = (i + 1..n)
                    .filter_map(|j| {
                        let d = s.space.min_image(s.pos[i] - s.pos[j]);
                        let c = s.radius[i] + s.radius[j];
                        (d.length() < c + skin).then(|| (d.length() - c, j))
                    })
                    .collect();
                let got: Vec<usize> = nl.neighbors(i).iter().map(|&e| unpack(e).0).collect();
                let mut got_sorted = got.clone();
                got_sorted.sort_unstable();
                let mut want_j: Vec<usize> = want.iter().map(|w| w.1).collect();
                want_j.sort_unstable();
                assert_eq!(got_sorted, want_j, "{dimension}D N = {n} strain {strain}: row {i}");
                // The order by gap; the list's own gaps may differ by rounding from these.
                let gap = |j: usize| want.iter().find(|w| w.1 == j).unwrap().0;
                for w in got.windows(2) {
                    assert!(gap(w[0]) <= gap(w[1]) + 1e-12, "row {i} out of gap order");
                }
                pairs += got.len();
            }
            assert!(pairs > 2 * n, "{dimension}D: only {pairs} pairs");
        }
    }
}
