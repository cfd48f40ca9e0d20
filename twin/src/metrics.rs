//! What a run did, reduced as it goes (no trace kept) by an [`Observer`]
//! of its samples, and the verdict of a scenario's pass criteria on it.

use serde::Serialize;

use crate::motion::wrap_angle;
use crate::scenario::Criteria;
use crate::sample::{Observer, Sample};

/// Default settle bands when a scenario gives none.
pub const DEFAULT_SETTLE_BAND_THETA_RAD: f64 = 0.02;
pub const DEFAULT_SETTLE_BAND_X_M: f64 = 0.02;

/// The steady-state window starts this long after the latest catch: the
/// catch's transient (from 5° in the default scenario) is over by then, and
/// what is left is the limit cycle the user sees on the rig.
pub const STEADY_FROM_CATCH_S: f64 = 5.0;

/// Running figures over the balancing window: from the moment the controller
/// balances (t = 0 for `lqr`, the catch for `supervisor`) to the end or the kill.
#[derive(Debug, Clone, Serialize)]
pub struct Metrics {
    band_theta_rad: f64,
    band_x_m: f64,
    x_ref_m: f64,
    /// When balancing started, s.
    pub balancing_from_s: Option<f64>,
    /// When the controller was killed and why.
    pub killed_at_s: Option<f64>,
    pub kill_reason: Option<String>,
    pub max_abs_x_m: f64,
    pub max_abs_theta_rad: f64,
    pub max_abs_force_n: f64,
    /// Last time the state was outside the settle band (while balancing).
    last_outside_s: Option<f64>,
    /// Time with |duty| at the cap, s.
    pub saturated_s: f64,
    pub balancing_s: f64,
    pub samples: u64,
    pub end_s: f64,
    pub final_theta_rad: f64,
    pub final_x_m: f64,
    /// max |x| over the whole run up to the kill, swinging up included.
    pub track_used_m: f64,
    /// How many times balancing started (a swing-up that loses its catch
    /// catches again).
    pub catches: u32,
    /// When the latest catch was (the start of balancing for `lqr`).
    pub last_catch_s: Option<f64>,
    /// Time at the duty cap while swinging up, s.
    pub swing_saturated_s: f64,
    /// ∫x², ∫θ² and the time over the steady window (from
    /// [`STEADY_FROM_CATCH_S`] after the latest catch), restarted by a catch.
    steady_x2: f64,
    steady_theta2: f64,
    steady_s: f64,
    was_balancing: bool,
}

impl Metrics {
    pub fn new(criteria: &Criteria, x_ref_m: f64) -> Metrics {
        Metrics {
            band_theta_rad: criteria.settle_band_theta_rad.unwrap_or(DEFAULT_SETTLE_BAND_THETA_RAD),
            band_x_m: criteria.settle_band_x_m.unwrap_or(DEFAULT_SETTLE_BAND_X_M),
            x_ref_m,
            balancing_from_s: None,
            killed_at_s: None,
            kill_reason: None,
            max_abs_x_m: 0.0,
            max_abs_theta_rad: 0.0,
            max_abs_force_n: 0.0,
            last_outside_s: None,
            saturated_s: 0.0,
            balancing_s: 0.0,
            samples: 0,
            end_s: 0.0,
            final_theta_rad: 0.0,
            final_x_m: 0.0,
            track_used_m: 0.0,
            catches: 0,
            last_catch_s: None,
            swing_saturated_s: 0.0,
            steady_x2: 0.0,
            steady_theta2: 0.0,
            steady_s: 0.0,
            was_balancing: false,
        }
    }

