//! Tangential friction: the Cundall–Strack linear spring-dashpot with a Coulomb slider and
//! per-contact history, and the frictional pair loop (docs/model.md §2.2). Off (mu = 0, the
//! paper's frictionless spheres) the engine never enters this file and allocates none of it.
//!
//! Per contact of normal n (from j to i), per time step:
//! - relative velocity of the contact points v = (u_i - u_j + gammadot d_y e_x)
//!   - (R_i omega_i + R_j omega_j) x n, tangential part v_t = v - (v . n) n;
//! - the stored displacement xi_t is turned into the new tangent plane keeping its length
//!   (objectivity; LAMMPS `tangential linear_history`), then xi_t += v_t dt;
//! - F_t = -k_t xi_t - eta_t v_t; if |F_t| > mu |F_n| (the Coulomb slider) F_t is cut to
//!   mu |F_n| along itself and xi_t = -(F_t + eta_t v_t) / k_t, the spring that holds it;
//! - F_t acts on i at its contact point, -F_t on j: torques -R_i n x F_t and -R_j n x F_t.
//!
//! References: Cundall & Strack, Geotechnique 29, 47 (1979); Silbert et al., PRE 64, 051302
//! (2001) (k_t = 2/7 k); Luding, Granular Matter 10, 235 (2008).
//!
//! The history is keyed by the pair's particle ids, so it survives neighbour-list builds, the
//! inner list's refreshes, the re-sorting of particles and Lees-Edwards crossings (the pair's
//! separation is continuous across the boundary). An evaluation advances it by the field's
//! `dt` (the step just drifted: the MD step, or FIRE's); one with `dt = 0` (an observation,
//! the start's evaluation) reads it without changing it, so observing never changes the
//! dynamics. An affine strain step outside the dynamics (AQS) adds its own tangential
//! displacement ([`ContactHistory::shear`]).
//!
//! The law ([`Frictional`]) is one [`ContactLaw`] of the one pair loop (`forces.rs`), which
//! runs it in blocks on threads like the frictionless one; its history is stored here.

use crate::contact::{
    Answer, Contact, ContactLaw, Drive, Geometry, Motion, NormalLaw, Pair, SpringDashpot,
};
use crate::counting_sort::group_by;
use crate::lanes::{Real, F8, V3};
use crate::space::LeesEdwardsBox;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::borrow::Cow;

/// k_t / k = 2/7: the tangential and normal oscillations of two solid spheres then have the
/// same period (Silbert et al. 2001; LAMMPS's default for `Kt NULL`).
pub const DEFAULT_KT_OVER_K: f64 = 2.0 / 7.0;
/// The reduced mass of the tangential mode of a pair, in units of m: the contact point moves
/// by translation (1/m each, 2/m) and rolling (R^2 / I = 5 / 2m each, 5/m), so 1/mu_t = 7/m
/// for spheres of any two sizes.
pub const TANGENTIAL_REDUCED_MASS: f64 = 1.0 / 7.0;
/// The same for disks, R^2 / I = 2 / m each: 1/mu_t = 6/m.
pub const TANGENTIAL_REDUCED_MASS_2D: f64 = 1.0 / 6.0;
/// Moment of inertia of a disk about its axis, I = (1/2) m R^2 (docs/model.md §16).
pub const INERTIA_FACTOR_2D: f64 = 0.5;

/// The tangential reduced mass in units of m in `dimension`.
pub fn tangential_reduced_mass(dimension: u8) -> f64 {
    if dimension == 2 {
        TANGENTIAL_REDUCED_MASS_2D
    } else {
        TANGENTIAL_REDUCED_MASS
    }
}
/// eta_t / eta = 1/2 (LAMMPS's default for `gamma_t NULL`).
pub const DEFAULT_ETAT_OVER_ETA: f64 = 0.5;
/// Moment of inertia of a solid sphere, I = (2/5) m R^2.
pub const INERTIA_FACTOR: f64 = 0.4;

/// The tangential law of a frictional contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tangential {
    /// k_t.
    pub stiffness: f64,
    /// eta_t.
    pub damping: f64,
    /// mu.
    pub friction: f64,
}

impl SpringDashpot {
    /// Whether the contacts have friction (mu > 0): the one answer to "frictional?"; the engine
    /// then runs [`Frictional`], whose type says it rotates (`ContactLaw::ROTATES`).
    pub fn is_frictional(&self) -> bool {
        self.friction > 0.0
    }

