//! The board boundary: what sits behind the Arduino's pins.
//!
//! The twin's loop hands a [`Board`] the pin-level inputs (encoder counts,
//! the limit switch) once per control period and gets the signed duty back.
//! [`SilBoard`] runs the `controllers` crate natively (software in the loop);
//! a processor-in-the-loop board (the firmware in simavr) and a replay board
//! are further implementations of the same trait.
//!
//! [`controller_config`] builds the controller's constants from the rig's
//! hardware profile, so the twin runs the firmware logic with the numbers of
//! whichever rig it simulates.

use controllers::estimator::{BACKWARD_DIFFERENCE_SAMPLES, TrackingGains};
use controllers::supervisor::MAX_STILL_SAMPLES;
use controllers::{BoardInputs, Controller, ControllerConfig, EncoderConfig, Event, Gains, Mode, StateEstimate, StepOutput, VelocityEstimatorKind};
use model::Rig;

/// What the board decided in one control period (mirrors
/// `controllers::StepOutput`, so every board reports the same things).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardStep {
    /// Signed PWM duty in counts; positive drives the cart toward +x.
    pub duty: i16,
    /// The supervisor's mode after this step.
    pub mode: Mode,
    /// The transition or kill of this step, if any.
    pub event: Option<Event>,
    /// The controller's state estimate (θ, θ̇, x, ẋ) after this step.
    pub estimate: StateEstimate,
    /// The saturated LQR force in Running, 0 otherwise, N.
    pub force_n: f32,
}

impl From<StepOutput> for BoardStep {
    fn from(o: StepOutput) -> Self {
        BoardStep { duty: o.duty, mode: o.mode, event: o.event, estimate: o.estimate, force_n: o.force_n }
    }
}

/// One control period of whatever runs the controller.
pub trait Board {
    /// `now_us` is the board's micros() at the sample (it may wrap).
    fn step(&mut self, inputs: BoardInputs, now_us: u32) -> BoardStep;
}

/// Software in the loop: the firmware's controller, compiled for the host.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SilBoard {
    controller: Controller,
}

impl SilBoard {
    /// Power-up: the controller starts in Homing, as the firmware does.
    pub fn new(config: ControllerConfig) -> SilBoard {
        SilBoard { controller: Controller::new(config) }
    }

    /// Starts balancing at once (`Controller::new_running`): x = 0 at
    /// `cart_zero_counts`, θ = 0 at `pendulum_zero_counts`.
    pub fn new_running(config: ControllerConfig, cart_zero_counts: i32, pendulum_zero_counts: i32) -> SilBoard {
        SilBoard { controller: Controller::new_running(config, cart_zero_counts, pendulum_zero_counts) }
    }

    pub fn from_controller(controller: Controller) -> SilBoard {
        SilBoard { controller }
    }

    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    pub fn mode(&self) -> Mode {
        self.controller.mode()
    }
}

impl Board for SilBoard {
    fn step(&mut self, inputs: BoardInputs, now_us: u32) -> BoardStep {
        self.controller.step(inputs, now_us).into()
    }
}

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
pub fn controller_config(rig: &Rig, gains: [f64; 4], period_s: f64, estimator: EstimatorChoice) -> Result<ControllerConfig, String> {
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
            if window != BACKWARD_DIFFERENCE_SAMPLES as f64 {
                return Err(format!(
                    "control.velocity_window_samples = {window}: the controller's backward difference is fixed at {BACKWARD_DIFFERENCE_SAMPLES} samples; choose the tracking estimator or change the profile"));
            }
            VelocityEstimatorKind::BackwardDifference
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
    })
}
