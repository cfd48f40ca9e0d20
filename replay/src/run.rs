//! A trace replayed against the twin and the first-order fit, with metrics.

use controllers::Mode;
use model::{Rig, State};
use twin::scenario::Engine;
use twin::time::to_ns;
use serde::Serialize;

use crate::engine::{Drive, Plan, RecordedSample, Scores, Tick};
use crate::error::ReplayError;
use crate::fit::FirstOrderFit;
use crate::metrics::ChannelMetrics;
use crate::predict::{ReplayTwin, Scale, state_of};
use crate::rows::{Columns, RowSink};
use crate::scan::Follow;
use crate::trace::Trace;

/// Open- or closed-loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LoopMode {
    OpenLoop,
    ClosedLoop,
}

/// What to do with a trace.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// None: closed-loop for firmware logs with RUNNING records, else open.
    pub mode: Option<LoopMode>,
    /// The twin's starting x, m (open-loop); None: centre the recorded
    /// excursion on the track.
    pub initial_x_m: Option<f64>,
    pub threshold_x_m: f64,
    pub threshold_theta_rad: f64,
    pub threshold_duty: f64,
    pub fit: FirstOrderFit,
    /// Override of the trace's latency (s).
    pub latency_s: Option<f64>,
    pub pendulum: PendulumChoice,
}

/// Whether the pendulum was on the cart during the recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PendulumChoice {
    /// Detached when the log has no pendulum angle, else attached.
    Auto,
    Attached,
    /// Replayed with the pendulum's mass at [`DETACHED_PENDULUM_KG`].
    Detached,
}

/// The pendulum mass of a "detached" replay, kg: small enough to leave the
/// cart's dynamics alone (1.5e-4 of the seed's 0.066 kg), large enough for
/// the multibody to stay well conditioned.
pub const DETACHED_PENDULUM_KG: f64 = 1e-5;

/// Whether the recording had its pendulum on the cart.
pub fn detached(trace: &Trace, choice: PendulumChoice) -> bool {
    detached_without_angle(choice, trace.theta_rad.is_none())
}

/// [`detached`] for a log with (`no_angle` false) or without an angle.
pub fn detached_without_angle(choice: PendulumChoice, no_angle: bool) -> bool {
    match choice {
        PendulumChoice::Auto => no_angle,
        PendulumChoice::Attached => false,
        PendulumChoice::Detached => true,
    }
}

impl Default for ReplayOptions {
    fn default() -> Self {
        ReplayOptions {
            mode: None,
            initial_x_m: None,
            threshold_x_m: 0.01,
            threshold_theta_rad: 0.05,
            threshold_duty: 10.0,
            fit: FirstOrderFit::default(),
            latency_s: None,
            pendulum: PendulumChoice::Auto,
        }
    }
}

/// One predictor's metrics; the `rmse_x`/`max_err_x` pair is the headline.
#[derive(Debug, Clone, Serialize)]
pub struct PredictorReport {
    /// Position RMSE over the compared samples, m.
    pub rmse_x: f64,
    /// max |x error|, m.
    pub max_err_x: f64,
    /// Angle RMSE, rad (None without an angle): the same key as piecewise
    /// replays report.
    pub rmse_theta: Option<f64>,
    pub x: ChannelMetrics,
    pub theta: Option<ChannelMetrics>,
    pub duty: Option<ChannelMetrics>,
}

impl PredictorReport {
    pub(crate) fn new(x: ChannelMetrics, theta: Option<ChannelMetrics>, duty: Option<ChannelMetrics>) -> PredictorReport {
        PredictorReport { rmse_x: x.rmse, max_err_x: x.max_err, rmse_theta: theta.map(|t| t.rmse), x, theta, duty }
    }
}

/// A replay's outcome: the metrics, and the compared traces when they were
/// kept (a whole-trace replay; a streamed one hands its rows to sinks).
#[derive(Debug, Clone)]
pub struct Replay {
    pub mode: LoopMode,
    /// The first compared sample of the trace (of the segment).
    pub first: usize,
    pub samples: usize,
    /// From the first compared sample to the last, s.
    pub duration_s: f64,
    pub initial: State,
    pub latency_s: f64,
    pub twin: PredictorReport,
    pub fit: PredictorReport,
    pub notes: Vec<String>,
    /// Closed-loop: records where the reconstructed controller, fed the
    /// recorded inputs, gave another duty than the recorded one.
    pub controller_mismatches: Option<u64>,
    pub traces: Option<Columns>,
}

impl Replay {
    pub fn twin_beats_fit(&self) -> bool {
        self.twin.rmse_x <= self.fit.rmse_x
    }
}

