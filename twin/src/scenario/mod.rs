//! Scenario files (TOML): what to simulate and what counts as a pass.
//!
//! ```toml
//! name = "balance from 5 degrees"
//! duration_s = 10.0
//! [initial]            # omitted fields are 0
//! theta_rad = 0.0872664626
//! [plant]
//! actuator = "motor"   # or "ideal-force"
//! friction = true
//! [controller]
//! kind = "lqr"         # "none" | "lqr" | "supervisor"
//! [sensors]
//! kind = "encoders"    # or "ideal"
//! [criteria]
//! must_not_be_killed = true
//! max_abs_theta_rad = 0.2
//! [expect]             # the outcome the suite holds it to
//! verdict = "pass"
//! killed = "none"
//! ```
//!
//! Every table and key is described on its struct below and in
//! docs/scenarios.md. Unknown keys are errors (a misspelt criterion must not be
//! silently ignored); errors name the file, line and column.

use std::collections::BTreeMap;
use std::path::PathBuf;

use controllers::design::SwingUpParams;
use serde::{Deserialize, Serialize};

pub use crate::driver::PwmModel;

mod check;
mod expect;

pub use check::ScenarioError;
pub use expect::{Expect, ExpectedKill, ExpectedVerdict};

/// The default scenario of `twin run`: the seed rig balancing from 5°, where
/// the seed firmware takes over from the user's hand.
pub const DEFAULT_SCENARIO: &str = include_str!("../../../scenarios/balance-5deg.toml");
pub const DEFAULT_SCENARIO_NAME: &str = "scenarios/balance-5deg.toml";

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub duration_s: f64,
    #[serde(default)]
    pub initial: Initial,
    #[serde(default)]
    pub plant: PlantSpec,
    #[serde(default)]
    pub controller: ControllerSpec,
    #[serde(default)]
    pub sensors: SensorSpec,
    #[serde(default, rename = "disturbance")]
    pub disturbances: Vec<Disturbance>,
    /// The scripted hand of the start-up sequence.
    #[serde(default)]
    pub hand: Option<HandSpec>,
    /// Rig values to change for this run, by key (`model::params::PARAMS`).
    #[serde(default)]
    pub overrides: BTreeMap<String, f64>,
    #[serde(default)]
    pub criteria: Criteria,
    /// The outcome the scenario states for itself (every shipped scenario
    /// does; `expect`'s module doc).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub expect: Option<Expect>,
    #[serde(default)]
    pub output: OutputSpec,
}

