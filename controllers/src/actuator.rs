//! Force → signed PWM duty through the inverse of the identified actuator
//! model ẍ = c·V + d·ẋ (seed: c = 6.50454 m/s²/V, d = −33.0202 1/s).

use crate::config::ControllerConfig;
use crate::fbits;

/// The constants of force → duty, computed once from the configuration so
/// the per-step inverse multiplies instead of dividing (avr-libc's f32
/// division costs ≈ 480 cycles, a multiplication about a quarter of that).
///
/// Only what the step uses is kept: the controller holds these in the
/// ATmega328P's RAM.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActuatorScales {
    /// [`effective_duty_cap`] as f32.
    pub duty_cap: f32,
    /// [`effective_duty_cap`].
    pub duty_cap_counts: i16,
    /// Duty per newton: (PWM_max/V_supply)·(1/c)·(1/m1).
    pub duty_per_n: f32,
    /// Duty per m/s of cart velocity: (PWM_max/V_supply)·(1/c)·d.
    pub duty_per_m_s: f32,
}

impl ActuatorScales {
    pub const fn new(config: &ControllerConfig) -> Self {
        let per_cart_mass_kg = 1.0 / config.cart_mass_kg;
        let per_c = 1.0 / config.actuator_c_m_s2_per_v;
        let duty_per_volt = config.pwm_max as f32 / config.supply_v;
        let cap = effective_duty_cap(config);
        Self {
            duty_cap: cap as f32,
            duty_cap_counts: cap,
            duty_per_n: duty_per_volt * per_c * per_cart_mass_kg,
            duty_per_m_s: duty_per_volt * per_c * config.actuator_d_per_s,
        }
    }
}

/// The voltage that makes the modelled cart accelerate at F/m1:
/// V = (F/m1 − d·ẋ)/c, evaluated in the seed's order with the divisions as
/// multiplications by 1/m1 and 1/c (so it can differ from the seed's
/// quotients in the last bit).
#[inline]
pub fn force_to_volts(force_n: f32, x_dot_m_s: f32, config: &ControllerConfig) -> f32 {
    force_to_volts_scaled(force_n, x_dot_m_s, &VoltScales::new(config))
}

/// The constants of force → volts (the twin's and the tests'; the step
/// goes straight to duty with [`ActuatorScales`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VoltScales {
    /// 1/m1 (1/kg).
    pub per_cart_mass_kg: f32,
    /// d of ẍ = c·V + d·ẋ, 1/s.
    pub d_per_s: f32,
    /// 1/c (V per m/s²).
    pub per_c: f32,
}

impl VoltScales {
    pub const fn new(config: &ControllerConfig) -> Self {
        Self { per_cart_mass_kg: 1.0 / config.cart_mass_kg, d_per_s: config.actuator_d_per_s, per_c: 1.0 / config.actuator_c_m_s2_per_v }
    }
}

/// [`force_to_volts`] with the scales precomputed.
#[inline]
pub fn force_to_volts_scaled(force_n: f32, x_dot_m_s: f32, scales: &VoltScales) -> f32 {
    (force_n * scales.per_cart_mass_kg - scales.d_per_s * x_dot_m_s) * scales.per_c
}

/// The cap actually enforced: `duty_cap` limited to 0..=pwm_max.
#[inline]
pub const fn effective_duty_cap(config: &ControllerConfig) -> i16 {
    let cap = if config.duty_cap < config.pwm_max { config.duty_cap } else { config.pwm_max };
    if cap < 0 { 0 } else { cap }
}

/// Clamps an integer duty to ±cap (used for the supervisor's fixed duties too).
#[inline]
pub fn clamp_duty(duty: i16, config: &ControllerConfig) -> i16 {
    let cap = effective_duty_cap(config);
    if duty > cap {
        cap
    } else if duty < -cap {
        -cap
    } else {
        duty
    }
}

/// Signed duty for a force: duty = V·(PWM_max/V_supply), truncated toward
/// zero like the seed's `(int)` cast (so |duty| < 1 becomes 0: a dead band of
/// ±(m1·c·V_supply/PWM_max) ≈ 0.063 N at rest on the seed rig) and clamped to
/// ±cap. NaN or infinite inputs give 0.
pub fn force_to_duty(force_n: f32, x_dot_m_s: f32, config: &ControllerConfig) -> i16 {
    force_to_duty_scaled(force_n, x_dot_m_s, &ActuatorScales::new(config))
}

/// [`force_to_duty`] with the scales precomputed: what the controller runs.
///
/// The inverse is folded into two constants, duty = F·duty_per_n −
/// ẋ·duty_per_m_s (two multiplications instead of the seed's three
/// divisions), so it can differ from the seed's quotient in the last bits,
/// which matters only exactly at an integer duty. Clamping and truncation
/// are done on the bit pattern (no float comparison calls on the AVR).
#[inline]
pub fn force_to_duty_scaled(force_n: f32, x_dot_m_s: f32, scales: &ActuatorScales) -> i16 {
    let duty = force_n * scales.duty_per_n - x_dot_m_s * scales.duty_per_m_s;
    if !fbits::is_finite(duty) {
        return 0;
    }
    // |duty| > cap (cap is a whole number ≥ 0): the cap with duty's sign.
    if fbits::abs_bits(duty) > fbits::abs_bits(scales.duty_cap) {
        let cap = scales.duty_cap_counts;
        return if duty.is_sign_negative() { -cap } else { cap };
    }
    // SAFETY: duty is finite and |duty| ≤ cap ≤ i16::MAX (effective_duty_cap
    // is at most pwm_max, an i16), so its truncation fits an i16; this is
    // exactly what `as i16` gives, without the saturation checks.
    unsafe { duty.to_int_unchecked::<i16>() }
}

/// The average voltage a duty applies (for the twin and for telemetry).
#[inline]
pub fn duty_to_volts(duty: i16, config: &ControllerConfig) -> f32 {
    if config.pwm_max == 0 {
        return 0.0;
    }
    duty as f32 / config.pwm_max as f32 * config.supply_v
}
