//! Prediction piece by piece: every segment of an open-loop log, or every
//! short-horizon window of a closed-loop one ([`crate::pieces`]), predicted
//! from the logged state at its first sample with the logged command, by
//! the twin (its own loop and plant, `twin::sim::Sim` with a log board),
//! by the rig builder's published model ([`crate::baseline`]) and, for
//! windows, by holding the first state. The first sample of a piece is the
//! start, so it is not scored; errors are pooled over every scored sample
//! of every piece (and reported per piece).

use std::collections::BTreeMap;

use model::{Rig, State};
use serde::Serialize;
use twin::driver::DutyOffsets;
use twin::scenario::Engine;

use crate::baseline::BuilderModel;
use crate::error::ReplayError;
use crate::pieces::{self, Piece, Plan};
use crate::predict::{ReplayTwin, open_loop_from};
use crate::run::{DETACHED_PENDULUM_KG, initial_x_for};
use crate::trace::Trace;

/// The cart friction that stands for a hand holding the cart still, N:
/// far above any reaction of a swinging pendulum on these rigs (< 1 N).
pub const HELD_CART_COULOMB_N: f64 = 100.0;

/// Segments of an open-loop log, or windows of a closed-loop one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Cut {
    Segments { on_command: bool },
    Windows { horizon_s: f64 },
}

/// Pooled errors over scored samples.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Score {
    pub samples: usize,
    /// m; None when the log has no position.
    pub rmse_x: Option<f64>,
    pub max_err_x: Option<f64>,
    /// rad; None when the log has no angle.
    pub rmse_theta: Option<f64>,
    pub max_err_theta: Option<f64>,
}

/// Sums of squared errors (and the largest) per channel, pooled over
/// samples; identification's cross-validation pools with it too.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Acc {
    n: usize,
    sx2: f64,
    mx: f64,
    nx: usize,
    st2: f64,
    mt: f64,
    nt: usize,
}

impl Acc {
    pub(crate) fn add(&mut self, ex: Option<f64>, et: Option<f64>) {
        self.n += 1;
        if let Some(e) = ex {
            self.sx2 += e * e;
            self.mx = self.mx.max(e.abs());
            self.nx += 1;
        }
        if let Some(e) = et {
            self.st2 += e * e;
            self.mt = self.mt.max(e.abs());
            self.nt += 1;
        }
    }

    pub(crate) fn merge(&mut self, o: &Acc) {
        self.n += o.n;
        self.sx2 += o.sx2;
        self.mx = self.mx.max(o.mx);
        self.nx += o.nx;
        self.st2 += o.st2;
        self.mt = self.mt.max(o.mt);
        self.nt += o.nt;
    }

    pub(crate) fn score(&self) -> Score {
        let rms = |s: f64, n: usize| (n > 0).then(|| (s / n as f64).sqrt());
        Score {
            samples: self.n,
            rmse_x: rms(self.sx2, self.nx),
            max_err_x: (self.nx > 0).then_some(self.mx),
            rmse_theta: rms(self.st2, self.nt),
            max_err_theta: (self.nt > 0).then_some(self.mt),
        }
    }
}

/// One piece's scores.
#[derive(Debug, Clone, Serialize)]
pub struct PieceScore {
    pub first: usize,
    pub end: usize,
    /// Its first sample's time from the log's first, s.
    pub t_start_s: f64,
    pub duration_s: f64,
    pub start: [f64; 4],
    pub twin: Score,
    pub builder: Option<Score>,
    pub hold: Score,
}

/// How pieces are predicted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PieceOptions {
    /// The command's latency (default: the log's).
    pub latency_s: Option<f64>,
    /// The recording had no pendulum on the cart.
    pub detached: bool,
    /// The twin's plant: rapier, or the analytic one.
    pub engine: Engine,
}

impl Default for PieceOptions {
    fn default() -> Self {
        PieceOptions { latency_s: None, detached: false, engine: Engine::Rapier }
    }
}

