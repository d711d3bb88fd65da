//! Verlet neighbour list with a skin, built through a Lees-Edwards-aware cell list
//! (docs/model.md §3.4, sliding-brick variant), and the rebuild criterion that accounts for affine drift.
//!
//! The list is a *half* list in CSR form: row i holds the neighbours j > i, nearest first,
//! one `u32` per entry with the neighbour index and its image code; an entry's position is the
//! pair's index. [`CrossPairs`] gives each block of the parallel force loop the pairs that
//! reach into it from earlier blocks, for each of its particles in pair order (built once per
//! list and block layout, not per evaluation, and only when there are several blocks); the
//! *incidence* ([`PairTable::incidence`]) gives every particle all the pairs in which it is
//! the second member.
//!
//! Positions are wrapped only at a build; in between each pair keeps the image it had at the
//! build, and the force loop translates it with [`crate::space::ImageShifts`]. Because the box
//! edge exceeds twice the list cutoff (checked), the image within the cutoff is unique, so a
//! fixed image is the minimum image whenever the pair is within reach.
//!
//! The list must never miss a contact. Let D be the largest non-affine displacement of any
//! particle since the build (a running maximum) and Delta gamma the strain since the build.
//! The y separation of a pair changes only non-affinely (by at most 2D), so the affine flow
//! changes its x separation by at most Delta gamma (|dy_build| + 2D) and a pair that reaches
//! contact at separation c <= c_max had |dy_build| <= c_max + 2D. A pair further than c + skin
//! at the build is therefore still outside contact while
//!
//! ```text
//! 2 D + |Delta gamma| (c_max + 4 D) < skin
//! ```
//!
//! and the list is rebuilt as soon as that fails.

use crate::counting_sort::{group_by, Grouped};
use crate::error::Error;
use crate::parallel::{block_bounds, parallel_blocks};
use crate::space::{image_code, ImageShifts, LeesEdwardsBox};
use crate::state::State;
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::{Arc, Mutex};

/// The largest |d|^2 over `disp`, NaN when any is NaN. For the values |d|^2 can take (>= 0,
/// or NaN) the order of the bit patterns as integers is the order of the values, with every
/// NaN above +inf, so one integer max finds both; f64::max would skip a NaN and let a
/// blown-up particle pass the skin test.
#[inline(always)]
pub fn max_length_squared(disp: &[DVec3]) -> f64 {
    f64::from_bits(disp.iter().map(|d| d.length_squared().to_bits()).max().unwrap_or(0))
}

/// The largest |a_i - b_i|^2 over the pairs of `a` and `b` (to the shorter's length), NaN
/// when any is NaN, by the bit order of [`max_length_squared`].
#[inline(always)]
pub fn max_separation_squared(a: &[DVec3], b: &[DVec3]) -> f64 {
    f64::from_bits(
        a.iter().zip(b).map(|(a, b)| (*a - *b).length_squared().to_bits()).max().unwrap_or(0),
    )
}

/// Default skin, 0.3 d as in the LAMMPS reference input (docs/model.md §3.4: 0.2–0.3 d).
pub const DEFAULT_SKIN: f64 = 0.3;

const INDEX_BITS: u32 = 26;
const INDEX_MASK: u32 = (1 << INDEX_BITS) - 1;
/// Largest N a list entry can index.
pub const MAX_PARTICLES: usize = 1 << INDEX_BITS;

