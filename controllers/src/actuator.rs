//! Force → signed PWM duty through the inverse of the identified actuator
//! model ẍ = c·V + d·ẋ (seed: c = 6.50454 m/s²/V, d = −33.0202 1/s).

use crate::config::ControllerConfig;

/// The voltage that makes the modelled cart accelerate at F/m1:
/// V = (F/m1 − d·ẋ)/c, evaluated in the seed's order.
#[inline]
pub fn force_to_volts(force_n: f32, x_dot_m_s: f32, config: &ControllerConfig) -> f32 {
    (force_n / config.cart_mass_kg - config.actuator_d_per_s * x_dot_m_s)
        / config.actuator_c_m_s2_per_v
}

/// The cap actually enforced: `duty_cap` limited to 0..=pwm_max.
#[inline]
pub fn effective_duty_cap(config: &ControllerConfig) -> i16 {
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

/// Signed duty for a force: duty = V/V_supply·PWM_max, truncated toward zero
/// like the seed's `(int)` cast (so |duty| < 1 becomes 0: a dead band of
/// ±(m1·c·V_supply/PWM_max) ≈ 0.063 N at rest on the seed rig) and clamped to
/// ±cap. NaN or infinite inputs give 0.
pub fn force_to_duty(force_n: f32, x_dot_m_s: f32, config: &ControllerConfig) -> i16 {
    let volts = force_to_volts(force_n, x_dot_m_s, config);
    let duty = volts / config.supply_v * config.pwm_max as f32;
    if !duty.is_finite() {
        return 0;
    }
    let cap = effective_duty_cap(config) as f32;
    // Clamp in float first, so the cast below never saturates: `as` then
    // just truncates toward zero.
    let clamped = if duty > cap {
        cap
    } else if duty < -cap {
        -cap
    } else {
        duty
    };
    clamped as i16
}

/// The average voltage a duty applies (for the twin and for telemetry).
#[inline]
pub fn duty_to_volts(duty: i16, config: &ControllerConfig) -> f32 {
    if config.pwm_max == 0 {
        return 0.0;
    }
    duty as f32 / config.pwm_max as f32 * config.supply_v
}
