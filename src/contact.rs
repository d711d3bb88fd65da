//! The normal contact law: a linear spring-dashpot between frictionless spheres
//! (the paper's Sec. 2; docs/model.md §2). Pure pair algebra, no loops, no storage.
//!
//! f_ij = [k xi_ij - eta (w_ij . n_ij)] n_ij for xi_ij = R_i + R_j - r_ij > 0 (docs/model.md §2), with the
//! dissipative sign: d(xi)/dt = -(w . n), so the dashpot opposes the approach (ambiguity A4).

use crate::lanes::{Real, F8, V3};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// The geometry of one candidate pair as the pair loop finds it: the separation d = r_i - r_j
/// (minimum image, Lees-Edwards shift included), its square and the contact distance
/// R_i + R_j. The loop has checked the strict contact 0 < |d| < R_i + R_j.
#[derive(Clone, Copy, Debug)]
pub struct Geometry {
    pub d: DVec3,
    pub r2: f64,
    pub reach: f64,
}

/// The motion of the two members: u_i - u_j (peculiar velocities), and for rotating laws
/// the angular velocities and radii.
#[derive(Clone, Copy, Debug)]
pub struct Motion {
    pub du: DVec3,
    pub omega_i: DVec3,
    pub omega_j: DVec3,
    pub rad_i: f64,
    pub rad_j: f64,
}

/// What drives one evaluation besides the positions (docs/model.md §3.2): the shear rate of
/// the affine flow, the time step by which a contact history advances (0: read it only), and
/// whether the dashpots act (off for minimisation).
#[derive(Clone, Copy, Debug)]
pub struct Drive {
    pub shear_rate: f64,
    pub dt: f64,
    pub damped: bool,
    /// The dilation rate L'/L of a box at constant pressure (docs/model.md Eq. 4.4b); 0 at
    /// constant volume.
    pub dilation: f64,
}

impl Drive {
    /// The affine relative velocity of a pair at separation `d` that its dashpot sees: the
    /// shear's gammadot y_ij e_x and the dilation's (L'/L) r_ij (docs/model.md §3.2, Eq. 4.4b),
    /// both under ambiguity A5's switch. The dilation's branch is never taken at constant
    /// volume, which keeps those bits.
    #[inline(always)]
    pub fn affine(&self, d: DVec3, w: &mut DVec3, affine: bool) {
        let mut v = V3::from(*w);
        self.affine_in(V3::from(d), &mut v, affine);
        *w = v.into();
    }

    /// [`Drive::affine`] for any number type (one contact or lanes of them).
    #[inline(always)]
    pub fn affine_in<T: Real>(&self, d: V3<T>, w: &mut V3<T>, affine: bool) {
        w.x = w.x + T::splat(if affine { self.shear_rate } else { 0.0 }) * d.y;
        if affine && self.dilation != 0.0 {
            *w = *w + d * T::splat(self.dilation);
        }
    }
}

/// A contact's observable terms (each entering the sums over i < j once).
#[derive(Clone, Copy, Debug, Default)]
pub struct Terms {
    /// The elastic shear term f^el_x r_y (its symmetric part for non-central forces).
    pub fxry_el: f64,
    pub fxry_dis: f64,
    /// f^el . r and f^dis . r (the normal forces only: a tangential force is normal to r).
    pub virial_el: f64,
    pub virial_dis: f64,
    pub energy: f64,
    /// The overlap xi.
    pub xi: f64,
}

/// The law's answer for one contact: the force on i (minus that on j), the lever of the
/// torques (each member feels -R n x F_t; zero for central laws), the observable terms, the
/// history the contact carries on, and whether it slides.
#[derive(Clone, Copy, Debug)]
pub struct Contact<H> {
    pub force: DVec3,
    pub arm: DVec3,
    pub terms: Terms,
    pub history: H,
    pub sliding: bool,
}

/// One pair's input to a law written over [`Real`] (one contact, or lanes of contacts):
/// the geometry and motion of [`Geometry`] and [`Motion`] and the past history as a vector.
#[derive(Clone, Copy, Debug, Default)]
pub struct Pair<T> {
    pub d: V3<T>,
    pub r2: T,
    pub reach: T,
    pub du: V3<T>,
    pub omega_i: V3<T>,
    pub omega_j: V3<T>,
    pub rad_i: T,
    pub rad_j: T,
    pub past: V3<T>,
}

