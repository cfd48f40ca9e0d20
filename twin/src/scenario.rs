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
//! ```
//!
//! Every table and key is described on its struct below and in
//! docs/scenarios.md. Unknown keys are errors (a misspelt criterion must not be
//! silently ignored); errors name the file, line and column.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// The default scenario of `twin run`: the seed rig balancing from 5°, where
/// the seed firmware takes over from the user's hand.
pub const DEFAULT_SCENARIO: &str = include_str!("../../scenarios/balance-5deg.toml");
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
    /// Rig values to change for this run, by name (see [`crate::overrides`]).
    #[serde(default)]
    pub overrides: BTreeMap<String, f64>,
    #[serde(default)]
    pub criteria: Criteria,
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
}

fn yes() -> bool {
    true
}

impl Default for PlantSpec {
    fn default() -> Self {
        PlantSpec { actuator: ActuatorKind::Motor, friction: true, gravity_m_s2: None, physics_dt_s: None, solver_iterations: None, engine: Engine::Rapier }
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
    /// The full start-up sequence of the firmware's supervisor.
    Supervisor,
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
    /// When the hand lets go.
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
fn hand_kp() -> f64 {
    2.0
}
fn hand_kd() -> f64 {
    0.1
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
}

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// CSV row spacing; default: every physics step.
    #[serde(default)]
    pub csv_period_s: Option<f64>,
}

/// A scenario that failed to load.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioError {
    pub file: PathBuf,
    pub line: Option<usize>,
    pub column: Option<usize>,
    pub message: String,
}

impl std::fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (self.line, self.column) {
            (Some(l), Some(c)) => write!(f, "{}:{l}:{c}: {}", self.file.display(), self.message),
            _ => write!(f, "{}: {}", self.file.display(), self.message),
        }
    }
}

impl std::error::Error for ScenarioError {}