    /// The tangential law, when the contacts have friction.
    pub fn tangential(&self) -> Option<Tangential> {
        self.is_frictional().then(|| Tangential {
            stiffness: self.tangential_stiffness.unwrap_or(DEFAULT_KT_OVER_K * self.stiffness),
            damping: self.tangential_damping.unwrap_or(DEFAULT_ETAT_OVER_ETA * self.damping),
            friction: self.friction,
        })
    }
}

/// Lookups of one evaluation in the history of the last, shared by the blocks of the pair
/// loop. The stored contacts are in row order (those of row i after those of earlier rows),
/// so a block walks its rows with a [`Cursor`], and a pair seen from a later block (a cross
/// pair) finds its row by bisection. On the list build that wrote them the stored rows are
/// the loop's; after a build (particles re-sorted) the contacts are first put in the new
/// rows ([`ContactHistory::in_rows_of`], one pass), which gives the same values as a search by
/// key at a fraction of its cost: the step after a build no longer pays a bisection per
/// contact, nor the serial sort of the keys before it (docs/performance.md, "The history in
/// the rows of a new list").
pub struct Lookup<'a> {
    history: Cow<'a, ContactHistory>,
}

/// A block's walk along the stored rows: the first stored contact of the current row (or
/// a later one), and the one after the last found.
pub struct Cursor {
    row_start: usize,
    next: usize,
}

impl<'a> Lookup<'a> {
    /// The lookups in `history` for an evaluation on list build `list_builds`, whose slots hold
    /// the particles `id`.
    pub fn new(history: &'a ContactHistory, list_builds: u64, id: &[u32]) -> Self {
        let current =
            history.list_builds == list_builds && history.rows.len() == history.keys.len();
        let history =
            if current { Cow::Borrowed(history) } else { Cow::Owned(history.in_rows_of(id)) };
        Self { history }
    }

    /// Contacts in the history looked up.
    pub fn contacts(&self) -> usize {
        self.history.len()
    }

    /// A cursor at the first stored contact of row `row` or later.
    pub fn cursor(&self, row: u32) -> Cursor {
        let k = self.history.rows.partition_point(|&r| r < row);
        Cursor { row_start: k, next: k }
    }

    /// The stored displacement of `key` met in row `row`; rows asked through one cursor must
    /// not decrease.
    #[inline]
    pub fn get(&self, cursor: &mut Cursor, row: u32, key: (u32, u32)) -> DVec3 {
        let h = &*self.history;
        // Between list builds a row meets its contacts in the order they were stored, so the
        // one after the last found is tried first. (A key is stored once, so a match there is
        // the value the walk below would find.)
        let guess = cursor.next;
        if h.keys.get(guess) == Some(&key) {
            cursor.next = guess + 1;
            return h.xi[guess];
        }
        while h.rows.get(cursor.row_start).is_some_and(|&r| r < row) {
            cursor.row_start += 1;
        }
        let mut k = cursor.row_start;
        while h.rows.get(k) == Some(&row) {
            if h.keys[k] == key {
                cursor.next = k + 1;
                return h.xi[k];
            }
            k += 1;
        }
        DVec3::ZERO
    }

    /// Move `cursor` on to the first stored contact of row `row` or later, by galloping from
    /// where it is (the cross pairs of a block skip many rows between theirs; rows asked must
    /// not decrease here either).
    #[inline]
    pub fn seek(&self, cursor: &mut Cursor, row: u32) {
        let rows = &self.history.rows;
        let mut lo = cursor.row_start;
        if rows.get(lo).is_none_or(|&r| r >= row) {
            return;
        }
        // rows[lo] < row throughout; the first row >= `row` lies in (lo, lo + step].
        let mut step = 1;
        while lo + step < rows.len() && rows[lo + step] < row {
            lo += step;
            step *= 2;
        }
        let hi = (lo + step).min(rows.len());
        cursor.row_start = lo + rows[lo..hi].partition_point(|&r| r < row);
    }
}

/// The slot of each particle id, from the id of each slot (a permutation of 0..N).
fn slots_of(id: &[u32]) -> Vec<u32> {
    let mut slot = vec![0u32; id.len()];
    for (k, &i) in id.iter().enumerate() {
        slot[i as usize] = k as u32;
    }
    slot
}

