//! Cutting a log into the pieces a prediction is scored on.
//!
//! - Segments (open-loop protocols): a change of the segment key (a packet
//!   number), of the command when the protocol holds one command per
//!   segment, or a time gap of more than [`GAP_PERIODS`] sample periods
//!   starts a new segment. Each segment is predicted from the logged state
//!   at its first sample.
//! - Windows (closed-loop logs, `--horizon H`): windows of H seconds
//!   starting every H seconds, each predicted from the logged state at its
//!   first sample with the logged command held between samples. A window is
//!   skipped, and counted by reason, when it has a gap, an error flag, or a
//!   stale command (the same unsaturated value for [`STALE_SAMPLES`] samples
//!   or more: a logger that keeps printing the last command after the
//!   controller stopped).
//!
//! Start velocities come from central differences of the logged positions
//! within the piece (one-sided at its ends), never from a logged velocity
//! column, which may be filtered, scaled or late.

use std::collections::BTreeMap;

use model::State;

use crate::trace::Trace;

/// A gap longer than this many median sample periods splits the log.
pub const GAP_PERIODS: f64 = 3.0;
/// A command unchanged (and unsaturated) for this many samples is stale.
pub const STALE_SAMPLES: usize = 50;
/// Pieces with fewer samples than this are not scored.
pub const MIN_SAMPLES: usize = 3;

/// Samples `first..end` of a trace.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Piece {
    pub first: usize,
    pub end: usize,
}

impl Piece {
    pub fn len(&self) -> usize {
        self.end - self.first
    }

    pub fn is_empty(&self) -> bool {
        self.end <= self.first
    }
}

/// Why a window was not scored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum SkipReason {
    Gap,
    ErrorFlag,
    StaleCommand,
    TooShort,
}

impl SkipReason {
    pub fn key(&self) -> &'static str {
        match self {
            SkipReason::Gap => "gap",
            SkipReason::ErrorFlag => "error_flag",
            SkipReason::StaleCommand => "stale_command",
            SkipReason::TooShort => "too_short",
        }
    }
}

/// The pieces of one log and what was left out.
#[derive(Debug, Clone, Default)]
pub struct Plan {
    pub pieces: Vec<Piece>,
    pub skipped: BTreeMap<&'static str, usize>,
    /// The median sample period, s.
    pub period_s: f64,
}

/// The median interval between samples, s.
pub fn median_period_s(t_s: &[f64]) -> f64 {
    let mut d: Vec<f64> = t_s.windows(2).map(|w| w[1] - w[0]).collect();
    if d.is_empty() {
        return 0.0;
    }
    d.sort_by(f64::total_cmp);
    d[d.len() / 2]
}

/// Whether the interval before sample `i` is a gap.
fn gap_before(t_s: &[f64], i: usize, period_s: f64) -> bool {
    i > 0 && t_s[i] - t_s[i - 1] > GAP_PERIODS * period_s
}

/// Segments of an open-loop log.
pub fn segments(trace: &Trace, on_command: bool) -> Plan {
    let t = &trace.t_s;
    let period_s = median_period_s(t);
    let mut plan = Plan { period_s, ..Plan::default() };
    let mut first = 0;
    for i in 1..=t.len() {
        let split = i == t.len()
            || gap_before(t, i, period_s)
            || trace.segment_key.as_ref().is_some_and(|k| k[i] != k[i - 1])
            || (on_command && trace.duty[i] != trace.duty[i - 1]);
        if split {
            let p = Piece { first, end: i };
            if p.len() >= MIN_SAMPLES {
                plan.pieces.push(p);
            } else {
                *plan.skipped.entry(SkipReason::TooShort.key()).or_default() += 1;
            }
            first = i;
        }
    }
    plan
}

/// Per sample: the command has held one unsaturated value for at least
/// [`STALE_SAMPLES`] samples up to and including it.
fn stale_flags(trace: &Trace, full_duty: i16) -> Vec<bool> {
    let n = trace.len();
    let mut out = vec![false; n];
    let same = |i: usize| match &trace.command_raw {
        Some(c) => c[i] == c[i - 1],
        None => trace.duty[i] == trace.duty[i - 1],
    };
    let mut run = 1usize;
    for i in 0..n {
        if i > 0 && same(i) {
            run += 1;
        } else {
            run = 1;
        }
        out[i] = run >= STALE_SAMPLES && trace.duty[i].unsigned_abs() < full_duty.unsigned_abs();
    }
    out
}

