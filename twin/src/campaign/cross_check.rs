//! The fast path's safety net. A campaign on the analytic plant (RK4, one
//! step per physics step: ≈ 20× faster than rapier in the loop) re-runs a
//! subset of its runs on the rapier plant: every run that failed, and a
//! random sample of the others. A run whose verdict differs between the two
//! plants fails the campaign: the fast path then cannot be trusted for
//! these gains, and the user re-runs on rapier.
//!
//! Which runs are sampled depends on (seed, index, runs, fraction) only, so
//! a shard re-runs exactly its own share of the whole campaign's sample and
//! the merged cross-check equals the one-machine cross-check.

use serde::{Deserialize, Serialize};

use super::report::distribution;
use super::{Campaign, CampaignPlant, Progress, RunRecord, run_indices};
use crate::error::TwinError;
use crate::rng::Rng;

/// A pass whose max |x| or max |θ| reaches this fraction of its limit is
/// re-run on rapier, every one. Measured on the seed's builder gains, 10 000
/// runs, seed 1: of the 24 runs that pass on the fast path and fail on
/// rapier, 20 had max |x| ≥ 0.8 of the 0.30 m limit (the lowest 0.193 m).
pub const BORDERLINE_FRACTION: f64 = 0.8;

/// Fewest runs the random sample aims at on a small campaign.
pub const MIN_SAMPLE_RUNS: f64 = 20.0;

/// Why a run was re-run on rapier.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Reason {
    /// It failed on the analytic plant.
    Failed,
    /// It passed within [`BORDERLINE_FRACTION`] of a limit: where verdicts flip.
    Borderline,
    /// It is in the random sample of the other passes.
    Sampled,
}

/// One run on both plants.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CrossCheckRun {
    pub index: u64,
    pub reason: Reason,
    pub analytic_pass: bool,
    pub rapier_pass: bool,
    pub analytic_max_abs_x_m: f64,
    pub rapier_max_abs_x_m: f64,
    pub analytic_max_abs_theta_rad: f64,
    pub rapier_max_abs_theta_rad: f64,
}

impl CrossCheckRun {
    pub fn agrees(&self) -> bool {
        self.analytic_pass == self.rapier_pass
    }
}

/// The cross-check of a campaign (or of one shard).
///
/// Per-run verdicts cannot be required to agree: a balance run's max |x|
/// over 10 s with a tap depends on the phase of the cart's limit cycle when
/// the tap comes, and that phase decorrelates between any two integrators
/// after a few seconds. Measured on the seed, 1000 runs, seed 1: rapier
/// and the converged reference (RK4 at 25 µs) disagree on 3 verdicts, the
/// fast path (RK4 at 1 ms) and the reference on 3 as well (docs/validate.md).
/// What must agree is the campaign's verdict: the rapier campaign's pass
/// rate is estimated from the re-runs (stratified: every failure and every
/// borderline pass re-run, a random sample of the other passes), and a
/// campaign the fast path calls safe
/// fails when that estimate is not [`SAFE_SIGMAS`] standard errors above
/// the minimum (too close to call on the fast path), or when the sample
/// shows a systematic bias in max |x| (a model difference, not chaos).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CrossCheck {
    /// The fraction of passing runs sampled (besides every failure).
    pub sample_fraction: f64,
    pub failures_rerun: u64,
    #[serde(default)]
    pub borderline_rerun: u64,
    pub sampled_rerun: u64,
    /// Runs whose verdict differs between the plants (reported; see above).
    pub verdict_flips: Vec<u64>,
    pub analytic_pass_rate: f64,
    /// The rapier campaign's pass rate as estimated from the re-runs, and
    /// its standard error.
    pub rapier_pass_rate: f64,
    pub rapier_pass_rate_se: f64,
    /// Mean of max|x|_rapier − max|x|_analytic over the random sample, m,
    /// and its standard error.
    pub max_x_bias_m: f64,
    pub max_x_bias_se_m: f64,
    /// |max|x|_analytic − max|x|_rapier| over all re-run runs, m: p50, p95, max.
    pub abs_diff_max_x_m: [f64; 3],
    /// The same for max |θ|, rad.
    pub abs_diff_max_theta_rad: [f64; 3],
    /// Why the cross-check fails the campaign (empty: it agrees).
    pub disagreements: Vec<String>,
    pub runs: Vec<CrossCheckRun>,
}

