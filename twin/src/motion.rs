//! The plant's motion over one physics step, as the world shows it to the
//! board: a tick, an encoder edge or a recorded sample inside the step sees
//! the state extrapolated from the step's start with the last step's
//! accelerations (second order in the lead: far below one encoder count at
//! the steps the twin runs).

use model::State;

use crate::time::secs;

/// One physics step [t0, t1) of the plant's motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepMotion {
    pub t0_ns: u64,
    pub t1_ns: u64,
    /// The true state at t0.
    pub start: State,
    /// θ̈ and ẍ over the previous step (0 after a tap, an impulse).
    pub theta_dd: f64,
    pub x_dd: f64,
}

impl StepMotion {
    /// The state `lead_s` after t0.
    pub fn after(&self, lead_s: f64) -> State {
        let s = &self.start;
        if lead_s == 0.0 {
            return *s;
        }
        State {
            theta_rad: s.theta_rad + lead_s * s.theta_dot_rad_s + 0.5 * lead_s * lead_s * self.theta_dd,
            theta_dot_rad_s: s.theta_dot_rad_s + lead_s * self.theta_dd,
            x_m: s.x_m + lead_s * s.x_dot_m_s + 0.5 * lead_s * lead_s * self.x_dd,
            x_dot_m_s: s.x_dot_m_s + lead_s * self.x_dd,
        }
    }

    /// The state at twin time `t_ns` (inside the step).
    pub fn at(&self, t_ns: u64) -> State {
        self.after(secs(t_ns.saturating_sub(self.t0_ns)))
    }

    /// The step's length, s.
    pub fn span_s(&self) -> f64 {
        secs(self.t1_ns - self.t0_ns)
    }
}

/// θ wrapped into (−π, π].
pub fn wrap_angle(theta: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let w = theta - two_pi * (theta / two_pi).round();
    if w <= -std::f64::consts::PI { w + two_pi } else { w }
}