/// Split a list entry into (neighbour index, image code).
#[inline(always)]
pub fn unpack(entry: u32) -> (usize, usize) {
    ((entry & INDEX_MASK) as usize, (entry >> INDEX_BITS) as usize)
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NeighborList {
    pub skin: f64,
    /// Largest contact distance R_i + R_j over all pairs.
    pub contact_max: f64,
    /// The pairs within the cutoff at the build (serialised at the top level, as before the
    /// inner list existed, so that older checkpoints load).
    #[serde(flatten)]
    pub table: PairTable,
    pub offset_build: f64,
    pub strain_build: f64,
    /// Non-affine displacement of each particle since the build.
    pub disp: Vec<DVec3>,
    /// Running maximum of max_i |disp_i| since the build.
    pub max_disp: f64,
    /// Accumulated |ln lambda| of isotropic box rescalings since the build.
    pub dilation: f64,
    pub builds: u64,
    /// Gap margin of the inner list (0: no inner list); a checkpoint written before it
    /// existed gets the default.
    #[serde(default = "default_margin")]
    pub margin: f64,
    /// The inner list, derived from the list and the positions; never serialised.
    #[serde(skip)]
    near: Near,
}

fn default_margin() -> f64 {
    DEFAULT_MARGIN
}

/// Default gap margin of the inner list in d (chosen with `softshear bench --set
/// neighbor.margin=...`, docs/model.md §3.4).
pub const DEFAULT_MARGIN: f64 = 0.05;

/// The `[neighbor]` section of a run's config: the list's settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NeighborConfig {
    /// Verlet skin in d.
    pub skin: f64,
    /// Gap margin in d of the inner list that the force loop visits (docs/model.md §3.4);
    /// 0 visits the whole list. Changes the speed only, never the bits.
    pub margin: f64,
}

impl Default for NeighborConfig {
    fn default() -> Self {
        Self { skin: DEFAULT_SKIN, margin: DEFAULT_MARGIN }
    }
}

/// A half list in CSR form (row i holds entries j > i, the position of an entry is its pair
/// index). (Checkpoints written before session 30 also hold its incidence, `inc_start` and
/// `incidence`; reading ignores them, since only the threaded loop needs it, derived.)
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PairTable {
    /// CSR row starts, N + 1 of them.
    pub start: Vec<u32>,
    /// Half-list entries (j > i); the position is the pair index.
    pub entries: Vec<u32>,
    #[serde(skip)]
    cross: CrossCache,
}

/// The inner level of the list: the entries whose gap r - R_i - R_j was below the margin at
/// the last refresh, in list order. The force loop adds contact terms in entry order and a
/// pair out of contact adds nothing, so an ordered subset holding every contact gives the
/// bits of the full list; the refresh criterion (module docs, with the margin for the skin
/// and displacements counted from the refresh) guarantees that it holds every contact.
#[derive(Clone, Debug, Default, PartialEq)]
struct Near {
    /// Whether `table` is the inner list of the current build.
    valid: bool,
    table: PairTable,
    /// The list's `disp` at the refresh.
    disp_ref: Vec<DVec3>,
    strain_ref: f64,
    dilation_ref: f64,
    /// The largest displacement since the refresh as a mover noted it after its last move
    /// (None: not noted, so the check measures it).
    moved: Option<f64>,
    refreshes: u64,
}

/// For a split of the particles into contiguous blocks, the pairs reaching into each block
/// from earlier ones: for particle p of a block after the first, the pairs (pair index, row)
/// in which p is the second member and the row lies before the block, in pair order; and
/// each block's cross pairs all together in pair order, the order in which the block
/// evaluates them (each once, walking the stored history like the rows of the list) before
/// handing each particle its own.
#[derive(Debug)]
pub struct CrossPairs {
    /// The block bounds (first particle of each block, then N) this was built for.
    pub bounds: Vec<usize>,
    /// CSR starts over the particles from `bounds[1]` on, into `place`.
    start: Vec<u32>,
    /// Each particle's cross pairs, in pair order, as places in its block's share of
    /// `in_order`.
    place: Vec<u32>,
    /// CSR starts over the blocks from the second on.
    block_start: Vec<u32>,
    /// (pair index, row), block by block, each block's in pair order.
    in_order: Vec<(u32, u32)>,
}

