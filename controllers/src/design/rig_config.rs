//! The rig → [`ControllerConfig`] mapping, host only.
//!
//! One function turns a rig's hardware profile and URDF (a [`model::Rig`])
//! plus a gain row into the controller's constants. The twin calls it to run
//! the firmware logic natively (`twin::board` re-exports it) and the
//! firmware's build script calls it to write the constants it flashes, so
//! both always compute the same numbers from the same `rig.toml`,
//! `cartpole.urdf` and `gains.toml`; no gain is ever copied by hand.

use model::Rig;

use crate::estimator::{BACKWARD_DIFFERENCE_SAMPLES, TrackingGains};
use crate::supervisor::MAX_STILL_SAMPLES;
use crate::{Arithmetic, BalanceOptions, ControllerConfig, EncoderConfig, Gains, VelocityEstimatorKind};

/// Why a rig cannot be mapped to the controller's constants: the value at
/// fault and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct ConfigError(pub String);

/// Which velocity estimator the controller runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EstimatorChoice {
    /// The seed firmware's backward difference over the profile's
    /// `control.velocity_window_samples` (must be the controller's 10).
    BackwardDifference,
    /// The α-β-γ tracking filter with a triple pole at s = −bandwidth,
    /// discretised at the control period.
    TrackingBandwidth { bandwidth_rad_s: f64 },
    /// The tracking filter with explicit gains.
    Tracking(TrackingGains),
}

/// The controller's constants for `rig`, from its hardware profile.
///
/// Every constant comes from the profile or the URDF except these:
/// - `gains` and `period_s`: the arguments (the gains file's K for its period);
///   the set-point is the track centre;
/// - `actuator_c_m_s2_per_v`, `actuator_d_per_s`: from `rig.actuator_model()`,
///   i.e. recomputed from the motor constants (the seed's rig.toml carries them
///   to 6 digits, so they agree with the published c, d to ~1e-6);
/// - `force_limit_n`: the URDF's effort limit (m1·c·V_supply, the most the
///   identified motor gives at stall), or m1·c·V_supply from the actuator model
///   when the URDF gives none; the seed's firmware config hard-codes 20 N. Both
///   only guard against nonsense: the duty cap binds first at any speed below
///   about 2.8 m/s;
/// - `half_travel_m`: the URDF's travel (checked against the profile's track);
///   the firmware assigns it when the switch opens while backing off;
/// - `centring_duty`: the homing duty (the firmware drives back to the centre
///   at −homing duty; the profile has no separate entry);
/// - `cart_mass_kg`: m1 from the URDF, without the rotor's reflected inertia,
///   because the firmware's inverse V = (F/m1 − d·ẋ)/c divides by m1.
pub fn controller_config(rig: &Rig, gains: [f64; 4], period_s: f64, estimator: EstimatorChoice) -> Result<ControllerConfig, ConfigError> {
    config_of(rig, gains, period_s, estimator).map_err(ConfigError)
}