/// The twin's start for an open-loop replay: the recorded excursion
/// (`x_range_m`, from the first sample) centred on the track unless given.
pub fn initial_x_for(x_range_m: (f64, f64), rig: &Rig, given: Option<f64>) -> (f64, Option<String>) {
    if let Some(x) = given {
        return (x, None);
    }
    let (lo, hi) = x_range_m;
    let x0 = -(lo + hi) / 2.0;
    let half = rig.mechanics.travel_half_m;
    let note = if hi - lo > 2.0 * half {
        Some(format!("the recorded excursion {:.3} m exceeds the rig's travel {:.3} m: the twin will meet an end stop", hi - lo, 2.0 * half))
    } else {
        None
    };
    (x0, note)
}

/// Open- or closed-loop, from the options and whether the recording has
/// RUNNING records (closed needs a firmware log).
pub(crate) fn loop_mode(opts: &ReplayOptions, has_running: bool) -> LoopMode {
    match opts.mode {
        Some(m) => m,
        None if has_running => LoopMode::ClosedLoop,
        None => LoopMode::OpenLoop,
    }
}

/// Replays `trace` against `rig`, keeping the compared traces.
pub fn replay(trace: &Trace, rig: &Rig, opts: &ReplayOptions) -> Result<Replay, ReplayError> {
    let running_at = trace.modes.as_ref().and_then(|m| m.iter().position(|m| *m == Mode::Running));
    let mode = loop_mode(opts, running_at.is_some() && trace.firmware.is_some());
    let latency_s = opts.latency_s.unwrap_or(trace.latency_s);
    let mut columns = Columns::default();
    let mut replay = match mode {
        LoopMode::OpenLoop => replay_open(trace, rig, opts, latency_s, &mut columns),
        LoopMode::ClosedLoop => replay_closed(trace, rig, opts, latency_s, &mut columns),
    }?;
    measured_note(rig, &mut replay.notes);
    replay.traces = Some(columns);
    Ok(replay)
}

/// The note that the twin's plant is the rig's `[measured]` one.
pub(crate) fn measured_note(rig: &Rig, notes: &mut Vec<String>) {
    // The twin's world is the rig as measured (the twin's loop applies
    // [measured]); the controller (closed loop) is built from the profile as
    // written, as the firmware was.
    if let Some((source, values)) = rig.measured_values() {
        let list: Vec<String> = values.iter().map(|(k, v)| format!("{k} = {v}")).collect();
        notes.push(format!("twin plant: the rig's [measured] values ({}; {source})", list.join(", ")));
    }
}

/// An open-loop replay's start: where the twin's cart and pendulum begin,
/// what it overrides, and the notes on those choices.
pub(crate) struct OpenStart {
    pub initial: State,
    pub overrides: Vec<(String, f64)>,
}

pub(crate) fn open_start(rig: &Rig, opts: &ReplayOptions, x_range_m: (f64, f64), theta0: Option<f64>, detached: bool, notes: &mut Vec<String>) -> OpenStart {
    if detached {
        notes.push(format!("pendulum detached: replayed with its mass at {DETACHED_PENDULUM_KG} kg (--pendulum attached to keep it)"));
    }
    let (x0, warn) = initial_x_for(x_range_m, rig, opts.initial_x_m);
    notes.extend(warn);
    if opts.initial_x_m.is_none() {
        notes.push(format!("twin starts at x = {x0:+.4} m: the recorded excursion centred on the track (the log has no absolute x)"));
    }
    if theta0.is_none() && !detached {
        notes.push("no pendulum angle in the log: the twin's pendulum hangs at rest (θ = π) at the start".into());
    }
    let initial = State { theta_rad: theta0.unwrap_or(std::f64::consts::PI), theta_dot_rad_s: 0.0, x_m: x0, x_dot_m_s: 0.0 };
    let overrides = if detached { vec![("pendulum_mass_kg".to_string(), DETACHED_PENDULUM_KG)] } else { Vec::new() };
    OpenStart { initial, overrides }
}

/// A closed-loop replay's start from the followed controller.
#[derive(Debug)]
pub(crate) struct ClosedStart {
    pub controller: controllers::Controller,
    pub initial: State,
    /// The first RUNNING record's index in the segment.
    pub at: usize,
    pub mismatches: u64,
}

pub(crate) fn closed_start(follow: &Follow, source: &str, notes: &mut Vec<String>) -> Result<ClosedStart, ReplayError> {
    let Some((controller, estimate, at)) = follow.start else {
        return Err(ReplayError::Input(format!("{source}: closed-loop replay needs a firmware log with RUNNING records; this one has none")));
    };
    if follow.mismatches > 0 {
        notes.push(format!("the shared controller fed the recorded inputs disagrees with {} recorded duties or modes (gains, config or firmware differ)", follow.mismatches));
    }
    Ok(ClosedStart { controller, initial: state_of(&estimate), at, mismatches: follow.mismatches })
}

