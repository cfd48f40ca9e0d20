//! The integer law's fixed-point scale and the `const fn` arithmetic its
//! folds share: a leaf under every counts module.

/// `tri!(e)`: `?` in a `const fn` (which cannot use `?`).
macro_rules! tri {
    ($e:expr) => {
        match $e {
            Ok(v) => v,
            Err(e) => return Err(e),
        }
    };
}

pub(crate) use tri;

/// Fraction bits of the law's fixed-point duty.
pub const DUTY_FRACTION_BITS: u32 = 16;
pub(crate) const ONE: f64 = (1u32 << DUTY_FRACTION_BITS) as f64;

/// Round half away from zero, in a `const fn`.
pub const fn round_i64(v: f64) -> i64 {
    if v < 0.0 { (v - 0.5) as i64 } else { (v + 0.5) as i64 }
}

pub(crate) const fn abs_f64(v: f64) -> f64 {
    if v < 0.0 { -v } else { v }
}
