//! How closely two boards follow each other on one scenario: the firmware
//! in simavr (PIL) against the controllers crate run natively (SIL), over
//! the catch and the whole run, with the tolerances docs/pil.md justifies.

use serde::Serialize;

use crate::sample::{Observer, Sample};

/// The true trajectory of a run, for comparing two boards on one scenario.
#[derive(Debug, Default, Clone)]
pub struct TrajectoryTrace {
    pub t_s: Vec<f64>,
    pub theta_rad: Vec<f64>,
    pub x_m: Vec<f64>,
    pub duty: Vec<i16>,
    pub balancing: Vec<bool>,
}

impl Observer for TrajectoryTrace {
    fn sample(&mut self, s: &Sample) {
        self.t_s.push(s.t_s);
        self.theta_rad.push(s.state.theta_rad);
        self.x_m.push(s.state.x_m);
        self.duty.push(s.duty);
        self.balancing.push(s.balancing);
    }
}

/// Pointwise differences of two trajectories over a time window.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Difference {
    pub from_s: f64,
    pub to_s: f64,
    pub steps: usize,
    pub max_abs_dtheta_rad: f64,
    pub rms_dtheta_rad: f64,
    pub max_abs_dx_m: f64,
    pub rms_dx_m: f64,
    /// Reported duties, counts.
    pub max_abs_dduty: i32,
    pub rms_dduty: f64,
}

/// One run's size of motion over a window: what a limit cycle's phase
/// does not change.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Motion {
    pub rms_theta_rad: f64,
    pub max_abs_theta_rad: f64,
    pub rms_x_m: f64,
    pub max_abs_x_m: f64,
    pub rms_duty: f64,
}

/// How closely the firmware in simavr (PIL) followed the controllers crate
/// run natively (SIL) on the same scenario.
#[derive(Debug, Clone, Serialize)]
pub struct Agreement {
    /// The SIL run compared with: `sil-pulses` (the same PWM pulse train on
    /// the motor) or `sil-average` (the averaged duty the SIL default uses).
    pub reference: String,
    /// Over the first [`CATCH_WINDOW_S`] (the response to the initial state).
    pub catch: Difference,
    /// Over the whole run.
    pub whole: Difference,
    /// Both runs' motion after the catch window.
    pub pil_after_catch: Motion,
    pub sil_after_catch: Motion,
    /// The tolerance on the catch window, and its verdict.
    pub tolerance_theta_rad: f64,
    pub tolerance_x_m: f64,
    pub within_tolerance: bool,
}

/// The catch window: from t = 0 until the initial error has been taken out.
pub const CATCH_WINDOW_S: f64 = 1.0;
/// Tolerances of the PIL-vs-SIL comparison over the catch window
/// (docs/pil.md, "Agreement", has the measurements). Both boards run the
/// same code on the same counts, and without noise they give the same duty
/// until an encoder edge falls between their sample instants (the firmware
/// samples ≈ 5 µs after the tick: interrupt entry and the loop waking): one
/// count apart, ≈ 21 duty counts for a step. Over the suite the worst catch
/// window differed by 6.4 mrad (one pendulum count is 6.1 mrad) and 7.1 mm:
/// the tolerance is two pendulum counts and 10 mm.
pub const AGREEMENT_THETA_RAD: f64 = 2.0 * std::f64::consts::TAU / 1024.0;
pub const AGREEMENT_X_M: f64 = 0.010;

fn difference(pil: &TrajectoryTrace, sil: &TrajectoryTrace, from_s: f64, to_s: f64) -> Difference {
    let n = pil.t_s.len().min(sil.t_s.len());
    let mut d = Difference { from_s, to_s, ..Difference::default() };
    let (mut sth, mut sx, mut sd) = (0.0, 0.0, 0.0);
    for i in (0..n).filter(|&i| pil.t_s[i] >= from_s && pil.t_s[i] <= to_s) {
        let dth = (pil.theta_rad[i] - sil.theta_rad[i]).abs();
        let dx = (pil.x_m[i] - sil.x_m[i]).abs();
        let dd = (pil.duty[i] as i32 - sil.duty[i] as i32).abs();
        d.max_abs_dtheta_rad = d.max_abs_dtheta_rad.max(dth);
        d.max_abs_dx_m = d.max_abs_dx_m.max(dx);
        d.max_abs_dduty = d.max_abs_dduty.max(dd);
        sth += dth * dth;
        sx += dx * dx;
        sd += (dd * dd) as f64;
        d.steps += 1;
    }
    if d.steps > 0 {
        let n = d.steps as f64;
        d.rms_dtheta_rad = (sth / n).sqrt();
        d.rms_dx_m = (sx / n).sqrt();
        d.rms_dduty = (sd / n).sqrt();
    }
    d
}

fn motion(t: &TrajectoryTrace, from_s: f64) -> Motion {
    let mut m = Motion::default();
    let (mut sth, mut sx, mut sd, mut n) = (0.0, 0.0, 0.0, 0usize);
    for i in (0..t.t_s.len()).filter(|&i| t.t_s[i] > from_s) {
        m.max_abs_theta_rad = m.max_abs_theta_rad.max(t.theta_rad[i].abs());
        m.max_abs_x_m = m.max_abs_x_m.max(t.x_m[i].abs());
        sth += t.theta_rad[i] * t.theta_rad[i];
        sx += t.x_m[i] * t.x_m[i];
        sd += (t.duty[i] as f64).powi(2);
        n += 1;
    }
    if n > 0 {
        m.rms_theta_rad = (sth / n as f64).sqrt();
        m.rms_x_m = (sx / n as f64).sqrt();
        m.rms_duty = (sd / n as f64).sqrt();
    }
    m
}

pub fn agreement(pil: &TrajectoryTrace, sil: &TrajectoryTrace, reference: &str) -> Agreement {
    let end = pil.t_s.last().copied().unwrap_or(0.0).min(sil.t_s.last().copied().unwrap_or(0.0));
    let catch = difference(pil, sil, 0.0, CATCH_WINDOW_S.min(end));
    let whole = difference(pil, sil, 0.0, end);
    let within_tolerance = catch.max_abs_dtheta_rad <= AGREEMENT_THETA_RAD && catch.max_abs_dx_m <= AGREEMENT_X_M;
    Agreement {
        reference: reference.to_string(),
        pil_after_catch: motion(pil, CATCH_WINDOW_S),
        sil_after_catch: motion(sil, CATCH_WINDOW_S),
        catch,
        whole,
        tolerance_theta_rad: AGREEMENT_THETA_RAD,
        tolerance_x_m: AGREEMENT_X_M,
        within_tolerance,
    }
}
