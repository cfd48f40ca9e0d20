//! A search over Q: for each candidate weighting, design the sampled-data
//! gains and run the same campaign on them.

use super::{Campaign, Progress, Report, run_indices, shard_indices};
use crate::error::TwinError;

/// The weights tried: Q = diag(qθ, 1, qx, 1), R = 1.
pub const Q_THETA: [f64; 3] = [1.0, 10.0, 100.0];
pub const Q_X: [f64; 4] = [1.0, 10.0, 100.0, 1000.0];

/// One candidate and its campaign.
#[derive(Debug, Clone)]
pub struct SweepRow {
    pub q_theta: f64,
    pub q_x: f64,
    pub k: [f64; 4],
    pub report: Report,
}

impl SweepRow {
    /// The 95th percentile of max |x| over the runs, m.
    pub fn p95_max_abs_x_m(&self) -> f64 {
        self.report.distributions["max_abs_x_m"].p95.unwrap_or(f64::NAN)
    }
}

/// Every candidate's campaign (`base`'s rig, seed, runs, limits and rules;
/// its gains are replaced), in order, each handed to `on_row` as it ends;
/// `progress` makes what is told of each candidate's runs. The best:
/// highest pass rate, then lowest p95 max |x|.
pub fn sweep_q(
    base: &Campaign,
    jobs: usize,
    progress: &dyn Fn(f64, f64) -> Box<dyn Progress>,
    on_row: &mut dyn FnMut(&SweepRow),
) -> Result<(Vec<SweepRow>, Option<usize>), TwinError> {
    let rig = &base.rig;
    let period = rig.hardware.as_ref().map_or(0.002, |h| h.control.period_s.value);
    let mut rows = Vec::new();
    let mut best: Option<usize> = None;
    for q_theta in Q_THETA {
        for q_x in Q_X {
            let k = super::tune::design_k(rig, [q_theta, 1.0, q_x, 1.0], period)?;
            let campaign = Campaign { k, gains_source: "sweep".into(), firmware: None, ..base.clone() };
            let records = run_indices(&campaign, &shard_indices(base.runs, None), jobs, progress(q_theta, q_x).as_ref())?;
            let row = SweepRow { q_theta, q_x, k, report: campaign.report(None, records, 0.0) };
            let better = match best.map(|i| &rows[i]) {
                None => true,
                Some(b) => {
                    let b: &SweepRow = b;
                    row.report.pass_rate > b.report.pass_rate || (row.report.pass_rate == b.report.pass_rate && row.p95_max_abs_x_m() < b.p95_max_abs_x_m())
                }
            };
            on_row(&row);
            rows.push(row);
            if better {
                best = Some(rows.len() - 1);
            }
        }
    }
    Ok((rows, best))
}
