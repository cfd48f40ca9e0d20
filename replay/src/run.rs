//! A trace replayed against the twin and the first-order fit, with metrics.

use controllers::design::{EstimatorChoice, GainsChoice, controller_config, resolve_gains};
use controllers::firmware::GainsHash;
use controllers::{BoardInputs, Controller, Mode};
use model::{Rig, State};
use twin::TwinError;
use twin::scenario::Engine;
use serde::Serialize;

use crate::error::ReplayError;
use crate::fit::FirstOrderFit;
use crate::predict::{Prediction, ReplayTwin, closed_loop, open_loop, state_of};
use crate::metrics::{ChannelMetrics, compare};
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
    match choice {
        PendulumChoice::Auto => trace.theta_rad.is_none(),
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
    fn new(x: ChannelMetrics, theta: Option<ChannelMetrics>, duty: Option<ChannelMetrics>) -> PredictorReport {
        PredictorReport { rmse_x: x.rmse, max_err_x: x.max_err, rmse_theta: theta.map(|t| t.rmse), x, theta, duty }
    }
}

/// A replay's outcome: the compared traces and the metrics.
#[derive(Debug, Clone)]
pub struct Replay {
    pub mode: LoopMode,
    /// Sample range of the trace that was compared.
    pub first: usize,
    /// Times of the compared samples from the first compared one, s.
    pub t_s: Vec<f64>,
    pub x_recorded: Vec<f64>,
    pub x_twin: Vec<f64>,
    pub x_fit: Vec<f64>,
    pub theta_recorded: Option<Vec<f64>>,
    pub theta_twin: Option<Vec<f64>>,
    pub duty_recorded: Vec<i16>,
    pub duty_twin: Vec<i16>,
    pub initial: State,
    pub latency_s: f64,
    pub twin: PredictorReport,
    pub fit: PredictorReport,
    pub notes: Vec<String>,
    /// Closed-loop: records where the reconstructed controller, fed the
    /// recorded inputs, gave another duty than the recorded one.
    pub controller_mismatches: Option<u64>,
}

impl Replay {
    pub fn twin_beats_fit(&self) -> bool {
        self.twin.rmse_x <= self.fit.rmse_x
    }
}

/// The twin's start for an open-loop replay: the recorded excursion centred
/// on the track unless given.
pub fn initial_x_for(trace: &Trace, rig: &Rig, given: Option<f64>) -> (f64, Option<String>) {
    if let Some(x) = given {
        return (x, None);
    }
    let (lo, hi) = trace.x_range();
    let x0 = -(lo + hi) / 2.0;
    let half = rig.mechanics.travel_half_m;
    let note = if hi - lo > 2.0 * half {
        Some(format!("the recorded excursion {:.3} m exceeds the rig's travel {:.3} m: the twin will meet an end stop", hi - lo, 2.0 * half))
    } else {
        None
    };
    (x0, note)
}

/// Replays `trace` against `rig`.
pub fn replay(trace: &Trace, rig: &Rig, opts: &ReplayOptions) -> Result<Replay, ReplayError> {
    let running_at = trace.modes.as_ref().and_then(|m| m.iter().position(|m| *m == Mode::Running));
    let mode = match opts.mode {
        Some(m) => m,
        None if running_at.is_some() && trace.firmware.is_some() => LoopMode::ClosedLoop,
        None => LoopMode::OpenLoop,
    };
    let latency_s = opts.latency_s.unwrap_or(trace.latency_s);
    // The twin's world is the rig as measured (the twin's loop applies
    // [measured]); the controller (closed loop) is built from the profile as
    // written, as the firmware was.
    let mut replay = match mode {
        LoopMode::OpenLoop => replay_open(trace, rig, opts, latency_s),
        LoopMode::ClosedLoop => {
            let Some(at) = running_at else {
                return Err(ReplayError::Input(format!("{}: closed-loop replay needs a firmware log with RUNNING records; this one has none", trace.source)));
            };
            replay_closed(trace, rig, opts, latency_s, at)
        }
    }?;
    if let Some((source, values)) = rig.measured_values() {
        let list: Vec<String> = values.iter().map(|(k, v)| format!("{k} = {v}")).collect();
        replay.notes.push(format!("twin plant: the rig's [measured] values ({}; {source})", list.join(", ")));
    }
    Ok(replay)
}