impl Pair<f64> {
    /// One contact's input.
    #[inline(always)]
    pub fn one(g: &Geometry, m: &Motion, past: DVec3) -> Self {
        Pair {
            d: g.d.into(),
            r2: g.r2,
            reach: g.reach,
            du: m.du.into(),
            omega_i: m.omega_i.into(),
            omega_j: m.omega_j.into(),
            rad_i: m.rad_i,
            rad_j: m.rad_j,
            past: past.into(),
        }
    }
}

impl Pair<F8> {
    /// Write one contact's input into lane `l`.
    #[inline(always)]
    pub fn set_lane(&mut self, l: usize, g: &Geometry, m: &Motion, past: DVec3) {
        self.d.set_lane(l, g.d);
        self.r2.0[l] = g.r2;
        self.reach.0[l] = g.reach;
        self.du.set_lane(l, m.du);
        self.omega_i.set_lane(l, m.omega_i);
        self.omega_j.set_lane(l, m.omega_j);
        self.rad_i.0[l] = m.rad_i;
        self.rad_j.0[l] = m.rad_j;
        self.past.set_lane(l, past);
    }
}

/// A law's answer for [`Pair`]: [`Contact`]'s fields over [`Real`].
#[derive(Clone, Copy, Debug)]
pub struct Answer<T: Real> {
    pub force: V3<T>,
    pub arm: V3<T>,
    pub fxry_el: T,
    pub fxry_dis: T,
    pub virial_el: T,
    pub virial_dis: T,
    pub energy: T,
    pub xi: T,
    pub history: V3<T>,
    pub sliding: T::Mask,
}

impl Answer<f64> {
    /// The answer as the pair loop takes it.
    #[inline(always)]
    pub fn contact<H: Oriented>(&self) -> Contact<H> {
        self.lane_contact(
            self.force.into(),
            self.arm.into(),
            self.history.into(),
            self.sliding,
            |t| t,
        )
    }
}

impl Answer<F8> {
    /// Lane `l` of the answer as the pair loop takes it.
    #[inline(always)]
    pub fn lane<H: Oriented>(&self, l: usize) -> Contact<H> {
        let (f, a, h) = (self.force.lane(l), self.arm.lane(l), self.history.lane(l));
        self.lane_contact(f, a, h, self.sliding.get(l), |t| t.0[l])
    }
}

impl<T: Real> Answer<T> {
    #[inline(always)]
    fn lane_contact<H: Oriented>(
        &self,
        force: DVec3,
        arm: DVec3,
        history: DVec3,
        sliding: bool,
        at: impl Fn(T) -> f64,
    ) -> Contact<H> {
        let terms = Terms {
            fxry_el: at(self.fxry_el),
            fxry_dis: at(self.fxry_dis),
            virial_el: at(self.virial_el),
            virial_dis: at(self.virial_dis),
            energy: at(self.energy),
            xi: at(self.xi),
        };
        Contact { force, arm, terms, history: H::from_stored(history), sliding }
    }
}

/// A per-contact history value. The table (`friction::ContactHistory`) stores it as a
/// vector in the orientation of the lower particle id (`flip(-1)` turns it into the other
/// member's); a law without history uses `()`.
pub trait Oriented: Copy + Default + Send + Sync + 'static {
    fn flip(self, sign: f64) -> Self;
    fn from_stored(v: DVec3) -> Self;
    fn stored(self) -> DVec3;
}

impl Oriented for () {
    #[inline(always)]
    fn flip(self, _: f64) -> Self {}
    #[inline(always)]
    fn from_stored(_: DVec3) -> Self {}
    #[inline(always)]
    fn stored(self) -> DVec3 {
        DVec3::ZERO
    }
}

impl Oriented for DVec3 {
    #[inline(always)]
    fn flip(self, sign: f64) -> Self {
        self * sign
    }
    #[inline(always)]
    fn from_stored(v: DVec3) -> Self {
        v
    }
    #[inline(always)]
    fn stored(self) -> DVec3 {
        self
    }
}

