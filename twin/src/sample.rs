//! What a run hands its observers: one [`Sample`] per physics step, the
//! [`SimEvent`]s as they happen, and (PIL) the firmware's own telemetry.
//! Metrics, CSV traces, recordings and comparisons are all observers.

use std::fmt;

use controllers::{Event, Mode, StateEstimate};
use model::State;

use crate::board::ControlReport;

/// One physics step's signals.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    /// Time at the end of the step, s.
    pub t_s: f64,
    /// The step it covers, s.
    pub dt_s: f64,
    /// True state at `t_s` (θ unwrapped).
    pub state: State,
    /// The actuator's force on the cart during the step, N.
    pub force_n: f64,
    /// The duty of the control step in effect at the driver (0 without a board).
    pub duty: i16,
    pub current_a: f64,
    pub voltage_v: f64,
    /// The board's latest mode and estimate (`None` without them).
    pub mode: Option<Mode>,
    pub estimate: Option<StateEstimate>,
    pub cart_counts: i32,
    pub pendulum_counts: i32,
    pub limit_switch: bool,
    /// The controller is balancing (RUNNING).
    pub balancing: bool,
    pub kill_reason: Option<&'static str>,
    /// |duty| at the cap (or |F| at the force limit for an ideal force).
    pub saturated: bool,
    pub disturbance_n: f64,
    pub hand_torque_n_m: f64,
}

/// Something that happened during a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EventKind {
    /// The supervisor's transition or kill, as the board reported it.
    Board(Event),
    /// A tap on the pendulum, N·s.
    Tap { impulse_n_s: f64 },
    /// A push on the cart begins: force N, for duration s.
    Push { force_n: f64, duration_s: f64 },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimEvent {
    pub t_s: f64,
    pub kind: EventKind,
}

impl SimEvent {
    /// A kill: shown as a warning.
    pub fn is_kill(&self) -> bool {
        matches!(self.kind, EventKind::Board(Event::Killed { .. }))
    }
}

impl fmt::Display for SimEvent {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.kind {
            EventKind::Board(Event::Transition { from, to }) => write!(f, "mode {} → {}", from.as_str(), to.as_str()),
            EventKind::Board(Event::Killed { from, reason }) => write!(f, "KILLED ({}) from {}", reason.as_str(), from.as_str()),
            EventKind::Tap { impulse_n_s } => write!(f, "tap on the pendulum: {impulse_n_s:+} N·s"),
            EventKind::Push { force_n, duration_s } => write!(f, "push on the cart: {force_n:+} N for {duration_s:.3} s"),
        }
    }
}

/// Receives a run as it happens.
pub trait Observer {
    fn sample(&mut self, s: &Sample);
    fn event(&mut self, _e: &SimEvent) {}
    /// One control step of the board: what it sampled and decided.
    fn control(&mut self, _r: &ControlReport) {}
    /// PIL: one of the firmware's own telemetry records, at its sample time
    /// (twin seconds).
    fn firmware_record(&mut self, _t_s: f64, _r: &controllers::telemetry::Record) {}
}

/// Several observers as one.
pub struct Fanout<'a, 'b>(pub &'a mut [&'b mut dyn Observer]);

impl Observer for Fanout<'_, '_> {
    fn sample(&mut self, s: &Sample) {
        for o in self.0.iter_mut() {
            o.sample(s);
        }
    }
    fn event(&mut self, e: &SimEvent) {
        for o in self.0.iter_mut() {
            o.event(e);
        }
    }
    fn control(&mut self, r: &ControlReport) {
        for o in self.0.iter_mut() {
            o.control(r);
        }
    }
    fn firmware_record(&mut self, t_s: f64, r: &controllers::telemetry::Record) {
        for o in self.0.iter_mut() {
            o.firmware_record(t_s, r);
        }
    }
}
