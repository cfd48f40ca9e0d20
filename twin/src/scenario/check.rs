//! Reading a scenario file: serde for its shape (unknown keys are errors:
//! a misspelt criterion must not be silently ignored), then the ranges and
//! combinations below; every error names the file, line and column, found
//! through the toml crate's own key spans.

use std::path::{Path, PathBuf};

use model::error::TextPos;
use model::toml_place::key_span;

use super::{ControllerKind, Disturbance, Engine, Scenario, SensorKind};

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
        let text = model::text_file::read_bounded(path, model::text_file::MAX_TEXT_FILE_BYTES)
            .map_err(|e| ScenarioError { file: path.to_path_buf(), line: None, column: None, message: format!("cannot read: {e}") })?;
        Scenario::parse(path, &text)
    }

    pub fn parse(path: &Path, text: &str) -> Result<Scenario, ScenarioError> {
        let s: Scenario = toml::from_str(text).map_err(|e| {
            let pos = e.span().map(|sp| TextPos::of_offset(text, sp.start));
            ScenarioError { file: path.to_path_buf(), line: pos.map(|p| p.line), column: pos.map(|p| p.column), message: e.message().trim().to_string() }
        })?;
        s.validate().map_err(|(key, message)| {
            // Point at the key where the text has it.
            let segments: Vec<&str> = key.split('.').collect();
            let pos = key_span(text, &segments).map(|sp| TextPos::of_offset(text, sp.start));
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
        if let Some(h) = self.plant.rk4_step_s {
            if !(finite_pos(h) && h <= 0.01) {
                return bad("plant.rk4_step_s", format!("{h}: expected a step in (0, 0.01] s"));
            }
            if self.plant.engine != Engine::Analytic {
                return bad("plant.rk4_step_s", "the RK4 step applies to engine = \"analytic\" only".to_string());
            }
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
        if c.kind.starts_before_balancing() && self.sensors.kind == SensorKind::Ideal {
            return bad("sensors.kind", "the supervisor needs encoders and the limit switch: expected \"encoders\"".to_string());
        }
        if !c.arithmetic.is_float() && (c.kind == ControllerKind::None || self.sensors.kind == SensorKind::Ideal) {
            // The ideal board runs the f32 law on the true state: an
            // integer law there would be a setting nothing reads.
            return bad("controller.arithmetic", "the integer law runs on the firmware's encoder counts: expected sensors.kind = \"encoders\" and a controller".to_string());
        }
        if c.kind == ControllerKind::WaitingLift && self.hand.is_none() {
            return bad("hand", "kind = \"waiting-lift\" waits for a hand to lift the pendulum: expected a [hand] table".to_string());
        }
        if c.swing_up && c.kind != ControllerKind::Supervisor {
            return bad("controller.swing_up", "only with kind = \"supervisor\" (the start-up sequence, then the swing-up); kind = \"swing-up\" swings up from t = 0".to_string());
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
                return bad(&format!("disturbance.{n}"), "expected times ≥ 0, a duration > 0 and finite magnitudes".to_string());
            }
        }
        if let Some(h) = &self.hand {
            // It lets go after the lift, or before it starts (a hand that
            // only steadies the hanging pendulum, e.g. for a swing-up).
            let lets_go = h.release_s >= h.lift_start_s + h.lift_duration_s || (h.release_s >= 0.0 && h.release_s <= h.lift_start_s);
            let ok = h.lift_start_s >= 0.0 && finite_pos(h.lift_duration_s) && lets_go
                && (h.direction == 1.0 || h.direction == -1.0) && finite_pos(h.stiffness_n_m_rad) && h.damping_n_m_s_rad >= 0.0
                && h.end_offset_rad.is_finite();
            if !ok {
                return bad("hand", "expected lift_start_s ≥ 0, lift_duration_s > 0, release_s ≥ lift end (or ≤ lift_start_s: no lift), direction ±1, stiffness > 0, damping ≥ 0".to_string());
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
            ("criteria.balanced_for_s", cr.balanced_for_s),
            ("criteria.max_track_used_m", cr.max_track_used_m),
            ("criteria.max_steady_rms_x_m", cr.max_steady_rms_x_m),
            ("criteria.max_steady_rms_theta_rad", cr.max_steady_rms_theta_rad),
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