fn config_of(rig: &Rig, gains: [f64; 4], period_s: f64, estimator: EstimatorChoice) -> Result<ControllerConfig, String> {
    let h = rig.hardware.as_ref().ok_or_else(|| format!(
        "rig '{}' has no hardware profile (rig.toml): the controller needs its encoders, pulley radius, motor model, supply, PWM, safety limits and start-up duties; a bare URDF can only be analysed (twin model / twin lqr), not run",
        rig.id))?;
    let actuator = rig.actuator_model().ok_or_else(|| format!("rig '{}': no actuator model", rig.id))?;
    if !(period_s.is_finite() && period_s > 0.0) {
        return Err(format!("control period {period_s} s: expected a finite period > 0"));
    }
    if let Some((i, k)) = gains.iter().enumerate().find(|(_, k)| !k.is_finite()) {
        return Err(format!("gain K[{i}] = {k}: expected finite gains"));
    }

    let whole_i16 = |key: &str, v: f64| -> Result<i16, String> {
        if v.fract() == 0.0 && (0.0..=i16::MAX as f64).contains(&v) {
            Ok(v as i16)
        } else {
            Err(format!("{key} = {v}: expected a whole number of PWM counts in 0..={}", i16::MAX))
        }
    };
    let counts_per_rev = |key: &str, v: f64| -> Result<i32, String> {
        if v.fract() == 0.0 && v >= 2.0 && v <= i32::MAX as f64 {
            Ok(v as i32)
        } else {
            Err(format!("{key} = {v}: expected a whole number of counts per revolution ≥ 2"))
        }
    };
    let micros = |key: &str, s: f64| -> Result<u32, String> {
        let us = (s * 1e6).round();
        if s.is_finite() && (0.0..=u32::MAX as f64).contains(&us) {
            Ok(us as u32)
        } else {
            Err(format!("{key} = {s} s: expected a duration that fits the firmware's 32-bit micros()"))
        }
    };

    let velocity_estimator = match estimator {
        EstimatorChoice::BackwardDifference => {
            let window = h.control.velocity_window_samples.value;
            if !(2.0..=BACKWARD_DIFFERENCE_SAMPLES as f64).contains(&window) {
                return Err(format!(
                    "control.velocity_window_samples = {window}: the controller's backward difference spans 2 to {BACKWARD_DIFFERENCE_SAMPLES} samples; choose the tracking estimator or change the profile"));
            }
            VelocityEstimatorKind::BackwardDifference { samples: window as u8 }
        }
        EstimatorChoice::TrackingBandwidth { bandwidth_rad_s } => {
            if !(bandwidth_rad_s.is_finite() && bandwidth_rad_s > 0.0) {
                return Err(format!("tracking bandwidth {bandwidth_rad_s} rad/s: expected > 0"));
            }
            VelocityEstimatorKind::Tracking(TrackingGains::from_bandwidth(bandwidth_rad_s as f32, period_s as f32))
        }
        EstimatorChoice::Tracking(g) => VelocityEstimatorKind::Tracking(g),
    };

    let s = &h.safety;
    let still_samples = s.still_samples.value;
    if still_samples > MAX_STILL_SAMPLES as f64 {
        return Err(format!("safety.still_samples = {still_samples}: the controller holds at most {MAX_STILL_SAMPLES}"));
    }
    let pwm_max = whole_i16("pwm.resolution_counts", h.pwm.resolution_counts.value)?;
    let duty_cap = whole_i16("pwm.duty_cap_counts", h.pwm.duty_cap_counts.value)?;
    let homing_duty = whole_i16("safety.homing_duty_counts", s.homing_duty_counts.value)?;
    let jog_duty = whole_i16("safety.jog_duty_counts", s.jog_duty_counts.value)?;
    let supply_v = h.supply.voltage_v.value;
    let cart_mass_kg = rig.mechanics.cart_mass_kg;
    let force_limit_n = rig.mechanics.effort_limit_n.filter(|f| *f > 0.0)
        .unwrap_or(cart_mass_kg * actuator.c_m_s2_per_v * supply_v);

    Ok(ControllerConfig {
        cart_encoder: EncoderConfig {
            counts_per_rev: counts_per_rev("cart_encoder.counts_per_rev", h.cart_encoder.counts_per_rev.value)?,
            sign: if h.cart_encoder.counts_increase_toward_positive_x { 1 } else { -1 },
        },
        pendulum_encoder: EncoderConfig {
            counts_per_rev: counts_per_rev("pendulum_encoder.counts_per_rev", h.pendulum_encoder.counts_per_rev.value)?,
            sign: if h.pendulum_encoder.counts_increase_with_theta { 1 } else { -1 },
        },
        pulley_radius_m: h.transmission.pulley_radius_m.value as f32,
        actuator_c_m_s2_per_v: actuator.c_m_s2_per_v as f32,
        actuator_d_per_s: actuator.d_per_s as f32,
        cart_mass_kg: cart_mass_kg as f32,
        supply_v: supply_v as f32,
        pwm_max,
        duty_cap,
        control_period_s: period_s as f32,
        force_limit_n: force_limit_n as f32,
        half_travel_m: rig.mechanics.travel_half_m as f32,
        kill_margin_m: s.kill_margin_m.value as f32,
        kill_angle_rad: s.kill_angle_rad.value as f32,
        lift_window_rad: s.catch_window_rad.value as f32,
        still_band_rad: s.still_band_rad.value as f32,
        still_samples: still_samples as u32,
        still_sample_period_us: micros("safety.still_interval_s", s.still_interval_s.value)?,
        homing_duty,
        centring_duty: homing_duty,
        jog_duty,
        jog_duration_us: micros("safety.jog_time_s", s.jog_time_s.value)?,
        velocity_estimator,
        gains: Gains { k: gains.map(|k| k as f32), x_ref_m: 0.0 },
        balance: BalanceOptions::NONE,
        swing_up: None,
    })
}