    /// Take one physics step's sample, θ wrapped into (−π, π].
    fn observe(&mut self, s: &Sample) {
        let dt_s = s.dt_s;
        let theta = wrap_angle(s.state.theta_rad);
        self.samples += 1;
        self.end_s = s.t_s;
        self.final_theta_rad = theta;
        self.final_x_m = s.state.x_m;
        if self.killed_at_s.is_none() && s.balancing && self.balancing_from_s.is_none() {
            self.balancing_from_s = Some(s.t_s - dt_s);
        }
        if let Some(reason) = s.kill_reason
            && self.killed_at_s.is_none()
        {
            self.killed_at_s = Some(s.t_s);
            self.kill_reason = Some(reason.to_string());
        }
        if self.killed_at_s.is_none() {
            self.track_used_m = self.track_used_m.max(s.state.x_m.abs());
            if s.balancing && !self.was_balancing {
                self.catches += 1;
                self.last_catch_s = Some(s.t_s - dt_s);
                (self.steady_x2, self.steady_theta2, self.steady_s) = (0.0, 0.0, 0.0);
            }
            self.was_balancing = s.balancing;
            if !s.balancing && s.saturated {
                self.swing_saturated_s += dt_s;
            }
        }
        if !s.balancing || self.killed_at_s.is_some() {
            return;
        }
        self.balancing_s += dt_s;
        let st = &s.state;
        self.max_abs_x_m = self.max_abs_x_m.max(st.x_m.abs());
        self.max_abs_theta_rad = self.max_abs_theta_rad.max(theta.abs());
        self.max_abs_force_n = self.max_abs_force_n.max(s.force_n.abs());
        if s.saturated {
            self.saturated_s += dt_s;
        }
        if self.last_catch_s.is_some_and(|c| s.t_s - dt_s >= c + STEADY_FROM_CATCH_S - 1e-9) {
            let dx = st.x_m - self.x_ref_m;
            self.steady_x2 += dx * dx * dt_s;
            self.steady_theta2 += theta * theta * dt_s;
            self.steady_s += dt_s;
        }
        if theta.abs() > self.band_theta_rad || (st.x_m - self.x_ref_m).abs() > self.band_x_m {
            self.last_outside_s = Some(s.t_s);
        }
    }

    /// How long the run balanced after its latest catch without a kill or
    /// a lost catch, up to the end; 0 if it is not balancing at the end.
    pub fn balanced_to_end_s(&self) -> f64 {
        match (self.last_catch_s, self.killed_at_s) {
            (Some(t), None) if self.was_balancing => self.end_s - t,
            _ => 0.0,
        }
    }

    /// RMS of x − x_ref over the steady window, m; `None` when the run
    /// never balanced that long after its latest catch or was killed.
    pub fn steady_rms_x_m(&self) -> Option<f64> {
        (self.steady_s > 0.0 && self.killed_at_s.is_none()).then(|| (self.steady_x2 / self.steady_s).sqrt())
    }

    /// RMS of θ over the steady window, rad (see [`Metrics::steady_rms_x_m`]).
    pub fn steady_rms_theta_rad(&self) -> Option<f64> {
        (self.steady_s > 0.0 && self.killed_at_s.is_none()).then(|| (self.steady_theta2 / self.steady_s).sqrt())
    }

    /// The steady window's length, s.
    pub fn steady_s(&self) -> f64 {
        self.steady_s
    }

    /// Time from the start of balancing until the state entered the settle
    /// band for good; `None` if it never did (or was killed, or never balanced).
    pub fn settle_time_s(&self) -> Option<f64> {
        let start = self.balancing_from_s?;
        if self.killed_at_s.is_some() {
            return None;
        }
        match self.last_outside_s {
            None => Some(0.0),
            // Outside at the very end: not settled.
            Some(t) if t >= self.end_s => None,
            Some(t) => Some(t - start),
        }
    }
}

/// The metrics are an observer of the run like any other.
impl Observer for Metrics {
    fn sample(&mut self, s: &Sample) {
        self.observe(s);
    }
}

/// One criterion's outcome.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct CriterionResult {
    pub name: String,
    pub pass: bool,
    /// What the run gave (a number, a reason, or null).
    pub value: serde_json::Value,
    /// What the criterion asks for.
    pub limit: serde_json::Value,
}

