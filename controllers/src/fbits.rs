//! Float tests done on the bit pattern, with exactly the IEEE results.
//!
//! On the AVR every f32 comparison is a library call (`__cmpsf2`,
//! `__gesf2`, `__unordsf2`: tens of cycles each); these are a few integer
//! instructions. They rely on the IEEE 754 layout: for non-NaN values of the
//! same sign the bit patterns order like the numbers, and clearing the sign
//! bit is |x|.

/// The bits of |x|.
#[inline]
pub const fn abs_bits(x: f32) -> u32 {
    x.to_bits() & 0x7fff_ffff
}

const INFINITY_BITS: u32 = 0x7f80_0000;

/// `x.is_nan()`.
#[inline]
pub const fn is_nan(x: f32) -> bool {
    abs_bits(x) > INFINITY_BITS
}

/// `x.is_finite()`.
#[inline]
pub const fn is_finite(x: f32) -> bool {
    abs_bits(x) < INFINITY_BITS
}

/// `x < 0.0` (false for −0.0 and NaN).
#[inline]
pub const fn is_negative(x: f32) -> bool {
    x.to_bits() & 0x8000_0000 != 0 && abs_bits(x) != 0 && !is_nan(x)
}

/// `libm::fabsf(x) <= limit`, for any x and limit (NaN in either: false).
#[inline]
pub const fn abs_le(x: f32, limit: f32) -> bool {
    if is_nan(limit) || is_negative(limit) {
        // |x| ≤ a negative limit never holds; −0.0 is not negative here and
        // falls through with bits 0.
        return false;
    }
    // A NaN x has bits above +∞ ≥ every non-NaN limit, so this is false.
    abs_bits(x) <= abs_bits(limit)
}