/// The law of one pair, what the one pair loop (`forces.rs`) is generic over (docs/model.md
/// §2.3): given the geometry, the motion, the contact's history and the drive, the force and
/// torque lever, the observable terms and the new history. A new law provides this and, if it
/// carries a history, its type; the loop owns the neighbour traversal, the threads, the
/// Newton's-third-law scatter, the history's storage and the sums.
pub trait ContactLaw: Copy + Send + Sync {
    /// Per-contact state carried from step to step (`()` for none).
    type History: Oriented;
    /// Contacts exert torques: the particles rotate (docs/model.md §2.2).
    const ROTATES: bool;
    /// The sums over contacts are taken in pair order, one term after the other, rather than
    /// per chunk of rows: the order of the frictional loop before it ran in blocks, kept so
    /// that its runs keep their bits.
    const PAIR_ORDER_SUMS: bool;
    /// The pair loop evaluates the law on [`crate::lanes::LANES`] contacts at a time
    /// ([`ContactLaw::contact_lanes`]): worth it for a law whose arithmetic is one long chain
    /// of square roots and divisions (the frictional one), not for the central force.
    const IN_LANES: bool = false;
    fn contact(
        &self,
        g: &Geometry,
        m: &Motion,
        past: Self::History,
        drive: &Drive,
    ) -> Option<Contact<Self::History>>;

    /// [`ContactLaw::contact`] of the first `n` lanes of the pairs in contact `p`, each lane
    /// with the bits of the one-contact evaluation, handed to `each` (with its lane) in lane
    /// order. This default evaluates them one by one; a law with [`ContactLaw::IN_LANES`]
    /// computes them in lanes. (A callback, not an array of answers: the loop scatters each
    /// lane straight from the law's registers, where an array of `LANES` contacts was
    /// built and copied, 3 % of a frictional step at 16 lanes.)
    #[inline(always)]
    fn contact_lanes(
        &self,
        p: &Pair<F8>,
        drive: &Drive,
        n: usize,
        mut each: impl FnMut(usize, Contact<Self::History>),
    ) {
        for l in 0..n {
            each(l, one_lane(self, p, l, drive));
        }
    }
}

/// [`ContactLaw::contact`] of lane `l` of `p`: the lanes' reference.
#[inline(always)]
pub fn one_lane<L: ContactLaw>(
    law: &L,
    p: &Pair<F8>,
    l: usize,
    drive: &Drive,
) -> Contact<L::History> {
    let g = Geometry { d: p.d.lane(l), r2: p.r2.0[l], reach: p.reach.0[l] };
    let m = Motion {
        du: p.du.lane(l),
        omega_i: p.omega_i.lane(l),
        omega_j: p.omega_j.lane(l),
        rad_i: p.rad_i.0[l],
        rad_j: p.rad_j.0[l],
    };
    let past = L::History::from_stored(p.past.lane(l));
    law.contact(&g, &m, past, drive).expect("the pair loop tested the contact")
}

/// The normal part of a contact law: the elastic and dissipative force magnitudes along n
/// and the elastic energy as functions of the overlap (docs/model.md §2, §2.4), for one
/// contact or lanes of them ([`Real`]: the same operations in every lane). The harmonic
/// spring-dashpot and the Hertzian law implement it; the central (frictionless) and the
/// frictional contact laws are written once over it.
pub trait NormalLaw: Copy + Send + Sync {
    /// The parameters (stiffness, damping, the dashpot's variants).
    fn params(&self) -> &SpringDashpot;
    /// The elastic force magnitude at overlap `xi` (repulsive positive).
    fn elastic<T: Real>(&self, xi: T) -> T;
    /// Elastic and dissipative magnitudes along n for overlap `xi` and normal relative
    /// velocity `wn = w . n` (positive when separating).
    fn normal_force<T: Real>(&self, xi: T, wn: T) -> (T, T);
    /// The elastic energy of one contact at overlap `xi`.
    fn energy<T: Real>(&self, xi: T) -> T;
}

/// A7's clip: no attractive dashpot tail, f_dis = -f_el where f_el + f_dis < 0.
#[inline(always)]
fn clipped<T: Real>(clip: bool, f_el: T, f_dis: T) -> T {
    if clip {
        T::select(T::splat(0.0).gt(f_el + f_dis), -f_el, f_dis)
    } else {
        f_dis
    }
}

