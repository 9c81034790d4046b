//! A small deterministic RNG (SplitMix64) for building configurations from a
//! proptest seed, shared by the property tests.

// Each test crate uses its own subset.
#![allow(dead_code)]

use glam::DVec3;

pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `[0, 1)`, 53 bits.
    pub fn f(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.f()
    }
    /// Each component uniform in `[-s, s)`.
    pub fn v(&mut self, s: f64) -> DVec3 {
        DVec3::new(self.range(-s, s), self.range(-s, s), self.range(-s, s))
    }
    pub fn pick(&mut self, n: u64) -> u64 {
        self.next_u64() % n
    }
    /// Small dyadic value `k / 16`, `|k| <= 64`: products stay exact in f64.
    pub fn dyadic(&mut self) -> f64 {
        (self.pick(129) as f64 - 64.0) / 16.0
    }
    pub fn dyadic_v(&mut self) -> DVec3 {
        DVec3::new(self.dyadic(), self.dyadic(), self.dyadic())
    }
}