/// Moment of inertia of a sphere of mass m and radius R.
#[inline]
pub fn inertia(mass: f64, radius: f64) -> f64 {
    INERTIA_FACTOR * mass * radius * radius
}

/// Moment of inertia of a disk of mass m and radius R about its axis (2D rotates about z).
#[inline]
pub fn inertia_2d(mass: f64, radius: f64) -> f64 {
    INERTIA_FACTOR_2D * mass * radius * radius
}

/// The tangential displacement xi_t of every contact, keyed by (lower id, higher id), in the
/// order the pair loop met them, with the row (slot) it met each in and the list build it
/// ran on: until the next build the rows stay valid, so a lookup is a walk along the rows
/// ([`Lookup`]); after one, a binary search.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ContactHistory {
    pub keys: Vec<(u32, u32)>,
    pub xi: Vec<DVec3>,
    #[serde(default)]
    pub rows: Vec<u32>,
    /// `NeighborList::builds` when it was written.
    #[serde(default)]
    pub list_builds: u64,
}

impl ContactHistory {
    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    pub fn len(&self) -> usize {
        self.keys.len()
    }

    /// The sum over contacts of (k_t / 2) |xi_t|^2 (the tangential springs' energy).
    pub fn energy(&self, stiffness: f64) -> f64 {
        self.xi.iter().map(|x| 0.5 * stiffness * x.length_squared()).sum()
    }

    /// The same contacts in the rows of a half list on the slots `id`: a pair is in the row of
    /// its lower slot, the rows ascending, and within a row the stored order kept (a counting
    /// sort by row, [`group_by`]).
    pub fn in_rows_of(&self, id: &[u32]) -> ContactHistory {
        let slot = slots_of(id);
        let row: Vec<u32> =
            self.keys.iter().map(|&(a, b)| slot[a as usize].min(slot[b as usize])).collect();
        let order = group_by(row.len(), id.len(), |k| row[k] as usize).order;
        ContactHistory {
            keys: order.iter().map(|&k| self.keys[k as usize]).collect(),
            xi: order.iter().map(|&k| self.xi[k as usize]).collect(),
            rows: order.iter().map(|&k| row[k as usize]).collect(),
            list_builds: self.list_builds,
        }
    }

    /// The tangential displacement an affine strain step dgamma (x += dgamma y, AQS) gives each
    /// stored contact: the tangential part of dgamma r_y e_x, r the pair's separation now
    /// (`pos` and `id` by slot, as in `State`).
    pub fn shear(&mut self, id: &[u32], pos: &[DVec3], space: &LeesEdwardsBox, dgamma: f64) {
        if self.is_empty() {
            return;
        }
        let slot = slots_of(id);
        for (&(a, b), xi) in self.keys.iter().zip(self.xi.iter_mut()) {
            let d =
                space.min_image(pos[slot[a as usize] as usize] - pos[slot[b as usize] as usize]);
            let n = d.normalize();
            let step = DVec3::new(dgamma * d.y, 0.0, 0.0);
            *xi += step - n * step.dot(n);
        }
    }
}

/// The mean of a frictional observable over the steady-state window's samples.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WindowMean {
    pub samples: u64,
    pub sum: f64,
}

impl WindowMean {
    pub fn is_empty(&self) -> bool {
        self.samples == 0
    }

    pub fn add(&mut self, x: f64) {
        self.samples += 1;
        self.sum += x;
    }

    pub fn mean(&self) -> f64 {
        self.sum / self.samples as f64
    }
}

/// The frictional contact law (docs/model.md §2.2): a normal law (the spring-dashpot, or
/// Hertz's, §2.4) and the Cundall-Strack tangential spring-dashpot with its Coulomb slider,
/// the tangential displacement xi_t its history (stored as the lower id's contact point
/// against the other's).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frictional<N = SpringDashpot> {
    pub normal: N,
    pub tangential: Tangential,
}