/// The plan's fixed part for a mode.
#[allow(clippy::too_many_arguments)]
pub(crate) fn plan<'a>(rig: &'a Rig, opts: &ReplayOptions, source: &'a str, initial: State, overrides: Vec<(String, f64)>, drive: Drive, latency_s: f64, samples: usize, last_s: f64, with_theta: bool) -> Plan<'a> {
    let closed = matches!(drive, Drive::Closed { .. });
    Plan {
        twin: ReplayTwin { rig, initial, overrides, source, engine: Engine::Rapier },
        drive,
        latency_s,
        samples,
        last_s,
        fit: opts.fit,
        threshold_x_m: opts.threshold_x_m,
        threshold_theta_rad: with_theta.then_some(opts.threshold_theta_rad),
        threshold_duty: closed.then_some(opts.threshold_duty),
    }
}

/// The outcome from a run's scores.
pub(crate) fn outcome(mode: LoopMode, first: usize, samples: usize, duration_s: f64, initial: State, latency_s: f64, scores: Scores, notes: Vec<String>, mismatches: Option<u64>) -> Replay {
    Replay { mode, first, samples, duration_s, initial, latency_s, twin: scores.twin, fit: scores.fit, notes, controller_mismatches: mismatches, traces: None }
}

fn replay_open(trace: &Trace, rig: &Rig, opts: &ReplayOptions, latency_s: f64, sink: &mut dyn RowSink) -> Result<Replay, ReplayError> {
    let mut notes = trace.notes.clone();
    let start = open_start(rig, opts, trace.x_range(), trace.theta_rad.as_ref().map(|th| th[0]), detached(trace, opts.pendulum), &mut notes);
    let n = trace.len();
    let t0 = trace.t_s.first().copied().unwrap_or(0.0);
    let last_s = trace.t_s.last().map_or(0.0, |t| t - t0);
    let ticks: Vec<Tick> = trace.t_s.iter().zip(&trace.duty).map(|(t, d)| (to_ns(t - t0), 0, *d)).collect();
    let mut recorded = (0..n).map(|i| Ok(RecordedSample { t_s: trace.t_s[i], x_m: trace.x_m[i], theta_rad: trace.theta_rad.as_ref().map(|th| th[i]), duty: trace.duty[i] }));
    let p = plan(rig, opts, &trace.source, start.initial, start.overrides, Drive::Open, latency_s, n, last_s, trace.theta_rad.is_some());
    let scores = crate::engine::run(&p, Box::new(ticks.into_iter()), &mut recorded, sink)?;
    Ok(outcome(LoopMode::OpenLoop, 0, n, trace.duration_s(), start.initial, latency_s, scores, notes, None))
}

fn replay_closed(trace: &Trace, rig: &Rig, opts: &ReplayOptions, latency_s: f64, sink: &mut dyn RowSink) -> Result<Replay, ReplayError> {
    let mut notes = trace.notes.clone();
    let fw = trace.firmware.as_ref().ok_or_else(|| ReplayError::Input(format!("{}: closed-loop replay needs a firmware log with RUNNING records; this one has none", trace.source)))?;
    let gains = crate::scan::flashed_gains(rig)?;
    let mut follow = Follow::new(crate::scan::firmware_controller(&fw.header, rig, &gains, &mut notes)?);
    fw.records.iter().for_each(|r| follow.step(r));
    let start = closed_start(&follow, &trace.source, &mut notes)?;
    let at = start.at;
    let first = fw.records[at];
    let scale = Scale::of(rig, start.initial.theta_rad);
    let n = fw.records.len() - at;
    let t_at = trace.t_s[at];
    let ticks: Vec<Tick> = (at..fw.records.len()).map(|i| (to_ns(trace.t_s[i] - t_at), fw.records[i].t_us, trace.duty[i])).collect();
    // Recorded positions from the same base: the estimate at the start plus
    // the counts since.
    let mut recorded = (at..fw.records.len()).map(|i| {
        let r = &fw.records[i];
        Ok(RecordedSample {
            t_s: trace.t_s[i] - t_at,
            x_m: r.cart_counts.wrapping_sub(first.cart_counts) as f64 * scale.m_per_count,
            theta_rad: Some(start.initial.theta_rad + r.pendulum_counts.wrapping_sub(first.pendulum_counts) as f64 * scale.rad_per_count),
            duty: trace.duty[i],
        })
    });
    if rig.hardware.is_none() {
        return Err(ReplayError::Input(format!("rig '{}' has no hardware profile (rig.toml)", rig.id)));
    }
    let last_s = trace.t_s[fw.records.len() - 1] - t_at;
    let drive = Drive::Closed { controller: start.controller, counts_at_start: (first.cart_counts, first.pendulum_counts) };
    let p = plan(rig, opts, &trace.source, start.initial, Vec::new(), drive, latency_s, n, last_s, true);
    let scores = crate::engine::run(&p, Box::new(ticks.into_iter()), &mut recorded, sink)?;
    notes.push(format!("closed loop from record {} (line {}), the first in RUNNING; initial state from the controller's estimate", at, fw.lines[at]));
    Ok(outcome(LoopMode::ClosedLoop, at, n, last_s, start.initial, latency_s, scores, notes, Some(start.mismatches)))
}