impl CrossPairs {
    /// Only rows of earlier blocks can reach into a block (a row holds j > i), so the pairs
    /// of every block's rows but the last's are scanned for a second member in a later block,
    /// and those grouped by it (a stable counting sort over the few found, [`group_by`]): the
    /// pair order within each particle, as the full incidence gives it, at a fraction of its
    /// cost (it grouped every pair of the list after every build and refresh).
    fn new(nl: &PairTable, bounds: &[usize]) -> Self {
        let first = bounds[1];
        let n = nl.start.len() - 1;
        // (second member, pair, row) of each cross pair, in pair order.
        let mut found: Vec<(u32, u32, u32)> = Vec::new();
        for w in bounds[..bounds.len() - 1].windows(2) {
            for i in w[0]..w[1] {
                let row_start = nl.start[i];
                for (k, &e) in nl.neighbors(i).iter().enumerate() {
                    let j = unpack(e).0;
                    if j >= w[1] {
                        found.push((j as u32, row_start + k as u32, i as u32));
                    }
                }
            }
        }
        let pair_row = |k: u32| (found[k as usize].1, found[k as usize].2);
        let block_of = |k: usize| bounds.partition_point(|&b| b <= found[k].0 as usize) - 2;
        let by_block = group_by(found.len(), bounds.len() - 2, block_of);
        let mut place = vec![0u32; found.len()];
        for b in 0..bounds.len() - 2 {
            for (m, &k) in by_block.of(b).iter().enumerate() {
                place[k as usize] = m as u32;
            }
        }
        let grouped = group_by(found.len(), n - first, |k| found[k].0 as usize - first);
        Self {
            bounds: bounds.to_vec(),
            start: grouped.start,
            place: grouped.order.iter().map(|&k| place[k as usize]).collect(),
            block_start: by_block.start,
            in_order: by_block.order.iter().map(|&k| pair_row(k)).collect(),
        }
    }

    /// The cross pairs of particle `p` (of a block after the first), from their places (the
    /// engine reads the places; this is their meaning).
    pub fn of(&self, p: usize) -> Vec<(u32, u32)> {
        let listed = self.of_block(self.bounds.partition_point(|&b| b <= p) - 1);
        self.places_of(p).iter().map(|&m| listed[m as usize]).collect()
    }

    /// Where [`CrossPairs::of`]`(p)` lie in [`CrossPairs::of_block`] of p's block.
    pub fn places_of(&self, p: usize) -> &[u32] {
        let k = p - self.bounds[1];
        &self.place[self.start[k] as usize..self.start[k + 1] as usize]
    }

    /// The cross pairs of block `b` (after the first), in pair order.
    pub fn of_block(&self, b: usize) -> &[(u32, u32)] {
        &self.in_order[self.block_start[b - 1] as usize..self.block_start[b] as usize]
    }
}

/// [`CrossPairs`] for the last block layout asked for. Derived from the list, it is neither
/// serialised nor compared, and every build drops it.
#[derive(Debug, Default)]
struct CrossCache(Mutex<Option<Arc<CrossPairs>>>);

impl Clone for CrossCache {
    fn clone(&self) -> Self {
        Self(Mutex::new(self.0.lock().expect("cross-pair cache").clone()))
    }
}

impl PartialEq for CrossCache {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl NeighborList {
    /// Check that the box can hold the list, then build it (which wraps and re-sorts `state`).
    pub fn new(state: &mut State, skin: f64) -> Result<Self, Error> {
        Self::with_margin(state, skin, DEFAULT_MARGIN)
    }

    /// [`Self::new`] with the configured skin and inner-list margin.
    pub fn with(state: &mut State, c: &NeighborConfig) -> Result<Self, Error> {
        Self::with_margin(state, c.skin, c.margin)
    }

    fn with_margin(state: &mut State, skin: f64, margin: f64) -> Result<Self, Error> {
        let r_max = state.radius.iter().cloned().fold(0.0, f64::max);
        let contact_max = 2.0 * r_max;
        check_box(state.space.l, contact_max + skin)?;
        if state.len() >= MAX_PARTICLES {
            return Err(Error::Config(format!(
                "system.n = {}: the neighbour list holds at most {} particles",
                state.len(),
                MAX_PARTICLES - 1
            )));
        }
        let mut nl = Self {
            skin,
            contact_max,
            table: PairTable::default(),
            offset_build: 0.0,
            strain_build: 0.0,
            disp: Vec::new(),
            max_disp: 0.0,
            dilation: 0.0,
            builds: 0,
            margin,
            near: Near::default(),
        };
        nl.build(state);
        Ok(nl)
    }

    pub fn cutoff_max(&self) -> f64 {
        self.contact_max + self.skin
    }

    /// Whether the list may miss a contact after the displacements recorded so far
    /// (criterion in the module docs).
    pub fn needs_rebuild(&self, strain: f64) -> bool {
        let d = self.max_disp;
        let dg = (strain - self.strain_build).abs();
        // A rescaling by lambda moves a pair at the cutoff by |lambda - 1| (c_max + skin);
        // exp(dilation) - 1 bounds that over all rescalings since the build.
        let scale = self.dilation.exp_m1() * (self.contact_max + self.skin + 2.0 * d);
        !(2.0 * d + dg * (self.contact_max + 4.0 * d) + scale < self.skin)
    }

