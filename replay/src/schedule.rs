//! The recorded command as a piecewise-constant input: command k (the duty
//! of sample k) acts from t_k + latency until the next command takes over;
//! before the first one acts the duty is 0. Predictors walk it piece by
//! piece and report at every sample time.

/// What a walk over the schedule hands its visitor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Piece {
    /// Hold `duty` for `h_s` seconds.
    Hold { h_s: f64, duty: i16 },
    /// The sample `index` is reached: record the prediction now.
    Sample { index: usize },
}

/// Walks the samples `t_s` (increasing) with the commands `duty`
/// (same length) applied `latency_s` after their sample.
pub fn walk(t_s: &[f64], duty: &[i16], latency_s: f64, f: impl FnMut(Piece)) {
    walk_from(t_s, duty, latency_s, 0, f)
}

/// [`walk`] with `initial` acting until the first command does (a piece
/// cut from the middle of a log).
pub fn walk_from(t_s: &[f64], duty: &[i16], latency_s: f64, initial: i16, mut f: impl FnMut(Piece)) {
    let mut walker = Walker::new(latency_s, initial);
    for (t, d) in t_s.iter().zip(duty) {
        walker.sample(*t, *d, &mut f);
    }
}

/// The walk fed one sample at a time (a log being read): it holds only the
/// commands whose latency has not yet passed.
#[derive(Debug, Clone)]
pub struct Walker {
    latency_s: f64,
    now_s: Option<f64>,
    active: i16,
    /// Commands sampled but not yet acting: (when they act, duty).
    waiting: std::collections::VecDeque<(f64, i16)>,
    index: usize,
}

impl Walker {
    /// `initial` acts until the first command does.
    pub fn new(latency_s: f64, initial: i16) -> Walker {
        let latency_s = if latency_s.is_finite() && latency_s > 0.0 { latency_s } else { 0.0 };
        Walker { latency_s, now_s: None, active: initial, waiting: Default::default(), index: 0 }
    }

    /// The next sample, at `t_s` (after the previous one) with its command
    /// `duty`: the holds since the previous sample, then the sample.
    pub fn sample(&mut self, t_s: f64, duty: i16, mut f: impl FnMut(Piece)) {
        self.waiting.push_back((t_s + self.latency_s, duty));
        let mut now = *self.now_s.get_or_insert(t_s);
        loop {
            let next_switch = self.waiting.front().map_or(f64::INFINITY, |w| w.0);
            let end = t_s.min(next_switch);
            if end > now {
                f(Piece::Hold { h_s: end - now, duty: self.active });
                now = end;
            }
            let reached = t_s <= now;
            if reached {
                f(Piece::Sample { index: self.index });
                self.index += 1;
            }
            while let Some(&(_, d)) = self.waiting.front().filter(|w| w.0 <= now) {
                self.active = d;
                self.waiting.pop_front();
            }
            if reached {
                break;
            }
        }
        self.now_s = Some(now);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The schedule walked over whole slices, straight from the module's
    /// definition: the reference the online walker must repeat.
    fn reference(t_s: &[f64], duty: &[i16], latency: f64, initial: i16) -> Vec<Piece> {
        let mut out = Vec::new();
        let n = t_s.len();
        let switch = |k: usize| t_s[k] + latency;
        let (mut now, mut active, mut k) = (t_s[0], initial, 0);
        while k < n && switch(k) <= now {
            active = duty[k];
            k += 1;
        }
        out.push(Piece::Sample { index: 0 });
        let mut i = 1;
        while i < n {
            let end = t_s[i].min(if k < n { switch(k) } else { f64::INFINITY });
            if end > now {
                out.push(Piece::Hold { h_s: end - now, duty: active });
                now = end;
            }
            if t_s[i] <= now {
                out.push(Piece::Sample { index: i });
                i += 1;
            }
            while k < n && switch(k) <= now {
                active = duty[k];
                k += 1;
            }
        }
        out
    }

    #[test]
    fn the_online_walk_is_the_whole_slice_walk() {
        // Uneven sample times; latencies of none, less than, equal to and
        // several sample intervals.
        let t: Vec<f64> = (0..400).map(|i| i as f64 * 0.002 + if i % 7 == 3 { 0.0011 } else { 0.0 }).collect();
        let duty: Vec<i16> = (0..400).map(|i| ((i * 37) % 101) as i16 - 50).collect();
        for latency in [0.0, 0.0005, 0.002, 0.0071, -1.0, f64::NAN] {
            let mut online = Vec::new();
            walk_from(&t, &duty, latency, 9, |p| online.push(p));
            let l = if latency.is_finite() && latency > 0.0 { latency } else { 0.0 };
            assert_eq!(online, reference(&t, &duty, l, 9), "latency {latency}");
            assert_eq!(online.iter().filter(|p| matches!(p, Piece::Sample { .. })).count(), 400);
        }
    }
}
