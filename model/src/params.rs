//! The one table of a rig's numeric parameters.
//!
//! Every key a user can write — in `rig.toml`, in a scenario's
//! `[overrides]`, in `[measured]` — and every value a validation campaign
//! samples is a row of [`PARAMS`]: its key, the rule its value obeys, where
//! it lives (the URDF, with its tolerance in `[urdf_tolerances]`, or a
//! `rig.toml` parameter) and whether a campaign samples it. The profile's
//! checks, [`crate::Rig::overridden`], [`crate::Rig::nominal_and_tol`], the
//! `[measured]` check and the campaign all read this table, so a new
//! parameter is one new row (plus its field in the profile's structs).
//!
//! The rows are in `rig.toml`'s order, URDF values first; a campaign draws
//! the sampled ones in this order, so moving a row changes every campaign's
//! samples.

use crate::profile::{HardwareProfile, Param, Tolerance, UrdfTolerances};
use crate::urdf::Mechanics;

/// What a parameter's value must satisfy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rule {
    /// > 0 (in rig.toml also still > 0 anywhere within the tolerance).
    Positive,
    /// ≥ 0.
    NonNegative,
    /// A whole number ≥ 1 (in rig.toml with no tolerance).
    Count,
    /// A whole number ≥ 0 (in rig.toml with no tolerance).
    WholeNonNegative,
    /// Any finite value.
    Finite,
}

impl Rule {
    /// A value that may be negative (a bias force): optimisers and
    /// samplers must not keep it positive.
    pub fn signed(self) -> bool {
        self == Rule::Finite
    }

    /// `None` when `v` obeys the rule, else what was expected.
    pub fn expected(self, v: f64) -> Option<&'static str> {
        let whole = v.fract() == 0.0;
        let ok = v.is_finite()
            && match self {
                Rule::Positive => v > 0.0,
                Rule::NonNegative => v >= 0.0,
                Rule::Count => whole && v >= 1.0,
                Rule::WholeNonNegative => whole && v >= 0.0,
                Rule::Finite => true,
            };
        if ok {
            return None;
        }
        Some(match self {
            Rule::Positive => "a value > 0",
            Rule::NonNegative => "a value ≥ 0",
            Rule::Count => "a whole number ≥ 1",
            Rule::WholeNonNegative => "a whole number ≥ 0",
            Rule::Finite => "a finite number",
        })
    }
}

/// Whether a validation campaign draws the parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sampling {
    /// Held at its value.
    Fixed,
    /// Uniform within value ± tol (never below 0).
    Uniform,
    /// Drawn together with the named key: the same relative deviation from
    /// its nominal value (the back-EMF and torque constants of one motor
    /// move together; equal in SI for an ideal motor, published apart for
    /// some rigs).
    SameAs(&'static str),
}

/// Where a parameter's value lives.
#[derive(Clone, Copy)]
pub enum Place {
    /// In the URDF (the typed [`Mechanics`]), with its tolerance in
    /// `[urdf_tolerances]` under the same key.
    Urdf { value: fn(&Mechanics) -> Option<f64>, set: fn(&mut Mechanics, f64), tol: fn(&UrdfTolerances) -> &Tolerance, tol_mut: fn(&mut UrdfTolerances) -> &mut Tolerance },
    /// A `rig.toml` parameter `{ value, tol, source }`.
    Profile { param: fn(&HardwareProfile) -> &Param, param_mut: fn(&mut HardwareProfile) -> &mut Param },
    /// Gravity: the rig's own value (a bare URDF has one too), written in
    /// rig.toml as `environment.gravity_m_s2`.
    Gravity,
}

/// One row of the table.
#[derive(Clone, Copy)]
pub struct ParamDef {
    /// As written in overrides and `[measured]`: a URDF value by name
    /// (`cart_mass_kg`), a rig.toml parameter by its dotted path
    /// (`motor.resistance_ohm`).
    pub key: &'static str,
    /// Another accepted spelling of the key.
    pub alias: Option<&'static str>,
    pub rule: Rule,
    pub sampling: Sampling,
    pub place: Place,
}

impl std::fmt::Debug for ParamDef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ParamDef").field("key", &self.key).field("rule", &self.rule).field("sampling", &self.sampling).finish()
    }
}

