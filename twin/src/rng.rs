//! A small deterministic, seedable pseudo-random number generator.
//!
//! xoshiro256** (Blackman & Vigna, 2018) for the stream, SplitMix64 to expand a
//! 64-bit seed into its 256-bit state (the seeding its authors recommend).
//! Written out here, not taken from a crate, on purpose: the twin's noise
//! and every campaign sample must never depend on the version of an
//! external crate (a rand release that changed a distribution's algorithm
//! would change every pinned campaign): the same seed gives the same bits
//! on every machine and every release. It is pinned by the reference
//! vectors of xoshiro256** and SplitMix64 (twin/tests/sensors_rng.rs).
//!
//! Streams for Monte Carlo campaigns come from [`Rng::derive`]: run `i` of a
//! campaign seeded with `s` draws from `Rng::derive(s, i)`, which depends on
//! nothing else (not on the thread that runs it, nor on the order of the runs).

/// SplitMix64 (Steele, Lea & Flood, 2014): a 64-bit state advanced by the
/// golden-ratio increment and passed through a bijective finaliser. Used to
/// expand seeds; good enough as a generator by itself, but only 64 bits of state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    pub const fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        mix64(self.state)
    }
}

/// The SplitMix64 finaliser: a bijection of u64 with full avalanche.
pub const fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// xoshiro256** with a cached second Gaussian from Box–Muller.
#[derive(Debug, Clone, PartialEq)]
pub struct Rng {
    s: [u64; 4],
    /// The second value of the latest Box–Muller pair, not yet returned.
    spare_gaussian: Option<f64>,
}

impl Rng {
    /// A generator whose 256-bit state is four SplitMix64 outputs from `seed`.
    /// Never all-zero: SplitMix64's finaliser is a bijection of distinct inputs,
    /// so four consecutive outputs cannot all be 0.
    pub fn new(seed: u64) -> Self {
        let mut sm = SplitMix64::new(seed);
        let s = [sm.next_u64(), sm.next_u64(), sm.next_u64(), sm.next_u64()];
        Self { s, spare_gaussian: None }
    }

    /// A generator from an explicit state (reference vectors, tests). An
    /// all-zero state is the one fixed point of xoshiro: it is replaced by the
    /// state of `Rng::new(0)`.
    pub fn from_state(s: [u64; 4]) -> Self {
        if s == [0; 4] { Self::new(0) } else { Self { s, spare_gaussian: None } }
    }

    /// The independent stream number `index` of the campaign seeded `seed`.
    ///
    /// The index is mixed into the seed through two rounds of the SplitMix64
    /// finaliser, so nearby indices (0, 1, 2, …) and nearby seeds give
    /// unrelated states; the result depends only on (seed, index).
    pub fn derive(seed: u64, index: u64) -> Self {
        let key = mix64(seed ^ 0x5851_F42D_4C95_7F2D);
        let stream = mix64(key ^ mix64(index.wrapping_add(0x2545_F491_4F6C_DD1D)));
        Self::new(stream)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1): the top 53 bits as a multiple of 2⁻⁵³.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }

    /// True with probability `p` (p ≤ 0 never, p ≥ 1 always).
    pub fn bernoulli(&mut self, p: f64) -> bool {
        self.next_f64() < p
    }

    /// A standard normal deviate (mean 0, variance 1) by Box–Muller: each pair
    /// of uniforms gives two independent deviates, the second kept for the next
    /// call. Uses std's `ln`, `sqrt`, `sin_cos` (host only; the firmware never
    /// draws noise).
    pub fn gaussian(&mut self) -> f64 {
        if let Some(z) = self.spare_gaussian.take() {
            return z;
        }
        // u1 in (0, 1] so that ln(u1) is finite.
        let u1 = 1.0 - self.next_f64();
        let u2 = self.next_f64();
        let radius = (-2.0 * u1.ln()).sqrt();
        let (sin, cos) = (core::f64::consts::TAU * u2).sin_cos();
        self.spare_gaussian = Some(radius * sin);
        radius * cos
    }

    /// A normal deviate with the given mean and standard deviation.
    pub fn normal(&mut self, mean: f64, std_dev: f64) -> f64 {
        mean + std_dev * self.gaussian()
    }
}
