//! The brushed DC motor behind the driver: the rig's duty → force chain.

use model::{HardwareProfile, Rig};

use super::ActuatorOutput;

/// Plain constants of the duty → force chain, in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DcMotorParams {
    /// Supply voltage at 100 % duty, V.
    pub supply_v: f64,
    /// Full-scale duty (255): the hardware cannot apply more than the supply.
    pub pwm_resolution_counts: f64,
    /// Driver drop, V: subtracted from the magnitude of a non-zero duty's
    /// voltage (never reversing it).
    pub driver_drop_v: f64,
    /// Armature resistance R, Ω.
    pub resistance_ohm: f64,
    /// Armature inductance L, H; 0 makes the current algebraic.
    pub inductance_h: f64,
    /// Torque constant Kt, N·m/A.
    pub torque_constant_n_m_a: f64,
    /// Back-EMF constant Ke, V·s/rad.
    pub back_emf_v_s_rad: f64,
    /// Rotor inertia J, kg·m².
    pub rotor_inertia_kg_m2: f64,
    /// |i| limit of the driver, A; 0 = none.
    pub current_limit_a: f64,
    /// Gear ratio G: motor turns per pulley turn.
    pub gear_ratio: f64,
    /// Timing pulley radius r, m.
    pub pulley_radius_m: f64,
}

impl DcMotorParams {
    /// The nominal values of the profile.
    pub fn from_profile(h: &HardwareProfile) -> DcMotorParams {
        DcMotorParams {
            supply_v: h.supply.voltage_v.value,
            pwm_resolution_counts: h.pwm.resolution_counts.value,
            driver_drop_v: h.driver.voltage_drop_v.value,
            resistance_ohm: h.motor.resistance_ohm.value,
            inductance_h: h.motor.inductance_h.value,
            torque_constant_n_m_a: h.motor.torque_constant_n_m_a.value,
            back_emf_v_s_rad: h.motor.back_emf_v_s_rad.value,
            rotor_inertia_kg_m2: h.motor.rotor_inertia_kg_m2.value,
            current_limit_a: h.motor.current_limit_a.value,
            gear_ratio: h.transmission.gear_ratio.value,
            pulley_radius_m: h.transmission.pulley_radius_m.value,
        }
    }

    /// Electrical time constant L/R, s.
    pub fn electrical_time_constant_s(&self) -> f64 {
        self.inductance_h / self.resistance_ohm
    }

    /// J·G²/r², kg.
    pub fn reflected_inertia_kg(&self) -> f64 {
        self.rotor_inertia_kg_m2 * self.gear_ratio * self.gear_ratio / (self.pulley_radius_m * self.pulley_radius_m)
    }
}

/// The duty → force chain with its one state, the armature current.
///
/// Per step of h with the cart speed ẋ held:
/// - driver: V = sign(duty)·max(|duty|/255·Vs − drop, 0), |duty| ≤ 255;
/// - motor speed ω = G·ẋ/r, back-EMF Ke·ω, steady current i∞ = (V − Ke·ω)/R;
/// - L > 0: i(t) = i∞ + (i₀ − i∞)·e^(−R·t/L), exact for constant V and ω,
///   stable for any h; L = 0: i = i∞;
/// - current limit (if > 0): the current is held at ±limit from the moment
///   the exponential reaches it (exactly, by the crossing time);
/// - force F = G·Kt·ī/r with ī the mean current over the step, so the
///   impulse over the step is exact for the held speed.
#[derive(Debug, Clone, PartialEq)]
pub struct DcMotor {
    params: DcMotorParams,
    current_a: f64,
}

impl DcMotor {
    pub fn new(params: DcMotorParams) -> DcMotor {
        DcMotor { params, current_a: 0.0 }
    }

    /// From the rig's hardware profile; a bare URDF has none.
    pub fn from_rig(rig: &Rig) -> Result<DcMotor, String> {
        let h = rig.hardware.as_ref().ok_or_else(|| format!(
            "rig '{}' has no hardware profile (rig.toml): the DC motor model needs its [motor], [transmission], [supply], [pwm] and [driver] tables; use the ideal-force actuator for a bare URDF",
            rig.id))?;
        Ok(DcMotor::new(DcMotorParams::from_profile(h)))
    }

    pub fn params(&self) -> &DcMotorParams {
        &self.params
    }

    /// The armature current now, A.
    pub fn current_a(&self) -> f64 {
        self.current_a
    }

