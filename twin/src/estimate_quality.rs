//! How good the controller's velocity estimates are, on the run itself: an
//! observer that keeps, over the steady window (from
//! [`crate::metrics::STEADY_FROM_CATCH_S`] after the catch), the true θ̇ and
//! ẋ beside the estimates the board last reported, then finds for each the
//! delay τ that best lines the estimate up with the truth and the RMS error
//! left at that delay. τ is the estimate's lag (the estimator's own, the
//! sample's latency and the hold until the next step, together); the RMS
//! error is its noise (count quantisation through the differencing, and
//! whatever lag does not explain).

use serde::Serialize;

use crate::metrics::STEADY_FROM_CATCH_S;
use crate::sample::{Observer, Sample};

/// The longest lag searched, s.
pub const MAX_LAG_S: f64 = 0.05;

/// One velocity's estimate against the truth.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct ChannelQuality {
    /// The delay that best aligns estimate and truth, s.
    pub lag_s: f64,
    /// RMS of estimate(t) − truth(t − lag).
    pub noise_rms: f64,
    /// RMS of the truth over the window, for scale.
    pub signal_rms: f64,
}

/// Both velocities (rad/s and m/s).
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct EstimateQuality {
    pub theta_dot: ChannelQuality,
    pub x_dot: ChannelQuality,
    /// The window's length, s.
    pub window_s: f64,
}

/// The observer.
#[derive(Debug, Default)]
pub struct EstimateTrace {
    catch_s: Option<f64>,
    dt_s: f64,
    truth: Vec<(f64, f64)>,
    estimate: Vec<(f64, f64)>,
}

impl Observer for EstimateTrace {
    fn sample(&mut self, s: &Sample) {
        if !s.balancing || s.kill_reason.is_some() {
            // A lost catch starts the window again.
            self.catch_s = None;
            self.truth.clear();
            self.estimate.clear();
            return;
        }
        let catch = *self.catch_s.get_or_insert(s.t_s - s.dt_s);
        let Some(e) = s.estimate else { return };
        if s.t_s - s.dt_s < catch + STEADY_FROM_CATCH_S - 1e-9 {
            return;
        }
        self.dt_s = s.dt_s;
        self.truth.push((s.state.theta_dot_rad_s, s.state.x_dot_m_s));
        self.estimate.push((f64::from(e.theta_dot_rad_s), f64::from(e.x_dot_m_s)));
    }
}

impl EstimateTrace {
    /// The figures, or `None` without a steady window with estimates.
    pub fn quality(&self) -> Option<EstimateQuality> {
        let n = self.truth.len();
        let max_lag = ((MAX_LAG_S / self.dt_s.max(1e-9)).round() as usize).min(n / 2);
        if n < 10 || max_lag == 0 {
            return None;
        }
        let channel = |pick: fn(&(f64, f64)) -> f64| {
            let truth: Vec<f64> = self.truth.iter().map(pick).collect();
            let est: Vec<f64> = self.estimate.iter().map(pick).collect();
            // Compare over the same span for every lag: the last n − max_lag samples.
            let rms_at = |lag: usize| {
                let m = n - max_lag;
                let sum: f64 = (max_lag..n).map(|i| (est[i] - truth[i - lag]).powi(2)).sum();
                (sum / m as f64).sqrt()
            };
            let (lag, noise) = (0..=max_lag).map(|l| (l, rms_at(l))).min_by(|a, b| a.1.total_cmp(&b.1)).unwrap_or((0, f64::NAN));
            let signal = (truth[max_lag..].iter().map(|v| v * v).sum::<f64>() / (n - max_lag) as f64).sqrt();
            ChannelQuality { lag_s: lag as f64 * self.dt_s, noise_rms: noise, signal_rms: signal }
        };
        Some(EstimateQuality { theta_dot: channel(|p| p.0), x_dot: channel(|p| p.1), window_s: n as f64 * self.dt_s })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_delayed_noisy_copy_gives_its_delay_and_noise_back() {
        // Truth a 2 Hz sine at 1 kHz; the estimate the same 7 ms late plus
        // ±0.01 alternating noise (RMS 0.01).
        let dt = 0.001;
        let truth = |t: f64| (2.0 * std::f64::consts::PI * 2.0 * t).sin();
        let mut tr = EstimateTrace { catch_s: Some(0.0), dt_s: dt, ..EstimateTrace::default() };
        for i in 0..10_000 {
            let t = i as f64 * dt;
            let noise = if i % 2 == 0 { 0.01 } else { -0.01 };
            tr.truth.push((truth(t), 0.5 * truth(t)));
            tr.estimate.push((truth(t - 0.007) + noise, 0.5 * truth(t - 0.003)));
        }
        let q = tr.quality().unwrap();
        assert!((q.theta_dot.lag_s - 0.007).abs() < 1e-9, "{q:?}");
        assert!((q.theta_dot.noise_rms - 0.01).abs() < 1e-3, "{q:?}");
        assert!((q.x_dot.lag_s - 0.003).abs() < 1e-9 && q.x_dot.noise_rms < 1e-9, "{q:?}");
        assert!((q.theta_dot.signal_rms - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-2);
    }
}