impl Scenario {
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ScenarioError { file: path.to_path_buf(), line: None, column: None, message: format!("cannot read: {e}") })?;
        Scenario::parse(path, &text)
    }

    pub fn parse(path: &Path, text: &str) -> Result<Scenario, ScenarioError> {
        let s: Scenario = toml::from_str(text).map_err(|e| {
            let pos = e.span().map(|sp| model::error::TextPos::of_offset(text, sp.start));
            ScenarioError { file: path.to_path_buf(), line: pos.map(|p| p.line), column: pos.map(|p| p.column), message: e.message().trim().to_string() }
        })?;
        s.validate().map_err(|(key, message)| {
            // Point at the key's line when the text has it.
            let pos = find_key(text, &key).map(|off| model::error::TextPos::of_offset(text, off));
            ScenarioError { file: path.to_path_buf(), line: pos.map(|p| p.line), column: pos.map(|p| p.column), message: format!("`{key}`: {message}") }
        })?;
        Ok(s)
    }

    fn validate(&self) -> Result<(), (String, String)> {
        let bad = |k: &str, m: String| Err((k.to_string(), m));
        let finite_pos = |v: f64| v.is_finite() && v > 0.0;
        if !finite_pos(self.duration_s) || self.duration_s > 3600.0 {
            return bad("duration_s", format!("{}: expected a duration in (0, 3600] s", self.duration_s));
        }
        let i = &self.initial;
        for (k, v) in [("initial.theta_rad", i.theta_rad), ("initial.theta_dot_rad_s", i.theta_dot_rad_s), ("initial.x_m", i.x_m), ("initial.x_dot_m_s", i.x_dot_m_s)] {
            if !v.is_finite() {
                return bad(k, format!("{v}: expected a finite number"));
            }
        }
        if let Some(g) = self.plant.gravity_m_s2
            && !finite_pos(g)
        {
            return bad("plant.gravity_m_s2", format!("{g}: expected gravity > 0"));
        }
        if let Some(h) = self.plant.physics_dt_s
            && !(finite_pos(h) && h <= 0.01)
        {
            return bad("plant.physics_dt_s", format!("{h}: expected a step in (0, 0.01] s"));
        }
        if let Some(n) = self.plant.solver_iterations
            && !(1..=64).contains(&n)
        {
            return bad("plant.solver_iterations", format!("{n}: expected 1 to 64"));
        }
        let c = &self.controller;
        if let Some(k) = c.k
            && k.iter().any(|v| !v.is_finite())
        {
            return bad("controller.k", "expected four finite gains".to_string());
        }
        if c.k.is_some() && c.gains.is_some() {
            return bad("controller.gains", "give either inline `k` or a `gains` file, not both".to_string());
        }
        if let Some(t) = c.period_s
            && !(finite_pos(t) && t <= 0.1)
        {
            return bad("controller.period_s", format!("{t}: expected a period in (0, 0.1] s"));
        }
        if let Some(l) = c.latency_s
            && !(l.is_finite() && l >= 0.0)
        {
            return bad("controller.latency_s", format!("{l}: expected a latency ≥ 0 s"));
        }
        if !c.x_ref_m.is_finite() {
            return bad("controller.x_ref_m", "expected a finite set-point".to_string());
        }
        if c.kind == ControllerKind::Supervisor && self.sensors.kind == SensorKind::Ideal {
            return bad("sensors.kind", "the supervisor needs encoders and the limit switch: expected \"encoders\"".to_string());
        }
        for (k, v) in [("sensors.theta_noise_rad", self.sensors.theta_noise_rad), ("sensors.x_noise_m", self.sensors.x_noise_m)] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(k, format!("{v}: expected a standard deviation ≥ 0"));
            }
        }
        for (n, d) in self.disturbances.iter().enumerate() {
            let ok = match d {
                Disturbance::CartForce { start_s, duration_s, force_n } => {
                    start_s.is_finite() && *start_s >= 0.0 && finite_pos(*duration_s) && force_n.is_finite()
                }
                Disturbance::PendulumImpulse { at_s, impulse_n_s } => at_s.is_finite() && *at_s >= 0.0 && impulse_n_s.is_finite(),
            };
            if !ok {
                return bad("disturbance", format!("disturbance #{}: expected times ≥ 0, a duration > 0 and finite magnitudes", n + 1));
            }
        }
        if let Some(h) = &self.hand {
            let ok = h.lift_start_s >= 0.0 && finite_pos(h.lift_duration_s) && h.release_s >= h.lift_start_s + h.lift_duration_s
                && (h.direction == 1.0 || h.direction == -1.0) && finite_pos(h.stiffness_n_m_rad) && h.damping_n_m_s_rad >= 0.0
                && h.end_offset_rad.is_finite();
            if !ok {
                return bad("hand", "expected lift_start_s ≥ 0, lift_duration_s > 0, release_s ≥ lift end, direction ±1, stiffness > 0, damping ≥ 0".to_string());
            }
        }
        for (k, v) in &self.overrides {
            if !v.is_finite() {
                return bad(&format!("overrides.{k}"), format!("{v}: expected a finite number"));
            }
        }
        let cr = &self.criteria;
        for (k, v) in [
            ("criteria.settle_time_s", cr.settle_time_s),
            ("criteria.settle_band_theta_rad", cr.settle_band_theta_rad),
            ("criteria.settle_band_x_m", cr.settle_band_x_m),
            ("criteria.max_abs_x_m", cr.max_abs_x_m),
            ("criteria.max_abs_theta_rad", cr.max_abs_theta_rad),
            ("criteria.max_abs_force_n", cr.max_abs_force_n),
            ("criteria.running_by_s", cr.running_by_s),
        ] {
            if let Some(v) = v
                && !finite_pos(v)
            {
                return bad(k, format!("{v}: expected a positive number"));
            }
        }
        if let Some(r) = &cr.must_be_killed
            && !["limit_switch", "track_end", "angle"].contains(&r.as_str())
        {
            return bad("criteria.must_be_killed", format!("\"{r}\": expected \"limit_switch\", \"track_end\" or \"angle\""));
        }
        if cr.must_be_killed.is_some() && cr.must_not_be_killed == Some(true) {
            return bad("criteria.must_be_killed", "contradicts must_not_be_killed = true".to_string());
        }
        if let Some(p) = self.output.csv_period_s
            && !finite_pos(p)
        {
            return bad("output.csv_period_s", format!("{p}: expected a period > 0 s"));
        }
        Ok(())
    }

    /// The scenario's gains file path, resolved against the scenario's folder.
    pub fn gains_path(&self, scenario_file: &Path) -> Option<PathBuf> {
        let g = self.controller.gains.as_ref()?;
        Some(if g.is_absolute() { g.clone() } else { scenario_file.parent().unwrap_or(Path::new(".")).join(g) })
    }
}

/// Byte offset of `a.b.c`'s last segment as a key in the text, for error
/// positions: inside the table `[a.b]` when the text has it (two tables may
/// both have a `kind`), else the first line with that key.
fn find_key(text: &str, dotted: &str) -> Option<usize> {
    let (table, key) = match dotted.rsplit_once('.') {
        Some((t, k)) => (t, k),
        None => ("", dotted),
    };
    let is_key = |t: &str| t.starts_with(key) && t[key.len()..].trim_start().starts_with('=');
    let is_header = |t: &str| t.starts_with(&format!("[{key}]")) || t.starts_with(&format!("[[{key}]]"));
    let mut current = String::new();
    let mut offset = 0;
    let mut anywhere = None;
    for line in text.split_inclusive('\n') {
        let t = line.trim_start();
        let at = offset + (line.len() - t.len());
        if let Some(h) = t.strip_prefix('[') {
            let name = h.trim_start_matches('[').split(']').next().unwrap_or("").trim();
            // A table header, not a line of a multi-line array.
            if !name.is_empty() && name.chars().all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c)) {
                current = name.to_string();
            }
        }
        if is_key(t) || is_header(t) {
            if is_header(t) || current == table {
                return Some(at);
            }
            anywhere.get_or_insert(at);
        }
        offset += line.len();
    }
    anywhere
}