impl<N: NormalLaw> Frictional<N> {
    /// The law over [`Real`] (one contact or lanes of them), branches as selects. The force on
    /// i with the stress's symmetric part in the terms: f_x r_y is (f_x r_y + f_y r_x) / 2,
    /// which for central forces is the same number (docs/model.md §6.1). Elastic: the normal
    /// and the tangential spring; dissipative: the dashpots (all of F_t beyond the spring when
    /// sliding). The history advances by the drive's dt; at dt = 0 it is read, not changed.
    #[inline(always)]
    fn law<T: Real>(&self, p: &Pair<T>, drive: &Drive) -> Answer<T> {
        let (law, t) = (&self.normal, &self.tangential);
        let zero = T::splat(0.0);
        let d = p.d;
        let r = p.r2.sqrt();
        // A division, not a multiplication by 1/r: the bits of every frictional run so far.
        let nrm = d / r;
        let overlap = p.reach - r;
        let mut w = p.du;
        let (f_el, f_dis) = if drive.damped {
            let mut wn = w;
            drive.affine_in(d, &mut wn, law.params().dashpot_affine);
            law.normal_force(overlap, wn.dot(nrm))
        } else {
            (law.elastic(overlap), zero)
        };
        // The true relative velocity of the contact points (the affine flow included).
        w.x = w.x + T::splat(drive.shear_rate) * d.y;
        let vc = w - (p.omega_i * p.rad_i + p.omega_j * p.rad_j).cross(nrm);
        let vt = vc - nrm * vc.dot(nrm);
        let eta_t = T::splat(if drive.damped { t.damping } else { 0.0 });
        let k_t = T::splat(t.stiffness);
        let advance = drive.dt > 0.0;
        let mut xi = p.past;
        if advance {
            // Turned into the tangent plane, its length kept (a zero one stays zero).
            let before = xi.length();
            xi = xi - nrm * xi.dot(nrm);
            let after = xi.length();
            xi = V3::select(after.gt(zero), xi * (before / after), xi);
            xi = xi + vt * T::splat(drive.dt);
        }
        let mut ft = -xi * k_t - vt * eta_t;
        let limit = T::splat(t.friction) * (f_el + f_dis).abs();
        let ft_len = ft.length();
        // The Coulomb slider: F_t cut to mu |F_n| along itself, the spring set to hold it.
        let sliding = ft_len.gt(limit);
        let cut = V3::select(ft_len.gt(zero), ft * (limit / ft_len), V3::splat(0.0));
        ft = V3::select(sliding, cut, ft);
        if advance {
            xi = V3::select(sliding, -(ft + vt * eta_t) / k_t, xi);
        }
        let ft_el = V3::select(sliding, ft + vt * eta_t, -xi * k_t);
        let fel = nrm * f_el + ft_el;
        let fdis = nrm * f_dis + (ft - ft_el);
        let sym = |f: V3<T>| T::splat(0.5) * (f.x * d.y + f.y * d.x);
        Answer {
            force: nrm * (f_el + f_dis) + ft,
            arm: nrm.cross(ft),
            fxry_el: sym(fel),
            fxry_dis: sym(fdis),
            virial_el: f_el * r,
            virial_dis: f_dis * r,
            energy: law.energy(overlap) + T::splat(0.5 * t.stiffness) * xi.length_squared(),
            xi: overlap,
            history: xi,
            sliding,
        }
    }
}

impl<N: NormalLaw> ContactLaw for Frictional<N> {
    type History = DVec3;
    const ROTATES: bool = true;
    const PAIR_ORDER_SUMS: bool = true;
    const IN_LANES: bool = true;

    #[inline(always)]
    fn contact(
        &self,
        g: &Geometry,
        m: &Motion,
        past: DVec3,
        drive: &Drive,
    ) -> Option<Contact<DVec3>> {
        Some(self.law(&Pair::one(g, m, past), drive).contact())
    }