/// The keys drawn with one of `keys` (`Sampling::SameAs`) that are not in
/// `keys` themselves: what moves with a fitted or overridden value (the
/// back-EMF constant with the torque constant).
pub fn followers_of(keys: &[&str]) -> Vec<&'static str> {
    PARAMS.iter().filter(|d| matches!(d.sampling, Sampling::SameAs(l) if keys.contains(&l)) && !keys.contains(&d.key)).map(|d| d.key).collect()
}

impl ParamDef {
    pub fn is_urdf(&self) -> bool {
        matches!(self.place, Place::Urdf { .. })
    }

    /// The key under which the parameter's tolerance (URDF values) or
    /// whole entry (rig.toml values) is written in rig.toml.
    pub fn profile_key(&self) -> String {
        match self.place {
            Place::Urdf { .. } => format!("urdf_tolerances.{}", self.key),
            Place::Profile { .. } | Place::Gravity => self.key.to_string(),
        }
    }

    /// The rig.toml entry of a parameter that has one (`None` for URDF values).
    pub fn profile_param<'a>(&self, h: &'a HardwareProfile) -> Option<&'a Param> {
        match self.place {
            Place::Profile { param, .. } => Some(param(h)),
            Place::Gravity => Some(&h.environment.gravity_m_s2),
            Place::Urdf { .. } => None,
        }
    }

    pub fn profile_param_mut<'a>(&self, h: &'a mut HardwareProfile) -> Option<&'a mut Param> {
        match self.place {
            Place::Profile { param_mut, .. } => Some(param_mut(h)),
            Place::Gravity => Some(&mut h.environment.gravity_m_s2),
            Place::Urdf { .. } => None,
        }
    }

    pub fn answers_to(&self, key: &str) -> bool {
        self.key == key || self.alias == Some(key)
    }
}

macro_rules! urdf {
    ($key:literal, $field:ident, $rule:ident, $sampling:expr) => {
        ParamDef {
            key: $key,
            alias: None,
            rule: Rule::$rule,
            sampling: $sampling,
            place: Place::Urdf { value: |m| Some(m.$field), set: |m, v| m.$field = v, tol: |t| &t.$field, tol_mut: |t| &mut t.$field },
        }
    };
}

macro_rules! profile {
    ($key:literal, $table:ident . $field:ident, $rule:ident, $sampling:expr) => {
        ParamDef {
            key: $key,
            alias: None,
            rule: Rule::$rule,
            sampling: $sampling,
            place: Place::Profile { param: |h| &h.$table.$field, param_mut: |h| &mut h.$table.$field },
        }
    };
}

use Sampling::{Fixed, SameAs, Uniform};

