//! The integral action and the dead-band feed-forward (`compensation.rs`)
//! on the integer law's scale: forces in 2⁻¹⁶ duty counts, the integral's
//! sum in cart counts × periods.
//!
//! Why: the LQI design with the feed-forward (gains-quiet-lqi.toml) is the
//! quietest cart across the campaign, and in f32 its step takes ≈ 5 400
//! cycles on the AVR (docs/firmware.md); the integer law's takes ≈ 2 500.
//!
//! The model, as the float law's:
//! - z = Σ T·(x − x_ref) becomes Z = Σ 4·(c − centre + residual), in
//!   quarters of a count (the residual is the set-point's part of a count
//!   from its nearest count, [`crate::counts_law::CartBias`]), so
//!   z = T·r_x·Z/4. −k_i·z is (Z·g) >> 8 in 2⁻¹⁶ duty.
//!   |z| ≤ limit/|k_i| becomes |Z| ≤ Z_max; the sum stops while the duty
//!   sits at the cap in the direction it would grow (conditional
//!   integration), and is cleared outside Running.
//! - offset·clamp(F/band, ±1) becomes ±offset outside ±band and
//!   (|F|·q) >> 8 inside, q = offset/band·2⁸, taken on |F| so that the ramp
//!   is odd as the float one is.
//!
//! Why a shift of 8: a shift by a constant multiple of 8 is a register move
//! on the AVR, a shift by a variable one a loop (a variable shift measured
//! 90 cycles more per step in simavr), and the product, the force times
//! 2ˢ, must stay in an i32. On the seed's LQI design g is 130 and q 260:
//! k_i and the ramp's slope within 0.4 % and 0.2 % of the float law's. A
//! design whose g or q would be under 64 (1 % steps) is refused.

use crate::fixed::{DUTY_FRACTION_BITS, abs_f64 as abs, round_i64};

/// Fraction bits of the integral's sum (quarters of a count).
pub const SUM_FRACTION_BITS: u32 = 2;

/// Products of a gain and its input stay under this (2³⁰), leaving a bit
/// of the i32 for the sums the overflow proof adds them to.
const PRODUCT_MAX: f64 = (1u32 << 30) as f64;

/// The fraction bits of the additions' gains (see the module's doc).
pub const GAIN_SHIFT: u32 = 8;

/// The least |gain| folded (1 % steps).
pub const MIN_GAIN: f64 = 64.0;

/// The integral action folded: −k_i·z in 2⁻¹⁶ duty is (Z·per_sum) >> 8.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CountsIntegral {
    pub per_sum: i32,
    /// |Z| ≤ this: the gains file's `limit_n` on the integral's force.
    pub sum_max: i32,
}

/// The feed-forward folded, in 2⁻¹⁶ duty: ±offset outside ±band, and
/// (|F|·per_band) >> 8 with F's sign inside.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CountsDeadBand {
    pub offset: i32,
    pub band: i32,
    pub per_band: i32,
}

/// Why an addition has no integer form.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AdditionFoldError {
    /// A scale, the gain, the limit, the offset or the band is zero (where
    /// it must not be), negative or not finite.
    BadScales,
    /// The sum's bound or the product's is over what i32 holds.
    TooLarge,
    /// The gain folds to under [`MIN_GAIN`]: too coarse a step.
    Coarse,
}

/// [`round_i64`] as f64, for the bounds checked in f64 before any cast.
const fn round(v: f64) -> f64 {
    round_i64(v) as f64
}

/// real·2⁸ rounded, when |gain|·input_max stays under 2³⁰ and |gain| is
/// at least [`MIN_GAIN`].
const fn scaled_gain(real: f64, input_max: f64) -> Result<i32, AdditionFoldError> {
    let g = round(real * (1u32 << GAIN_SHIFT) as f64);
    if !(abs(g) * input_max < PRODUCT_MAX) {
        Err(AdditionFoldError::TooLarge)
    } else if abs(g) < MIN_GAIN {
        Err(AdditionFoldError::Coarse)
    } else {
        Ok(g as i32)
    }
}