fn metrics_for(opts: &ReplayOptions, t: &[f64], xr: &[f64], xp: &[f64], th: Option<(&[f64], &[f64])>, duty: Option<(&[i16], &[i16])>) -> PredictorReport {
    let x = compare(t, xr, xp, opts.threshold_x_m);
    let theta = th.map(|(r, p)| compare(t, r, p, opts.threshold_theta_rad));
    let duty = duty.map(|(r, p)| {
        let r: Vec<f64> = r.iter().map(|d| *d as f64).collect();
        let p: Vec<f64> = p.iter().map(|d| *d as f64).collect();
        compare(t, &r, &p, opts.threshold_duty)
    });
    PredictorReport::new(x, theta, duty)
}

fn replay_open(trace: &Trace, rig: &Rig, opts: &ReplayOptions, latency_s: f64) -> Result<Replay, ReplayError> {
    let mut notes = trace.notes.clone();
    let detached = detached(trace, opts.pendulum);
    if detached {
        notes.push(format!("pendulum detached: replayed with its mass at {DETACHED_PENDULUM_KG} kg (--pendulum attached to keep it)"));
    }
    let (x0, warn) = initial_x_for(trace, rig, opts.initial_x_m);
    notes.extend(warn);
    if opts.initial_x_m.is_none() {
        notes.push(format!("twin starts at x = {x0:+.4} m: the recorded excursion centred on the track (the log has no absolute x)"));
    }
    let theta0 = trace.theta_rad.as_ref().map_or(std::f64::consts::PI, |th| th[0]);
    if trace.theta_rad.is_none() && !detached {
        notes.push("no pendulum angle in the log: the twin's pendulum hangs at rest (θ = π) at the start".into());
    }
    let initial = State { theta_rad: theta0, theta_dot_rad_s: 0.0, x_m: x0, x_dot_m_s: 0.0 };
    let overrides = if detached { vec![("pendulum_mass_kg".to_string(), DETACHED_PENDULUM_KG)] } else { Vec::new() };
    let twin = ReplayTwin { rig, initial, overrides, source: &trace.source, engine: Engine::Rapier };
    let pred: Prediction = open_loop(&twin, &trace.t_s, &trace.duty, latency_s)?;
    let fit_x = opts.fit.predict(&trace.t_s, &trace.duty, latency_s);
    let th = trace.theta_rad.as_ref().map(|r| (r.as_slice(), pred.theta_rad.as_slice()));
    let twin = metrics_for(opts, &trace.t_s, &trace.x_m, &pred.x_m, th, None);
    let fit = metrics_for(opts, &trace.t_s, &trace.x_m, &fit_x, None, None);
    Ok(Replay {
        mode: LoopMode::OpenLoop,
        first: 0,
        t_s: trace.t_s.clone(),
        x_recorded: trace.x_m.clone(),
        x_twin: pred.x_m,
        x_fit: fit_x,
        theta_recorded: trace.theta_rad.clone(),
        theta_twin: trace.theta_rad.as_ref().map(|_| pred.theta_rad),
        duty_recorded: trace.duty.clone(),
        duty_twin: pred.duty,
        initial,
        latency_s,
        twin,
        fit,
        notes,
        controller_mismatches: None,
    })
}

/// The controller the firmware ran: the rig's gains file (stamp checked
/// as everywhere), the log's period.
fn firmware_controller(trace: &Trace, rig: &Rig, notes: &mut Vec<String>) -> Result<Controller, ReplayError> {
    let fw = trace.firmware.as_ref().ok_or_else(|| ReplayError::Input("closed-loop replay needs a firmware log".into()))?;
    let g = resolve_gains(rig, &[GainsChoice::RigDefault]).map_err(|e| ReplayError::Input(format!("closed-loop replay needs the flashed gains: {e}")))?;
    notes.extend(g.warning());
    let period_s = fw.header.period_us as f64 * 1e-6;
    let mut config = controller_config(rig, g.k, period_s, EstimatorChoice::BackwardDifference).map_err(TwinError::from)?;
    g.balance.apply(rig, period_s, &mut config).map_err(|e| ReplayError::Input(format!("{}: {e}", g.source)))?;
    let hash = GainsHash::of(&config.gains.k);
    if hash != fw.header.gains_hash {
        notes.push(format!("the log's gains hash {} differs from {hash} of {}: the twin's controller is not the one flashed", fw.header.gains_hash, g.source));
    }
    Ok(if fw.header.start_mode == Mode::Running { Controller::new_running(config, 0, 0) } else { Controller::new(config) })
}

