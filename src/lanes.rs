//! Eight contacts at a time: a number type of eight f64 lanes ([`F8`]) and a 3-vector over any
//! number type ([`V3`]), so that a contact law is written once, generic over [`Real`], and
//! runs on one contact (`f64`) or eight (`F8`) with the same IEEE operations in the same order
//! in every lane: the same bits (docs/model.md §3.8, docs/performance.md "The frictional law
//! in lanes").
//!
//! The operations mirror glam's `DVec3` formula for formula (`dot` sums x, y, z left to right,
//! `cross` is glam's, `length` is the square root of `dot`), so a law moved from `DVec3` onto
//! `V3<f64>` keeps its bits. Branches become selects: both sides are computed and each lane
//! keeps one, which on one lane is the branch's value (a side not kept may hold an infinity
//! or a NaN; it is dropped). `F8`'s operations are element-wise loops over `[f64; 8]`, which the
//! x86-64-v3 compilation of the hot loops (`isa.rs`) turns into two AVX instructions each
//! (`vsqrtpd`, `vdivpd`, `vblendvpd`), and the v4 one into one AVX-512 instruction; Rust
//! neither fuses nor reassociates them.

use glam::DVec3;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// Lanes of [`F8`].
pub const LANES: usize = 8;

/// The number type a lane-generic law computes with: `f64` (one contact) or [`F8`].
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// The outcome of a comparison, per lane.
    type Mask: Copy;
    fn splat(v: f64) -> Self;
    fn sqrt(self) -> Self;
    fn abs(self) -> Self;
    /// self > o, per lane.
    fn gt(self, o: Self) -> Self::Mask;
    /// `a` where `m` holds, `b` elsewhere.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
}

impl Real for f64 {
    type Mask = bool;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> bool {
        self > o
    }
    #[inline(always)]
    fn select(m: bool, a: Self, b: Self) -> Self {
        if m {
            a
        } else {
            b
        }
    }
}

/// Eight f64 lanes: two AVX registers per number (one AVX-512 register on the v4 path), so on
/// v3 the law's chain of square roots and divisions runs as two independent chains that the
/// core overlaps (four lanes with the same hand-off lost two alternations of three, sixteen
/// and thirty-two lost every one: docs/performance.md, session 32).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(align(32))]
pub struct F8(pub [f64; LANES]);

/// The lanes of [`F8`] where a comparison held: all bits set there, none elsewhere (the form
/// of `vcmppd`'s result, so that a select is a bitwise blend).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct M8(pub [u64; LANES]);

impl M8 {
    /// Whether lane `l` holds.
    #[inline(always)]
    pub fn get(&self, l: usize) -> bool {
        self.0[l] != 0
    }
}

impl F8 {
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        F8(std::array::from_fn(|l| f(self.0[l])))
    }
    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        F8(std::array::from_fn(|l| f(self.0[l], o.0[l])))
    }
}

macro_rules! lanewise {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for F8 {
            type Output = F8;
            #[inline(always)]
            fn $f(self, o: F8) -> F8 {
                self.zip(o, |a, b| a $op b)
            }
        }
    };
}
lanewise!(Add, add, +);
lanewise!(Sub, sub, -);
lanewise!(Mul, mul, *);
lanewise!(Div, div, /);

impl Neg for F8 {
    type Output = F8;
    #[inline(always)]
    fn neg(self) -> F8 {
        self.map(|a| -a)
    }
}

impl Real for F8 {
    type Mask = M8;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        F8([v; LANES])
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        self.map(f64::abs)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> M8 {
        let (a, b) = (self.0, o.0);
        let all = |c: bool| (c as u64).wrapping_neg();
        M8(std::array::from_fn(|l| all(a[l] > b[l])))
    }
    #[inline(always)]
    fn select(m: M8, a: Self, b: Self) -> Self {
        let (m, a, b) = (m.0, a.0, b.0);
        let pick = |l: usize| f64::from_bits((m[l] & a[l].to_bits()) | (!m[l] & b[l].to_bits()));
        F8(std::array::from_fn(pick))
    }
}

/// A 3-vector of [`Real`]s, with glam's `DVec3` formulas.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct V3<T> {
    pub x: T,
    pub y: T,
    pub z: T,
}