    /// [`crate::lanes::LANES`] contacts in the lanes of [`F8`]: the chain of four square roots
    /// and up to eight divisions per contact runs for all of them at once (docs/performance.md,
    /// "The frictional law in lanes").
    #[inline(always)]
    fn contact_lanes(
        &self,
        p: &Pair<F8>,
        drive: &Drive,
        n: usize,
        mut each: impl FnMut(usize, Contact<DVec3>),
    ) {
        let a = self.law(p, drive);
        for l in 0..n {
            each(l, a.lane(l));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::LANES;
    use crate::rng::Stream;
    use std::collections::BTreeMap;

    /// The lanes' answers as `contact_lanes` hands them to the loop, checked to come in lane
    /// order.
    fn in_lanes<L: ContactLaw>(law: &L, p: &Pair<F8>, drive: &Drive) -> Vec<Contact<L::History>> {
        let mut v = Vec::new();
        law.contact_lanes(p, drive, LANES, |l, c| {
            assert_eq!(l, v.len(), "lanes in order");
            v.push(c)
        });
        v
    }

    /// Each lane evaluated alone: the reference.
    fn one_at_a_time<L: ContactLaw>(
        law: &L,
        p: &Pair<F8>,
        drive: &Drive,
    ) -> Vec<Contact<L::History>> {
        (0..LANES).map(|l| crate::contact::one_lane(law, p, l, drive)).collect()
    }

    /// The law in lanes gives each lane the bits of the one-contact law, sticking and sliding,
    /// advancing and reading, damped and not, harmonic and Hertzian (the pair loop's
    /// `rows_in_lanes` relies on it for the bits of every frictional run).
    #[test]
    fn the_law_in_lanes_has_the_bits_of_one_contact_at_a_time() {
        let mut rng = Stream::new(11);
        let mut u = |a: f64, b: f64| a + (b - a) * rng.uniform();
        let base = SpringDashpot { friction: 0.5, ..Default::default() };
        let hooke = Frictional { normal: base, tangential: base.tangential().unwrap() };
        let hertz =
            Frictional { normal: crate::contact::Hertz(base), tangential: hooke.tangential };
        let (mut slid, mut stuck) = (0, 0);
        for round in 0..400 {
            let mut p = Pair::<F8>::default();
            for l in 0..LANES {
                let reach = u(1.0, 1.4);
                let r = reach * u(0.9, 0.999_999);
                let d = DVec3::new(u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0)).normalize() * r;
                let g = Geometry { d, r2: d.length_squared(), reach };
                let v = |s: f64, u: &mut dyn FnMut(f64, f64) -> f64| {
                    DVec3::new(u(-s, s), u(-s, s), u(-s, s))
                };
                let m = Motion {
                    du: v(0.05, &mut u),
                    omega_i: v(0.1, &mut u),
                    omega_j: v(0.1, &mut u),
                    rad_i: u(0.5, 0.7),
                    rad_j: u(0.5, 0.7),
                };
                // Some contacts new (no history), some far past the Coulomb cone.
                let past = if l == 0 {
                    DVec3::ZERO
                } else {
                    v(0.5 * (r - reach).abs(), &mut u) * (round % 3) as f64
                };
                p.set_lane(l, &g, &m, past);
            }
            let drive = Drive {
                shear_rate: 1e-3,
                dt: if round % 4 == 0 { 0.0 } else { 0.1 },
                damped: round % 5 != 0,
                dilation: 0.0,
            };
            let check = |lanes: Vec<Contact<DVec3>>, one: Vec<Contact<DVec3>>| {
                assert_eq!(lanes.len(), LANES);
                for (a, b) in lanes.iter().zip(&one) {
                    assert_eq!(
                        (a.force, a.arm, a.history, a.sliding),
                        (b.force, b.arm, b.history, b.sliding)
                    );
                    let bits = |t: &crate::contact::Terms| {
                        [t.fxry_el, t.fxry_dis, t.virial_el, t.virial_dis, t.energy, t.xi]
                            .map(f64::to_bits)
                    };
                    assert_eq!(bits(&a.terms), bits(&b.terms));
                }
            };
            let lanes = in_lanes(&hooke, &p, &drive);
            for c in &lanes {
                if c.sliding {
                    slid += 1
                } else {
                    stuck += 1
                }
            }
            check(lanes, one_at_a_time(&hooke, &p, &drive));
            check(in_lanes(&hertz, &p, &drive), one_at_a_time(&hertz, &p, &drive));
        }
        assert!(slid > 100 && stuck > 100, "sliding {slid}, sticking {stuck}");
    }

    /// 500 contacts stored under random keys of `n` particles (each with its value, the
    /// reference) and a random permutation of the slots, as a list build's re-sort makes.
    fn random_history(n: u32) -> (ContactHistory, BTreeMap<(u32, u32), DVec3>, Vec<u32>) {
        let mut rng = Stream::new(7);
        let mut history = ContactHistory::default();
        let mut seen = BTreeMap::new();
        while history.len() < 500 {
            let (a, b) = (rng.next_u64() as u32 % n, rng.next_u64() as u32 % n);
            if a == b || seen.contains_key(&(a.min(b), a.max(b))) {
                continue;
            }
            let key = (a.min(b), a.max(b));
            let xi = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform());
            seen.insert(key, xi);
            history.keys.push(key);
            history.xi.push(xi);
        }
        // By a Fisher-Yates shuffle.
        let mut id: Vec<u32> = (0..n).collect();
        for k in (1..id.len()).rev() {
            id.swap(k, (rng.next_u64() % (k as u64 + 1)) as usize);
        }
        (history, seen, id)
    }