impl NormalLaw for SpringDashpot {
    #[inline(always)]
    fn params(&self) -> &SpringDashpot {
        self
    }
    #[inline(always)]
    fn elastic<T: Real>(&self, xi: T) -> T {
        T::splat(self.stiffness) * xi
    }
    #[inline(always)]
    fn normal_force<T: Real>(&self, xi: T, wn: T) -> (T, T) {
        let f_el = T::splat(self.stiffness) * xi;
        let f_dis = T::splat(-self.damping) * wn;
        (f_el, clipped(self.clip_attractive, f_el, f_dis))
    }
    #[inline(always)]
    fn energy<T: Real>(&self, xi: T) -> T {
        T::splat(0.5 * self.stiffness) * xi * xi
    }
}

/// The Hertzian normal law (docs/model.md §2.4): f_el = k xi^(3/2), energy (2/5) k xi^(5/2),
/// and the dashpot of Tsuji et al., Powder Technol. 71, 239 (1992), f_dis = -eta xi^(1/4)
/// (w . n), whose restitution does not depend on the impact speed
/// ([`hertz_restitution`]). `contact.law = "hertz"`; the parameters are the spring-dashpot's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hertz(pub SpringDashpot);

impl NormalLaw for Hertz {
    #[inline(always)]
    fn params(&self) -> &SpringDashpot {
        &self.0
    }
    #[inline(always)]
    fn elastic<T: Real>(&self, xi: T) -> T {
        T::splat(self.0.stiffness) * xi * xi.sqrt()
    }
    #[inline(always)]
    fn normal_force<T: Real>(&self, xi: T, wn: T) -> (T, T) {
        let root = xi.sqrt();
        let f_el = T::splat(self.0.stiffness) * xi * root;
        let f_dis = T::splat(-self.0.damping) * root.sqrt() * wn;
        (f_el, clipped(self.0.clip_attractive, f_el, f_dis))
    }
    #[inline(always)]
    fn energy<T: Real>(&self, xi: T) -> T {
        T::splat(0.4 * self.0.stiffness) * xi * xi * xi.sqrt()
    }
}

/// Which normal law the contacts follow (`contact.law`, docs/model.md §2.4).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Law {
    /// The paper's harmonic spring-dashpot (docs/model.md §2).
    #[default]
    Hooke,
    /// Hertzian contacts with the Tsuji dashpot.
    Hertz,
}

impl Law {
    pub fn is_hooke(&self) -> bool {
        *self == Law::Hooke
    }
}

/// The central force of a frictionless contact of normal law `n`: no torque, no history.
#[inline(always)]
fn central<N: NormalLaw>(n: &N, g: &Geometry, m: &Motion, drive: &Drive) -> Option<Contact<()>> {
    let r = g.r2.sqrt();
    let inv = 1.0 / r;
    let nrm = g.d * inv;
    let xi = g.reach - r;
    let (f_el, f_dis) = if drive.damped {
        let mut w = m.du;
        drive.affine(g.d, &mut w, n.params().dashpot_affine);
        n.normal_force(xi, w.dot(nrm))
    } else {
        (n.elastic(xi), 0.0)
    };
    let ry_over_r = g.d.y * inv;
    let terms = Terms {
        fxry_el: f_el * g.d.x * ry_over_r,
        fxry_dis: f_dis * g.d.x * ry_over_r,
        virial_el: f_el * r,
        virial_dis: f_dis * r,
        energy: n.energy(xi),
        xi,
    };
    let force = nrm * (f_el + f_dis);
    Some(Contact { force, arm: DVec3::ZERO, terms, history: (), sliding: false })
}

/// Every normal law on its own is a frictionless contact law: a central force, no history
/// (the spring-dashpot of docs/model.md §2 and the Hertzian law of §2.4).
impl<N: NormalLaw> ContactLaw for N {
    type History = ();
    const ROTATES: bool = false;
    const PAIR_ORDER_SUMS: bool = false;