/// The fast path calls gains safe only when the estimated rapier pass rate
/// is this many standard errors above the minimum: the estimate's own, and
/// the campaign's binomial error √(p(1−p)/N). Measured on the seed's
/// builder gains, 10 000 runs, seed 1: the fast path passed 99.04 %, rapier
/// 98.99 %, and the cross-check estimated rapier's 99.02 %. The same plant
/// statistically, on either side of 99 % by a few runs; with the binomial
/// error (0.10 %) the fast path refuses to call it, and rapier's verdict
/// is NOT SAFE too.
pub const SAFE_SIGMAS: f64 = 1.0;
/// Confidence of the bias test, in standard errors.
pub const SIGMAS: f64 = 3.0;
/// A bias in max |x| below this is not a model difference worth failing on, m.
pub const MAX_X_BIAS_FLOOR_M: f64 = 0.005;

/// The fraction of a campaign of `runs` runs that is sampled: `fraction`,
/// but at least [`MIN_SAMPLE_RUNS`] runs' worth.
pub fn effective_fraction(fraction: f64, runs: u64) -> f64 {
    if fraction <= 0.0 {
        return 0.0;
    }
    fraction.max(MIN_SAMPLE_RUNS / runs.max(1) as f64).min(1.0)
}

/// Whether run `index` is in the random sample.
pub fn sampled(seed: u64, index: u64, fraction: f64) -> bool {
    // Its own stream, apart from the run's draws: (seed, index) with the
    // seed's bits turned, so the sample does not correlate with the runs.
    let u = (Rng::derive(seed ^ 0x5a5a_c0ff_ee00_0001, index).next_u64() >> 11) as f64 / (1u64 << 53) as f64;
    u < fraction
}

/// Re-runs on rapier the runs of `records` that need it and compares.
pub fn cross_check(campaign: &Campaign, records: &[RunRecord], jobs: usize, progress: &dyn Progress) -> Result<Vec<CrossCheckRun>, TwinError> {
    let CampaignPlant::Analytic { cross_check_fraction, .. } = campaign.limits.plant else {
        return Ok(Vec::new());
    };
    let fraction = effective_fraction(cross_check_fraction, campaign.runs);
    let lim = &campaign.limits;
    let borderline = |r: &RunRecord| r.max_abs_x_m >= BORDERLINE_FRACTION * lim.max_abs_x_m || r.max_abs_theta_rad >= BORDERLINE_FRACTION * lim.max_abs_theta_rad;
    let chosen: Vec<(&RunRecord, Reason)> = records
        .iter()
        .filter_map(|r| {
            if !r.pass {
                Some((r, Reason::Failed))
            } else if borderline(r) {
                Some((r, Reason::Borderline))
            } else if sampled(campaign.seed, r.index, fraction) {
                Some((r, Reason::Sampled))
            } else {
                None
            }
        })
        .collect();
    let mut on_rapier = campaign.clone();
    on_rapier.limits.plant = CampaignPlant::Rapier;
    let indices: Vec<u64> = chosen.iter().map(|(r, _)| r.index).collect();
    let rapier = run_indices(&on_rapier, &indices, jobs, progress)?;
    Ok(chosen
        .iter()
        .zip(&rapier)
        .map(|((a, reason), r)| CrossCheckRun {
            index: a.index,
            reason: *reason,
            analytic_pass: a.pass,
            rapier_pass: r.pass,
            analytic_max_abs_x_m: a.max_abs_x_m,
            rapier_max_abs_x_m: r.max_abs_x_m,
            analytic_max_abs_theta_rad: a.max_abs_theta_rad,
            rapier_max_abs_theta_rad: r.max_abs_theta_rad,
        })
        .collect())
}

