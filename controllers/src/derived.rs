//! The constants the step derives from a configuration, once.

use crate::actuator::ActuatorScales;
use crate::config::ControllerConfig;
use crate::encoder::{m_per_count, rad_per_count};

/// Everything the control step needs that follows from the configuration
/// alone: computed once (the controller's `const` constructor does it), so
/// no step recomputes a per-count scale or divides by a constant.
///
/// Each value is the very expression the per-step code used to evaluate,
/// rounded once to f32 the same way, so positions and the kill limit are bit
/// for bit what they were; only force → duty multiplies by reciprocals where
/// it used to divide (see `actuator.rs`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DerivedConstants {
    /// Pendulum radians per count: 2π / counts_per_rev (0 if that is ≤ 0).
    pub theta_rad_per_count: f32,
    /// Cart metres per count: (2π / counts_per_rev) · pulley radius.
    pub x_m_per_count: f32,
    /// |x| beyond which Running is killed: half_travel_m − kill_margin_m.
    pub track_kill_m: f32,
    /// Force → duty scales (1/m1, 1/c, PWM counts per volt, the cap).
    pub actuator: ActuatorScales,
}

impl DerivedConstants {
    pub const fn new(config: &ControllerConfig) -> Self {
        Self {
            theta_rad_per_count: rad_per_count(&config.pendulum_encoder),
            x_m_per_count: m_per_count(&config.cart_encoder, config.pulley_radius_m),
            track_kill_m: config.track_kill_m(),
            actuator: ActuatorScales::new(config),
        }
    }
}

impl ControllerConfig {
    /// The constants the control step uses, derived once from this
    /// configuration (see [`DerivedConstants`]).
    pub const fn derived(&self) -> DerivedConstants {
        DerivedConstants::new(self)
    }
}
