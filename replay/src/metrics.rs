//! Comparison of a predicted channel with the recorded one at the recorded
//! sample times.

use serde::Serialize;

/// How far a lag is searched, s.
pub const LAG_WINDOW_S: f64 = 0.1;
/// The grid the lag search resamples to, s.
pub const LAG_GRID_S: f64 = 0.001;
/// Half-width of the central difference for velocities on that grid, s.
const VELOCITY_HALF_WIDTH_S: f64 = 0.005;

/// The errors of one channel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ChannelMetrics {
    pub samples: usize,
    /// √(mean e²) over every sample.
    pub rmse: f64,
    /// max |e|.
    pub max_err: f64,
    /// When |e| is largest, s from the first sample.
    pub t_max_err_s: f64,
    /// The threshold of `divergence_time_s`.
    pub divergence_threshold: f64,
    /// The first time |e| exceeds the threshold, s (None: never).
    pub divergence_time_s: Option<f64>,
    /// The shift of the prediction that best matches the recording, by
    /// cross-correlation of the velocities within ±0.1 s (positive: the
    /// prediction lags the recording), s; None when a channel does not move.
    pub lag_s: Option<f64>,
    /// The normalised correlation at that lag.
    pub lag_correlation: Option<f64>,
}

/// Errors of `predicted` against `recorded` (same length as `t_s`).
pub fn compare(t_s: &[f64], recorded: &[f64], predicted: &[f64], threshold: f64) -> ChannelMetrics {
    let n = t_s.len().min(recorded.len()).min(predicted.len());
    let (mut sum2, mut max_err, mut t_max) = (0.0f64, 0.0f64, 0.0f64);
    let mut divergence = None;
    for i in 0..n {
        let e = (predicted[i] - recorded[i]).abs();
        sum2 += e * e;
        if e > max_err {
            max_err = e;
            t_max = t_s[i];
        }
        if divergence.is_none() && e > threshold {
            divergence = Some(t_s[i]);
        }
    }
    let rmse = if n > 0 { (sum2 / n as f64).sqrt() } else { 0.0 };
    let lag = lag_by_velocity(&t_s[..n], &recorded[..n], &predicted[..n]);
    ChannelMetrics {
        samples: n,
        rmse,
        max_err,
        t_max_err_s: t_max,
        divergence_threshold: threshold,
        divergence_time_s: divergence,
        lag_s: lag.map(|l| l.0),
        lag_correlation: lag.map(|l| l.1),
    }
}

/// Linear interpolation of (t, y) on a uniform grid from t[0] in steps of `dt`.
pub fn resample(t_s: &[f64], y: &[f64], dt: f64) -> Vec<f64> {
    let n = t_s.len().min(y.len());
    if n == 0 || !(dt > 0.0) {
        return Vec::new();
    }
    let span = t_s[n - 1] - t_s[0];
    let m = (span / dt).floor() as usize + 1;
    let mut out = Vec::with_capacity(m);
    let mut j = 0;
    for k in 0..m {
        let t = t_s[0] + k as f64 * dt;
        while j + 1 < n && t_s[j + 1] < t {
            j += 1;
        }
        if j + 1 >= n {
            out.push(y[n - 1]);
            continue;
        }
        let (t0, t1) = (t_s[j], t_s[j + 1]);
        let w = if t1 > t0 { ((t - t0) / (t1 - t0)).clamp(0.0, 1.0) } else { 0.0 };
        out.push(y[j] + w * (y[j + 1] - y[j]));
    }
    out
}

fn velocity(y: &[f64], dt: f64) -> Vec<f64> {
    let h = ((VELOCITY_HALF_WIDTH_S / dt).round() as usize).max(1);
    if y.len() <= 2 * h {
        return Vec::new();
    }
    (h..y.len() - h).map(|i| (y[i + h] - y[i - h]) / (2 * h) as f64 / dt).collect()
}

/// (lag, correlation) maximising the normalised cross-correlation of the
/// velocities over lags within ±[`LAG_WINDOW_S`] on a 1 ms grid.
pub fn lag_by_velocity(t_s: &[f64], recorded: &[f64], predicted: &[f64]) -> Option<(f64, f64)> {
    let r = velocity(&resample(t_s, recorded, LAG_GRID_S), LAG_GRID_S);
    let p = velocity(&resample(t_s, predicted, LAG_GRID_S), LAG_GRID_S);
    let n = r.len().min(p.len());
    let max_lag = (LAG_WINDOW_S / LAG_GRID_S).round() as isize;
    if n < 2 * max_lag as usize + 10 {
        return None;
    }
    let mut best: Option<(isize, f64)> = None;
    for lag in -max_lag..=max_lag {
        // p(t + lag) against r(t): a positive lag means p is late.
        let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
        for i in 0..n as isize {
            let j = i + lag;
            if j < 0 || j >= n as isize {
                continue;
            }
            let (a, b) = (r[i as usize], p[j as usize]);
            sxy += a * b;
            sxx += a * a;
            syy += b * b;
        }
        if sxx <= 0.0 || syy <= 0.0 {
            continue;
        }
        let c = sxy / (sxx * syy).sqrt();
        if best.is_none_or(|(_, bc)| c > bc) {
            best = Some((lag, c));
        }
    }
    best.map(|(l, c)| (l as f64 * LAG_GRID_S, c))
}