/// The initial state; omitted fields are 0. θ from the upright (θ = π hangs).
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Initial {
    #[serde(default)]
    pub theta_rad: f64,
    #[serde(default)]
    pub theta_dot_rad_s: f64,
    /// From the track centre.
    #[serde(default)]
    pub x_m: f64,
    #[serde(default)]
    pub x_dot_m_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ActuatorKind {
    /// The commanded force acts exactly (model checks).
    IdealForce,
    /// PWM duty → driver → DC motor → gear → pulley (the rig).
    #[default]
    Motor,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Engine {
    /// The rapier2d multibody world (the twin).
    #[default]
    Rapier,
    /// The analytic model integrated by RK4 (the reference).
    Analytic,
}

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSpec {
    #[serde(default)]
    pub actuator: ActuatorKind,
    /// Belt friction and pivot damping from the rig (false: none).
    #[serde(default = "yes")]
    pub friction: bool,
    /// Overrides the rig's gravity.
    #[serde(default)]
    pub gravity_m_s2: Option<f64>,
    /// Physics step; default: the twin's chosen accuracy (docs/fidelity.md).
    #[serde(default)]
    pub physics_dt_s: Option<f64>,
    /// rapier solver iterations; default as for the step.
    #[serde(default)]
    pub solver_iterations: Option<usize>,
    #[serde(default)]
    pub engine: Engine,
    /// The analytic engine's RK4 step (default: the converged reference,
    /// min(physics_dt_s / 40, 25 µs)); campaigns on the fast path use one
    /// RK4 step per physics step.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rk4_step_s: Option<f64>,
    /// How a written duty reaches the motor: its average over the PWM
    /// period (default) or the timer's pulse train.
    #[serde(default)]
    pub pwm: PwmModel,
}

fn yes() -> bool {
    true
}

impl Default for PlantSpec {
    fn default() -> Self {
        PlantSpec { actuator: ActuatorKind::Motor, friction: true, gravity_m_s2: None, physics_dt_s: None, solver_iterations: None, engine: Engine::Rapier, rk4_step_s: None, pwm: PwmModel::Average }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// No control: the motor is off.
    None,
    /// The LQR runs from t = 0, as if the supervisor had just caught the pendulum.
    #[default]
    Lqr,
    /// The full start-up sequence of the firmware's supervisor (with
    /// `swing_up = true`, the swing-up takes the place of the hand).
    Supervisor,
    /// The swing-up from t = 0, as if the start-up sequence had just zeroed
    /// θ hanging at the centre; the gains file's `[swing_up]`, then the LQR.
    SwingUp,
    /// The end of the start-up sequence without a swing-up, from t = 0: θ
    /// zeroed hanging at the centre, the motor off until a `[hand]` lifts
    /// the pendulum into the catch window, then the LQR (the catch from a
    /// hand without the 12 s of homing before it).
    WaitingLift,
}

impl ControllerKind {
    /// Its name in a scenario file.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Lqr => "lqr",
            Self::Supervisor => "supervisor",
            Self::SwingUp => "swing-up",
            Self::WaitingLift => "waiting-lift",
        }
    }

    /// It runs the supervisor's modes before balancing: it needs the rig's
    /// hardware, encoders and the motor.
    pub const fn starts_before_balancing(self) -> bool {
        matches!(self, Self::Supervisor | Self::SwingUp | Self::WaitingLift)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum EstimatorKind {
    /// The seed firmware's backward difference over 10 samples.
    #[default]
    BackwardDifference,
    /// The α-β-γ tracking filter of the controllers crate.
    Tracking,
}

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    #[serde(default)]
    pub kind: ControllerKind,
    /// Inline gains K for F = −K·(θ, θ̇, x − x_ref, ẋ).
    #[serde(default)]
    pub k: Option<[f64; 4]>,
    /// A gains file, relative to the scenario file.
    #[serde(default)]
    pub gains: Option<PathBuf>,
    /// Control period; default: the gains' design period, else the rig's.
    #[serde(default)]
    pub period_s: Option<f64>,
    /// Sampling-to-actuation delay added on top of the loop; default: the rig's.
    #[serde(default)]
    pub latency_s: Option<f64>,
    #[serde(default)]
    pub estimator: EstimatorKind,
    /// Cart set-point from the track centre.
    #[serde(default)]
    pub x_ref_m: f64,
    /// `kind = "supervisor"`: after the start-up sequence the firmware swings
    /// the pendulum up itself (the gains file's `[swing_up]`) instead of
    /// waiting for a hand.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub swing_up: bool,
    /// Inline swing-up parameters (the gains file's `[swing_up]` table's
    /// keys), which beat the gains file's; a campaign writes its runs so.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub swing_up_gains: Option<SwingUpParams>,
    /// Inline balancing additions (the gains file's `[balance.observer]`,
    /// `[balance.integral]`, `[balance.dead_band]` tables), which beat the gains file's
    /// when any is given; a campaign writes its runs so.
    #[serde(default, skip_serializing_if = "controllers::design::BalanceParams::is_empty")]
    pub balance: controllers::design::BalanceParams,
    /// The balancing law's numbers, a realisation of the design (never in
    /// its gains file): "float", the seed firmware's f32, or "integer", the
    /// same law folded per encoder count (`controllers::counts_law`).
    #[serde(default, skip_serializing_if = "ArithmeticKind::is_float")]
    pub arithmetic: ArithmeticKind,
    /// Caps the swing-up's duty for this run below its table's `max_duty`
    /// (PWM counts, 1 ..= the rig's cap): the swing-up at a lower cap.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub swing_up_max_duty: Option<u16>,
}

/// `[controller] arithmetic`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ArithmeticKind {
    #[default]
    Float,
    Integer,
}

impl ArithmeticKind {
    pub fn is_float(&self) -> bool {
        *self == Self::Float
    }

    /// The controller's own.
    pub fn law(self) -> controllers::Arithmetic {
        match self {
            Self::Float => controllers::Arithmetic::Float,
            Self::Integer => controllers::Arithmetic::Integer,
        }
    }

    pub fn of(law: controllers::Arithmetic) -> Self {
        match law {
            controllers::Arithmetic::Float => Self::Float,
            controllers::Arithmetic::Integer => Self::Integer,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SensorKind {
    /// The controller sees the true state (no quantisation, no estimator).
    Ideal,
    /// Quantised encoder counts and the limit switch, through the firmware's decoding and estimator.
    #[default]
    Encoders,
}

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SensorSpec {
    #[serde(default)]
    pub kind: SensorKind,
    /// Gaussian jitter on the pendulum angle before quantisation, rad (1σ).
    #[serde(default)]
    pub theta_noise_rad: f64,
    /// Gaussian jitter on the cart position before quantisation, m (1σ).
    #[serde(default)]
    pub x_noise_m: f64,
    /// Seed of the noise stream.
    #[serde(default)]
    pub seed: u64,
}

/// Something that happens to the rig from outside.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Disturbance {
    /// A constant force on the cart along +x for a while (a push).
    CartForce { start_s: f64, duration_s: f64, force_n: f64 },
    /// A horizontal impulse at the pendulum's centre of mass (a tap), along +x.
    PendulumImpulse { at_s: f64, impulse_n_s: f64 },
}

/// A hand that holds the hanging pendulum still, lifts it to upright and lets
/// go: a PD torque on the pendulum toward a scripted angle.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct HandSpec {
    /// The hand holds the pendulum hanging until the lift starts.
    pub lift_start_s: f64,
    /// Time to swing it from hanging to upright.
    pub lift_duration_s: f64,
    /// When the hand lets go: after the lift, or at or before
    /// `lift_start_s` for a hand that only steadies the hanging pendulum.
    pub release_s: f64,
    /// Which way it is lifted: +1 raises it through θ decreasing from π
    /// (bob passing +x), −1 through θ increasing from −π.
    #[serde(default = "plus_one")]
    pub direction: f64,
    /// Stiffness and damping of the hand's grip.
    #[serde(default = "hand_kp")]
    pub stiffness_n_m_rad: f64,
    #[serde(default = "hand_kd")]
    pub damping_n_m_s_rad: f64,
    /// Where, short of exactly upright, the lift ends (rad from upright).
    #[serde(default)]
    pub end_offset_rad: f64,
}

fn plus_one() -> f64 {
    1.0
}
/// The hand's grip unless a scenario says otherwise.
pub const HAND_STIFFNESS_N_M_RAD: f64 = 2.0;
pub const HAND_DAMPING_N_M_S_RAD: f64 = 0.1;

fn hand_kp() -> f64 {
    HAND_STIFFNESS_N_M_RAD
}
fn hand_kd() -> f64 {
    HAND_DAMPING_N_M_S_RAD
}

/// Pass criteria; each one absent is not checked.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Criteria {
    /// The run must reach the settle band within this time (from the start
    /// of balancing) and stay in it.
    #[serde(default)]
    pub settle_time_s: Option<f64>,
    /// Settle band on |θ|, rad (default 0.02).
    #[serde(default)]
    pub settle_band_theta_rad: Option<f64>,
    /// Settle band on |x − x_ref|, m (default 0.02).
    #[serde(default)]
    pub settle_band_x_m: Option<f64>,
    #[serde(default)]
    pub max_abs_x_m: Option<f64>,
    #[serde(default)]
    pub max_abs_theta_rad: Option<f64>,
    #[serde(default)]
    pub max_abs_force_n: Option<f64>,
    #[serde(default)]
    pub must_not_be_killed: Option<bool>,
    /// The run must end KILLED with this reason ("limit_switch", "track_end", "angle").
    #[serde(default)]
    pub must_be_killed: Option<String>,
    /// The run must reach RUNNING (the supervisor caught the pendulum) by this time.
    #[serde(default)]
    pub running_by_s: Option<f64>,
    /// The run must end balancing, caught at least this long before the end
    /// (no kill, no lost catch since).
    #[serde(default)]
    pub balanced_for_s: Option<f64>,
    /// max |x| over the whole run, swinging up included, m.
    #[serde(default)]
    pub max_track_used_m: Option<f64>,
    /// RMS of x − x_ref and of θ from 5 s after the latest catch to the
    /// end (the steady limit cycle; metrics::STEADY_FROM_CATCH_S) at most.
    #[serde(default)]
    pub max_steady_rms_x_m: Option<f64>,
    #[serde(default)]
    pub max_steady_rms_theta_rad: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// CSV row spacing; default: every physics step.
    #[serde(default)]
    pub csv_period_s: Option<f64>,
}

