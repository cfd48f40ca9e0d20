//! The state-feedback law F = −K·(θ, θ̇, x − x_ref, ẋ).

use crate::gains::Gains;
use crate::estimator::StateEstimate;
use crate::fbits;

/// Clamps a force to ±`limit_n`; NaN (and a NaN or negative limit) gives 0 so
/// a bad estimate can never become a full-scale command.
///
/// Decided on the bit patterns ([`crate::fbits`]): the same results as the
/// float comparisons `force_n > limit_n`, `force_n < −limit_n`, without the
/// AVR's comparison calls.
#[inline]
pub fn saturate_force_n(force_n: f32, limit_n: f32) -> f32 {
    if fbits::is_nan(force_n) || fbits::is_nan(limit_n) || fbits::is_negative(limit_n) {
        return 0.0;
    }
    // Here limit_n is +0.0 … +∞ or −0.0, and |force_n| > |limit_n| is
    // exactly "force_n > limit_n or force_n < −limit_n".
    if fbits::abs_bits(force_n) > fbits::abs_bits(limit_n) {
        if force_n.is_sign_negative() { -limit_n } else { limit_n }
    } else {
        force_n
    }
}

/// Unsaturated LQR force in newtons. The sum runs in a fixed order, left to
/// right, with separate multiplies (no fused multiply-add) so host and AVR
/// round identically.
#[inline]
pub fn lqr_force_raw_n(gains: &Gains, state: &StateEstimate) -> f32 {
    state_feedback_n(&gains.k, gains.x_ref_m, state)
}

/// −K·(θ, θ̇, x − x_ref, ẋ) for any K (the catch's, `catch.rs`), in the
/// order above.
#[inline]
pub fn state_feedback_n(k: &[f32; 4], x_ref_m: f32, state: &StateEstimate) -> f32 {
    let [k_theta, k_theta_dot, k_x, k_x_dot] = *k;
    let feedback = k_theta * state.theta_rad
        + k_theta_dot * state.theta_dot_rad_s
        + k_x * (state.x_m - x_ref_m)
        + k_x_dot * state.x_dot_m_s;
    -feedback
}

/// LQR force saturated to ±`force_limit_n`.
#[inline]
pub fn lqr_force_n(gains: &Gains, state: &StateEstimate, force_limit_n: f32) -> f32 {
    saturate_force_n(lqr_force_raw_n(gains, state), force_limit_n)
}
