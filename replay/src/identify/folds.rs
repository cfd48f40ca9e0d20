//! Cross-validation: held-out predictions and the folds of a single log.

use model::Rig;

use super::{Case, ChannelRmse, FOLDS, inner};
use crate::error::ReplayError;
use crate::piecewise::{Acc, Cut, PieceOptions, replay_pieces};

/// Adds the analytic plant's errors on `cases` (true state against the log).
/// `latency_s`: the fitted command latency, if it was fitted.
pub(super) fn accumulate(acc: &mut Acc, cases: &[&Case], rig: &Rig, latency_s: Option<f64>) -> Result<(), ReplayError> {
    for c in cases {
        let r = replay_pieces(&c.trace, rig, c.cut, None, PieceOptions { detached: c.detached, latency_s, ..inner() })?;
        let s = &r.series;
        for i in 0..c.trace.len() {
            if !s.x_true[i].is_finite() {
                continue;
            }
            let ex = c.trace.x_recorded.then(|| s.x_true[i] - s.x_logged[i]);
            let et = c.trace.theta_rad.as_ref().map(|th| s.theta_true[i] - th[i]);
            acc.add(ex, et);
        }
    }
    Ok(())
}

pub(super) fn finish(acc: Acc) -> ChannelRmse {
    let s = acc.score();
    ChannelRmse { x: s.rmse_x, theta: s.rmse_theta }
}

/// A one-file case as [`FOLDS`] cases, each with every FOLDS-th piece (the
/// others' samples marked as gaps so they are not cut into pieces).
pub(super) fn split_folds(c: &Case) -> Vec<Case> {
    let plan = match c.cut {
        Cut::Segments { on_command } => crate::pieces::segments(&c.trace, on_command),
        Cut::Windows { horizon_s } => crate::pieces::windows(&c.trace, horizon_s, i16::MAX),
    };
    let n = plan.pieces.len().min(FOLDS).max(1);
    (0..n)
        .map(|k| {
            let mut t = c.trace.clone();
            // Keep the fold's pieces, as their own segments.
            let keep: Vec<_> = plan.pieces.iter().enumerate().filter(|(i, _)| i % n == k).map(|(_, p)| *p).collect();
            let idx: Vec<usize> = keep.iter().flat_map(|p| p.first..p.end).collect();
            let key: Vec<i64> = keep.iter().enumerate().flat_map(|(j, p)| std::iter::repeat_n(j as i64, p.len())).collect();
            let pick = |v: &Vec<f64>| idx.iter().map(|&i| v[i]).collect::<Vec<f64>>();
            t.t_s = pick(&c.trace.t_s);
            t.x_m = pick(&c.trace.x_m);
            t.theta_rad = c.trace.theta_rad.as_ref().map(pick);
            t.duty = idx.iter().map(|&i| c.trace.duty[i]).collect();
            t.command_raw = c.trace.command_raw.as_ref().map(pick);
            t.error_flag = c.trace.error_flag.as_ref().map(|e| idx.iter().map(|&i| e[i]).collect());
            t.segment_key = Some(key);
            t.x_start_m = c.trace.x_start_m;
            Case { name: format!("{} fold {k}", c.name), trace: t, cut: Cut::Segments { on_command: false }, detached: c.detached, weight: c.weight }
        })
        .collect()
}