/// Check a scenario's criteria against a finished run's metrics.
pub fn evaluate(c: &Criteria, m: &Metrics) -> Vec<CriterionResult> {
    use serde_json::json;
    let mut out = Vec::new();
    let mut push = |name: &str, pass: bool, value: serde_json::Value, limit: serde_json::Value| {
        out.push(CriterionResult { name: name.to_string(), pass, value, limit });
    };
    if let Some(limit) = c.settle_time_s {
        let st = m.settle_time_s();
        push("settle_time_s", st.is_some_and(|t| t <= limit), json!(st), json!(limit));
    }
    // Maxima only mean something if the controller balanced at all.
    let balanced = m.balancing_from_s.is_some();
    if let Some(limit) = c.max_abs_x_m {
        push("max_abs_x_m", balanced && m.max_abs_x_m <= limit, json!(m.max_abs_x_m), json!(limit));
    }
    if let Some(limit) = c.max_abs_theta_rad {
        push("max_abs_theta_rad", balanced && m.max_abs_theta_rad <= limit, json!(m.max_abs_theta_rad), json!(limit));
    }
    if let Some(limit) = c.max_abs_force_n {
        push("max_abs_force_n", balanced && m.max_abs_force_n <= limit, json!(m.max_abs_force_n), json!(limit));
    }
    if c.must_not_be_killed == Some(true) {
        push("must_not_be_killed", m.killed_at_s.is_none(), json!(m.kill_reason), json!(null));
    }
    if let Some(reason) = &c.must_be_killed {
        push("must_be_killed", m.kill_reason.as_deref() == Some(reason.as_str()), json!(m.kill_reason), json!(reason));
    }
    if let Some(limit) = c.running_by_s {
        push("running_by_s", m.balancing_from_s.is_some_and(|t| t <= limit), json!(m.balancing_from_s), json!(limit));
    }
    if let Some(limit) = c.balanced_for_s {
        let held = m.balanced_to_end_s();
        push("balanced_for_s", held >= limit, json!(held), json!(limit));
    }
    if let Some(limit) = c.max_track_used_m {
        push("max_track_used_m", m.track_used_m <= limit, json!(m.track_used_m), json!(limit));
    }
    // No steady window (killed, or not balanced that long): failed.
    if let Some(limit) = c.max_steady_rms_x_m {
        let v = m.steady_rms_x_m();
        push("max_steady_rms_x_m", v.is_some_and(|v| v <= limit), json!(v), json!(limit));
    }
    if let Some(limit) = c.max_steady_rms_theta_rad {
        let v = m.steady_rms_theta_rad();
        push("max_steady_rms_theta_rad", v.is_some_and(|v| v <= limit), json!(v), json!(limit));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t_s: f64, x_m: f64, theta_rad: f64, balancing: bool, kill_reason: Option<&'static str>) -> Sample {
        Sample {
            t_s,
            dt_s: 0.001,
            state: model::State { theta_rad, theta_dot_rad_s: 0.0, x_m, x_dot_m_s: 0.0 },
            force_n: 0.0,
            duty: 0,
            current_a: 0.0,
            voltage_v: 0.0,
            mode: None,
            estimate: None,
            cart_counts: 0,
            pendulum_counts: 0,
            limit_switch: false,
            balancing,
            kill_reason,
            saturated: false,
            disturbance_n: 0.0,
            hand_torque_n_m: 0.0,
        }
    }

    /// 2 s swinging, then balancing from t = 2 s: x is 0.3 m during the
    /// catch's first 5 s, then a ±0.01 m square wave; θ ±0.004 rad.
    fn run(until_s: f64, kill_at_s: Option<f64>) -> Metrics {
        let mut m = Metrics::new(&Criteria::default(), 0.0);
        for i in 1..=(until_s * 1000.0).round() as u64 {
            let t = i as f64 * 1e-3;
            let balancing = t > 2.0;
            let steady = t > 7.0;
            let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
            let (x, th) = if steady { (0.01 * sign, 0.004 * sign) } else { (0.3, 0.1) };
            let kill = kill_at_s.filter(|&k| (t - k).abs() < 5e-4).map(|_| "angle");
            m.sample(&sample(t, x, th, balancing, kill));
        }
        m
    }

    #[test]
    fn the_steady_rms_starts_five_seconds_after_the_catch() {
        let m = run(20.0, None);
        assert!((m.steady_rms_x_m().unwrap() - 0.01).abs() < 1e-12, "{:?}", m.steady_rms_x_m());
        assert!((m.steady_rms_theta_rad().unwrap() - 0.004).abs() < 1e-12);
        assert!((m.steady_s() - 13.0).abs() < 1e-6, "{}", m.steady_s());
        // Not yet 5 s after the catch: no steady figure.
        assert_eq!(run(6.5, None).steady_rms_x_m(), None);
        // Killed: none either.
        assert_eq!(run(20.0, Some(15.0)).steady_rms_x_m(), None);
    }
}
