//! Quadrature decoding and counts → physical units, as the seed firmware does.
//!
//! The seed interrupts on every change of channel A and reads channel B for
//! the direction: 2 counts per pulse, so 512 pulses/rev give 1024 counts/rev.

/// One incremental encoder as the firmware decodes it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EncoderConfig {
    /// Counts per revolution after decoding (x2 decoding of 512 pulses: 1024).
    pub counts_per_rev: i32,
    /// +1 or −1: maps the decoder's count direction onto the state convention
    /// (θ > 0 bob toward −x; x > 0 toward the motor end). Anything negative is
    /// treated as −1, anything else as +1.
    pub sign: i8,
}

/// One x2 quadrature step, called on every edge of channel A with the levels
/// of A (after the edge) and B.
///
/// With A leading B (the forward direction) B is low on A's rising edge and
/// high on its falling edge, so A ≠ B on both: +1. Reverse rotation gives A = B
/// on both edges: −1. Pure and branch-light so it fits in the firmware's ISR
/// and the twin's edge generator produces exactly the same counts.
#[inline]
pub const fn quadrature_x2_step(a: bool, b: bool) -> i8 {
    if a ^ b { 1 } else { -1 }
}

/// Tracks channel A so a caller that sees every level change of both channels
/// (the twin's edge generator) counts only A edges, exactly like the ISR.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct QuadratureX2Decoder {
    last_a: bool,
    /// Accumulated counts; wraps like the firmware's integer counter.
    pub counts: i32,
}

impl QuadratureX2Decoder {
    /// Starts with the given level of A and zero counts.
    pub const fn new(a: bool) -> Self {
        Self { last_a: a, counts: 0 }
    }

    /// Feeds the current levels; counts only when A has changed.
    pub fn update(&mut self, a: bool, b: bool) -> i32 {
        if a != self.last_a {
            self.last_a = a;
            self.counts = self.counts.wrapping_add(quadrature_x2_step(a, b) as i32);
        }
        self.counts
    }
}

/// Signed count offset from the zero, with the encoder's sign applied. Uses
/// wrapping arithmetic so a counter that wrapped still gives the short way.
#[inline]
pub fn signed_counts(counts: i32, zero_counts: i32, encoder: &EncoderConfig) -> i32 {
    let delta = counts.wrapping_sub(zero_counts);
    if encoder.sign < 0 { delta.wrapping_neg() } else { delta }
}

/// Radians per count (2π / counts_per_rev); 0 for a nonsensical count.
/// A `const fn`: the controller evaluates it once, in its constructor.
#[inline]
pub const fn rad_per_count(encoder: &EncoderConfig) -> f32 {
    if encoder.counts_per_rev > 0 {
        core::f32::consts::TAU / encoder.counts_per_rev as f32
    } else {
        0.0
    }
}

/// Metres of cart travel per count: (2π / counts_per_rev) · pulley radius,
/// the product rounded once (the constant the controller precomputes).
#[inline]
pub const fn m_per_count(encoder: &EncoderConfig, pulley_radius_m: f32) -> f32 {
    rad_per_count(encoder) * pulley_radius_m
}

/// Angle in radians of `counts` relative to `zero_counts`.
///
/// Computed as (integer count difference) × (2π/cpr) in one rounding, so the
/// result is an exact multiple of the count size on every target.
#[inline]
pub fn counts_to_rad(counts: i32, zero_counts: i32, encoder: &EncoderConfig) -> f32 {
    counts_to_rad_scaled(counts, zero_counts, encoder, rad_per_count(encoder))
}

/// [`counts_to_rad`] with the precomputed [`rad_per_count`]: the same bits,
/// without the division.
#[inline]
pub fn counts_to_rad_scaled(counts: i32, zero_counts: i32, encoder: &EncoderConfig, rad_per_count: f32) -> f32 {
    signed_counts(counts, zero_counts, encoder) as f32 * rad_per_count
}

/// Cart position in metres: pulley angle × pulley radius, plus `offset_m` (the
/// position assigned to `zero_counts`; +half-travel after homing).
#[inline]
pub fn counts_to_m(
    counts: i32,
    zero_counts: i32,
    offset_m: f32,
    encoder: &EncoderConfig,
    pulley_radius_m: f32,
) -> f32 {
    counts_to_m_scaled(counts, zero_counts, offset_m, encoder, m_per_count(encoder, pulley_radius_m))
}

/// [`counts_to_m`] with the precomputed [`m_per_count`]: the same bits,
/// without the division.
#[inline]
pub fn counts_to_m_scaled(counts: i32, zero_counts: i32, offset_m: f32, encoder: &EncoderConfig, m_per_count: f32) -> f32 {
    offset_m + signed_counts(counts, zero_counts, encoder) as f32 * m_per_count
}

/// The zero that makes the current reading 0: used when the pendulum hangs
/// still (θ = 0 hanging) and when the cart leaves the switch.
#[inline]
pub const fn zero_here(counts: i32) -> i32 {
    counts
}

/// Moves a hanging zero by half a turn so that upright reads 0 and the
/// convention (θ > 0 bob toward −x) is kept: a reading θ_h > 0 from hanging
/// becomes θ_h − π, a reading ≤ 0 becomes θ_h + π.
///
/// Done in counts so θ stays an exact multiple of the count size; needs an
/// even counts_per_rev (1024 on the seed) for the shift to be exactly π.
pub fn shift_zero_half_turn(counts: i32, zero_counts: i32, encoder: &EncoderConfig) -> i32 {
    let half_turn = encoder.counts_per_rev / 2;
    // θ_new = θ_h ∓ π means sign·(counts − zero') = sign·(counts − zero) ∓ half,
    // i.e. zero' = zero ± sign·half.
    let step = if encoder.sign < 0 { half_turn.wrapping_neg() } else { half_turn };
    if signed_counts(counts, zero_counts, encoder) > 0 {
        zero_counts.wrapping_add(step)
    } else {
        zero_counts.wrapping_sub(step)
    }
}
