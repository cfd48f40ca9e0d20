//! The twin of a recording: the scenario it runs in (`twin::sim::Sim`, the
//! same loop every scenario runs: the rig's `[measured]` plant from the
//! replay's start), the encoder scale its readings are compared in, and
//! the open-loop prediction of one piece cut from a log
//! ([`open_loop_from`], for piecewise replays). A whole-log replay, open-
//! or closed-loop, runs through [`crate::engine`]. At every recorded
//! sample the twin's encoders are read, as the rig's were.

use std::path::Path;

use controllers::StateEstimate;
use model::{Rig, State};
use twin::board::{ControlReport, LogBoard};
use twin::scenario::{ControllerKind, ControllerSpec, Engine, Initial, PlantSpec, Scenario};
use twin::sim::{Observer, Sample, Sim, SimSetup};
use twin::time::to_ns;

use crate::error::ReplayError;

/// The twin's prediction at the recorded sample times.
#[derive(Debug, Clone, Default)]
pub struct Prediction {
    /// Cart position relative to the first sample, m, as the twin's cart
    /// encoder reads it.
    pub x_m: Vec<f64>,
    /// Pendulum angle (0 upright), rad, as the twin's pendulum encoder reads
    /// it from the initial angle.
    pub theta_rad: Vec<f64>,
    /// The twin's true state at each sample.
    pub states: Vec<State>,
    /// The duty the twin applied from each sample (closed-loop: the twin's
    /// controller; open-loop: the recorded one).
    pub duty: Vec<i16>,
}

/// What the twin is: the rig (its `[measured]` plant), where it starts,
/// and the rig values the recording had otherwise (a detached pendulum).
pub struct ReplayTwin<'a> {
    pub rig: &'a Rig,
    pub initial: State,
    pub overrides: Vec<(String, f64)>,
    /// The log, for messages.
    pub source: &'a str,
    /// rapier (the twin) or the analytic plant (cheap: identification's
    /// inner loop, docs/fidelity.md for where they agree).
    pub engine: Engine,
}

impl ReplayTwin<'_> {
    /// The run's setup: the twin's default plant (rapier, friction, the
    /// rig's motor and encoders) from `initial`, until just after `last_s`.
    pub(crate) fn setup(&self, last_s: f64) -> Result<SimSetup, ReplayError> {
        let s = &self.initial;
        let scenario = Scenario {
            name: format!("replay of {}", self.source),
            description: String::new(),
            duration_s: twin::time::secs(to_ns(last_s) + 1),
            initial: Initial { theta_rad: s.theta_rad, theta_dot_rad_s: s.theta_dot_rad_s, x_m: s.x_m, x_dot_m_s: s.x_dot_m_s },
            plant: PlantSpec { engine: self.engine, ..PlantSpec::default() },
            controller: ControllerSpec { kind: ControllerKind::None, ..ControllerSpec::default() },
            sensors: Default::default(),
            disturbances: Vec::new(),
            hand: None,
            overrides: self.overrides.iter().cloned().collect(),
            criteria: Default::default(),
            expect: None,
            output: Default::default(),
        };
        if self.rig.hardware.is_none() {
            return Err(ReplayError::Input(format!("rig '{}' has no hardware profile (rig.toml): replay drives the DC motor and reads the encoders", self.rig.id)));
        }
        let mut setup = SimSetup::prepare(&scenario, Path::new(self.source), self.rig, None)?;
        // A replay follows its whole recording, killed or not.
        setup.linger_after_kill_s = None;
        Ok(setup)
    }
}

/// Collects the board's reports at the recorded samples.
struct Reports(Vec<ControlReport>);

impl Observer for Reports {
    fn sample(&mut self, _s: &Sample) {}
    fn control(&mut self, r: &ControlReport) {
        self.0.push(*r);
    }
}

/// Encoder counts → positions from the first sample.
pub(crate) struct Scale {
    pub(crate) m_per_count: f64,
    pub(crate) rad_per_count: f64,
    theta0: f64,
}

impl Scale {
    pub(crate) fn of(rig: &Rig, theta0: f64) -> Scale {
        let h = rig.hardware.as_ref();
        let tau = std::f64::consts::TAU;
        let sign = |up: bool| if up { 1.0 } else { -1.0 };
        Scale {
            m_per_count: h.map_or(0.0, |h| tau / h.cart_encoder.counts_per_rev.value * h.transmission.pulley_radius_m.value * sign(h.cart_encoder.counts_increase_toward_positive_x)),
            rad_per_count: h.map_or(0.0, |h| tau / h.pendulum_encoder.counts_per_rev.value * sign(h.pendulum_encoder.counts_increase_with_theta)),
            theta0,
        }
    }

    /// (x, θ) the twin's encoders read at a report, counts from `base`.
    pub(crate) fn position(&self, r: &ControlReport, base: (i32, i32)) -> (f64, f64) {
        let c = r.readings.unwrap_or_default();
        (c.cart_counts.wrapping_sub(base.0) as f64 * self.m_per_count, self.theta0 + c.pendulum_counts.wrapping_sub(base.1) as f64 * self.rad_per_count)
    }

    /// The prediction from the reports, counts taken from `base` (the
    /// counts at the first sample).
    fn prediction(&self, reports: &[ControlReport], n: usize, base: (i32, i32)) -> Prediction {
        let mut p = Prediction { x_m: vec![0.0; n], theta_rad: vec![0.0; n], states: vec![State::default(); n], duty: vec![0; n] };
        for (i, r) in reports.iter().take(n).enumerate() {
            (p.x_m[i], p.theta_rad[i]) = self.position(r, base);
            p.states[i] = r.state.unwrap_or_default();
            p.duty[i] = r.duty;
        }
        p
    }
}

fn check_complete(reports: &[ControlReport], n: usize) -> Result<(), ReplayError> {
    if reports.len() < n {
        return Err(ReplayError::Input(format!("the twin reported {} of the {n} recorded samples", reports.len())));
    }
    Ok(())
}

/// Open-loop: the recorded duties, `latency_s` after their samples, from
/// `twin.initial`, with `duty_before` acting until the first sample's duty
/// does (a piece cut from the middle of a log); `t_s` from the first sample.
pub fn open_loop_from(twin: &ReplayTwin, t_s: &[f64], duty: &[i16], latency_s: f64, duty_before: Option<i16>) -> Result<Prediction, ReplayError> {
    let n = t_s.len().min(duty.len());
    let t0 = t_s.first().copied().unwrap_or(0.0);
    let samples: Vec<(u64, i16)> = t_s.iter().zip(duty).map(|(t, d)| (to_ns(t - t0), *d)).collect();
    let setup = twin.setup(t_s.last().map_or(0.0, |t| t - t0))?;
    let mut board = LogBoard::new(samples, to_ns(latency_s.max(0.0)));
    if let Some(d) = duty_before {
        board = board.with_initial_duty(d);
    }
    let mut reports = Reports(Vec::with_capacity(n));
    Sim::with_board(&setup, Box::new(board))?.run(&mut [&mut reports])?;
    check_complete(&reports.0, n)?;
    Ok(Scale::of(&setup.rig, twin.initial.theta_rad).prediction(&reports.0, n, (0, 0)))
}

/// The controller's estimate as a plant state.
pub fn state_of(e: &StateEstimate) -> State {
    State { theta_rad: e.theta_rad as f64, theta_dot_rad_s: e.theta_dot_rad_s as f64, x_m: e.x_m as f64, x_dot_m_s: e.x_dot_m_s as f64 }
}
