//! Seeded randomness, keyed by what it decides (a patch seed, a cone index, a pixel) and
//! never by thread or time, so results are reproducible on any thread count.

/// SplitMix64 finaliser: a well-mixed 64-bit hash of `x`.
#[inline]
pub fn splitmix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// A small deterministic generator (SplitMix64 stream) for sequences of draws.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    /// A stream keyed by a seed and a purpose (e.g. `Rng::keyed(seed, CONE, index)`).
    pub fn keyed(seed: u64, purpose: u64, index: u64) -> Self {
        Rng(splitmix64(seed ^ splitmix64(purpose ^ splitmix64(index))))
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        splitmix64(self.0)
    }
    /// Uniform in [0, 1).
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }
    /// Uniform integer in 0..n.
    pub fn below(&mut self, n: u64) -> u64 {
        self.next_u64() % n.max(1)
    }
}