impl CountsIntegral {
    /// From the integral's gain k_i (N per m·s), its sum's bound
    /// (m·s), the period it sums over (s), metres per cart count and the
    /// duty per newton: every factor in f64, rounded once.
    pub const fn fold(k_i: f64, z_limit_m_s: f64, period_s: f64, m_per_count: f64, duty_per_n: f64) -> Result<Self, AdditionFoldError> {
        let per_unit_m_s = period_s * m_per_count / (1u32 << SUM_FRACTION_BITS) as f64;
        let scales_ok = per_unit_m_s > 0.0 && per_unit_m_s < f64::INFINITY && duty_per_n > 0.0 && duty_per_n < f64::INFINITY;
        let gain_ok = k_i < f64::INFINITY && k_i > -f64::INFINITY && k_i != 0.0;
        if !scales_ok || !gain_ok || !(z_limit_m_s >= 0.0) || !(z_limit_m_s < f64::INFINITY) {
            return Err(AdditionFoldError::BadScales);
        }
        let sum_max = z_limit_m_s / per_unit_m_s;
        if !(sum_max < PRODUCT_MAX) {
            return Err(AdditionFoldError::TooLarge);
        }
        let sum_max = sum_max as i32;
        let real = -k_i * per_unit_m_s * duty_per_n * (1u32 << DUTY_FRACTION_BITS) as f64;
        match scaled_gain(real, if sum_max > 0 { sum_max as f64 } else { 1.0 }) {
            Ok(per_sum) => Ok(Self { per_sum, sum_max }),
            Err(e) => Err(e),
        }
    }

    /// The integral's force for the sum `sum`, 2⁻¹⁶ duty.
    #[inline]
    pub fn force(&self, sum: i32) -> i32 {
        (sum * self.per_sum) >> GAIN_SHIFT
    }

    /// The largest |force| (2⁻¹⁶ duty), for the overflow proof.
    pub const fn force_max(&self) -> f64 {
        abs(self.per_sum as f64) * self.sum_max as f64 / (1u32 << GAIN_SHIFT) as f64 + 1.0
    }

    /// The sum after this sample's error `error` (quarters of a count),
    /// unless the duty sat at the cap (`duty_at_cap` ±1) in the direction
    /// the force would grow; held within ±sum_max.
    #[inline]
    pub fn advance(&self, sum: i32, error: i32, duty_at_cap: i8) -> i32 {
        if error == 0 {
            return sum;
        }
        let pushes_up = (error > 0) == (self.per_sum > 0);
        if (duty_at_cap > 0 && pushes_up) || (duty_at_cap < 0 && !pushes_up) {
            return sum;
        }
        let next = sum + error;
        if next > self.sum_max { self.sum_max } else if next < -self.sum_max { -self.sum_max } else { next }
    }
}

impl CountsDeadBand {
    /// From the offset (N), 1/band (1/N) and the duty per newton.
    pub const fn fold(offset_n: f64, per_band_n: f64, duty_per_n: f64) -> Result<Self, AdditionFoldError> {
        let unit = duty_per_n * (1u32 << DUTY_FRACTION_BITS) as f64;
        let ok = offset_n >= 0.0 && offset_n < f64::INFINITY && per_band_n > 0.0 && per_band_n < f64::INFINITY && unit > 0.0 && unit < f64::INFINITY;
        if !ok {
            return Err(AdditionFoldError::BadScales);
        }
        let offset = round(offset_n * unit);
        let band = round(unit / per_band_n);
        if !(offset < PRODUCT_MAX) || !(band < PRODUCT_MAX) || band < 1.0 {
            return Err(AdditionFoldError::TooLarge);
        }
        match scaled_gain(offset / band, band) {
            Ok(per_band) => Ok(Self { offset: offset as i32, band: band as i32, per_band }),
            Err(e) => Err(e),
        }
    }