fn replay_closed(trace: &Trace, rig: &Rig, opts: &ReplayOptions, latency_s: f64, at: usize) -> Result<Replay, ReplayError> {
    let mut notes = trace.notes.clone();
    let fw = trace.firmware.as_ref().ok_or_else(|| ReplayError::Input("closed-loop replay needs a firmware log".into()))?;
    let mut ctl = firmware_controller(trace, rig, &mut notes)?;
    // Follow the recording with the controller on the recorded inputs up to
    // the first RUNNING record: the zeros and the estimators as they were.
    let mut mismatches = 0u64;
    let mut snapshot = None;
    let mut start_estimate = None;
    let now_us: Vec<u32> = fw.records.iter().map(|r| r.t_us).collect();
    for (i, r) in fw.records.iter().enumerate() {
        let inputs = BoardInputs { cart_counts: r.cart_counts, pendulum_counts: r.pendulum_counts, limit_switch_pressed: r.limit_switch };
        if i == at {
            snapshot = Some(ctl);
        }
        let out = ctl.step(inputs, r.t_us);
        if out.duty != r.duty || out.mode != r.mode {
            mismatches += 1;
        }
        if i == at {
            start_estimate = Some(out.estimate);
        }
    }
    let (Some(controller), Some(est)) = (snapshot, start_estimate) else {
        return Err(ReplayError::Input(format!("{}: no RUNNING record", trace.source)));
    };
    if mismatches > 0 {
        notes.push(format!("the shared controller fed the recorded inputs disagrees with {mismatches} recorded duties or modes (gains, config or firmware differ)"));
    }
    let initial = state_of(&est);
    let t: Vec<f64> = trace.t_s[at..].iter().map(|t| t - trace.t_s[at]).collect();
    let first = fw.records[at];
    let twin = ReplayTwin { rig, initial, overrides: Vec::new(), source: &trace.source, engine: Engine::Rapier };
    let pred = closed_loop(&twin, controller, &t, &now_us[at..], (first.cart_counts, first.pendulum_counts), latency_s)?;
    // Recorded positions from the same base: the estimate at the start plus
    // the counts since.
    let h = rig.hardware.as_ref().ok_or_else(|| ReplayError::Input(format!("rig '{}' has no hardware profile (rig.toml)", rig.id)))?;
    let tau = std::f64::consts::TAU;
    let mpc = tau / h.cart_encoder.counts_per_rev.value * h.transmission.pulley_radius_m.value * if h.cart_encoder.counts_increase_toward_positive_x { 1.0 } else { -1.0 };
    let rpc = tau / h.pendulum_encoder.counts_per_rev.value * if h.pendulum_encoder.counts_increase_with_theta { 1.0 } else { -1.0 };
    let x_rec: Vec<f64> = fw.records[at..].iter().map(|r| r.cart_counts.wrapping_sub(first.cart_counts) as f64 * mpc).collect();
    let th_rec: Vec<f64> = fw.records[at..].iter().map(|r| initial.theta_rad + r.pendulum_counts.wrapping_sub(first.pendulum_counts) as f64 * rpc).collect();
    let duty_rec: Vec<i16> = trace.duty[at..].to_vec();
    let fit_x = opts.fit.predict(&t, &duty_rec, latency_s);
    let twin = metrics_for(opts, &t, &x_rec, &pred.x_m, Some((&th_rec, &pred.theta_rad)), Some((&duty_rec, &pred.duty)));
    let fit = metrics_for(opts, &t, &x_rec, &fit_x, None, None);
    notes.push(format!("closed loop from record {} (line {}), the first in RUNNING; initial state from the controller's estimate", at, fw.lines[at]));
    Ok(Replay {
        mode: LoopMode::ClosedLoop,
        first: at,
        t_s: t,
        x_recorded: x_rec,
        x_twin: pred.x_m,
        x_fit: fit_x,
        theta_recorded: Some(th_rec),
        theta_twin: Some(pred.theta_rad),
        duty_recorded: duty_rec,
        duty_twin: pred.duty,
        initial,
        latency_s,
        twin,
        fit,
        notes,
        controller_mismatches: Some(mismatches),
    })
}
