//! Gains chosen by the campaign (`twin tune`): a grid over the LQR weights
//! Q = diag(qθ, 1, qx, qẋ), R = 1, each candidate designed as sampled-data
//! gains and judged by a validation campaign on the fast path, its loop
//! margins and an objective.
//!
//! The objective is what a builder complains about: how far the cart and
//! the pendulum wander once balanced. J = p95(steady RMS x) / 1 cm +
//! p95(steady RMS θ) / one pendulum count, over the campaign's runs, from
//! 5 s after the catch ([`crate::metrics::STEADY_FROM_CATCH_S`]). A
//! candidate is feasible when every search run passes (the robustness
//! floor), the margins meet the verdict's rules, and the p95 time at the
//! duty cap stays under [`MAX_SATURATION_P95_S`] (gains that live at the
//! cap have no authority left for a disturbance). A feasible candidate
//! then catches a pendulum from a hand's lift in every one of a hand-lift
//! campaign's runs ([`Campaign::hand_lifts`]), or is not feasible: the
//! quiet designs first chosen without it lose that catch
//! (docs/quiet-balance.md). The lowest J wins.
//!
//! Measured on the seed (docs/quiet-balance.md): the weight on x is what
//! moves J, from ≈ 55 mm RMS with the builder's Q = I to ≈ 5 mm.

use controllers::design::{self, Method};
use model::Rig;
use nalgebra::{DMatrix, DVector};

use super::{Campaign, Progress, Report, run_indices, shard_indices};
use crate::error::TwinError;

pub const Q_THETA: [f64; 3] = [1.0, 10.0, 100.0];
pub const Q_X: [f64; 6] = [10.0, 30.0, 100.0, 300.0, 1000.0, 3000.0];
pub const Q_X_DOT: [f64; 2] = [1.0, 10.0];

/// The steady RMS of x the objective counts as one unit, m (the 1 cm).
pub const TARGET_RMS_X_M: f64 = 0.01;
/// A feasible candidate's p95 time at the duty cap per run, s.
pub const MAX_SATURATION_P95_S: f64 = 0.05;

/// One candidate and how its campaign went.
#[derive(Debug, Clone)]
pub struct Candidate {
    /// diag(Q) for (θ, θ̇, x, ẋ).
    pub q: [f64; 4],
    pub k: [f64; 4],
    /// The observer, integral and dead band designed with K (the search's
    /// additions, the same for every candidate).
    pub balance: design::BalanceParams,
    pub report: Report,
    /// p95 of the runs' steady RMS x (m) and θ (rad).
    pub p95_rms_x_m: f64,
    pub p95_rms_theta_rad: f64,
    pub p95_saturation_s: f64,
    /// The hand lifts' pass rate, when they ran (feasible so far).
    pub hand_pass_rate: Option<f64>,
    /// J when feasible.
    pub score: Option<f64>,
    /// Why not feasible.
    pub why_not: Vec<String>,
}

/// The sampled-data LQR gains of `q` (R = 1) for `rig` at `period_s`.
pub fn design_k(rig: &Rig, q: [f64; 4], period_s: f64) -> Result<[f64; 4], TwinError> {
    let (a, b) = design::upright_ab(rig);
    let qm = DMatrix::from_diagonal(&DVector::from_row_slice(&q));
    let r = DMatrix::from_element(1, 1, 1.0);
    let d = design::design(Method::Sampled, &a, &b, &qm, &r, Some(period_s))?;
    let kr = d.k_row();
    Ok([kr[0], kr[1], kr[2], kr[3]])
}

/// The radians of one pendulum count on `rig` (the θ unit of J).
pub fn theta_count_rad(rig: &Rig) -> f64 {
    rig.hardware.as_ref().map_or(2.0 * std::f64::consts::PI / 1024.0, |h| 2.0 * std::f64::consts::PI / h.pendulum_encoder.counts_per_rev.value)
}