/// Windows of `horizon_s` every `horizon_s` over a closed-loop log.
pub fn windows(trace: &Trace, horizon_s: f64, full_duty: i16) -> Plan {
    let t = &trace.t_s;
    let period_s = median_period_s(t);
    let mut plan = Plan { period_s, ..Plan::default() };
    let stale = stale_flags(trace, full_duty);
    let Some(&last) = t.last() else { return plan };
    let mut start_s = t[0];
    let mut first = 0usize;
    while start_s + horizon_s <= last + 1e-9 {
        while first < t.len() && t[first] < start_s - 1e-9 {
            first += 1;
        }
        let mut end = first;
        while end < t.len() && t[end] <= start_s + horizon_s + 1e-9 {
            end += 1;
        }
        let p = Piece { first, end };
        let reason = if p.len() < MIN_SAMPLES {
            Some(SkipReason::TooShort)
        } else if (first + 1..end).any(|i| gap_before(t, i, period_s)) {
            Some(SkipReason::Gap)
        } else if trace.error_flag.as_ref().is_some_and(|e| e[first..end].iter().any(|f| *f)) {
            Some(SkipReason::ErrorFlag)
        } else if stale[first..end].iter().any(|s| *s) {
            Some(SkipReason::StaleCommand)
        } else {
            None
        };
        match reason {
            Some(r) => *plan.skipped.entry(r.key()).or_default() += 1,
            None => plan.pieces.push(p),
        }
        start_s += horizon_s;
    }
    plan
}

/// The slope of `y` at sample `i`: a central difference over its two
/// neighbours, one-sided where a neighbour is missing or across a gap.
fn slope(t: &[f64], y: &[f64], i: usize, period_s: f64) -> f64 {
    let lo = if i > 0 && !gap_before(t, i, period_s) { i - 1 } else { i };
    let hi = if i + 1 < t.len() && !gap_before(t, i + 1, period_s) { i + 1 } else { i };
    if hi == lo { 0.0 } else { (y[hi] - y[lo]) / (t[hi] - t[lo]) }
}

/// The logged state at the piece's first sample: positions as logged
/// (absolute x when the log has it, else `x_base_m` plus the relative x),
/// velocities from differences of the positions.
pub fn start_state(trace: &Trace, p: Piece, x_base_m: f64) -> State {
    let i = p.first;
    let t = &trace.t_s;
    let period_s = median_period_s(t);
    let x_dot = if trace.x_recorded && !trace.cart_held { slope(t, &trace.x_m, i, period_s) } else { 0.0 };
    let (theta, theta_dot) = match &trace.theta_rad {
        Some(th) => (th[i], slope(t, th, i, period_s)),
        None => (std::f64::consts::PI, 0.0),
    };
    State { theta_rad: theta, theta_dot_rad_s: theta_dot, x_m: x_base_m + trace.x_m[i], x_dot_m_s: x_dot }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trace(t: Vec<f64>, duty: Vec<i16>) -> Trace {
        let x = (0..t.len()).map(|i| i as f64 * 0.01).collect();
        Trace::new("t", "csv", t, x, duty)
    }

    #[test]
    fn gaps_keys_and_command_changes_split_segments() {
        let t = vec![0.0, 0.01, 0.02, 0.03, 0.5, 0.51, 0.52, 0.53, 0.54, 0.55];
        let mut tr = trace(t, vec![5, 5, 5, 5, 7, 7, 7, 9, 9, 9]);
        let p = segments(&tr, false);
        assert_eq!(p.pieces, vec![Piece { first: 0, end: 4 }, Piece { first: 4, end: 10 }]);
        let p = segments(&tr, true);
        assert_eq!(p.pieces, vec![Piece { first: 0, end: 4 }, Piece { first: 4, end: 7 }, Piece { first: 7, end: 10 }]);
        tr.segment_key = Some(vec![0, 0, 0, 0, 0, 1, 1, 1, 1, 1]);
        let p = segments(&tr, false);
        assert_eq!(p.pieces, vec![Piece { first: 0, end: 4 }, Piece { first: 5, end: 10 }]);
        assert_eq!(p.skipped.get("too_short"), Some(&1));
    }

    #[test]
    fn windows_skip_gaps_flags_and_stale_commands() {
        let n = 200;
        let mut t: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
        for v in t.iter_mut().skip(30) {
            *v += 0.1; // a gap between samples 29 and 30
        }
        let duty: Vec<i16> = (0..n).map(|i| if i < 120 { (i % 7) as i16 } else { 3 }).collect();
        let mut tr = trace(t, duty);
        let mut flags = vec![false; n];
        flags[70] = true;
        tr.error_flag = Some(flags);
        let p = windows(&tr, 0.25, 255);
        assert_eq!(p.skipped.get("gap"), Some(&1), "{:?}", p.skipped);
        assert_eq!(p.skipped.get("error_flag"), Some(&1), "{:?}", p.skipped);
        assert!(p.skipped.get("stale_command").copied().unwrap_or(0) >= 1, "{:?}", p.skipped);
        assert!(p.pieces.iter().all(|w| tr.t_s[w.end - 1] - tr.t_s[w.first] <= 0.25 + 1e-9));
        assert!(!p.pieces.is_empty());
    }

    #[test]
    fn a_start_takes_velocities_from_positions() {
        let tr = trace(vec![0.0, 0.01, 0.02, 0.03], vec![0; 4]);
        let s = start_state(&tr, Piece { first: 1, end: 4 }, 0.2);
        assert!((s.x_m - 0.21).abs() < 1e-12);
        assert!((s.x_dot_m_s - 1.0).abs() < 1e-9, "{}", s.x_dot_m_s);
    }
}