    /// Record an isotropic rescaling of the box by `lambda` (the image offset at the build
    /// scales with it, so stored images stay exact).
    pub fn note_rescale(&mut self, lambda: f64) {
        self.offset_build *= lambda;
        self.dilation += lambda.ln().abs();
    }

    /// Record the largest current displacement (max_i |disp_i|) after a move.
    pub fn note_displacement(&mut self, max_disp: f64) {
        if !(max_disp <= self.max_disp) {
            // NaN lands here too and forces a rebuild, where it is caught.
            self.max_disp = if max_disp.is_nan() { f64::INFINITY } else { max_disp };
        }
    }

    /// Wrap positions, sort particles into cell order, and rebuild the list.
    pub fn build(&mut self, state: &mut State) {
        let space = state.space;
        for p in state.pos.iter_mut() {
            *p = space.wrap(*p);
        }
        let mut cells = CellGrid::new(&space, self.cutoff_max(), state.len());
        if let Some(grid) = cells.as_mut() {
            let perm = grid.sort_order(&state.pos);
            state.permute(&perm);
        }
        let n = state.len();
        // One length for both slices: the optimiser then checks a candidate's index once.
        let (pos, radius, skin) = (&state.pos[..n], &state.radius[..n], self.skin);
        let offset = space.offset();
        let rows = |b0: usize, b1: usize, entries: &mut Vec<u32>, ends: &mut Vec<u32>| {
            let first = entries.len();
            let mut row: Vec<(f64, u32, u32)> = Vec::with_capacity(64);
            for i in b0..b1 {
                row.clear();
                let ri = pos[i];
                let mut consider = |j: usize, (nx, ny, nz): (i32, i32, i32)| {
                    let d = ri - pos[j];
                    let dm = d - space.shift(nx, ny, nz, offset);
                    let rc = radius[i] + radius[j] + skin;
                    if dm.length_squared() < rc * rc {
                        let gap = dm.length() - (rc - skin);
                        row.push((gap, j as u32, image_code(nx, ny, nz)));
                    }
                };
                match &cells {
                    Some(grid) => grid.for_each_candidate(&space, ri, i + 1, &mut consider),
                    None => (i + 1..n).for_each(|j| {
                        let (ny, nx, nz) = space.image_of_wrapped(ri - pos[j], offset);
                        consider(j, (nx, ny, nz))
                    }),
                }
                // Smallest gap r - R_i - R_j first, ties by index: contacts then
                // lead each row, so the force loop's contact test is predictable.
                row.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                entries.extend(row.iter().map(|&(_, j, c)| j | (c << INDEX_BITS)));
                ends.push((entries.len() - first) as u32);
            }
        };
        self.table.fill(n, rows);
        self.offset_build = space.offset();
        self.strain_build = space.strain;
        self.disp.clear();
        self.disp.resize(n, DVec3::ZERO);
        self.max_disp = 0.0;
        self.dilation = 0.0;
        self.builds += 1;
        self.near.valid = false;
        self.refresh_near(state);
    }

    /// Rebuild if the criterion says so; true when it rebuilt. A non-finite displacement
    /// (NaN or infinite positions) is an error, reported with the step and strain.
    pub fn update(&mut self, state: &mut State) -> Result<bool, Error> {
        if !self.needs_rebuild(state.space.strain) {
            self.refresh_near(state);
            return Ok(false);
        }
        if !self.max_disp.is_finite() {
            return Err(Error::Blowup {
                step: state.step,
                strain: state.space.strain,
                what: "non-finite particle positions (NaN or infinite displacement)".into(),
            });
        }
        self.build(state);
        Ok(true)
    }

    /// The pairs the force loop must visit: the inner list when it is current, else the whole
    /// list (the same bits either way).
    pub fn active(&self) -> &PairTable {
        if self.near.valid {
            &self.near.table
        } else {
            &self.table
        }
    }

    /// Refreshes of the inner list since the list was made.
    pub fn near_refreshes(&self) -> u64 {
        self.near.refreshes
    }