/// The summary of the re-runs `runs` of the campaign whose analytic
/// records are `records`, checked against `min_pass_rate`.
pub fn summarise(sample_fraction: f64, mut runs: Vec<CrossCheckRun>, records: &[RunRecord], min_pass_rate: f64) -> CrossCheck {
    runs.sort_by_key(|r| r.index);
    let spread = |f: &dyn Fn(&CrossCheckRun) -> f64| {
        let d = distribution(&runs.iter().map(f).collect::<Vec<f64>>(), 1);
        [d.p50.unwrap_or(0.0), d.p95.unwrap_or(0.0), d.max.unwrap_or(0.0)]
    };
    let n = records.len().max(1) as f64;
    let n_pass = records.iter().filter(|r| r.pass).count() as f64;
    let sampled: Vec<&CrossCheckRun> = runs.iter().filter(|r| r.reason == Reason::Sampled).collect();
    // Failures and borderline passes are all re-run: counted exactly.
    let exact_rapier_pass = runs.iter().filter(|r| r.reason != Reason::Sampled && r.rapier_pass).count() as f64;
    let n_borderline = runs.iter().filter(|r| r.reason == Reason::Borderline).count() as f64;
    // Of the other passes, the share rapier passes too, from the sample.
    let n_far = (n_pass - n_borderline).max(0.0);
    let ns = sampled.len() as f64;
    let ks = sampled.iter().filter(|r| r.rapier_pass).count() as f64;
    let q = if ns > 0.0 { ks / ns } else { 1.0 };
    let fpc = if n_far > 0.0 { (1.0 - ns / n_far).max(0.0) } else { 0.0 };
    let rapier_pass_rate = (n_far * q + exact_rapier_pass) / n;
    let rapier_pass_rate_se = if ns > 1.0 { n_far / n * (q * (1.0 - q) / (ns - 1.0) * fpc).sqrt() } else { 0.0 };
    // The campaign's own binomial error: within it of the minimum, the
    // verdict is the luck of the draws, and the fast path does not call it.
    let campaign_se = (rapier_pass_rate * (1.0 - rapier_pass_rate) / n).sqrt();
    let decision_se = (rapier_pass_rate_se.powi(2) + campaign_se.powi(2)).sqrt();
    let d: Vec<f64> = sampled.iter().map(|r| r.rapier_max_abs_x_m - r.analytic_max_abs_x_m).collect();
    let (bias, bias_se) = mean_and_se(&d);
    let analytic_pass_rate = n_pass / n;
    let mut disagreements = Vec::new();
    if analytic_pass_rate >= min_pass_rate && rapier_pass_rate - SAFE_SIGMAS * decision_se < min_pass_rate {
        disagreements.push(format!(
            "the re-runs put the rapier campaign's pass rate at {:.2} % (± {:.2} % with the campaign's own binomial error), too close to the minimum {:.2} % to call safe on the fast path (which has {:.2} %)",
            100.0 * rapier_pass_rate,
            100.0 * decision_se,
            100.0 * min_pass_rate,
            100.0 * analytic_pass_rate
        ));
    }
    if bias.abs() > SIGMAS * bias_se && bias.abs() > MAX_X_BIAS_FLOOR_M {
        disagreements.push(format!(
            "max |x| is systematically {} on rapier by {:.1} ± {:.1} mm over {} sampled runs: the plants differ",
            if bias > 0.0 { "larger" } else { "smaller" },
            1e3 * bias.abs(),
            1e3 * bias_se,
            d.len()
        ));
    }
    CrossCheck {
        sample_fraction,
        failures_rerun: runs.iter().filter(|r| r.reason == Reason::Failed).count() as u64,
        borderline_rerun: n_borderline as u64,
        sampled_rerun: sampled.len() as u64,
        verdict_flips: runs.iter().filter(|r| !r.agrees()).map(|r| r.index).collect(),
        analytic_pass_rate,
        rapier_pass_rate,
        rapier_pass_rate_se,
        max_x_bias_m: bias,
        max_x_bias_se_m: bias_se,
        abs_diff_max_x_m: spread(&|r| (r.analytic_max_abs_x_m - r.rapier_max_abs_x_m).abs()),
        abs_diff_max_theta_rad: spread(&|r| (r.analytic_max_abs_theta_rad - r.rapier_max_abs_theta_rad).abs()),
        disagreements,
        runs,
    }
}