    /// J·G²/r², kg: the plant adds this to the cart mass.
    pub fn reflected_inertia_kg(&self) -> f64 {
        self.params.reflected_inertia_kg()
    }

    /// The driver's average terminal voltage for a signed duty (averaged PWM
    /// with a brake / slow-decay driver: duty·Vs; docs/motor-model.md).
    pub fn terminal_voltage_v(&self, duty: i16) -> f64 {
        let p = &self.params;
        let full = p.pwm_resolution_counts;
        let counts = (duty as f64).clamp(-full, full);
        if counts == 0.0 || full <= 0.0 {
            return 0.0;
        }
        let magnitude = (counts.abs() / full * p.supply_v - p.driver_drop_v).max(0.0);
        magnitude.copysign(counts)
    }

    /// The motor's angular speed for a cart speed, rad/s.
    pub fn motor_speed_rad_s(&self, x_dot_m_s: f64) -> f64 {
        self.params.gear_ratio * x_dot_m_s / self.params.pulley_radius_m
    }

    /// Force on the cart for a motor current, N.
    pub fn force_for_current_n(&self, current_a: f64) -> f64 {
        self.params.gear_ratio * self.params.torque_constant_n_m_a * current_a / self.params.pulley_radius_m
    }

    /// Advance by `dt_s` with `duty` and the cart speed `x_dot_m_s` held.
    /// A non-positive or non-finite `dt_s` changes nothing and reports the
    /// force of the present current.
    pub fn step(&mut self, duty: i16, x_dot_m_s: f64, dt_s: f64) -> ActuatorOutput {
        let p = self.params;
        let voltage_v = self.terminal_voltage_v(duty);
        let back_emf_v = p.back_emf_v_s_rad * self.motor_speed_rad_s(x_dot_m_s);
        let i_inf = (voltage_v - back_emf_v) / p.resistance_ohm;
        let limit = if p.current_limit_a > 0.0 { Some(p.current_limit_a) } else { None };
        let clamp = |i: f64| match limit {
            Some(l) => i.clamp(-l, l),
            None => i,
        };

        if !(dt_s.is_finite() && dt_s > 0.0) {
            let i = self.current_a;
            return ActuatorOutput { force_n: self.force_for_current_n(i), current_a: i, voltage_v };
        }

        let (i_end, i_mean) = if p.inductance_h <= 0.0 {
            let i = clamp(i_inf);
            (i, i)
        } else {
            let tau = p.inductance_h / p.resistance_ohm;
            let i0 = clamp(self.current_a);
            exact_rl_step(i0, i_inf, tau, dt_s, limit)
        };
        self.current_a = i_end;
        ActuatorOutput { force_n: self.force_for_current_n(i_mean), current_a: i_end, voltage_v }
    }
}

/// The RL current over one step of h from i₀ toward i∞ with time constant τ,
/// optionally held at ±limit once it gets there: (end current, mean current).
///
/// The exponential moves monotonically from i₀ to i∞, so with i₀ inside the
/// limit only the bound on i∞'s side can be reached, at
/// t* = τ·ln((i₀ − i∞)/(b − i∞)).
fn exact_rl_step(i0: f64, i_inf: f64, tau: f64, h: f64, limit: Option<f64>) -> (f64, f64) {
    let x = h / tau;
    let decay = (-x).exp();
    // (1 − e^(−x))/x, without cancellation for small x.
    let mean_factor = if x < 1e-8 { 1.0 - 0.5 * x } else { -(-x).exp_m1() / x };
    let free_end = i_inf + (i0 - i_inf) * decay;
    let free_mean = i_inf + (i0 - i_inf) * mean_factor;
    let Some(l) = limit else {
        return (free_end, free_mean);
    };
    if i_inf.abs() <= l {
        return (free_end, free_mean);
    }
    let bound = l.copysign(i_inf);
    if free_end.abs() <= l {
        return (free_end, free_mean);
    }
    if (i0 - bound).abs() == 0.0 || (i0 - i_inf).abs() <= (bound - i_inf).abs() {
        // Already at (or beyond, numerically) the bound: held there all step.
        return (bound, bound);
    }
    let t_star = tau * ((i0 - i_inf) / (bound - i_inf)).ln();
    let t_star = t_star.clamp(0.0, h);
    // ∫₀^t* of the exponential, then the bound for the rest of the step.
    let integral_free = i_inf * t_star + (i0 - i_inf) * tau * (-(-t_star / tau).exp_m1());
    let mean = (integral_free + bound * (h - t_star)) / h;
    (bound, mean)
}