/// The configuration as a Rust constant expression of type
/// `controllers::ControllerConfig`, for a build script to write into
/// `OUT_DIR` and the firmware to `include!`.
///
/// Every `f32` is written as `f32::from_bits(0x…)` (with its decimal value in
/// a comment), so the constant the firmware compiles is bit for bit the one
/// computed here, whatever the float formatting.
pub fn config_rust_expr(config: &ControllerConfig) -> String {
    fn f(v: f32) -> String {
        format!("f32::from_bits(0x{:08x}) /* {:?} */", v.to_bits(), v)
    }
    fn encoder(e: &EncoderConfig) -> String {
        format!("::controllers::EncoderConfig {{ counts_per_rev: {}_i32, sign: {}_i8 }}", e.counts_per_rev, e.sign)
    }
    let estimator = match config.velocity_estimator {
        VelocityEstimatorKind::BackwardDifference { samples } => format!("::controllers::VelocityEstimatorKind::BackwardDifference {{ samples: {samples}_u8 }}"),
        VelocityEstimatorKind::Tracking(g) => format!(
            "::controllers::VelocityEstimatorKind::Tracking(::controllers::estimator::TrackingGains {{ alpha: {}, beta: {}, gamma: {} }})",
            f(g.alpha), f(g.beta), f(g.gamma)),
    };
    let c = config;
    let k = c.gains.k;
    let mut s = String::new();
    s.push_str("::controllers::ControllerConfig {\n");
    let mut field = |name: &str, value: String| {
        s.push_str("    ");
        s.push_str(name);
        s.push_str(": ");
        s.push_str(&value);
        s.push_str(",\n");
    };
    field("cart_encoder", encoder(&c.cart_encoder));
    field("pendulum_encoder", encoder(&c.pendulum_encoder));
    field("pulley_radius_m", f(c.pulley_radius_m));
    field("actuator_c_m_s2_per_v", f(c.actuator_c_m_s2_per_v));
    field("actuator_d_per_s", f(c.actuator_d_per_s));
    field("cart_mass_kg", f(c.cart_mass_kg));
    field("supply_v", f(c.supply_v));
    field("pwm_max", format!("{}_i16", c.pwm_max));
    field("duty_cap", format!("{}_i16", c.duty_cap));
    field("control_period_s", f(c.control_period_s));
    field("force_limit_n", f(c.force_limit_n));
    field("half_travel_m", f(c.half_travel_m));
    field("kill_margin_m", f(c.kill_margin_m));
    field("kill_angle_rad", f(c.kill_angle_rad));
    field("lift_window_rad", f(c.lift_window_rad));
    field("still_band_rad", f(c.still_band_rad));
    field("still_samples", format!("{}_u32", c.still_samples));
    field("still_sample_period_us", format!("{}_u32", c.still_sample_period_us));
    field("homing_duty", format!("{}_i16", c.homing_duty));
    field("centring_duty", format!("{}_i16", c.centring_duty));
    field("jog_duty", format!("{}_i16", c.jog_duty));
    field("jog_duration_us", format!("{}_u32", c.jog_duration_us));
    field("velocity_estimator", estimator);
    field("gains", format!(
        "::controllers::Gains {{ k: [{}, {}, {}, {}], x_ref_m: {} }}",
        f(k[0]), f(k[1]), f(k[2]), f(k[3]), f(c.gains.x_ref_m)));
    field("balance", balance_expr(&c.balance, f));
    field("swing_up", match &c.swing_up {
        None => "None".to_string(),
        Some(su) => format!(
            "Some(::controllers::SwingUpConfig {{ half_inv_natural_freq_sq_s2: {}, loop_force_per_m_s: {}, pendulum_moment_kg_m: {}, gravity_pull_n: {}, energy_target: {}, energy_gain_m_s: {}, pump_speed_m_s: {}, cart_band_m: {}, cart_gain_per_s: {}, wall_gain_per_s: {}, catch_window_rad: {}, catch_energy_band: {}, catch_grace_us: {}_u32, max_duty: {}_i16 }})",
            f(su.half_inv_natural_freq_sq_s2), f(su.loop_force_per_m_s), f(su.pendulum_moment_kg_m), f(su.gravity_pull_n),
            f(su.energy_target), f(su.energy_gain_m_s), f(su.pump_speed_m_s), f(su.cart_band_m), f(su.cart_gain_per_s), f(su.wall_gain_per_s),
            f(su.catch_window_rad), f(su.catch_energy_band), su.catch_grace_us, su.max_duty),
    });
    s.push('}');
    s
}

