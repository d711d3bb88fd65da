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

    const GOLDEN_U64: [u64; 3] = [15021278609987233951, 5881210131331364753, 18149643915985481100];
}
