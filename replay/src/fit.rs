//! The builder's first-order fit as a predictor: v̇ = b·(a·V − v), i.e.
//! v = a·V·(1 − e^(−b·t)) after a step from rest, with V = duty/255 · 24 V.
//! Integrated exactly over every interval in which the duty is held, so for
//! a constant-duty step it is the closed form
//! x(t) = a·V·(t − (1 − e^(−b·t))/b) from the step's start.

use crate::schedule::{Piece, Walker};

/// a, m/s per V (../shared/rig/seed-rig.md).
pub const FIT_A_M_S_PER_V: f64 = 0.196987;
/// b, 1/s.
pub const FIT_B_PER_S: f64 = 33.0202;
/// The supply the fit's V refers to, V.
pub const FIT_SUPPLY_V: f64 = 24.0;

/// The fit's constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstOrderFit {
    pub a_m_s_per_v: f64,
    pub b_per_s: f64,
    pub supply_v: f64,
}

impl Default for FirstOrderFit {
    fn default() -> Self {
        FirstOrderFit { a_m_s_per_v: FIT_A_M_S_PER_V, b_per_s: FIT_B_PER_S, supply_v: FIT_SUPPLY_V }
    }
}

impl FirstOrderFit {
    pub fn volts(&self, duty: i16) -> f64 {
        (duty as f64).clamp(-255.0, 255.0) / 255.0 * self.supply_v
    }

    /// Closed form after a step from rest at t = 0 (0 before it).
    pub fn step_position_m(&self, duty: i16, t_s: f64) -> f64 {
        if t_s <= 0.0 {
            return 0.0;
        }
        let (a, b) = (self.a_m_s_per_v, self.b_per_s);
        a * self.volts(duty) * (t_s + (-b * t_s).exp_m1() / b)
    }

    /// Positions relative to the first sample at the sample times, for the
    /// duty held from each sample to the next, delayed by `latency_s`; from
    /// rest.
    pub fn predict(&self, t_s: &[f64], duty: &[i16], latency_s: f64) -> Vec<f64> {
        let mut tracker = FitTracker::new(*self, latency_s);
        t_s.iter().zip(duty).map(|(t, d)| tracker.sample(*t, *d)).collect()
    }
}

/// [`FirstOrderFit::predict`] one sample at a time.
#[derive(Debug, Clone)]
pub struct FitTracker {
    fit: FirstOrderFit,
    walker: Walker,
    x_m: f64,
    v_m_s: f64,
}

impl FitTracker {
    /// From rest at x = 0.
    pub fn new(fit: FirstOrderFit, latency_s: f64) -> FitTracker {
        FitTracker { fit, walker: Walker::new(latency_s, 0), x_m: 0.0, v_m_s: 0.0 }
    }

    /// The fit's position at the next sample `t_s`, whose command is `duty`.
    pub fn sample(&mut self, t_s: f64, duty: i16) -> f64 {
        let (fit, x, v) = (self.fit, &mut self.x_m, &mut self.v_m_s);
        let (a, b) = (fit.a_m_s_per_v, fit.b_per_s);
        let mut at_sample = 0.0;
        self.walker.sample(t_s, duty, |p| match p {
            Piece::Hold { h_s, duty } => {
                let vt = a * fit.volts(duty);
                *x += vt * h_s + (*v - vt) * (-(-b * h_s).exp_m1()) / b;
                *v = vt + (*v - vt) * (-b * h_s).exp();
            }
            Piece::Sample { .. } => at_sample = *x,
        });
        at_sample
    }
}