/// `BalanceOptions` as a Rust expression, every f32 through `f`.
fn balance_expr(b: &BalanceOptions, f: fn(f32) -> String) -> String {
    let list = |v: &[f32]| v.iter().map(|x| f(*x)).collect::<Vec<_>>().join(", ");
    let observer = match &b.observer {
        None => "None".to_string(),
        Some(o) => format!(
            "Some(::controllers::observer::ObserverGains {{ phi: [{}], gamma_new: [{}], gamma_old: [{}], correction: [{}], force_per_duty_n: {}, force_per_m_s: {} }})",
            o.phi.iter().map(|r| format!("[{}]", list(r))).collect::<Vec<_>>().join(", "),
            list(&o.gamma_new), list(&o.gamma_old),
            o.correction.iter().map(|r| format!("[{}]", list(r))).collect::<Vec<_>>().join(", "),
            f(o.force_per_duty_n), f(o.force_per_m_s)),
    };
    let integral = match &b.integral {
        None => "None".to_string(),
        Some(i) => format!("Some(::controllers::compensation::IntegralAction {{ k_i: {}, period_s: {}, z_limit_m_s: {} }})", f(i.k_i), f(i.period_s), f(i.z_limit_m_s)),
    };
    let dead_band = match &b.dead_band {
        None => "None".to_string(),
        Some(d) => format!("Some(::controllers::compensation::DeadBandFeedForward {{ offset_n: {}, coulomb_n: {}, per_band_n: {} }})", f(d.offset_n), f(d.coulomb_n), f(d.per_band_n)),
    };
    let arithmetic = match b.arithmetic {
        Arithmetic::Float => "Float",
        Arithmetic::Integer => "Integer",
    };
    let catch = match &b.catch {
        None => "None".to_string(),
        Some(c) => format!("Some(::controllers::catch::CatchGains {{ k: [{}], hold_us: {}, ramp_us: {} }})", list(&c.k), c.hold_us, c.ramp_us),
    };
    format!("::controllers::BalanceOptions {{ observer: {observer}, integral: {integral}, dead_band: {dead_band}, arithmetic: ::controllers::Arithmetic::{arithmetic}, catch: {catch} }}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rust_expression_names_every_field_and_keeps_the_bits() {
        let rig = Rig::seed();
        let c = controller_config(&rig, [9.35777, 2.05238, -0.968795, -1.56884], 0.002, EstimatorChoice::BackwardDifference).unwrap();
        let text = config_rust_expr(&c);
        // Debug lists every field; each must appear once as `name:`.
        let debug = format!("{c:?}");
        for name in ["cart_encoder", "pendulum_encoder", "pulley_radius_m", "actuator_c_m_s2_per_v", "actuator_d_per_s", "cart_mass_kg", "supply_v", "pwm_max", "duty_cap", "control_period_s", "force_limit_n", "half_travel_m", "kill_margin_m", "kill_angle_rad", "lift_window_rad", "still_band_rad", "still_samples", "still_sample_period_us", "homing_duty", "centring_duty", "jog_duty", "jog_duration_us", "velocity_estimator", "gains", "balance", "swing_up"] {
            assert!(debug.contains(&format!("{name}:")), "{name} is not a field any more");
            assert_eq!(text.matches(&format!("\n    {name}: ")).count(), 1, "{name} in\n{text}");
        }
        assert!(text.contains(&format!("f32::from_bits(0x{:08x})", c.gains.k[0].to_bits())));
        assert!(text.contains(&format!("f32::from_bits(0x{:08x})", c.actuator_d_per_s.to_bits())));
        let tracking = controller_config(&rig, [1.0, 2.0, 3.0, 4.0], 0.002, EstimatorChoice::Tracking(TrackingGains::SEED_2MS)).unwrap();
        assert!(config_rust_expr(&tracking).contains(&format!("alpha: f32::from_bits(0x{:08x})", TrackingGains::SEED_2MS.alpha.to_bits())));
    }
}