/// Every numeric parameter of a rig (see the module docs).
pub static PARAMS: &[ParamDef] = &[
    urdf!("cart_mass_kg", cart_mass_kg, Positive, Uniform),
    urdf!("pendulum_mass_kg", pendulum_mass_kg, Positive, Uniform),
    urdf!("com_distance_m", com_distance_m, Positive, Uniform),
    urdf!("inertia_com_kg_m2", inertia_com_kg_m2, NonNegative, Uniform),
    urdf!("cart_coulomb_n", cart_coulomb_n, NonNegative, Uniform),
    urdf!("cart_viscous_n_s_m", cart_viscous_n_s_m, NonNegative, Uniform),
    urdf!("pivot_damping_n_m_s_rad", pivot_damping_n_m_s_rad, NonNegative, Uniform),
    ParamDef {
        key: "effort_limit_n",
        alias: None,
        rule: Rule::Positive,
        sampling: Fixed,
        place: Place::Urdf { value: |m| m.effort_limit_n, set: |m, v| m.effort_limit_n = Some(v), tol: |t| &t.effort_limit_n, tol_mut: |t| &mut t.effort_limit_n },
    },
    ParamDef { key: "environment.gravity_m_s2", alias: Some("gravity_m_s2"), rule: Rule::Positive, sampling: Uniform, place: Place::Gravity },
    profile!("supply.voltage_v", supply.voltage_v, Positive, Uniform),
    profile!("pwm.resolution_counts", pwm.resolution_counts, Count, Fixed),
    profile!("pwm.duty_cap_counts", pwm.duty_cap_counts, Count, Fixed),
    profile!("pwm.frequency_hz", pwm.frequency_hz, Positive, Fixed),
    profile!("driver.voltage_drop_v", driver.voltage_drop_v, NonNegative, Uniform),
    profile!("driver.offset_positive_counts", driver.offset_positive_counts, WholeNonNegative, Fixed),
    profile!("driver.offset_negative_counts", driver.offset_negative_counts, WholeNonNegative, Fixed),
    profile!("motor.torque_constant_n_m_a", motor.torque_constant_n_m_a, Positive, Uniform),
    profile!("motor.back_emf_v_s_rad", motor.back_emf_v_s_rad, Positive, SameAs("motor.torque_constant_n_m_a")),
    profile!("motor.resistance_ohm", motor.resistance_ohm, Positive, Uniform),
    profile!("motor.rotor_inertia_kg_m2", motor.rotor_inertia_kg_m2, NonNegative, Uniform),
    profile!("motor.inductance_h", motor.inductance_h, NonNegative, Uniform),
    profile!("motor.current_limit_a", motor.current_limit_a, NonNegative, Fixed),
    profile!("transmission.gear_ratio", transmission.gear_ratio, Positive, Fixed),
    profile!("transmission.pulley_radius_m", transmission.pulley_radius_m, Positive, Uniform),
    profile!("cart_encoder.pulses_per_rev", cart_encoder.pulses_per_rev, Count, Fixed),
    profile!("cart_encoder.counts_per_rev", cart_encoder.counts_per_rev, Count, Fixed),
    profile!("pendulum_encoder.pulses_per_rev", pendulum_encoder.pulses_per_rev, Count, Fixed),
    profile!("pendulum_encoder.counts_per_rev", pendulum_encoder.counts_per_rev, Count, Fixed),
    profile!("limit_switch.position_m", limit_switch.position_m, Finite, Fixed),
    profile!("limit_switch.actuation_travel_m", limit_switch.actuation_travel_m, NonNegative, Fixed),
    profile!("limit_switch.release_hysteresis_m", limit_switch.release_hysteresis_m, NonNegative, Fixed),
    profile!("track.length_m", track.length_m, Positive, Fixed),
    profile!("track.cart_width_m", track.cart_width_m, Positive, Fixed),
    // Fixed unless identified (a campaign then draws it with the other
    // identified values): most rigs have none, and their campaigns' draws
    // stay as they were.
    profile!("track.bias_force_n", track.bias_force_n, Finite, Fixed),
    profile!("control.period_s", control.period_s, Positive, Fixed),
    profile!("control.latency_s", control.latency_s, NonNegative, Fixed),
    profile!("control.velocity_window_samples", control.velocity_window_samples, Count, Fixed),
    profile!("safety.kill_margin_m", safety.kill_margin_m, NonNegative, Fixed),
    profile!("safety.kill_angle_rad", safety.kill_angle_rad, Positive, Fixed),
    profile!("safety.catch_window_rad", safety.catch_window_rad, Positive, Fixed),
    profile!("safety.still_band_rad", safety.still_band_rad, Positive, Fixed),
    profile!("safety.still_samples", safety.still_samples, Count, Fixed),
    profile!("safety.still_interval_s", safety.still_interval_s, Positive, Fixed),
    profile!("safety.homing_duty_counts", safety.homing_duty_counts, WholeNonNegative, Fixed),
    profile!("safety.jog_duty_counts", safety.jog_duty_counts, WholeNonNegative, Fixed),
    profile!("safety.jog_time_s", safety.jog_time_s, NonNegative, Fixed),
];

/// The row for `key` (or its alias).
pub fn find(key: &str) -> Option<&'static ParamDef> {
    PARAMS.iter().find(|d| d.answers_to(key))
}

/// Every key, for "expected one of" messages.
pub fn known_keys() -> String {
    PARAMS.iter().map(|d| d.key).collect::<Vec<_>>().join(", ")
}

/// The keys a bare URDF has (no rig.toml): its own values and gravity.
pub fn urdf_keys() -> String {
    PARAMS.iter().filter(|d| !matches!(d.place, Place::Profile { .. })).map(|d| d.key).collect::<Vec<_>>().join(", ")
}