    #[inline(always)]
    fn contact(&self, g: &Geometry, m: &Motion, _: (), drive: &Drive) -> Option<Contact<()>> {
        central(self, g, m, drive)
    }
}

/// Spring constant k (units: the force unit over d), docs/model.md §13.
pub const DEFAULT_STIFFNESS: f64 = 1.0;
/// Dashpot coefficient eta; t0 = eta/k = 1 (docs/model.md §13).
pub const DEFAULT_DAMPING: f64 = 1.0;
/// Particle mass m = eta^2/(2k) = 1/2: critical damping of the two-body normal mode, i.e. zero
/// restitution (docs/model.md §1, Luding 2005).
pub const DEFAULT_MASS: f64 = 0.5;

/// Parameters of the spring-dashpot law and its documented variants (docs/model.md §11).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SpringDashpot {
    /// k.
    pub stiffness: f64,
    /// eta.
    pub damping: f64,
    /// A5: include the affine flow gammadot * y_ij e_x in the dashpot's relative velocity.
    pub dashpot_affine: bool,
    /// A7: clip the total normal force at zero (no attractive dashpot tail).
    pub clip_attractive: bool,
    /// The two-body restitution coefficient e in [0, 1), given instead of `damping`; the
    /// config resolves it into `damping` ([`damping_for_restitution`]), which the force law
    /// uses. Kept for the record only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub restitution: Option<f64>,
    /// Coulomb friction coefficient mu of the tangential contact law (docs/model.md §2.2); 0,
    /// the default, is the paper's frictionless spheres (and leaves configs and checkpoints
    /// as they were).
    #[serde(skip_serializing_if = "is_zero")]
    pub friction: f64,
    /// k_t; with friction, 2/7 k unless given ([`crate::friction::DEFAULT_KT_OVER_K`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tangential_stiffness: Option<f64>,
    /// eta_t; with friction, eta / 2 unless given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tangential_damping: Option<f64>,
    /// The normal law (docs/model.md §2.4); the harmonic one, the default, is not written, so
    /// configs and run identities of harmonic runs stay as they were.
    #[serde(skip_serializing_if = "Law::is_hooke")]
    pub law: Law,
}

/// The bound on (fastest rate x dt) past which an explicit step of a damped spring grows
/// instead of decaying: velocity Verlet is stable for omega dt < 2, the explicit dashpot for
/// (eta / mu) dt < 2, and an overdamped pair's fast root is what both become.
pub const EXPLICIT_STABILITY: f64 = 2.0;

/// The fastest rate |s| of a two-body spring-dashpot mode mu x'' = -k x - eta x' (the larger
/// root of mu s^2 + eta s + k = 0 in modulus): omega = sqrt(k / mu) when underdamped,
/// eta / 2mu + sqrt((eta / 2mu)^2 - omega^2) when overdamped (docs/model.md §3.5).
pub fn fastest_rate(stiffness: f64, damping: f64, reduced_mass: f64) -> f64 {
    let (w2, c) = (stiffness / reduced_mass, 0.5 * damping / reduced_mass);
    if c * c <= w2 {
        w2.sqrt()
    } else {
        c + (c * c - w2).sqrt()
    }
}

/// The dashpot that gives restitution `e` to a head-on collision of two particles of mass m
/// (reduced mass m/2): the inverse of [`SpringDashpot::restitution`],
/// eta = sqrt(2 m k / (1 + (pi / ln e)^2)), and at e = 0 critical damping sqrt(2 m k)
/// (docs/model.md §2.1).
pub fn damping_for_restitution(e: f64, stiffness: f64, mass: f64) -> f64 {
    let q = (std::f64::consts::PI / e.ln()).powi(2);
    (2.0 * mass * stiffness / (1.0 + q)).sqrt()
}

/// The Tsuji dashpot's dimensionless coefficient alpha = eta / sqrt(mu k) (mu the reduced
/// mass) at and above which a head-on Hertzian collision does not rebound: sqrt(6). Late in a
/// collision the pair is, in the scaled units of [`hertz_restitution`], a linear oscillator
/// of stiffness (3/2) s^(1/2) and damping alpha s^(1/4), whose damping ratio
/// alpha / (2 sqrt(3/2)) does not depend on s (docs/model.md §2.4). Below it the rebound
/// fades fast: e = 1.9e-3 at alpha = 2 and 3e-8 at 2.2, so e = 0 maps to sqrt(6).
pub const HERTZ_CRITICAL_ALPHA: f64 = 2.449_489_742_783_178;