/// Judges a candidate's campaign.
pub fn judge(q: [f64; 4], k: [f64; 4], balance: design::BalanceParams, report: Report, theta_count_rad: f64) -> Candidate {
    let p95 = |name: &str| report.distributions.get(name).and_then(|d| d.p95).unwrap_or(f64::INFINITY);
    let (x, th, sat) = (p95("steady_rms_x_m"), p95("steady_rms_theta_rad"), p95("time_in_saturation_s"));
    let mut why_not = Vec::new();
    if report.failed > 0 {
        why_not.push(format!("{} of {} runs failed", report.failed, report.records.len()));
    }
    // The margins' rules (the pass-rate rule is the floor above).
    why_not.extend(report.verdict_reasons.iter().filter(|r| !r.starts_with("pass rate")).cloned());
    if sat > MAX_SATURATION_P95_S {
        why_not.push(format!("p95 time at the duty cap {sat:.3} s > {MAX_SATURATION_P95_S} s"));
    }
    if !(x.is_finite() && th.is_finite()) {
        why_not.push("no steady window in some runs".into());
    }
    let score = why_not.is_empty().then(|| x / TARGET_RMS_X_M + th / theta_count_rad);
    Candidate { q, k, balance, report, p95_rms_x_m: x, p95_rms_theta_rad: th, p95_saturation_s: sat, hand_pass_rate: None, score, why_not }
}

/// Adds a candidate's hand-lift campaign: it must catch at the verdict's
/// pass rate. (Not every run, as the balance runs must: the builder's
/// gains, which catch from the builder's hand on the real rig, lose 1 of
/// 200 drawn lifts at the track end; docs/validate.md.)
pub fn judge_hand(c: &mut Candidate, hand: &Report) {
    c.hand_pass_rate = Some(hand.pass_rate);
    if hand.pass_rate < hand.rules.min_pass_rate {
        c.why_not.push(format!("{} of {} hand lifts lost", hand.failed, hand.records.len()));
        c.score = None;
    }
}

/// What a candidate's Q designs: K and the balancing additions.
pub type CandidateDesign<'a> = &'a dyn Fn([f64; 4]) -> Result<([f64; 4], design::BalanceParams), TwinError>;

/// Every candidate's campaign (`base`'s rig, seed, runs and limits; its
/// gains and additions replaced by `design`'s), then, for one still
/// feasible, `hand_runs` hand lifts ([`Campaign::hand_lifts`]); each handed
/// to `on_row` as it ends; the index of the lowest J among the feasible.
pub fn tune(
    base: &Campaign,
    design: CandidateDesign,
    hand_runs: u64,
    jobs: usize,
    progress: &dyn Fn(&[f64; 4]) -> Box<dyn Progress>,
    on_row: &mut dyn FnMut(&Candidate),
) -> Result<(Vec<Candidate>, Option<usize>), TwinError> {
    let unit = theta_count_rad(&base.rig);
    let mut rows = Vec::new();
    for q_theta in Q_THETA {
        for q_x in Q_X {
            for q_x_dot in Q_X_DOT {
                let q = [q_theta, 1.0, q_x, q_x_dot];
                let (k, balance) = design(q)?;
                let campaign = Campaign { k, gains_source: "tune".into(), firmware: None, balance: balance.clone(), ..base.clone() };
                let records = run_indices(&campaign, &shard_indices(base.runs, None), jobs, progress(&q).as_ref())?;
                let mut row = judge(q, k, balance, campaign.report(None, records, 0.0), unit);
                if hand_runs > 0 && row.score.is_some() {
                    let hand = campaign.hand_lifts(hand_runs);
                    let records = run_indices(&hand, &shard_indices(hand_runs, None), jobs, progress(&q).as_ref())?;
                    judge_hand(&mut row, &hand.report(None, records, 0.0));
                }
                on_row(&row);
                rows.push(row);
            }
        }
    }
    let best = rows.iter().enumerate().filter_map(|(i, r)| r.score.map(|s| (i, s))).min_by(|a, b| a.1.total_cmp(&b.1)).map(|(i, _)| i);
    Ok((rows, best))
}