    /// After a re-sort of the particles, every stored contact is found by walking the new rows
    /// with the value stored under its key, and a pair never stored reads zero: what the
    /// search by key gave before (a brute-force map over the keys is the reference).
    #[test]
    fn contacts_put_in_the_rows_of_a_new_list_are_found_by_their_keys() {
        let n = 200u32;
        let (history, seen, id) = random_history(n);
        let slot = slots_of(&id);
        let lookup = Lookup::new(&history, 1, &id);
        assert_eq!(lookup.contacts(), history.len());
        let rows = &lookup.history.rows;
        assert!(rows.windows(2).all(|w| w[0] <= w[1]), "rows not ascending");
        // Walk the rows in order with one cursor, as a block does, over every pair of the system.
        let mut cursor = lookup.cursor(0);
        let mut found = 0;
        for row in 0..n {
            for other in row + 1..n {
                let (a, b) = (id[row as usize], id[other as usize]);
                let key = (a.min(b), a.max(b));
                assert_eq!(slot[a as usize].min(slot[b as usize]), row);
                let want = seen.get(&key).copied().unwrap_or(DVec3::ZERO);
                assert_eq!(lookup.get(&mut cursor, row, key), want, "key {key:?}");
                found += seen.contains_key(&key) as usize;
            }
        }
        assert_eq!(found, history.len());
    }

    /// Rows far apart, as a block's cross pairs meet them: a cursor moved on by galloping
    /// ([`Lookup::seek`]) finds each stored value under its key, and an absent pair reads zero.
    #[test]
    fn a_cursor_that_skips_rows_finds_each_stored_value() {
        let n = 300u32;
        let (history, seen, id) = random_history(n);
        let lookup = Lookup::new(&history, 1, &id);
        let mut rng = Stream::new(11);
        let mut cursor = lookup.cursor(0);
        let (mut row, mut asked) = (0u32, 0);
        while row < n {
            lookup.seek(&mut cursor, row);
            for other in row + 1..n {
                let (a, b) = (id[row as usize], id[other as usize]);
                let key = (a.min(b), a.max(b));
                let want = seen.get(&key).copied().unwrap_or(DVec3::ZERO);
                assert_eq!(lookup.get(&mut cursor, row, key), want, "row {row}, key {key:?}");
                asked += seen.contains_key(&key) as usize;
            }
            // Gaps of 1 to about 60 rows, some far past a doubling step.
            row += 1 + (rng.next_u64() % 60) as u32;
        }
        assert!(asked > 0 && asked < history.len(), "{asked} of {} stored asked", history.len());
    }

    /// A row's contacts asked in the order they were stored (the cursor's first guess, right
    /// every time), in the reverse order (the first guess wrong but in one-contact rows), and
    /// with never stored pairs between them: each reads the value under its key, each absent
    /// pair zero.
    #[test]
    fn a_row_asked_in_any_order_finds_each_stored_value() {
        let (history, seen, id) = random_history(50);
        let lookup = Lookup::new(&history, 1, &id);
        let h = &*lookup.history;
        let absent = (u32::MAX - 1, u32::MAX);
        for pass in 0..3 {
            let mut cursor = lookup.cursor(0);
            let mut k = 0;
            while k < h.len() {
                let row = h.rows[k];
                let end = k + h.rows[k..].iter().take_while(|&&r| r == row).count();
                let mut keys = h.keys[k..end].to_vec();
                match pass {
                    1 => keys.reverse(),
                    2 => keys = keys.iter().flat_map(|&key| [absent, key, absent]).collect(),
                    _ => {}
                }
                for key in keys {
                    let want = seen.get(&key).copied().unwrap_or(DVec3::ZERO);
                    assert_eq!(lookup.get(&mut cursor, row, key), want, "pass {pass}, {key:?}");
                }
                k = end;
            }
        }
    }
}