/// Time step and horizon of the scaled collision [`hertz_restitution`] integrates (a
/// collision below the critical alpha ends by s = 13 at alpha = 2).
const HERTZ_STEP: f64 = 1e-3;
const HERTZ_HORIZON: f64 = 1e3;

/// Restitution of a head-on collision under the Hertz-Tsuji law with alpha = eta / sqrt(mu k).
/// With xi = X s, t = (X / v0) tau and X = (mu v0^2 / k)^(2/5) the overlap obeys
/// s'' = -s^(3/2) - alpha s^(1/4) s' from s = 0, s' = 1: the impact speed and k drop out, so e
/// does not depend on the speed (Tsuji et al. 1992). e = -s' when s returns to 0 (RK4), 0 at
/// or above [`HERTZ_CRITICAL_ALPHA`].
pub fn hertz_restitution(alpha: f64) -> f64 {
    if alpha >= HERTZ_CRITICAL_ALPHA {
        return 0.0;
    }
    let acc = |s: f64, v: f64| {
        let s = s.max(0.0);
        -s * s.sqrt() - alpha * s.sqrt().sqrt() * v
    };
    let (mut s, mut v, h) = (0.0f64, 1.0f64, HERTZ_STEP);
    let mut t = 0.0;
    while t < HERTZ_HORIZON {
        let (k1s, k1v) = (v, acc(s, v));
        let (k2s, k2v) = (v + 0.5 * h * k1v, acc(s + 0.5 * h * k1s, v + 0.5 * h * k1v));
        let (k3s, k3v) = (v + 0.5 * h * k2v, acc(s + 0.5 * h * k2s, v + 0.5 * h * k2v));
        let (k4s, k4v) = (v + h * k3v, acc(s + h * k3s, v + h * k3v));
        s += h / 6.0 * (k1s + 2.0 * k2s + 2.0 * k3s + k4s);
        v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        t += h;
        if s <= 0.0 {
            return -v;
        }
    }
    0.0
}

/// The Tsuji dashpot eta that gives restitution `e` in [0, 1) to a head-on collision of two
/// particles of mass m under the Hertzian law of stiffness k: alpha(e) sqrt(mu k), mu = m/2,
/// alpha by bisection on [`hertz_restitution`] (which falls from 1 at alpha = 0 to 0 at
/// [`HERTZ_CRITICAL_ALPHA`]); e = 0 is the critical alpha itself.
pub fn hertz_damping_for_restitution(e: f64, stiffness: f64, mass: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, HERTZ_CRITICAL_ALPHA);
    if e > 0.0 {
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if hertz_restitution(mid) > e {
                lo = mid;
            } else {
                hi = mid;
            }
        }
    }
    hi * (0.5 * mass * stiffness).sqrt()
}

impl Default for SpringDashpot {
    fn default() -> Self {
        Self {
            stiffness: DEFAULT_STIFFNESS,
            damping: DEFAULT_DAMPING,
            dashpot_affine: true,
            clip_attractive: false,
            restitution: None,
            friction: 0.0,
            tangential_stiffness: None,
            tangential_damping: None,
            law: Law::Hooke,
        }
    }
}

/// For `skip_serializing_if`: a zero that means "off" is not written.
pub(crate) fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

impl SpringDashpot {
    /// Elastic and dissipative force magnitudes along n for overlap `xi` and normal relative
    /// velocity `wn = w . n` (positive when separating).
    #[inline(always)]
    pub fn normal_force(&self, xi: f64, wn: f64) -> (f64, f64) {
        NormalLaw::normal_force(self, xi, wn)
    }

    /// The same law without friction (what prepares a start: docs/model.md §2.2).
    pub fn frictionless(&self) -> Self {
        Self { friction: 0.0, ..*self }
    }

    /// Pair potential energy (k/2) xi^2 (docs/model.md §2); the dashpot stores none.
    #[inline(always)]
    pub fn energy(&self, xi: f64) -> f64 {
        NormalLaw::energy(self, xi)
    }

