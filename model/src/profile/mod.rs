//! The hardware profile (`rig.toml`): what a URDF cannot carry.
//!
//! Every numeric parameter is `{ value, tol, source [, note] }` so that each
//! value says where it came from and how well it is known; robustness
//! campaigns sample within `value ± tol`. Unknown keys, missing keys and
//! out-of-range values are errors naming the file, line and column.

use std::ops::Range;

use serde::Deserialize;
use serde_spanned::Spanned;

mod check;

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

    /// The default of an optional setting a profile leaves out: 0, exactly.
    pub fn zero_assumed() -> Param {
        Param::new(0.0, 0.0, Source::Assumed)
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

/// What the rig's controller commands, and so what its logs record as the
/// command: a signed PWM duty in counts, or a motor voltage that its board
/// turns into a duty on the supply (duty = V / supply × resolution).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
pub enum CommandUnit {
    #[default]
    #[serde(rename = "pwm-counts")]
    PwmCounts,
    #[serde(rename = "volts")]
    Volts,
}

impl CommandUnit {
    pub fn as_str(&self) -> &'static str {
        match self {
            CommandUnit::PwmCounts => "pwm-counts",
            CommandUnit::Volts => "volts",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Driver {
    /// Whether a LOW direction pin drives the cart toward +x.
    pub direction_low_is_positive_x: bool,
    /// What the rig's controller commands (default: PWM counts).
    #[serde(default)]
    pub command: CommandUnit,
    pub voltage_drop_v: Param,
    /// Counts the driver adds to the magnitude of every non-zero command
    /// toward +x (a dead-band compensation some drivers build in, e.g.
    /// pendule_pi's); default 0.
    #[serde(default = "Param::zero_assumed")]
    pub offset_positive_counts: Param,
    /// The same toward −x.
    #[serde(default = "Param::zero_assumed")]
    pub offset_negative_counts: Param,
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
    /// A constant force on the cart along +x, N, whatever the command: a
    /// slight tilt of the rails, a cable's pull, a driver's bias. Hand fits
    /// state it as a command offset (pendule_pi's u0: F = α·(u − u0), so
    /// this is −α·u0). Default 0.
    #[serde(default = "Param::zero_assumed")]
    pub bias_force_n: Param,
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
    /// Parameter key → the identification's standard error (same unit).
    #[serde(default)]
    pub standard_errors: std::collections::BTreeMap<String, Spanned<f64>>,
    /// Correlations of the identified values' errors: key → other key → ρ
    /// (each pair once; the campaign draws correlated values jointly).
    #[serde(default)]
    pub correlations: std::collections::BTreeMap<String, std::collections::BTreeMap<String, Spanned<f64>>>,
    /// Where each identified value came from: one entry per `replay
    /// identify` run whose values are still here.
    #[serde(default)]
    pub identified: Vec<Provenance>,
}

/// One identification's part of `[measured]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// The keys it wrote that `values` still holds.
    pub keys: Vec<String>,
    /// The logs.
    pub files: Vec<String>,
    /// The command, re-runnable from the repository root.
    pub command: String,
}