    /// Whether the inner list may miss a contact: the list's criterion with the margin for
    /// the skin, the strain and dilation counted from the refresh, and D the largest
    /// non-affine displacement since the refresh.
    fn near_stale(&self, strain: f64) -> bool {
        let nr = &self.near;
        if !nr.valid {
            return true;
        }
        let dg = (strain - nr.strain_ref).abs();
        let stale = |d: f64| {
            let scale = (self.dilation - nr.dilation_ref).exp_m1()
                * (self.contact_max + self.margin + 2.0 * d);
            !(2.0 * d + dg * (self.contact_max + 4.0 * d) + scale < self.margin)
        };
        if let Some(moved) = nr.moved {
            return stale(moved);
        }
        // |disp - disp_ref| <= 2 max_disp: a pass over the particles only when that bound fails.
        if !stale(2.0 * self.max_disp) {
            return false;
        }
        stale(max_separation_squared(&self.disp, &nr.disp_ref).sqrt())
    }

    /// The displacements since the build, to be advanced by a mover, and those at the inner
    /// list's refresh (empty when there is none) for [`Self::note_near_displacement`].
    pub fn displacements(&mut self) -> (&mut [DVec3], &[DVec3]) {
        let reference = if self.near.valid { &self.near.disp_ref[..] } else { &[] };
        (&mut self.disp, reference)
    }

    /// Record max_i |disp_i - disp_ref_i| after a move, which spares the next check its pass
    /// over the particles. Only the next check uses it.
    pub fn note_near_displacement(&mut self, moved: f64) {
        self.near.moved = Some(if moved.is_nan() { f64::INFINITY } else { moved });
    }

    /// Refresh the inner list if it is stale (or drop it if the margin is 0). The caller has
    /// just checked (or rebuilt) the list itself.
    fn refresh_near(&mut self, state: &State) {
        if !(self.margin > 0.0) {
            self.near.valid = false;
            return;
        }
        let stale = self.near_stale(state.space.strain);
        self.near.moved = None;
        if !stale {
            return;
        }
        let shifts = ImageShifts::new(&state.space, self.offset_build, self.strain_build);
        let n = state.len();
        let (pos, radius, margin) = (&state.pos[..n], &state.radius[..n], self.margin);
        let (outer, near) = (&self.table, &mut self.near);
        let rows = |b0: usize, b1: usize, entries: &mut Vec<u32>, ends: &mut Vec<u32>| {
            let first = entries.len();
            for i in b0..b1 {
                let ri = pos[i];
                entries.extend(outer.neighbors(i).iter().copied().filter(|&e| {
                    let (j, code) = unpack(e);
                    let d = ri - pos[j] - shifts.shift[code];
                    let reach = radius[i] + radius[j] + margin;
                    d.length_squared() < reach * reach
                }));
                ends.push((entries.len() - first) as u32);
            }
        };
        near.table.fill(n, rows);
        near.disp_ref.clone_from(&self.disp);
        near.strain_ref = state.space.strain;
        near.dilation_ref = self.dilation;
        near.valid = true;
        near.refreshes += 1;
    }

    /// Set the inner list's margin (0 turns it off); takes effect at the next update.
    pub fn set_margin(&mut self, margin: f64) {
        self.margin = margin;
        self.near.valid = false;
    }

    /// The half-list row of i: neighbours j > i.
    pub fn neighbors(&self, i: usize) -> &[u32] {
        self.table.neighbors(i)
    }

    /// Pairs (i, j, image code) with i < j, in pair-index order.
    pub fn pairs(&self) -> impl Iterator<Item = (usize, usize, usize)> + '_ {
        self.table.pairs()
    }

    /// Mean number of half-list neighbours (pairs) per particle.
    pub fn mean_neighbors(&self) -> f64 {
        self.table.mean_neighbors()
    }

    /// Mean number of inner-list pairs per particle (the pairs the force loop visits).
    pub fn mean_near(&self) -> f64 {
        self.active().mean_neighbors()
    }
}

