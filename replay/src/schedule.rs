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
    let n = t_s.len().min(duty.len());
    if n == 0 {
        return;
    }
    let latency = if latency_s.is_finite() && latency_s > 0.0 { latency_s } else { 0.0 };
    let switch = |k: usize| t_s[k] + latency;
    let mut now = t_s[0];
    let mut active: i16 = initial;
    let mut k = 0;
    while k < n && switch(k) <= now {
        active = duty[k];
        k += 1;
    }
    f(Piece::Sample { index: 0 });
    let mut i = 1;
    while i < n {
        let next_switch = if k < n { switch(k) } else { f64::INFINITY };
        let end = t_s[i].min(next_switch);
        if end > now {
            f(Piece::Hold { h_s: end - now, duty: active });
            now = end;
        }
        if t_s[i] <= now {
            f(Piece::Sample { index: i });
            i += 1;
        }
        while k < n && switch(k) <= now {
            active = duty[k];
            k += 1;
        }
    }
}
