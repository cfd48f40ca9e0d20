//! The catch (`catch.rs`) on the integer law: the catch's K folded like the
//! law's, held for whole periods, then blended into the law's K.
//!
//! The float catch blends the two laws' forces, own + s·(caught − own),
//! with s the catch's share. The law is linear in K, so this blends the
//! folded gains instead: g = g_own + (g_catch − g_own)·s, s in 2⁻¹², and
//! the cart's bias (−kx·d_F times the set-point's fraction of a count) the
//! same way. The blend runs after the duty is out (`CountsEstimator::finish`,
//! called after the PWM write), once per period during the ramp, so the
//! step itself only reads the gains it finds, as it does without a catch.
//!
//! The clock is the step count since the estimator last started afresh
//! (the catch's zero shift, or a board's first step), in whole periods:
//! hold_us and ramp_us rounded to periods, the share falling by 1/R per
//! period of an R-period ramp. While the catch's K holds or blends, the
//! integral neither sums nor pushes and the feed-forward is off, as in the
//! float catch; they start at the hand-over, the integral from zero.
//!
//! Overflow: every blended gain lies between the two it blends, or one
//! unit below (the blend rounds down), so the fold's proof runs on the
//! larger magnitude of each pair plus one (`CountsLaw::fold`); the blend's
//! own products need |g_catch − g_own| < 2³⁰ ([`MAX_BLEND_SPAN`]), which
//! the fold checks.

use crate::catch::CatchGains;
use crate::counts_gains::CountsGains;
pub use crate::counts_gains::MAX_BLEND_SPAN;
use crate::fixed::round_i64;

/// Fraction bits of the share as the ramp counts it down.
const SHARE_BITS: u32 = 24;
/// The share as the blend reads it: 2⁻¹² (mul_q12's scale).
const BLEND_SHIFT: u32 = SHARE_BITS - 12;

/// The catch's gains on the integer law's scale, and its hold and ramp in
/// periods.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CountsCatch {
    pub gains: CountsGains,
    /// Periods the catch's K holds (at least one).
    pub hold_periods: u32,
    /// Periods the blend takes (0: the law's K straight after the hold).
    pub ramp_periods: u32,
    /// The share's fall per period of the ramp, 2⁻²⁴: ⌊2²⁴/R⌋.
    pub share_step: u32,
    /// The cart bias (`CartBias::bias`) of the catch's K before and after
    /// homing, as the law's (`CountsLaw::cart_biases`).
    pub biases: [i32; 2],
}

impl CountsCatch {
    /// `catch`'s timing for a loop of `period_s`, with its K folded as
    /// `gains` and its cart biases (by the law's fold, `CountsLaw::fold`).
    pub const fn new(catch: &CatchGains, gains: CountsGains, biases: [i32; 2], period_s: f64) -> Self {
        let period_us = period_s * 1e6;
        let hold = round_i64(catch.hold_us as f64 / period_us);
        let ramp = round_i64(catch.ramp_us as f64 / period_us);
        let hold_periods = if hold < 1 { 1 } else if hold > u32::MAX as i64 { u32::MAX } else { hold as u32 };
        let ramp_periods = if ramp < 0 { 0 } else if ramp > u32::MAX as i64 { u32::MAX } else { ramp as u32 };
        let share_step = if ramp_periods == 0 { 1 << SHARE_BITS } else { (1u32 << SHARE_BITS) / ramp_periods };
        Self { gains, hold_periods, ramp_periods, share_step, biases }
    }
}

/// Where a catch has got to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CatchPhase {
    /// The catch's K, for this many more periods.
    Holding { periods_left: u32 },
    /// The blend, with this many more periods and the share now (2⁻²⁴).
    Ramping { periods_left: u32, share: u32 },
    /// The law's own K and its additions.
    HandedOver,
}

impl CatchPhase {
    /// At the estimator's restart: holding if the law has a catch.
    pub const fn start(catch: Option<&CountsCatch>) -> Self {
        match catch {
            Some(c) => Self::Holding { periods_left: c.hold_periods },
            None => Self::HandedOver,
        }
    }

    pub const fn handed_over(&self) -> bool {
        matches!(self, Self::HandedOver)
    }

    /// After one balancing period: the phase for the next, and the catch's
    /// share (2⁻¹², 4096 = the catch's K) its gains are blended with, or
    /// `None` once the law's own K takes over.
    pub fn advance(self, catch: &CountsCatch) -> (Self, Option<u32>) {
        let full = 1u32 << SHARE_BITS;
        let next = match self {
            Self::Holding { periods_left } if periods_left > 1 => Self::Holding { periods_left: periods_left - 1 },
            Self::Holding { .. } => Self::Ramping { periods_left: catch.ramp_periods, share: full },
            Self::Ramping { periods_left, share } => Self::Ramping { periods_left: periods_left.saturating_sub(1), share: share.saturating_sub(catch.share_step) },
            Self::HandedOver => Self::HandedOver,
        };
        match next {
            Self::Holding { .. } => (next, Some(full >> BLEND_SHIFT)),
            Self::Ramping { periods_left: 0, .. } | Self::HandedOver => (Self::HandedOver, None),
            Self::Ramping { share, .. } => (next, Some(share >> BLEND_SHIFT)),
        }
    }
}

/// own + ⌊(catch − own)·share·2⁻¹²⌋ for a gain or a bias (share ≤ 4096),
/// exact: the blended gain multiplies hundreds of counts, so mul_q12's
/// 16-unit rounding (fine for a product already in duty) would be 16 units
/// per count here (measured: the cart's gain of 60 blended to 53 instead
/// of 62 in the ramp's first period, a 4 mN step in the force).
#[inline]
pub fn blend(own: i32, catch: i32, share_q12: u32) -> i32 {
    own + scale_q12(catch - own, share_q12 as i32)
}

/// ⌊g·s·2⁻¹²⌋ for |g| ≤ [`MAX_BLEND_SPAN`] and 0 ≤ s ≤ 4096, in i32: g as
/// whole 2¹² and the rest (g = 2¹²·(g >> 12) + (g & 0xfff) in two's
/// complement), each product under 2³¹.
#[inline]
fn scale_q12(g: i32, s: i32) -> i32 {
    (g >> 12) * s + (((g & 0xfff) * s) >> 12)
}

/// [`blend`] for each of the four gains.
pub fn blend_gains(own: &CountsGains, catch: &CountsGains, share_q12: u32) -> CountsGains {
    CountsGains {
        per_theta_count: blend(own.per_theta_count, catch.per_theta_count, share_q12),
        per_theta_window_count: blend(own.per_theta_window_count, catch.per_theta_window_count, share_q12),
        per_x_count: blend(own.per_x_count, catch.per_x_count, share_q12),
        per_x_window_count: blend(own.per_x_window_count, catch.per_x_window_count, share_q12),
    }
}
