//! A gain row folded onto encoder counts, and why a configuration has no
//! integer form: what the integer law and its catch's blend both hold.

use crate::counts_additions::AdditionFoldError;
use crate::fixed::{ONE, round_i64, tri};

/// A K for (θ, θ̇, x − x_ref, ẋ) folded onto the counts (units 2⁻¹⁶ duty).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CountsGains {
    /// Per pendulum count from upright: −kθ·rθ·d_F.
    pub per_theta_count: i32,
    /// Per pendulum count moved over the full window: −kθ̇·rθ/(nT)·d_F.
    pub per_theta_window_count: i32,
    /// Per cart count from the re-centred zero: −kx·rx·d_F.
    pub per_x_count: i32,
    /// Per cart count moved over the full window: −kẋ·rx/(nT)·d_F.
    pub per_x_window_count: i32,
}

impl CountsGains {
    /// `k` on counts of rθ rad and rx m, a window of `window_s`, at
    /// `duty_per_n` duty counts per newton.
    pub(crate) const fn fold(k: [f32; 4], r_theta: f64, r_x: f64, window_s: f64, duty_per_n: f64) -> Result<Self, CountsFoldError> {
        let [k_theta, k_theta_dot, k_x, k_x_dot] = k;
        let (k_theta, k_theta_dot, k_x, k_x_dot) = (k_theta as f64, k_theta_dot as f64, k_x as f64, k_x_dot as f64);
        Ok(Self {
            per_theta_count: tri!(gain(-k_theta * r_theta * duty_per_n * ONE)),
            per_theta_window_count: tri!(gain(-k_theta_dot * r_theta / window_s * duty_per_n * ONE)),
            per_x_count: tri!(gain(-k_x * r_x * duty_per_n * ONE)),
            per_x_window_count: tri!(gain(-k_x_dot * r_x / window_s * duty_per_n * ONE)),
        })
    }

    /// Each gain's magnitude, the larger of `self`'s and `other`'s plus
    /// the blend's rounding: what the overflow proof must cover when a
    /// catch blends the two.
    pub(crate) const fn bound_with(&self, other: &CountsGains) -> Self {
        const fn wider(a: i32, b: i32) -> i32 {
            let (a, b) = (a.unsigned_abs(), b.unsigned_abs());
            let m = (if a > b { a } else { b }) + BLEND_ROUNDING;
            // Saturated: a bound that large fails the proof anyway.
            if m > i32::MAX as u32 { i32::MAX } else { m as i32 }
        }
        Self {
            per_theta_count: wider(self.per_theta_count, other.per_theta_count),
            per_theta_window_count: wider(self.per_theta_window_count, other.per_theta_window_count),
            per_x_count: wider(self.per_x_count, other.per_x_count),
            per_x_window_count: wider(self.per_x_window_count, other.per_x_window_count),
        }
    }

    /// The largest |catch − own| over the four gains.
    pub(crate) const fn widest_span(&self, other: &CountsGains) -> i64 {
        let d = [
            self.per_theta_count as i64 - other.per_theta_count as i64,
            self.per_theta_window_count as i64 - other.per_theta_window_count as i64,
            self.per_x_count as i64 - other.per_x_count as i64,
            self.per_x_window_count as i64 - other.per_x_window_count as i64,
        ];
        let mut widest = 0;
        let mut i = 0;
        while i < 4 {
            let a = if d[i] < 0 { -d[i] } else { d[i] };
            if a > widest {
                widest = a;
            }
            i += 1;
        }
        widest
    }
}

/// A blended gain's distance past the wider of its two ends (the blend
/// rounds down: `counts_catch::blend`).
pub(crate) const BLEND_ROUNDING: u32 = 1;

/// The largest |g_catch − g_own| the blend can take: its products
/// (`scale_q12`) then stay under 2³¹, and so does the difference itself.
pub const MAX_BLEND_SPAN: i64 = (1 << 30) - 1;

/// Why a configuration has no integer form.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CountsFoldError {
    /// The law needs the backward difference's whole-period window.
    NotBackwardDifference,
    /// The law has no Kalman filter (its model runs in f32).
    Observer,
    /// The integral action's or the feed-forward's constants do not fold.
    Addition(AdditionFoldError),
    /// The catch's K and the law's are too far apart for the blend's i32
    /// products (`counts_catch.rs`).
    CatchTooFar { span: i64 },
    /// A per-count scale, the period, the cart mass, the actuator gain or
    /// the supply is zero, negative or not finite.
    BadScales,
    /// The largest |sum| the kill rules allow, in 2⁻¹⁶ duty, is over i32
    /// (`with_catch`: the proof covered the catch's K and the blend too).
    Overflow { worst: f64, with_catch: bool },
    /// A folded gain rounds to more than i32.
    GainTooLarge,
}

impl core::fmt::Display for CountsFoldError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::NotBackwardDifference => write!(f, "the integer law needs `estimator = \"backward_difference\"`"),
            Self::Observer => write!(f, "the integer law has no Kalman filter: no [balance.observer] (integral action and the dead-band feed-forward fold)"),
            Self::Addition(AdditionFoldError::BadScales) => write!(f, "the integral's gain, limit and period and the feed-forward's offset and band must be finite, the gain and the band non-zero"),
            Self::Addition(AdditionFoldError::TooLarge) => write!(f, "the integral's limit or the feed-forward's offset is too large for the integer law on this rig"),
            Self::Addition(AdditionFoldError::Coarse) => write!(f, "the integral's gain or the feed-forward's slope folds to under 64 steps on this rig (over 1 % each)"),
            Self::CatchTooFar { span } => write!(f, "[balance.catch] k is too far from the law's k for the integer law's blend: a folded gain differs by {span} units of 2^-16 duty, expected under {}", MAX_BLEND_SPAN + 1),
            Self::BadScales => write!(f, "the rig's per-count scales, period, cart mass, actuator gain and supply must be positive and finite"),
            Self::Overflow { worst, with_catch } => write!(
                f,
                "the design's gains{} are too large for the integer law on this rig: the kill rules allow sums up to {worst:.3e} × 2⁻¹⁶ duty, over i32's 2.147e9",
                if *with_catch { " (with [balance.catch] k and the blend to the law's)" } else { "" }
            ),
            Self::GainTooLarge => write!(f, "a folded gain is over i32"),
        }
    }
}

/// A folded gain, refused when it rounds past i32.
pub(crate) const fn gain(v: f64) -> Result<i32, CountsFoldError> {
    let r = round_i64(v);
    if r > i32::MAX as i64 || r < -(i32::MAX as i64) { Err(CountsFoldError::GainTooLarge) } else { Ok(r as i32) }
}