    /// The feed-forward for a request of `request` (2⁻¹⁶ duty).
    #[inline]
    pub fn force(&self, request: i32) -> i32 {
        let magnitude = if request < 0 { request.wrapping_neg() } else { request };
        // (|request| < band here, so the product stays under 2³⁰.)
        let ff = if magnitude >= self.band || magnitude < 0 { self.offset } else { (magnitude * self.per_band) >> GAIN_SHIFT };
        if request < 0 { -ff } else { ff }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_feed_forward_is_an_odd_saturated_ramp() {
        let ff = CountsDeadBand::fold(0.1, 1.0 / 0.1, 16.0).unwrap();
        let unit = 16.0 * 65536.0;
        assert_eq!(ff.force((unit * 1.0) as i32), ff.offset);
        assert_eq!(ff.force(-(unit * 1.0) as i32), -ff.offset);
        // The slope within half a step of q (2⁻⁸ of offset/band).
        let half = ff.force((unit * 0.05) as i32) as f64 / unit;
        assert!((half - 0.05).abs() <= 0.05 * 0.5 / ff.per_band as f64 + 1.0 / unit, "{half}");
        assert_eq!(ff.force(0), 0);
        for r in [1, 17, 1000, 50_000, 104_000] {
            assert_eq!(ff.force(-r), -ff.force(r));
        }
        assert_eq!(ff.force(i32::MIN), -ff.offset);
    }

    #[test]
    fn the_integral_sums_within_its_limit_and_stops_at_the_cap_in_its_own_direction() {
        // k_i < 0: a positive error pushes the force up.
        let i = CountsIntegral::fold(-30.0, 0.5 / 30.0, 0.002, 5.0e-5, 16.0).unwrap();
        assert!(i.per_sum > 0);
        let unit = 16.0 * 65536.0;
        // 100 samples 1 count off: z = 100·T·r_x, force −k_i·z.
        let mut sum = 0;
        for _ in 0..100 {
            sum = i.advance(sum, 4, 0);
        }
        // Within half a step of the gain.
        let force_n = i.force(sum) as f64 / unit;
        let expected_n = 30.0 * 100.0 * 0.002 * 5.0e-5;
        let step = 0.5 / i.per_sum as f64;
        assert!((force_n - expected_n).abs() <= step * expected_n + 1.0 / unit, "{force_n} vs {expected_n}");
        assert_eq!(i.advance(sum, 4, 1), sum, "capped upward: blocked");
        assert!(i.advance(sum, 4, -1) > sum, "capped downward: the sum may still grow");
        assert!(i.advance(sum, -4, 1) < sum);
        let mut sum = 0;
        for _ in 0..10_000_000 {
            sum = i.advance(sum, 4 * 9000, 0);
            if sum == i.sum_max {
                break;
            }
        }
        assert_eq!(sum, i.sum_max);
        // The gain's rounding: within half a step of k_i.
        let limit_n = i.force(sum) as f64 / unit;
        assert!((limit_n - 0.5).abs() <= 0.5 * 0.5 / i.per_sum as f64 + 2.0 / unit, "{limit_n}");
        assert!(i.force_max() >= i.force(sum).abs() as f64);
    }

    #[test]
    fn what_cannot_fold_is_refused() {
        assert_eq!(CountsIntegral::fold(0.0, 0.01, 0.002, 5e-5, 16.0), Err(AdditionFoldError::BadScales));
        assert_eq!(CountsIntegral::fold(f64::NAN, 0.01, 0.002, 5e-5, 16.0), Err(AdditionFoldError::BadScales));
        assert_eq!(CountsIntegral::fold(-30.0, 1.0e9, 0.002, 5e-5, 16.0), Err(AdditionFoldError::TooLarge));
        assert_eq!(CountsDeadBand::fold(0.1, 0.0, 16.0), Err(AdditionFoldError::BadScales));
        assert_eq!(CountsDeadBand::fold(-0.1, 10.0, 16.0), Err(AdditionFoldError::BadScales));
        // A sum so long that the gain per unit is a fraction of a step.
        assert_eq!(CountsIntegral::fold(-30.0, 0.5 / 30.0, 0.002, 1.0e-7, 16.0), Err(AdditionFoldError::Coarse));
    }
}