impl<T: Real> V3<T> {
    #[inline(always)]
    pub fn new(x: T, y: T, z: T) -> Self {
        Self { x, y, z }
    }
    #[inline(always)]
    pub fn splat(v: f64) -> Self {
        Self::new(T::splat(v), T::splat(v), T::splat(v))
    }
    #[inline(always)]
    pub fn dot(self, o: Self) -> T {
        (self.x * o.x) + (self.y * o.y) + (self.z * o.z)
    }
    #[inline(always)]
    pub fn cross(self, o: Self) -> Self {
        Self::new(
            self.y * o.z - o.y * self.z,
            self.z * o.x - o.z * self.x,
            self.x * o.y - o.x * self.y,
        )
    }
    #[inline(always)]
    pub fn length_squared(self) -> T {
        self.dot(self)
    }
    #[inline(always)]
    pub fn length(self) -> T {
        self.dot(self).sqrt()
    }
    /// Each component `a` where `m` holds, `b` elsewhere.
    #[inline(always)]
    pub fn select(m: T::Mask, a: Self, b: Self) -> Self {
        Self::new(T::select(m, a.x, b.x), T::select(m, a.y, b.y), T::select(m, a.z, b.z))
    }
}

impl<T: Real> Add for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}

impl<T: Real> Sub for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}

impl<T: Real> Mul<T> for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, s: T) -> Self {
        Self::new(self.x * s, self.y * s, self.z * s)
    }
}

impl<T: Real> Div<T> for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn div(self, s: T) -> Self {
        Self::new(self.x / s, self.y / s, self.z / s)
    }
}

impl<T: Real> Neg for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Self::new(-self.x, -self.y, -self.z)
    }
}

impl From<DVec3> for V3<f64> {
    #[inline(always)]
    fn from(v: DVec3) -> Self {
        Self::new(v.x, v.y, v.z)
    }
}

impl From<V3<f64>> for DVec3 {
    #[inline(always)]
    fn from(v: V3<f64>) -> Self {
        DVec3::new(v.x, v.y, v.z)
    }
}

impl V3<F8> {
    /// Lane `l` as a `DVec3`.
    #[inline(always)]
    pub fn lane(&self, l: usize) -> DVec3 {
        DVec3::new(self.x.0[l], self.y.0[l], self.z.0[l])
    }
    /// Write `v` into lane `l`.
    #[inline(always)]
    pub fn set_lane(&mut self, l: usize, v: DVec3) {
        self.x.0[l] = v.x;
        self.y.0[l] = v.y;
        self.z.0[l] = v.z;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// V3<f64> computes glam's DVec3 results bit for bit, and each lane of V3<F8> the f64 one
    /// (the contract the lane-generic laws rest on), on values spanning signs and magnitudes.
    #[test]
    fn lanes_and_v3_match_glam_bit_for_bit() {
        let mut s = 0x9e3779b97f4a7c15u64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 10f64.powi((s % 7) as i32 - 3)
        };
        for _ in 0..2000 {
            let a = DVec3::new(next(), next(), next());
            let b = DVec3::new(next(), next(), next());
            let k = next();
            let (va, vb) = (V3::from(a), V3::from(b));
            assert_eq!(DVec3::from(va.cross(vb)), a.cross(b));
            assert_eq!(va.dot(vb).to_bits(), a.dot(b).to_bits());
            assert_eq!(va.length().to_bits(), a.length().to_bits());
            assert_eq!(DVec3::from(-va * k - vb / k), -a * k - b / k);
            let mut wa = V3::<F8>::default();
            let mut wb = V3::<F8>::default();
            for l in 0..LANES {
                wa.set_lane(l, a * (l as f64 + 1.0));
                wb.set_lane(l, b - DVec3::splat(l as f64));
            }
            let c = wa.cross(wb) / wa.length();
            let m = wa.x.gt(wb.x);
            let sel = V3::select(m, wa, wb);
            for l in 0..LANES {
                let (al, bl) = (V3::from(wa.lane(l)), V3::from(wb.lane(l)));
                assert_eq!(c.lane(l), DVec3::from(al.cross(bl) / al.length()));
                assert_eq!(m.get(l), al.x > bl.x);
                assert_eq!(sel.lane(l), if al.x > bl.x { wa.lane(l) } else { wb.lane(l) });
            }
        }
    }
}