    /// Restitution coefficient of the two-body normal collision for particle mass m
    /// (reduced mass m/2): e = exp(-pi / sqrt(2 m k / eta^2 - 1)), zero at or past critical
    /// damping (docs/model.md §1).
    pub fn restitution(&self, mass: f64) -> f64 {
        let q = 2.0 * mass * self.stiffness / (self.damping * self.damping) - 1.0;
        if q <= 0.0 {
            0.0
        } else {
            (-std::f64::consts::PI / q.sqrt()).exp()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_critically_damped() {
        assert_eq!(SpringDashpot::default().restitution(DEFAULT_MASS), 0.0);
        let under = SpringDashpot { damping: 0.5, ..Default::default() };
        assert!(under.restitution(DEFAULT_MASS) > 0.0);
    }

    #[test]
    fn restitution_and_damping_are_inverse() {
        // The paper's critical damping is e = 0 exactly (eta = 1 with today's bits).
        assert_eq!(damping_for_restitution(0.0, 1.0, DEFAULT_MASS), DEFAULT_DAMPING);
        for e in [0.05, 0.3, 0.7, 0.95] {
            let law = SpringDashpot {
                damping: damping_for_restitution(e, 2.0, 0.8),
                stiffness: 2.0,
                ..Default::default()
            };
            assert!((law.restitution(0.8) - e).abs() < 1e-12, "e = {e}");
        }
    }

    #[test]
    fn clipping_removes_attraction_only() {
        let c = SpringDashpot { clip_attractive: true, ..Default::default() };
        let (fe, fd) = c.normal_force(0.01, 0.1);
        assert_eq!(fe + fd, 0.0);
        let (fe, fd) = c.normal_force(0.01, -0.1);
        assert!((fe + fd - 0.11).abs() < 1e-15);
    }

    #[test]
    fn hertz_restitution_falls_from_one_to_zero_at_the_critical_alpha() {
        // Undamped: the scaled collision conserves energy, so it rebounds at its speed.
        assert!((hertz_restitution(0.0) - 1.0).abs() < 1e-6);
        let es: Vec<f64> =
            [0.1, 0.5, 1.0, 1.5, 2.0].iter().map(|&a| hertz_restitution(a)).collect();
        assert!(es.windows(2).all(|w| w[0] > w[1]), "{es:?}");
        // The rebound fades long before the critical alpha (e(2) = 1.9e-3, e(2.2) = 3e-8 in
        // the scaled integration of docs/model.md §2.4), and above it none is left.
        assert!(es[4] > 1e-3 && es[4] < 3e-3, "{es:?}");
        assert!(hertz_restitution(0.99 * HERTZ_CRITICAL_ALPHA) < 1e-6);
        assert_eq!(hertz_restitution(1.01 * HERTZ_CRITICAL_ALPHA), 0.0);
        assert!((HERTZ_CRITICAL_ALPHA - 6f64.sqrt()).abs() < 1e-15);
    }

    #[test]
    fn hertz_damping_and_restitution_are_inverse() {
        let (k, m) = (2.0, 0.8);
        for e in [0.05, 0.3, 0.7, 0.95] {
            let eta = hertz_damping_for_restitution(e, k, m);
            let alpha = eta / (0.5 * m * k).sqrt();
            assert!((hertz_restitution(alpha) - e).abs() < 1e-9, "e = {e}");
        }
        let critical = hertz_damping_for_restitution(0.0, k, m);
        assert!((critical / (0.5 * m * k).sqrt() - HERTZ_CRITICAL_ALPHA).abs() < 1e-15);
    }

    #[test]
    fn the_harmonic_law_is_not_written_into_a_config() {
        // Configs and run identities of harmonic runs stay as they were.
        let text = toml::to_string(&SpringDashpot::default()).unwrap();
        assert!(!text.contains("law"), "{text}");
        let hertz = SpringDashpot { law: Law::Hertz, ..Default::default() };
        let text = toml::to_string(&hertz).unwrap();
        assert!(text.contains("law = \"hertz\""), "{text}");
        assert_eq!(toml::from_str::<SpringDashpot>(&text).unwrap(), hertz);
    }
}