fn mean_and_se(v: &[f64]) -> (f64, f64) {
    if v.len() < 2 {
        return (v.first().copied().unwrap_or(0.0), f64::INFINITY);
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sample_has_about_the_asked_fraction_and_a_floor() {
        let n = (0..20_000).filter(|&i| sampled(7, i, 0.01)).count();
        assert!((150..=250).contains(&n), "{n} of 20 000 sampled at 1 %");
        assert_eq!(effective_fraction(0.01, 1000), 0.02);
        assert_eq!(effective_fraction(0.01, 10_000), 0.01);
        assert_eq!(effective_fraction(0.0, 10_000), 0.0);
        assert_eq!(effective_fraction(0.5, 10), 1.0);
    }

    fn record(index: u64, pass: bool) -> RunRecord {
        RunRecord {
            index,
            pass,
            kill_reason: None,
            settle_time_s: None,
            max_abs_x_m: 0.1,
            max_abs_theta_rad: 0.05,
            max_abs_force_n: 1.0,
            time_in_saturation_s: 0.0,
            failed: Vec::new(),
            time_to_catch_s: None,
            track_used_m: None,
            catches: None,
            steady_rms_x_m: None,
            steady_rms_theta_rad: None,
        }
    }

    fn rerun(index: u64, reason: Reason, analytic_pass: bool, rapier_pass: bool, dx: f64) -> CrossCheckRun {
        CrossCheckRun {
            index,
            reason,
            analytic_pass,
            rapier_pass,
            analytic_max_abs_x_m: 0.1,
            rapier_max_abs_x_m: 0.1 + dx,
            analytic_max_abs_theta_rad: 0.05,
            rapier_max_abs_theta_rad: 0.05,
        }
    }

    /// 1000 runs, 10 failures (all re-run; rapier passes one), 10 borderline
    /// passes (all re-run; rapier fails one), every 10th run (a pass)
    /// sampled, the first `flips_in_sample` failing on rapier.
    fn campaign(flips_in_sample: u64, bias_m: f64, min_pass_rate: f64) -> CrossCheck {
        let records: Vec<RunRecord> = (0..1000).map(|i| record(i, i % 100 != 7)).collect();
        let mut runs = Vec::new();
        for r in &records {
            if !r.pass {
                runs.push(rerun(r.index, Reason::Failed, false, r.index == 7, 0.0));
            } else if r.index % 100 == 3 {
                runs.push(rerun(r.index, Reason::Borderline, true, r.index != 3, 0.0));
            } else if r.index % 10 == 0 {
                let k = r.index / 10;
                // Noise of ±1 cm about the bias.
                let noise = if k % 2 == 0 { 0.01 } else { -0.01 };
                runs.push(rerun(r.index, Reason::Sampled, true, k >= flips_in_sample, bias_m + noise));
            }
        }
        summarise(0.1, runs, &records, min_pass_rate)
    }

    #[test]
    fn chaos_like_flips_do_not_fail_a_campaign_but_a_low_rapier_pass_rate_does() {
        let quiet = campaign(1, 0.0, 0.95);
        assert_eq!((quiet.failures_rerun, quiet.borderline_rerun, quiet.sampled_rerun), (10, 10, 100));
        assert_eq!(quiet.verdict_flips, vec![0, 3, 7]);
        assert!((quiet.analytic_pass_rate - 0.99).abs() < 1e-12);
        // (980 other passes · 99/100 + 9 borderline + 1 failure) / 1000
        assert!((quiet.rapier_pass_rate - 0.9802).abs() < 1e-9, "{}", quiet.rapier_pass_rate);
        assert!((quiet.rapier_pass_rate_se - 0.98 * (0.99f64 * 0.01 / 99.0 * (1.0 - 100.0 / 980.0)).sqrt()).abs() < 1e-12);
        assert!(quiet.disagreements.is_empty(), "{:?}", quiet.disagreements);
        let bad = campaign(30, 0.0, 0.95);
        assert!(bad.rapier_pass_rate < 0.8);
        assert_eq!(bad.disagreements.len(), 1, "{:?}", bad.disagreements);
        assert!(bad.disagreements[0].contains("pass rate"));
        // The same quiet campaign against a minimum just under its pass
        // rate: too close to call on the fast path.
        let close = campaign(1, 0.0, 0.98);
        assert_eq!(close.disagreements.len(), 1, "{:?}", close.disagreements);
        assert!(close.disagreements[0].contains("too close"));
        // A clean sample: the estimate is the exact strata plus the sample,
        // no error left to hold against a design with margin.
        let clean = campaign(0, 0.0, 0.98);
        assert!((clean.rapier_pass_rate - 0.99).abs() < 1e-9 && clean.rapier_pass_rate_se == 0.0, "{clean:?}");
        assert!(clean.disagreements.is_empty(), "{:?}", clean.disagreements);
        // Already failing on the fast path: nothing to add.
        assert!(campaign(1, 0.0, 0.995).disagreements.is_empty());
    }

    #[test]
    fn a_systematic_bias_in_max_x_fails_and_noise_does_not() {
        assert!(campaign(0, 0.0005, 0.95).disagreements.is_empty());
        let biased = campaign(0, 0.02, 0.95);
        assert!((biased.max_x_bias_m - 0.02).abs() < 2e-3, "{}", biased.max_x_bias_m);
        assert_eq!(biased.disagreements.len(), 1, "{:?}", biased.disagreements);
        assert!(biased.disagreements[0].contains("systematically larger"));
    }
}
