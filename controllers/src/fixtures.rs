//! Test fixtures: the seed rig's controller as flashed, for tests and
//! examples. Host and AVR alike can build it (it is plain data), but only
//! behind the `fixtures` feature, and nothing in the core names it: a
//! product configuration comes from a rig (`design::rig_config`), never
//! from here.

use crate::config::{BalanceOptions, ControllerConfig, EncoderConfig, Gains, VelocityEstimatorKind};
use crate::estimator::TrackingGains;

/// The seed rig (chrisdoble/self-balancing-inverted-pendulum) with its
/// flashed 2 ms sampled-data gains and its backward-difference estimator.
pub const fn seed_config() -> ControllerConfig {
    ControllerConfig {
        cart_encoder: EncoderConfig { counts_per_rev: 1024, sign: 1 },
        pendulum_encoder: EncoderConfig { counts_per_rev: 1024, sign: 1 },
        pulley_radius_m: 0.00965,
        actuator_c_m_s2_per_v: 6.50454,
        actuator_d_per_s: -33.0202,
        cart_mass_kg: 0.103,
        supply_v: 24.0,
        pwm_max: 255,
        duty_cap: 100,
        control_period_s: 0.002,
        // At rest the cap gives m1·c·(100/255·24 V) ≈ 6.3 N; 20 N only
        // catches nonsense and never binds before the duty cap does.
        force_limit_n: 20.0,
        half_travel_m: 0.4625,
        kill_margin_m: 0.1,
        kill_angle_rad: core::f32::consts::FRAC_PI_4,
        lift_window_rad: 5.0 * core::f32::consts::PI / 180.0,
        still_band_rad: 0.0175,
        still_samples: 20,
        still_sample_period_us: 100_000,
        homing_duty: 10,
        centring_duty: 10,
        jog_duty: 5,
        jog_duration_us: 100_000,
        velocity_estimator: VelocityEstimatorKind::BackwardDifference { samples: 10 },
        gains: Gains { k: [9.35777, 2.05238, -0.968795, -1.56884], x_ref_m: 0.0 },
        balance: BalanceOptions::NONE,
        swing_up: None,
    }
}

/// The seed rig, but with the tracking filter instead of the seed's
/// backward difference.
pub const fn seed_config_with_tracking() -> ControllerConfig {
    let mut config = seed_config();
    config.velocity_estimator = VelocityEstimatorKind::Tracking(TrackingGains::SEED_2MS);
    config
}
