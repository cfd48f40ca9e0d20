//! The swing-up's parameters as the gains file holds them (`[swing_up]`),
//! their checks, and their mapping onto the controller's constants.
//!
//! The file holds what a person tunes (gains, band, catch window, duty); the
//! one physical constant the law needs, ω₀² = m·g·l / J_pivot, comes from
//! the rig the firmware is built for, like every other constant.

use model::Rig;
use serde::{Deserialize, Serialize};

use crate::ControllerConfig;
use crate::swing_up::SwingUpConfig;
/// A parameter that cannot be used, and why: `key` is the name in
/// `[swing_up]`.
pub use super::param::ParamProblem;

/// `[swing_up]` in a gains file. Units in the names; energies in units of
/// m·g·l above hanging at rest (upright at rest is 2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SwingUpParams {
    /// The energy pumped to (2: upright at rest).
    pub energy_target: f64,
    /// Cart speed per unit of energy short of the target, m/s.
    pub energy_gain_m_s: f64,
    /// The cart speed of full pumping, m/s.
    pub pump_speed_m_s: f64,
    /// Half-width of the band the cart may use freely, m.
    pub cart_band_m: f64,
    /// Centring: cart speed per metre from the centre, 1/s.
    pub cart_gain_per_s: f64,
    /// Wall beyond the band: cart speed per metre beyond it, 1/s.
    pub wall_gain_per_s: f64,
    /// Bandwidth of the cart's velocity loop, 1/s.
    pub speed_loop_per_s: f64,
    /// The LQR takes over within this angle of upright...
    pub catch_window_rad: f64,
    /// ...with the energy within this of the target.
    pub catch_energy_band: f64,
    /// After a catch, leaving the kill angle within this time pumps again.
    pub catch_grace_s: f64,
    /// The largest |duty| the swing-up commands, PWM counts.
    pub max_duty: f64,
}

impl SwingUpParams {
    /// The rig-independent checks, made when a gains file is read.
    ///
    /// The energy gain may have either sign here, like K: a pendulum
    /// encoder wired the other way round flips the pumping's sign with a
    /// positive gain in the file, so the sign is a behaviour to validate
    /// (`twin validate --swing-up` and the suite catch it), not a number to
    /// refuse; 0 pumps nothing and is refused.
    pub fn check(&self) -> Result<(), ParamProblem> {
        if !(self.energy_gain_m_s.is_finite() && self.energy_gain_m_s != 0.0) {
            return Err(ParamProblem { key: "energy_gain_m_s", message: format!("{}: expected a finite, non-zero gain (0 pumps nothing)", self.energy_gain_m_s) });
        }
        let positive = [
            ("energy_target", self.energy_target),
            ("pump_speed_m_s", self.pump_speed_m_s),
            ("cart_band_m", self.cart_band_m),
            ("speed_loop_per_s", self.speed_loop_per_s),
            ("catch_window_rad", self.catch_window_rad),
            ("catch_energy_band", self.catch_energy_band),
            ("max_duty", self.max_duty),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(ParamProblem { key, message: format!("{v}: expected a finite value > 0") });
            }
        }
        let non_negative = [
            ("cart_gain_per_s", self.cart_gain_per_s),
            ("wall_gain_per_s", self.wall_gain_per_s),
            ("catch_grace_s", self.catch_grace_s),
        ];
        for (key, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ParamProblem { key, message: format!("{v}: expected a finite value ≥ 0") });
            }
        }
        if self.energy_target > 4.0 {
            return Err(ParamProblem { key: "energy_target", message: format!("{}: upright at rest is 2 (units of m·g·l above hanging); above 4 the pendulum would be sent spinning", self.energy_target) });
        }
        if self.catch_window_rad >= core::f64::consts::FRAC_PI_2 {
            return Err(ParamProblem { key: "catch_window_rad", message: format!("{} rad: the LQR can only take over near upright (< π/2)", self.catch_window_rad) });
        }
        if self.max_duty.fract() != 0.0 || self.max_duty > i16::MAX as f64 {
            return Err(ParamProblem { key: "max_duty", message: format!("{}: expected a whole number of PWM counts", self.max_duty) });
        }
        if self.catch_grace_s * 1e6 > u32::MAX as f64 {
            return Err(ParamProblem { key: "catch_grace_s", message: format!("{} s: longer than the firmware's 32-bit micros()", self.catch_grace_s) });
        }
        Ok(())
    }
}

/// ω₀² = m·g·l / (I_com + m·l²) of `rig`'s pendulum, rad²/s².
pub fn natural_frequency_sq(rig: &Rig) -> f64 {
    let p = rig.plant();
    p.pendulum_mass_kg * p.gravity_m_s2 * p.com_distance_m / pivot_inertia(rig)
}

fn pivot_inertia(rig: &Rig) -> f64 {
    let p = rig.plant();
    p.inertia_com_kg_m2 + p.pendulum_mass_kg * p.com_distance_m * p.com_distance_m
}

/// The swing-up constants for a controller built for `rig`: the checks that
/// need the rig (the duty cap, the kill angle) and ω₀ from its pendulum.
pub fn swing_up_config(rig: &Rig, params: &SwingUpParams, config: &ControllerConfig) -> Result<SwingUpConfig, ParamProblem> {
    params.check()?;
    if params.max_duty > config.duty_cap as f64 {
        return Err(ParamProblem { key: "max_duty", message: format!("{}: above the rig's duty cap ({})", params.max_duty, config.duty_cap) });
    }
    if params.catch_window_rad >= config.kill_angle_rad as f64 {
        return Err(ParamProblem { key: "catch_window_rad", message: format!("{} rad: the catch must lie inside the kill angle ({} rad)", params.catch_window_rad, config.kill_angle_rad) });
    }
    let w2 = natural_frequency_sq(rig);
    if !(w2.is_finite() && w2 > 0.0) {
        return Err(ParamProblem { key: "energy_target", message: format!("rig '{}': its pendulum has no natural frequency (ω₀² = {w2})", rig.id) });
    }
    let p = rig.plant();
    let moment = p.pendulum_mass_kg * p.com_distance_m;
    Ok(SwingUpConfig {
        half_inv_natural_freq_sq_s2: (0.5 / w2) as f32,
        loop_force_per_m_s: ((p.cart_mass_kg + p.pendulum_mass_kg - moment * moment / pivot_inertia(rig)) * params.speed_loop_per_s) as f32,
        pendulum_moment_kg_m: moment as f32,
        gravity_pull_n: (moment * w2) as f32,
        energy_target: params.energy_target as f32,
        energy_gain_m_s: params.energy_gain_m_s as f32,
        pump_speed_m_s: params.pump_speed_m_s as f32,
        cart_band_m: params.cart_band_m as f32,
        cart_gain_per_s: params.cart_gain_per_s as f32,
        wall_gain_per_s: params.wall_gain_per_s as f32,
        catch_window_rad: params.catch_window_rad as f32,
        catch_energy_band: params.catch_energy_band as f32,
        catch_grace_us: (params.catch_grace_s * 1e6).round() as u32,
        max_duty: params.max_duty as i16,
    })
}
