//! Comparison of a predicted channel with the recorded one at the recorded
//! sample times, accumulated online: a replay of a 10-hour log compares
//! its channels as the twin runs and keeps a few kB per channel, whatever
//! the length (the lag search holds a window of ±0.1 s on its 1 ms grid).
//! The whole-slice [`compare`] feeds the same accumulator.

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
    let mut acc = ChannelAccumulator::new(threshold);
    for ((t, r), p) in t_s.iter().zip(recorded).zip(predicted) {
        acc.push(*t, *r, *p);
    }
    acc.finish()
}

/// One channel's comparison, fed sample by sample in time order.
#[derive(Debug, Clone)]
pub struct ChannelAccumulator {
    threshold: f64,
    samples: usize,
    sum2: f64,
    max_err: f64,
    t_max_s: f64,
    divergence: Option<f64>,
    lag: LagSearch,
}

impl ChannelAccumulator {
    pub fn new(threshold: f64) -> ChannelAccumulator {
        ChannelAccumulator { threshold, samples: 0, sum2: 0.0, max_err: 0.0, t_max_s: 0.0, divergence: None, lag: LagSearch::new() }
    }

    pub fn push(&mut self, t_s: f64, recorded: f64, predicted: f64) {
        let e = (predicted - recorded).abs();
        self.sum2 += e * e;
        if e > self.max_err {
            self.max_err = e;
            self.t_max_s = t_s;
        }
        if self.divergence.is_none() && e > self.threshold {
            self.divergence = Some(t_s);
        }
        self.samples += 1;
        self.lag.push(t_s, recorded, predicted);
    }

    pub fn finish(self) -> ChannelMetrics {
        let n = self.samples;
        let rmse = if n > 0 { (self.sum2 / n as f64).sqrt() } else { 0.0 };
        let lag = self.lag.finish();
        ChannelMetrics {
            samples: n,
            rmse,
            max_err: self.max_err,
            t_max_err_s: self.t_max_s,
            divergence_threshold: self.threshold,
            divergence_time_s: self.divergence,
            lag_s: lag.map(|l| l.0),
            lag_correlation: lag.map(|l| l.1),
        }
    }
}

/// Both channels linearly interpolated onto a uniform grid from the first
/// sample in steps of [`LAG_GRID_S`]. The grid ends at the last sample
/// (⌊span/dt⌋ + 1 points), which is known only at the end: a point is
/// handed on once the samples so far guarantee it is inside, the one or
/// two beyond wait in `pending`.
#[derive(Debug, Clone, Default)]
struct Resampler {
    first_t: Option<f64>,
    last: Option<(f64, f64, f64)>,
    /// The next grid index to interpolate.
    next_k: usize,
    /// Interpolated, not yet known to be inside: (k, recorded, predicted).
    pending: std::collections::VecDeque<(usize, f64, f64)>,
}

impl Resampler {
    fn grid_t(t0: f64, k: usize) -> f64 {
        t0 + k as f64 * LAG_GRID_S
    }

    /// Grid points up to `t_s` (the span so far guarantees them).
    fn inside(t0: f64, t_s: f64) -> usize {
        ((t_s - t0) / LAG_GRID_S).floor() as usize + 1
    }

    fn push(&mut self, t: f64, r: f64, p: f64, out: &mut impl FnMut(f64, f64)) {
        let t0 = *self.first_t.get_or_insert(t);
        if let Some((tp, rp, pp)) = self.last {
            // The grid points in (tp, t] (and t0 itself) lie on this interval.
            loop {
                let tk = Self::grid_t(t0, self.next_k);
                if t < tk {
                    break;
                }
                let w = if t > tp { ((tk - tp) / (t - tp)).clamp(0.0, 1.0) } else { 0.0 };
                self.pending.push_back((self.next_k, rp + w * (r - rp), pp + w * (p - pp)));
                self.next_k += 1;
            }
            self.release(Self::inside(t0, t), out);
        }
        self.last = Some((t, r, p));
    }

    fn release(&mut self, inside: usize, out: &mut impl FnMut(f64, f64)) {
        while let Some(&(k, r, p)) = self.pending.front() {
            if k >= inside {
                break;
            }
            out(r, p);
            self.pending.pop_front();
        }
    }