impl PairTable {
    /// Fill the table with the rows of `n` particles: `rows(b0, b1, entries, ends)` appends
    /// rows b0..b1 to `entries` and pushes each row's end, counted from the first entry it
    /// appended, to `ends`. Rows are independent, so large systems fill them in the force
    /// loop's blocks on all threads and join them in row order: the same table for any number
    /// of blocks.
    fn fill(&mut self, n: usize, rows: impl Fn(usize, usize, &mut Vec<u32>, &mut Vec<u32>) + Sync) {
        self.clear();
        let bounds = block_bounds(n, parallel_blocks(n));
        if bounds.len() > 2 {
            let parts: Vec<(Vec<u32>, Vec<u32>)> = bounds
                .par_windows(2)
                .map(|w| {
                    let (mut entries, mut ends) = (Vec::new(), Vec::with_capacity(w[1] - w[0]));
                    rows(w[0], w[1], &mut entries, &mut ends);
                    (entries, ends)
                })
                .collect();
            for (entries, ends) in parts {
                let base = self.entries.len() as u32;
                self.start.extend(ends.iter().map(|&e| base + e));
                self.entries.extend_from_slice(&entries);
            }
        } else {
            rows(0, n, &mut self.entries, &mut self.start);
        }
    }

    /// Empty the table for a new fill, row by row (row 0 begun), and drop its cross pairs.
    fn clear(&mut self) {
        self.start.clear();
        self.entries.clear();
        self.start.push(0);
        self.cross = CrossCache::default();
    }

    /// The incidence: for every particle p the pairs in which it is the second member, in
    /// pair order ([`Grouped::of`]). Derived on demand (the engine does not need it; the
    /// tests check the list and [`CrossPairs`] against it).
    pub fn incidence(&self) -> Grouped {
        let n = self.start.len().saturating_sub(1);
        group_by(self.entries.len(), n, |k| unpack(self.entries[k]).0)
    }

    /// The cross pairs of the block layout `bounds` (at least two blocks), built on first use
    /// after each list build.
    pub fn cross_pairs(&self, bounds: &[usize]) -> Arc<CrossPairs> {
        let mut cache = self.cross.0.lock().expect("cross-pair cache");
        match cache.as_ref() {
            Some(c) if c.bounds == bounds => Arc::clone(c),
            _ => {
                let c = Arc::new(CrossPairs::new(self, bounds));
                *cache = Some(Arc::clone(&c));
                c
            }
        }
    }

    /// The half-list row of i: neighbours j > i.
    pub fn neighbors(&self, i: usize) -> &[u32] {
        &self.entries[self.start[i] as usize..self.start[i + 1] as usize]
    }

    /// Pairs (i, j, image code) with i < j, in pair-index order.
    pub fn pairs(&self) -> impl Iterator<Item = (usize, usize, usize)> + '_ {
        (0..self.start.len() - 1).flat_map(move |i| {
            self.neighbors(i).iter().map(move |&e| {
                let (j, c) = unpack(e);
                (i, j, c)
            })
        })
    }

    /// Mean number of half-list neighbours (pairs) per particle.
    pub fn mean_neighbors(&self) -> f64 {
        self.entries.len() as f64 / (self.start.len() - 1).max(1) as f64
    }
}

/// The box must exceed twice the largest list cutoff so that every pair within reach has
/// exactly one image there.
pub fn check_box(l: f64, cutoff: f64) -> Result<(), Error> {
    if !(l > 2.0 * cutoff) {
        return Err(Error::Config(format!(
            "box edge L = {l:.4} is smaller than twice the neighbour-list cutoff 2 x {cutoff:.4}: \
             raise system.n or lower neighbor.skin"
        )));
    }
    Ok(())
}

/// Most cells per particle a grid may have. A dense packing has about half a cell per particle;
/// a dilute box (phi = 1e-9, or an init file's huge `Lattice`) would ask for a grid without
/// bound (a 798 GB allocation at N = 1000), so its cells grow instead: a cell larger than the
/// cutoff finds the same pairs.
const MAX_CELLS_PER_PARTICLE: usize = 64;

/// A cubic cell grid of side >= the list cutoff, at most [`MAX_CELLS_PER_PARTICLE`] cells per
/// particle; absent when fewer than 3 cells fit per edge (the list then falls back to the
/// O(N^2) scan, which finds the same pairs). In 2D one layer of cells, all at z = 0.
struct CellGrid {
    nc: usize,
    /// Cell layers along z: nc, or 1 in 2D.
    layers: usize,
    w: f64,
    cutoff: f64,
    /// Cell c holds slots head[c]..head[c + 1] once the particles are in cell order, and
    /// after that permutation a slot is the particle's index.
    head: Vec<u32>,
}

