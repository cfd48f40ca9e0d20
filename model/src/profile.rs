//! The hardware profile (`rig.toml`): what a URDF cannot carry.
//!
//! Every numeric parameter is `{ value, tol, source [, note] }` so that each
//! value says where it came from and how well it is known; robustness
//! campaigns sample within `value ± tol`. Unknown keys, missing keys and
//! out-of-range values are errors naming the file, line and column.

use std::ops::Range;
use std::path::Path;

use serde::Deserialize;
use serde_spanned::Spanned;

use crate::error::{ModelError, TextPos};

/// Where a value comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// Stated in the builder's write-up or firmware.
    Published,
    /// Derived from measurements (the builder's fit or the shared data).
    Identified,
    /// Not published: a physically sensible choice.
    Assumed,
}

impl Source {
    pub fn as_str(&self) -> &'static str {
        match self {
            Source::Published => "published",
            Source::Identified => "identified",
            Source::Assumed => "assumed",
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawParam {
    value: Spanned<f64>,
    tol: Spanned<f64>,
    source: Source,
    #[serde(default)]
    note: Option<String>,
}

/// A numeric parameter with its uncertainty and provenance.
#[derive(Debug, Clone, Deserialize)]
#[serde(try_from = "RawParam")]
pub struct Param {
    pub value: f64,
    /// Absolute half-width of the plausible range, same unit as `value`.
    pub tol: f64,
    pub source: Source,
    pub note: Option<String>,
    value_span: Range<usize>,
    tol_span: Range<usize>,
}

impl TryFrom<RawParam> for Param {
    type Error = std::convert::Infallible;
    fn try_from(r: RawParam) -> Result<Self, Self::Error> {
        Ok(Param {
            value_span: r.value.span(),
            tol_span: r.tol.span(),
            value: r.value.into_inner(),
            tol: r.tol.into_inner(),
            source: r.source,
            note: r.note,
        })
    }
}

impl PartialEq for Param {
    fn eq(&self, o: &Self) -> bool {
        self.value == o.value && self.tol == o.tol && self.source == o.source && self.note == o.note
    }
}

impl Param {
    /// A parameter made in code (overrides, samples): no place in a file.
    pub fn new(value: f64, tol: f64, source: Source) -> Param {
        Param { value, tol, source, note: None, value_span: 0..0, tol_span: 0..0 }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTol {
    tol: Spanned<f64>,
    source: Source,
    #[serde(default)]
    note: Option<String>,
}

/// Tolerance and provenance of a value that the URDF carries.
#[derive(Debug, Clone, Deserialize)]
#[serde(try_from = "RawTol")]
pub struct Tolerance {
    pub tol: f64,
    pub source: Source,
    pub note: Option<String>,
    tol_span: Range<usize>,
}

impl TryFrom<RawTol> for Tolerance {
    type Error = std::convert::Infallible;
    fn try_from(r: RawTol) -> Result<Self, Self::Error> {
        Ok(Tolerance { tol_span: r.tol.span(), tol: r.tol.into_inner(), source: r.source, note: r.note })
    }
}

impl PartialEq for Tolerance {
    fn eq(&self, o: &Self) -> bool {
        self.tol == o.tol && self.source == o.source && self.note == o.note
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Environment {
    pub gravity_m_s2: Param,
}

/// Tolerances of the values read from the URDF.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UrdfTolerances {
    pub cart_mass_kg: Tolerance,
    pub pendulum_mass_kg: Tolerance,
    pub com_distance_m: Tolerance,
    pub inertia_com_kg_m2: Tolerance,
    pub cart_coulomb_n: Tolerance,
    pub cart_viscous_n_s_m: Tolerance,
    pub pivot_damping_n_m_s_rad: Tolerance,
    pub effort_limit_n: Tolerance,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Supply {
    pub voltage_v: Param,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pwm {
    /// Full-scale duty (255 for 8-bit analogWrite).
    pub resolution_counts: Param,
    /// The firmware's cap on |duty|.
    pub duty_cap_counts: Param,
    pub frequency_hz: Param,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Driver {
    /// Whether a LOW direction pin drives the cart toward +x.
    pub direction_low_is_positive_x: bool,
    pub voltage_drop_v: Param,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Motor {
    pub torque_constant_n_m_a: Param,
    pub back_emf_v_s_rad: Param,
    pub resistance_ohm: Param,
    pub rotor_inertia_kg_m2: Param,
    pub inductance_h: Param,
    /// 0 means the driver has no current limit.
    pub current_limit_a: Param,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Transmission {
    /// Motor turns per pulley turn.
    pub gear_ratio: Param,
    pub pulley_radius_m: Param,
}

/// How edges become counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum Decoding {
    /// Count on rising edges of channel A only.
    #[serde(rename = "x1-channel-a")]
    X1ChannelA,
    /// Count on every change of channel A, channel B gives the direction (the seed).
    #[serde(rename = "x2-channel-a")]
    X2ChannelA,
    /// Count on every change of both channels.
    #[serde(rename = "x4")]
    X4,
}

impl Decoding {
    pub fn counts_per_pulse(&self) -> u32 {
        match self {
            Decoding::X1ChannelA => 1,
            Decoding::X2ChannelA => 2,
            Decoding::X4 => 4,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CartEncoder {
    pub pulses_per_rev: Param,
    pub counts_per_rev: Param,
    pub decoding: Decoding,
    pub counts_increase_toward_positive_x: bool,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PendulumEncoder {
    pub pulses_per_rev: Param,
    pub counts_per_rev: Param,
    pub decoding: Decoding,
    pub counts_increase_with_theta: bool,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitSwitch {
    /// Cart-centre x (from the track centre) at which the switch is fully pressed.
    pub position_m: Param,
    /// The switch closes this far before `position_m`.
    pub actuation_travel_m: Param,
    /// It opens again this much further back than where it closed.
    pub release_hysteresis_m: Param,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Track {
    pub length_m: Param,
    pub cart_width_m: Param,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Control {
    pub period_s: Param,
    /// Time from sampling the encoders to the new PWM duty.
    pub latency_s: Param,
    pub velocity_window_samples: Param,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Safety {
    pub kill_margin_m: Param,
    pub kill_angle_rad: Param,
    pub catch_window_rad: Param,
    pub still_band_rad: Param,
    pub still_samples: Param,
    pub still_interval_s: Param,
    pub homing_duty_counts: Param,
    pub jog_duty_counts: Param,
    pub jog_time_s: Param,
}

/// The hardware profile of a rig, as read from its `rig.toml`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HardwareProfile {
    pub schema: u32,
    pub id: String,
    #[serde(default)]
    pub description: String,
    /// The URDF file, relative to the profile's folder.
    pub urdf: String,
    /// The rig's default gains file, relative to the profile's folder.
    #[serde(default)]
    pub gains: Option<String>,
    pub environment: Environment,
    pub urdf_tolerances: UrdfTolerances,
    pub supply: Supply,
    pub pwm: Pwm,
    pub driver: Driver,
    pub motor: Motor,
    pub transmission: Transmission,
    pub cart_encoder: CartEncoder,
    pub pendulum_encoder: PendulumEncoder,
    pub limit_switch: LimitSwitch,
    pub track: Track,
    pub control: Control,
    pub safety: Safety,
    /// What the real plant was measured to be, where that differs from the
    /// values above (which stay what the controller is designed and built
    /// from). `None`: the plant is the profile as written.
    #[serde(default)]
    pub measured: Option<Measured>,
}

/// `[measured]`: parameter values identified on the real rig (for the seed,
/// by replaying its step tests), applied to the simulated plant only.
///
/// Why a separate table and not new values in place: the builder's firmware
/// and published gains were computed from the builder's own identified model;
/// a twin that checks that firmware must run it with those constants while
/// its world behaves like the rig actually measured.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Measured {
    /// Where the values come from (data, method, document).
    pub source: String,
    /// Parameter key (as in a scenario's `[overrides]`) → measured value.
    pub values: std::collections::BTreeMap<String, Spanned<f64>>,
}

/// A TOML or serde error: its place, the dotted path of the table or key it
/// concerns, and the message (a missing key also says what was expected).
fn toml_error(file: &Path, text: &str, e: &toml::de::Error) -> ModelError {
    let pos = e.span().map(|s| TextPos::of_offset(text, s.start));
    // toml keeps the key path private; its Display shows it ("in `a.b`")
    // when there is no input to quote.
    let mut bare = e.clone();
    bare.set_input(None);
    let shown = bare.to_string();
    let key = shown
        .lines()
        .rev()
        .find_map(|l| l.strip_prefix("in `").and_then(|r| r.strip_suffix('`')))
        .unwrap_or("")
        .to_string();
    let mut message = e.message().trim().to_string();
    if let Some(field) = message.strip_prefix("missing field `").and_then(|r| r.strip_suffix('`')) {
        let full = if key.is_empty() { field.to_string() } else { format!("{key}.{field}") };
        message = format!("{message}: expected `{full}` here");
    }
    ModelError::Profile { file: file.to_path_buf(), pos, key, message }
}

/// What a parameter's value must satisfy.
#[derive(Clone, Copy)]
enum Rule {
    /// > 0, and still > 0 anywhere within the tolerance.
    Positive,
    /// ≥ 0.
    NonNegative,
    /// A positive whole number with no tolerance.
    Count,
    /// A whole number ≥ 0 with no tolerance.
    WholeNonNegative,
    /// Any finite value.
    Finite,
}

struct Checker<'a> {
    file: &'a Path,
    text: &'a str,
}

impl Checker<'_> {
    fn fail(&self, span: &Range<usize>, key: &str, message: String) -> ModelError {
        let pos = (span.end > 0).then(|| TextPos::of_offset(self.text, span.start));
        ModelError::Profile { file: self.file.to_path_buf(), pos, key: key.to_string(), message }
    }

    fn param(&self, key: &str, p: &Param, rule: Rule) -> Result<(), ModelError> {
        let v = p.value;
        if !v.is_finite() {
            return Err(self.fail(&p.value_span, key, format!("value = {v}: expected a finite number")));
        }
        if !(p.tol.is_finite() && p.tol >= 0.0) {
            return Err(self.fail(&p.tol_span, key, format!("tol = {}: expected a tolerance ≥ 0", p.tol)));
        }
        let whole = v.fract() == 0.0;
        let problem = match rule {
            Rule::Positive if v <= 0.0 => Some("a value > 0".to_string()),
            Rule::Positive if p.tol >= v => {
                return Err(self.fail(&p.tol_span, key, format!(
                    "tol = {} would let the value reach {}: expected tol < value for a quantity that must stay > 0", p.tol, v - p.tol)));
            }
            Rule::NonNegative if v < 0.0 => Some("a value ≥ 0".to_string()),
            Rule::Count if !(whole && v >= 1.0) => Some("a whole number ≥ 1".to_string()),
            Rule::WholeNonNegative if !(whole && v >= 0.0) => Some("a whole number ≥ 0".to_string()),
            _ => None,
        };
        if let Some(expected) = problem {
            return Err(self.fail(&p.value_span, key, format!("value = {v}: expected {expected}")));
        }
        if matches!(rule, Rule::Count | Rule::WholeNonNegative) && p.tol != 0.0 {
            return Err(self.fail(&p.tol_span, key, format!("tol = {}: expected 0 for a whole-number setting", p.tol)));
        }
        Ok(())
    }

    fn tolerance(&self, key: &str, t: &Tolerance) -> Result<(), ModelError> {
        if !(t.tol.is_finite() && t.tol >= 0.0) {
            return Err(self.fail(&t.tol_span, key, format!("tol = {}: expected a tolerance ≥ 0", t.tol)));
        }
        Ok(())
    }
}

impl HardwareProfile {
    /// Parse and validate `rig.toml` text; `file` names it in errors.
    pub fn parse(file: &Path, text: &str) -> Result<HardwareProfile, ModelError> {
        let profile: HardwareProfile = toml::from_str(text).map_err(|e| toml_error(file, text, &e))?;
        profile.validate(&Checker { file, text })?;
        Ok(profile)
    }

    fn validate(&self, c: &Checker) -> Result<(), ModelError> {
        use Rule::*;
        if self.schema != 1 {
            // `schema` is a plain number in the public struct; read its span
            // from the text so the error can point at it.
            #[derive(Deserialize)]
            struct SchemaSpan {
                schema: Spanned<u32>,
            }
            let span = toml::from_str::<SchemaSpan>(c.text).map(|s| s.schema.span()).unwrap_or(0..0);
            return Err(c.fail(&span, "schema", format!("schema = {}: expected 1", self.schema)));
        }
        let t = &self.urdf_tolerances;
        for (k, v) in [
            ("urdf_tolerances.cart_mass_kg", &t.cart_mass_kg),
            ("urdf_tolerances.pendulum_mass_kg", &t.pendulum_mass_kg),
            ("urdf_tolerances.com_distance_m", &t.com_distance_m),
            ("urdf_tolerances.inertia_com_kg_m2", &t.inertia_com_kg_m2),
            ("urdf_tolerances.cart_coulomb_n", &t.cart_coulomb_n),
            ("urdf_tolerances.cart_viscous_n_s_m", &t.cart_viscous_n_s_m),
            ("urdf_tolerances.pivot_damping_n_m_s_rad", &t.pivot_damping_n_m_s_rad),
            ("urdf_tolerances.effort_limit_n", &t.effort_limit_n),
        ] {
            c.tolerance(k, v)?;
        }
        let m = &self.motor;
        let s = &self.safety;
        let checks: [(&str, &Param, Rule); 33] = [
            ("environment.gravity_m_s2", &self.environment.gravity_m_s2, Positive),
            ("supply.voltage_v", &self.supply.voltage_v, Positive),
            ("pwm.resolution_counts", &self.pwm.resolution_counts, Count),
            ("pwm.duty_cap_counts", &self.pwm.duty_cap_counts, Count),
            ("pwm.frequency_hz", &self.pwm.frequency_hz, Positive),
            ("driver.voltage_drop_v", &self.driver.voltage_drop_v, NonNegative),
            ("motor.torque_constant_n_m_a", &m.torque_constant_n_m_a, Positive),
            ("motor.back_emf_v_s_rad", &m.back_emf_v_s_rad, Positive),
            ("motor.resistance_ohm", &m.resistance_ohm, Positive),
            ("motor.rotor_inertia_kg_m2", &m.rotor_inertia_kg_m2, NonNegative),
            ("motor.inductance_h", &m.inductance_h, NonNegative),
            ("motor.current_limit_a", &m.current_limit_a, NonNegative),
            ("transmission.gear_ratio", &self.transmission.gear_ratio, Positive),
            ("transmission.pulley_radius_m", &self.transmission.pulley_radius_m, Positive),
            ("cart_encoder.pulses_per_rev", &self.cart_encoder.pulses_per_rev, Count),
            ("cart_encoder.counts_per_rev", &self.cart_encoder.counts_per_rev, Count),
            ("pendulum_encoder.pulses_per_rev", &self.pendulum_encoder.pulses_per_rev, Count),
            ("pendulum_encoder.counts_per_rev", &self.pendulum_encoder.counts_per_rev, Count),
            ("limit_switch.position_m", &self.limit_switch.position_m, Finite),
            ("limit_switch.actuation_travel_m", &self.limit_switch.actuation_travel_m, NonNegative),
            ("limit_switch.release_hysteresis_m", &self.limit_switch.release_hysteresis_m, NonNegative),
            ("track.length_m", &self.track.length_m, Positive),
            ("track.cart_width_m", &self.track.cart_width_m, Positive),
            ("control.period_s", &self.control.period_s, Positive),
            ("control.latency_s", &self.control.latency_s, NonNegative),
            ("control.velocity_window_samples", &self.control.velocity_window_samples, Count),
            ("safety.kill_margin_m", &s.kill_margin_m, NonNegative),
            ("safety.kill_angle_rad", &s.kill_angle_rad, Positive),
            ("safety.catch_window_rad", &s.catch_window_rad, Positive),
            ("safety.still_band_rad", &s.still_band_rad, Positive),
            ("safety.still_samples", &s.still_samples, Count),
            ("safety.still_interval_s", &s.still_interval_s, Positive),
            ("safety.homing_duty_counts", &s.homing_duty_counts, WholeNonNegative),
        ];
        for (k, p, r) in checks {
            c.param(k, p, r)?;
        }
        c.param("safety.jog_duty_counts", &s.jog_duty_counts, WholeNonNegative)?;
        c.param("safety.jog_time_s", &s.jog_time_s, NonNegative)?;

        // Cross-field rules, each reported at the value that breaks it.
        let pwm = &self.pwm;
        if pwm.duty_cap_counts.value > pwm.resolution_counts.value {
            return Err(c.fail(&pwm.duty_cap_counts.value_span, "pwm.duty_cap_counts", format!(
                "value = {}: expected at most pwm.resolution_counts = {}", pwm.duty_cap_counts.value, pwm.resolution_counts.value)));
        }
        for (k, e, d) in [
            ("cart_encoder.counts_per_rev", &self.cart_encoder.counts_per_rev, self.cart_encoder.pulses_per_rev.value * self.cart_encoder.decoding.counts_per_pulse() as f64),
            ("pendulum_encoder.counts_per_rev", &self.pendulum_encoder.counts_per_rev, self.pendulum_encoder.pulses_per_rev.value * self.pendulum_encoder.decoding.counts_per_pulse() as f64),
        ] {
            if e.value != d {
                return Err(c.fail(&e.value_span, k, format!(
                    "value = {}: expected pulses_per_rev × counts per pulse of the decoding = {d}", e.value)));
            }
        }
        if self.control.latency_s.value > self.control.period_s.value {
            return Err(c.fail(&self.control.latency_s.value_span, "control.latency_s", format!(
                "value = {}: expected at most control.period_s = {}", self.control.latency_s.value, self.control.period_s.value)));
        }
        if s.kill_angle_rad.value >= std::f64::consts::PI {
            return Err(c.fail(&s.kill_angle_rad.value_span, "safety.kill_angle_rad", format!("value = {}: expected less than π", s.kill_angle_rad.value)));
        }
        if self.track.cart_width_m.value >= self.track.length_m.value {
            return Err(c.fail(&self.track.cart_width_m.value_span, "track.cart_width_m", format!(
                "value = {}: expected less than track.length_m = {}", self.track.cart_width_m.value, self.track.length_m.value)));
        }
        Ok(())
    }

    /// Half of the usable travel the track and cart widths give.
    pub fn travel_half_m(&self) -> f64 {
        0.5 * (self.track.length_m.value - self.track.cart_width_m.value)
    }
}

impl HardwareProfile {
    /// Every numeric parameter with its dotted key (`motor.resistance_ohm`),
    /// for overrides and robustness campaigns.
    pub fn params(&self) -> Vec<(&'static str, &Param)> {
        let (m, s) = (&self.motor, &self.safety);
        vec![
            ("environment.gravity_m_s2", &self.environment.gravity_m_s2),
            ("supply.voltage_v", &self.supply.voltage_v),
            ("pwm.resolution_counts", &self.pwm.resolution_counts),
            ("pwm.duty_cap_counts", &self.pwm.duty_cap_counts),
            ("pwm.frequency_hz", &self.pwm.frequency_hz),
            ("driver.voltage_drop_v", &self.driver.voltage_drop_v),
            ("motor.torque_constant_n_m_a", &m.torque_constant_n_m_a),
            ("motor.back_emf_v_s_rad", &m.back_emf_v_s_rad),
            ("motor.resistance_ohm", &m.resistance_ohm),
            ("motor.rotor_inertia_kg_m2", &m.rotor_inertia_kg_m2),
            ("motor.inductance_h", &m.inductance_h),
            ("motor.current_limit_a", &m.current_limit_a),
            ("transmission.gear_ratio", &self.transmission.gear_ratio),
            ("transmission.pulley_radius_m", &self.transmission.pulley_radius_m),
            ("cart_encoder.pulses_per_rev", &self.cart_encoder.pulses_per_rev),
            ("cart_encoder.counts_per_rev", &self.cart_encoder.counts_per_rev),
            ("pendulum_encoder.pulses_per_rev", &self.pendulum_encoder.pulses_per_rev),
            ("pendulum_encoder.counts_per_rev", &self.pendulum_encoder.counts_per_rev),
            ("limit_switch.position_m", &self.limit_switch.position_m),
            ("limit_switch.actuation_travel_m", &self.limit_switch.actuation_travel_m),
            ("limit_switch.release_hysteresis_m", &self.limit_switch.release_hysteresis_m),
            ("track.length_m", &self.track.length_m),
            ("track.cart_width_m", &self.track.cart_width_m),
            ("control.period_s", &self.control.period_s),
            ("control.latency_s", &self.control.latency_s),
            ("control.velocity_window_samples", &self.control.velocity_window_samples),
            ("safety.kill_margin_m", &s.kill_margin_m),
            ("safety.kill_angle_rad", &s.kill_angle_rad),
            ("safety.catch_window_rad", &s.catch_window_rad),
            ("safety.still_band_rad", &s.still_band_rad),
            ("safety.still_samples", &s.still_samples),
            ("safety.still_interval_s", &s.still_interval_s),
            ("safety.homing_duty_counts", &s.homing_duty_counts),
            ("safety.jog_duty_counts", &s.jog_duty_counts),
            ("safety.jog_time_s", &s.jog_time_s),
        ]
    }

    /// The parameter named by `key`, to change it.
    pub fn param_mut(&mut self, key: &str) -> Option<&mut Param> {
        let (m, s) = (&mut self.motor, &mut self.safety);
        Some(match key {
            "environment.gravity_m_s2" => &mut self.environment.gravity_m_s2,
            "supply.voltage_v" => &mut self.supply.voltage_v,
            "pwm.resolution_counts" => &mut self.pwm.resolution_counts,
            "pwm.duty_cap_counts" => &mut self.pwm.duty_cap_counts,
            "pwm.frequency_hz" => &mut self.pwm.frequency_hz,
            "driver.voltage_drop_v" => &mut self.driver.voltage_drop_v,
            "motor.torque_constant_n_m_a" => &mut m.torque_constant_n_m_a,
            "motor.back_emf_v_s_rad" => &mut m.back_emf_v_s_rad,
            "motor.resistance_ohm" => &mut m.resistance_ohm,
            "motor.rotor_inertia_kg_m2" => &mut m.rotor_inertia_kg_m2,
            "motor.inductance_h" => &mut m.inductance_h,
            "motor.current_limit_a" => &mut m.current_limit_a,
            "transmission.gear_ratio" => &mut self.transmission.gear_ratio,
            "transmission.pulley_radius_m" => &mut self.transmission.pulley_radius_m,
            "cart_encoder.pulses_per_rev" => &mut self.cart_encoder.pulses_per_rev,
            "cart_encoder.counts_per_rev" => &mut self.cart_encoder.counts_per_rev,
            "pendulum_encoder.pulses_per_rev" => &mut self.pendulum_encoder.pulses_per_rev,
            "pendulum_encoder.counts_per_rev" => &mut self.pendulum_encoder.counts_per_rev,
            "limit_switch.position_m" => &mut self.limit_switch.position_m,
            "limit_switch.actuation_travel_m" => &mut self.limit_switch.actuation_travel_m,
            "limit_switch.release_hysteresis_m" => &mut self.limit_switch.release_hysteresis_m,
            "track.length_m" => &mut self.track.length_m,
            "track.cart_width_m" => &mut self.track.cart_width_m,
            "control.period_s" => &mut self.control.period_s,
            "control.latency_s" => &mut self.control.latency_s,
            "control.velocity_window_samples" => &mut self.control.velocity_window_samples,
            "safety.kill_margin_m" => &mut s.kill_margin_m,
            "safety.kill_angle_rad" => &mut s.kill_angle_rad,
            "safety.catch_window_rad" => &mut s.catch_window_rad,
            "safety.still_band_rad" => &mut s.still_band_rad,
            "safety.still_samples" => &mut s.still_samples,
            "safety.still_interval_s" => &mut s.still_interval_s,
            "safety.homing_duty_counts" => &mut s.homing_duty_counts,
            "safety.jog_duty_counts" => &mut s.jog_duty_counts,
            "safety.jog_time_s" => &mut s.jog_time_s,
            _ => return None,
        })
    }
}
