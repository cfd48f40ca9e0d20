//! What the balancing law adds to −K·s: integral action on the cart
//! position (LQI) and a feed-forward through the cart's dead band.
//!
//! Both answer the same measured fault: with Q = I the seed's cart
//! limit-cycles ≈ 5 cm about the centre, because a small force request
//! moves nothing. Duty is truncated toward zero, so any request under one
//! count (≈ 0.063 N on the seed) gives 0, and the belt's Coulomb friction
//! (identified ≈ 0.07 N) eats what is left. The feed-forward adds that much
//! in the direction the law asks for; the integral removes the offset the
//! dead band leaves behind.

use crate::fbits;

/// Integral action: F += −k_i·z with z = Σ T·(x − x_ref), designed with the
/// plant as a fifth state (`design::lqr`, LQI).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IntegralAction {
    /// The gain on z, N per (m·s).
    pub k_i: f32,
    /// The control period the sum advances by, s.
    pub period_s: f32,
    /// |z| is held within this (limit_n / |k_i|), so the integral's force
    /// never exceeds the gains file's `limit_n`.
    pub z_limit_m_s: f32,
}

/// The integral's running sum while balancing.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Integrator {
    z_m_s: f32,
}

impl Integrator {
    pub const fn new() -> Self {
        Self { z_m_s: 0.0 }
    }

    /// The integral's force this sample, −k_i·z.
    #[inline]
    pub fn force_n(&self, action: &IntegralAction) -> f32 {
        -(action.k_i * self.z_m_s)
    }

    /// Adds this sample's error unless the duty sat at the cap in the
    /// direction the sum would grow (conditional integration: no wind-up
    /// while the motor cannot give more).
    pub fn advance(&mut self, action: &IntegralAction, error_m: f32, duty_at_cap: i8) {
        let step = action.period_s * error_m;
        if !fbits::is_finite(step) {
            return;
        }
        // The integral's force is −k_i·z: growing z pushes with the sign
        // of −k_i·step. Skip when that is the direction already capped.
        let pushes = -(action.k_i * step);
        let blocked = (duty_at_cap > 0 && !pushes.is_sign_negative()) || (duty_at_cap < 0 && pushes.is_sign_negative());
        if blocked {
            return;
        }
        let z = self.z_m_s + step;
        self.z_m_s = if fbits::abs_le(z, action.z_limit_m_s) {
            z
        } else if z.is_sign_negative() {
            -action.z_limit_m_s
        } else {
            action.z_limit_m_s
        };
    }

    /// Starts again at 0 (not balancing).
    pub fn reset(&mut self) {
        self.z_m_s = 0.0;
    }

    pub fn z_m_s(&self) -> f32 {
        self.z_m_s
    }
}

/// Feed-forward through the dead band: F += offset·clamp(F / band, −1, 1).
///
/// A smooth sign: a request well over `band` gets the whole offset (the
/// friction it must overcome plus the half count truncation loses), and a
/// request near 0 gets a proportional share, so the law's small corrections
/// do not chatter between ±offset.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeadBandFeedForward {
    /// Newtons added at full request: Coulomb friction + half a duty count.
    pub offset_n: f32,
    /// The Coulomb friction part of `offset_n`, N: the part the plant
    /// spends on friction (the balancing filter's model has none).
    pub coulomb_n: f32,
    /// 1 / the request at which the whole offset is added, 1/N.
    pub per_band_n: f32,
}

impl DeadBandFeedForward {
    /// clamp(request / band, −1, 1); 0 for a non-finite request.
    #[inline]
    pub fn share(&self, request_n: f32) -> f32 {
        let share = request_n * self.per_band_n;
        if !fbits::is_finite(share) {
            0.0
        } else if fbits::abs_le(share, 1.0) {
            share
        } else if share.is_sign_negative() {
            -1.0
        } else {
            1.0
        }
    }

    /// The feed-forward for a request of `request_n`.
    #[inline]
    pub fn force_n(&self, request_n: f32) -> f32 {
        self.offset_n * self.share(request_n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ACTION: IntegralAction = IntegralAction { k_i: -10.0, period_s: 0.002, z_limit_m_s: 0.05 };

    #[test]
    fn the_integral_sums_the_error_and_holds_its_limit() {
        let mut i = Integrator::new();
        for _ in 0..100 {
            i.advance(&ACTION, 0.01, 0);
        }
        assert!((i.z_m_s() - 0.002).abs() < 1e-7, "{}", i.z_m_s());
        // F = −k_i·z.
        assert!((i.force_n(&ACTION) - 0.02).abs() < 1e-6);
        for _ in 0..100_000 {
            i.advance(&ACTION, 1.0, 0);
        }
        assert_eq!(i.z_m_s(), 0.05);
        i.reset();
        assert_eq!(i.z_m_s(), 0.0);
    }

    #[test]
    fn a_capped_duty_stops_the_wind_up_only_in_its_own_direction() {
        let mut i = Integrator::new();
        // error +: z grows, −k_i·z grows positive; capped at +: blocked.
        i.advance(&ACTION, 0.01, 1);
        assert_eq!(i.z_m_s(), 0.0);
        // capped at −: the sum may still move toward +.
        i.advance(&ACTION, 0.01, -1);
        assert!(i.z_m_s() > 0.0);
        i.advance(&ACTION, f32::NAN, 0);
        assert!(i.z_m_s().is_finite());
    }

    #[test]
    fn the_feed_forward_is_a_saturated_ramp() {
        let ff = DeadBandFeedForward { offset_n: 0.1, coulomb_n: 0.07, per_band_n: 1.0 / 0.05 };
        assert_eq!(ff.force_n(1.0), 0.1);
        assert_eq!(ff.force_n(-1.0), -0.1);
        assert!((ff.force_n(0.025) - 0.05).abs() < 1e-7);
        assert_eq!(ff.force_n(0.0), 0.0);
        assert_eq!(ff.force_n(f32::NAN), 0.0);
    }
}