impl CellGrid {
    fn new(space: &LeesEdwardsBox, cutoff: f64, n: usize) -> Option<Self> {
        let (l, planar) = (space.l, space.is_planar());
        let cells = (MAX_CELLS_PER_PARTICLE * n.max(1)) as f64;
        let most = if planar { cells.sqrt() } else { cells.cbrt() }.floor();
        let nc = (l / cutoff).floor().min(most) as usize;
        if nc < 3 {
            return None;
        }
        let layers = if planar { 1 } else { nc };
        Some(Self { nc, layers, w: l / nc as f64, cutoff, head: Vec::new() })
    }

    fn coord(&self, a: f64) -> usize {
        ((a / self.w) as usize).min(self.nc - 1)
    }

    fn cell_of(&self, r: DVec3) -> usize {
        (self.coord(r.z) * self.nc + self.coord(r.y)) * self.nc + self.coord(r.x)
    }

    /// Stable counting sort of particles by cell; fills the grid as a side effect so that
    /// after the permutation slot order equals cell order.
    fn sort_order(&mut self, pos: &[DVec3]) -> Vec<u32> {
        let cells: Vec<usize> = pos.iter().map(|&r| self.cell_of(r)).collect();
        let g = group_by(cells.len(), self.nc * self.nc * self.layers, |k| cells[k]);
        // After permuting, cell c holds slots head[c]..head[c+1].
        self.head = g.start;
        g.order
    }

    /// Call `f(j, (n_x, n_y, n_z))` for every particle j >= `first` in the cells that can
    /// hold a neighbour of a particle at `r`, with the image of j that the cell stands for
    /// (`LeesEdwardsBox::shift`): 3 x 3 x 3 cells, with the row across a y boundary shifted
    /// by the LE offset. After [`Self::sort_order`]'s permutation a slot is the particle's
    /// index and slots are in cell order, so the bound skips whole cells of a half list's
    /// earlier particles instead of testing each.
    ///
    /// The cell's image is the minimum image of every j within the cutoff: the box edge
    /// exceeds twice the cutoff (`check_box`) and no lattice vector is shorter than the edge,
    /// so at most one image of j lies within it, and the stencil meets each cell once. A pair
    /// kept by the caller's distance test thus gets the image `image_of_wrapped` would give,
    /// without rounding each candidate's separation (the same list, bit for bit).
    fn for_each_candidate(
        &self,
        space: &LeesEdwardsBox,
        r: DVec3,
        first: usize,
        f: &mut impl FnMut(usize, (i32, i32, i32)),
    ) {
        let first = first as u32;
        let nc = self.nc as i64;
        let cy = self.coord(r.y) as i64;
        let cz = self.coord(r.z) as i64;
        for dy in -1..=1i64 {
            let y = cy + dy;
            // A neighbour across the top (y >= nc) is the image of a particle near y = 0 moved
            // by +offset in x; across the bottom, by -offset.
            let x_centre = if y >= nc {
                r.x - space.offset()
            } else if y < 0 {
                r.x + space.offset()
            } else {
                r.x
            };
            let (yc, ny) = (y.rem_euclid(nc), y.div_euclid(nc) as i32);
            let x_lo = ((x_centre - self.cutoff) / self.w).floor() as i64;
            let x_hi = ((x_centre + self.cutoff) / self.w).floor() as i64;
            let dz_range = if self.layers == 1 { 0..=0 } else { -1..=1i64 };
            for dz in dz_range {
                let (zc, nz) = ((cz + dz).rem_euclid(nc), (cz + dz).div_euclid(nc) as i32);
                for x in x_lo..=x_hi {
                    let (xc, nx) = (x.rem_euclid(nc), x.div_euclid(nc) as i32);
                    let c = ((zc * nc + yc) * nc + xc) as usize;
                    for j in self.head[c].max(first)..self.head[c + 1] {
                        f(j as usize, (nx, ny, nz));
                    }
                }
            }
        }
    }
}
