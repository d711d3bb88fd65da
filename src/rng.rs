//! Random numbers: the Xoshiro256++ generator (Blackman & Vigna 2018) seeded through SplitMix64,
//! with our own samplers so that the numbers a seed produces never change with a crate upgrade
//! (pinned by golden values in the tests below).

use rand_core::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// A seeded stream of random numbers.
pub struct Stream(Xoshiro256PlusPlus);

impl Stream {
    /// Seed the stream: the 256-bit state is filled by SplitMix64 from `seed`.
    pub fn new(seed: u64) -> Self {
        Self(Xoshiro256PlusPlus::seed_from_u64(seed))
    }

    /// The stream of one named item among many that an analysis resamples (a point, a curve and
    /// its observable): `seed` mixed with the 64-bit FNV-1a hash of `name`. Each item draws
    /// from its own stream, so adding or dropping another item never changes its resamples, as
    /// one stream shared in the items' order did (docs/model.md §6.5, "Bootstrap streams").
    pub fn named(seed: u64, name: &str) -> Self {
        Self::new(seed ^ fnv1a(name.as_bytes()))
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }

    /// Uniform in [0, 1): the top 53 bits scaled by 2^-53.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [-1, 1).
    pub fn symmetric(&mut self) -> f64 {
        2.0 * self.uniform() - 1.0
    }
}

/// 64-bit FNV-1a (Fowler, Noll & Vo; offset basis and prime from the IETF draft
/// draft-eastlake-fnv): stable across platforms and releases, unlike `std`'s hasher.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Golden values from an independent Python transcription of the reference C code of
    /// splitmix64.c and xoshiro256plusplus.c (prng.di.unimi.it), seed 42.
    #[test]
    fn golden_values_seed_42() {
        let mut s = Stream::new(42);
        let got: Vec<u64> = (0..3).map(|_| s.next_u64()).collect();
        assert_eq!(got, GOLDEN_U64);
        let mut s = Stream::new(42);
        let u = s.uniform();
        assert_eq!(u, (GOLDEN_U64[0] >> 11) as f64 / 9007199254740992.0);
    }

    /// FNV-1a golden values from the test vectors of draft-eastlake-fnv ("" is the offset
    /// basis, "a" and "foobar" its listed 64-bit hashes).
    #[test]
    fn named_streams_hash_their_names_with_fnv1a() {
        assert_eq!(fnv1a(b""), 0xcbf29ce484222325);
        assert_eq!(fnv1a(b"a"), 0xaf63dc4c8601ec8c);
        assert_eq!(fnv1a(b"foobar"), 0x85944171f73967e8);
        let first = |seed, name| Stream::named(seed, name).next_u64();
        assert_eq!(first(7, "rate=1e-6/chi_z"), first(7, "rate=1e-6/chi_z"));
        assert_ne!(first(7, "rate=1e-6/chi_z"), first(7, "rate=1e-6/chi_sigma"));
        assert_eq!(first(7, "a"), Stream::new(7 ^ 0xaf63dc4c8601ec8c).next_u64());
    }

    const GOLDEN_U64: [u64; 3] = [15021278609987233951, 5881210131331364753, 18149643915985481100];
}