    /// The grid's end: what is inside of the pending points, then the last
    /// sample's values for the grid points past it (rounding).
    fn finish(&mut self, out: &mut impl FnMut(f64, f64)) {
        let (Some(t0), Some((t, r, p))) = (self.first_t, self.last) else { return };
        let m = Self::inside(t0, t);
        self.release(m, out);
        self.pending.clear();
        for _ in self.next_k..m {
            out(r, p);
        }
        self.next_k = m;
    }
}

/// The lag between the channels: the normalised cross-correlation of their
/// velocities (central differences on the grid) at every lag within
/// ±[`LAG_WINDOW_S`], summed pair by pair as the velocities arrive.
#[derive(Debug, Clone)]
struct LagSearch {
    grid: Resampler,
    /// The last 2h + 1 grid values, for the central difference.
    values: std::collections::VecDeque<(f64, f64)>,
    /// The last `max_lag` + 1 velocities.
    velocities: std::collections::VecDeque<(f64, f64)>,
    count: usize,
    /// Per lag from −max_lag: Σ r·p, Σ r², Σ p² over the pairs so far.
    sums: Vec<[f64; 3]>,
}

impl LagSearch {
    fn half_width() -> usize {
        ((VELOCITY_HALF_WIDTH_S / LAG_GRID_S).round() as usize).max(1)
    }

    fn max_lag() -> usize {
        (LAG_WINDOW_S / LAG_GRID_S).round() as usize
    }

    fn new() -> LagSearch {
        LagSearch { grid: Resampler::default(), values: Default::default(), velocities: Default::default(), count: 0, sums: vec![[0.0; 3]; 2 * Self::max_lag() + 1] }
    }

    fn push(&mut self, t: f64, r: f64, p: f64) {
        let mut grid = std::mem::take(&mut self.grid);
        grid.push(t, r, p, &mut |r, p| self.grid_value(r, p));
        self.grid = grid;
    }

    fn grid_value(&mut self, r: f64, p: f64) {
        let h = Self::half_width();
        self.values.push_back((r, p));
        if self.values.len() > 2 * h + 1 {
            self.values.pop_front();
        }
        if self.values.len() == 2 * h + 1 {
            let (a, b) = (self.values[0], self.values[2 * h]);
            let span = (2 * h) as f64;
            self.velocity((b.0 - a.0) / span / LAG_GRID_S, (b.1 - a.1) / span / LAG_GRID_S);
        }
    }

    /// Velocity q has arrived: the pairs (r_i, p_j), j = i + lag, whose later
    /// member it is.
    fn velocity(&mut self, r: f64, p: f64) {
        let l_max = Self::max_lag();
        self.velocities.push_back((r, p));
        if self.velocities.len() > l_max + 1 {
            self.velocities.pop_front();
        }
        let newest = self.velocities.len() - 1;
        for lag in 0..=l_max.min(newest) {
            let older = self.velocities[newest - lag];
            // lag ≥ 0: r at q − lag with p at q; lag < 0: r at q with p at q − |lag|.
            let pairs = [(l_max + lag, (older.0, p)), (l_max - lag, (r, older.1))];
            // Lag 0 is one pair, (r_q, p_q).
            for &(index, (a, b)) in &pairs[..if lag == 0 { 1 } else { 2 }] {
                let s = &mut self.sums[index];
                s[0] += a * b;
                s[1] += a * a;
                s[2] += b * b;
            }
        }
        self.count += 1;
    }

    fn finish(mut self) -> Option<(f64, f64)> {
        let mut grid = std::mem::take(&mut self.grid);
        grid.finish(&mut |r, p| self.grid_value(r, p));
        let l_max = Self::max_lag();
        if self.count < 2 * l_max + 10 {
            return None;
        }
        let mut best: Option<(isize, f64)> = None;
        for (index, [sxy, sxx, syy]) in self.sums.iter().enumerate() {
            if *sxx <= 0.0 || *syy <= 0.0 {
                continue;
            }
            let c = sxy / (sxx * syy).sqrt();
            if best.is_none_or(|(_, bc)| c > bc) {
                best = Some((index as isize - l_max as isize, c));
            }
        }
        best.map(|(l, c)| (l as f64 * LAG_GRID_S, c))
    }
}