/// Every sample's predictions (NaN outside scored pieces), for CSV and
/// recordings.
#[derive(Debug, Clone, Default)]
pub struct Series {
    /// As the twin's encoders read them.
    pub x_twin: Vec<f64>,
    pub theta_twin: Vec<f64>,
    /// The twin's true state (smooth in the parameters: what
    /// identification differentiates).
    pub x_true: Vec<f64>,
    pub theta_true: Vec<f64>,
    pub x_builder: Vec<f64>,
    pub theta_builder: Vec<f64>,
    /// The logged x on the same (absolute) base, m.
    pub x_logged: Vec<f64>,
}

/// A piecewise replay's outcome.
#[derive(Debug, Clone)]
pub struct PiecewiseReplay {
    pub cut: Cut,
    pub period_s: f64,
    pub pieces: Vec<PieceScore>,
    pub skipped: BTreeMap<&'static str, usize>,
    pub twin: Score,
    pub builder: Option<Score>,
    pub builder_name: Option<String>,
    pub hold: Score,
    pub latency_s: f64,
    pub notes: Vec<String>,
    pub series: Series,
}

impl PiecewiseReplay {
    /// Whether the twin's pooled errors are at most `other`'s, channel by
    /// channel (None: nothing to compare).
    pub fn twin_beats(&self, other: &Score) -> Option<bool> {
        let pairs = [(self.twin.rmse_x, other.rmse_x), (self.twin.rmse_theta, other.rmse_theta)];
        let mut any = false;
        let mut all = true;
        for (a, b) in pairs {
            if let (Some(a), Some(b)) = (a, b) {
                any = true;
                all &= a <= b;
            }
        }
        any.then_some(all)
    }
}

/// Replays `trace` piece by piece against the twin on `rig` (as measured),
/// its builder's model (when the rig has one) and the hold predictor;
/// `detached`: the recording had no pendulum on the cart.
pub fn replay_pieces(trace: &Trace, rig: &Rig, cut: Cut, builder: Option<&BuilderModel>, opts: PieceOptions) -> Result<PiecewiseReplay, ReplayError> {
    let PieceOptions { latency_s, detached, engine } = opts;
    let h = rig.hardware.as_ref().ok_or_else(|| ReplayError::Input(format!("rig '{}' has no hardware profile (rig.toml): replay drives its motor and reads its encoders", rig.id)))?;
    let full_duty = h.pwm.resolution_counts.value;
    let supply_v = h.supply.voltage_v.value;
    let latency_s = latency_s.unwrap_or(trace.latency_s);
    let plan: Plan = match cut {
        Cut::Segments { on_command } => pieces::segments(trace, on_command),
        Cut::Windows { horizon_s } => pieces::windows(trace, horizon_s, full_duty as i16),
    };
    let mut notes = trace.notes.clone();
    let x_base = match trace.x_start_m {
        Some(x0) => x0,
        None => {
            let (x0, warn) = initial_x_for(trace.x_range(), rig, None);
            notes.extend(warn);
            notes.push(format!("the log's positions are relative: the twin's track is centred on the recorded excursion (x0 = {x0:+.4} m)"));
            x0
        }
    };
    let mut overrides = Vec::new();
    let offsets = DutyOffsets {
        positive_counts: h.driver.offset_positive_counts.value as i16,
        negative_counts: h.driver.offset_negative_counts.value as i16,
    };
    let motor_offsets = if trace.driver_offsets {
        offsets
    } else {
        if offsets != DutyOffsets::default() {
            notes.push("the driver's offsets were off in this recording: replayed without them".into());
        }
        overrides.push(("driver.offset_positive_counts".to_string(), 0.0));
        overrides.push(("driver.offset_negative_counts".to_string(), 0.0));
        DutyOffsets::default()
    };
    if detached {
        overrides.push(("pendulum_mass_kg".to_string(), DETACHED_PENDULUM_KG));
        notes.push(format!("pendulum detached: the twin's at {DETACHED_PENDULUM_KG} kg, the builder's cart law alone (mapping: pendulum = \"attached\" to keep it)"));
    }
    if trace.cart_held {
        overrides.push(("cart_coulomb_n".to_string(), HELD_CART_COULOMB_N));
        notes.push(format!("the cart was held: the twin's cart friction is raised to {HELD_CART_COULOMB_N} N, the builder's model holds ẍ = 0"));
    }
    let n = trace.len();
    let nan = vec![f64::NAN; n];
    let mut series = Series {
        x_twin: nan.clone(),
        theta_twin: nan.clone(),
        x_true: nan.clone(),
        theta_true: nan.clone(),
        x_builder: nan.clone(),
        theta_builder: nan,
        x_logged: trace.x_m.iter().map(|x| x + x_base).collect(),
    };
    let (mut all_twin, mut all_builder, mut all_hold) = (Acc::default(), Acc::default(), Acc::default());
    let mut scores = Vec::with_capacity(plan.pieces.len());
    for p in &plan.pieces {
        let piece_builder = builder.map(|b| if detached { b.without_pendulum() } else { b.clone() });
        let s = score_piece(trace, rig, *p, x_base, &overrides, engine, piece_builder.as_ref(), motor_offsets, full_duty, supply_v, latency_s, &mut series)?;
        all_twin.merge(&s.1);
        all_builder.merge(&s.2);
        all_hold.merge(&s.3);
        scores.push(s.0);
    }
    if plan.pieces.is_empty() {
        notes.push("no piece could be scored".into());
    }
    Ok(PiecewiseReplay {
        cut,
        period_s: plan.period_s,
        pieces: scores,
        skipped: plan.skipped,
        twin: all_twin.score(),
        builder: builder.map(|_| all_builder.score()),
        builder_name: builder.map(|b| b.name.clone()),
        hold: all_hold.score(),
        latency_s,
        notes,
        series,
    })
}