#[cfg(test)]
mod tests {
    //! The online accumulator against a whole-slice reference written
    //! directly from the definitions: bit for bit, on samples that are not
    //! on the grid, with a lag and with noise.
    use super::*;

    fn reference_resample(t_s: &[f64], y: &[f64], dt: f64) -> Vec<f64> {
        let n = t_s.len();
        let m = ((t_s[n - 1] - t_s[0]) / dt).floor() as usize + 1;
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

    fn reference_lag(t_s: &[f64], rec: &[f64], pred: &[f64]) -> Option<(f64, f64)> {
        let h = 5;
        let vel = |y: Vec<f64>| -> Vec<f64> { (h..y.len().saturating_sub(h)).map(|i| (y[i + h] - y[i - h]) / (2 * h) as f64 / LAG_GRID_S).collect() };
        let r = vel(reference_resample(t_s, rec, LAG_GRID_S));
        let p = vel(reference_resample(t_s, pred, LAG_GRID_S));
        let n = r.len();
        if n < 210 {
            return None;
        }
        let mut best: Option<(isize, f64)> = None;
        for lag in -100isize..=100 {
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
            if sxx > 0.0 && syy > 0.0 {
                let c = sxy / (sxx * syy).sqrt();
                if best.is_none_or(|(_, bc)| c > bc) {
                    best = Some((lag, c));
                }
            }
        }
        best.map(|(l, c)| (l as f64 * LAG_GRID_S, c))
    }

    /// Jittered samples about 2 ms apart over `secs`; the prediction is the
    /// recording `lag_s` late plus a small ripple.
    fn traces(secs: f64, lag_s: f64, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let mut state = seed;
        let mut rnd = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut t, mut ts, mut r, mut p) = (0.0, Vec::new(), Vec::new(), Vec::new());
        while t < secs {
            ts.push(t);
            let f = |t: f64| 0.05 * (3.0 * t).sin() + 0.02 * (11.0 * t).cos();
            r.push(f(t));
            p.push(f(t - lag_s) + 1e-4 * (rnd() - 0.5));
            t += 0.0019 + 0.0002 * rnd();
        }
        (ts, r, p)
    }

    #[test]
    fn the_online_lag_is_the_whole_slice_one_bit_for_bit() {
        for (secs, lag, seed) in [(3.0, 0.012, 1), (7.5, -0.031, 2), (0.41, 0.0, 3), (20.0, 0.07, 4)] {
            let (t, r, p) = traces(secs, lag, seed);
            let m = compare(&t, &r, &p, 0.01);
            let want = reference_lag(&t, &r, &p);
            assert_eq!(m.lag_s.zip(m.lag_correlation), want, "{secs} s, lag {lag}");
            if secs > 1.0 {
                let (l, _) = want.unwrap();
                assert!((l - lag).abs() <= 0.0011, "found {l} for {lag}");
            }
        }
    }

    #[test]
    fn a_channel_too_short_or_still_has_no_lag() {
        let (t, r, p) = traces(0.2, 0.01, 5);
        assert_eq!(compare(&t, &r, &p, 0.01).lag_s, None, "0.2 s is shorter than the lag window needs");
        let (t, r, _) = traces(2.0, 0.0, 6);
        let still = vec![0.0; t.len()];
        assert_eq!(compare(&t, &r, &still, 0.01).lag_s, None, "a channel that does not move has no lag");
    }

    #[test]
    fn errors_rmse_max_and_divergence() {
        let t = [0.0, 0.5, 1.0, 1.5];
        let m = compare(&t, &[0.0, 0.0, 0.0, 0.0], &[0.1, -0.3, 0.2, 0.0], 0.15);
        assert_eq!(m.samples, 4);
        assert!((m.rmse - (0.14f64 / 4.0).sqrt()).abs() < 1e-12);
        assert_eq!((m.max_err, m.t_max_err_s), (0.3, 0.5));
        assert_eq!(m.divergence_time_s, Some(0.5));
    }
}