#[allow(clippy::too_many_arguments)]
fn score_piece(
    trace: &Trace,
    rig: &Rig,
    p: Piece,
    x_base: f64,
    overrides: &[(String, f64)],
    engine: Engine,
    builder: Option<&BuilderModel>,
    motor_offsets: DutyOffsets,
    full_duty: f64,
    supply_v: f64,
    latency_s: f64,
    series: &mut Series,
) -> Result<(PieceScore, Acc, Acc, Acc), ReplayError> {
    let start = pieces::start_state(trace, p, x_base);
    let t = &trace.t_s[p.first..p.end];
    let duty = &trace.duty[p.first..p.end];
    let before = if p.first > 0 { trace.duty[p.first - 1] } else { 0 };
    let twin = ReplayTwin { rig, initial: start, overrides: overrides.to_vec(), source: &trace.source, engine };
    let pred = open_loop_from(&twin, t, duty, latency_s, Some(before))?;
    let full = full_duty as i16;
    let motor: Vec<i16> = duty.iter().map(|d| motor_offsets.apply(*d, full)).collect();
    let built: Option<Vec<State>> = builder.map(|b| b.predict(start, t, &motor, motor_offsets.apply(before, full), latency_s, full_duty, supply_v, trace.cart_held));
    let (mut a_twin, mut a_builder, mut a_hold) = (Acc::default(), Acc::default(), Acc::default());
    let has_x = trace.x_recorded;
    for k in 0..p.len() {
        let i = p.first + k;
        let x_log = x_base + trace.x_m[i];
        let th_log = trace.theta_rad.as_ref().map(|th| th[i]);
        let x_twin = start.x_m + pred.x_m[k];
        series.x_twin[i] = x_twin;
        series.theta_twin[i] = pred.theta_rad[k];
        series.x_true[i] = pred.states[k].x_m;
        series.theta_true[i] = pred.states[k].theta_rad;
        if let Some(b) = &built {
            series.x_builder[i] = b[k].x_m;
            series.theta_builder[i] = b[k].theta_rad;
        }
        if k == 0 {
            continue;
        }
        let ex = |x: f64| has_x.then(|| x - x_log);
        let et = |th: f64| th_log.map(|l| th - l);
        a_twin.add(ex(x_twin), et(pred.theta_rad[k]));
        if let Some(b) = &built {
            a_builder.add(ex(b[k].x_m), et(b[k].theta_rad));
        }
        a_hold.add(ex(start.x_m), et(start.theta_rad));
    }
    let score = PieceScore {
        first: p.first,
        end: p.end,
        t_start_s: trace.t_s[p.first],
        duration_s: trace.t_s[p.end - 1] - trace.t_s[p.first],
        start: start.to_array(),
        twin: a_twin.score(),
        builder: built.as_ref().map(|_| a_builder.score()),
        hold: a_hold.score(),
    };
    Ok((score, a_twin, a_builder, a_hold))
}
