//! A campaign's report: distributions of the runs' metrics, kill reasons,
//! the margins of the nominal sampled-data loop, and the verdict.

use std::collections::BTreeMap;

use controllers::design::SwingUpParams;
use serde::{Deserialize, Serialize};

use super::cross_check::{self, CrossCheck, CrossCheckRun};
use super::{Campaign, CampaignLimits, CampaignPlant, RunRecord};
use crate::margins::{Drive, LoopSpec, Margins, margins};

/// The complete loop's margins at the two places it can be broken.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoopMargins {
    /// At the controller's force, applied as decided.
    pub force: Margins,
    /// At the motor's input: the firmware's back-EMF compensation on its
    /// velocity estimate and the rotor's inertia included (absent without
    /// a motor model).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motor: Option<Margins>,
}

/// Percentiles of one metric over the runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Distribution {
    pub count: usize,
    pub min: Option<f64>,
    pub p05: Option<f64>,
    pub p50: Option<f64>,
    pub p95: Option<f64>,
    pub max: Option<f64>,
    /// Histogram over [min, max] in `bins` equal bins.
    pub histogram: Vec<u64>,
}

pub fn distribution(values: &[f64], bins: usize) -> Distribution {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let q = |p: f64| -> Option<f64> {
        if v.is_empty() {
            return None;
        }
        let i = ((v.len() - 1) as f64 * p).round() as usize;
        Some(v[i])
    };
    let mut histogram = vec![0u64; bins];
    if let (Some(&lo), Some(&hi)) = (v.first(), v.last()) {
        let w = (hi - lo).max(1e-300);
        for &x in &v {
            let b = (((x - lo) / w) * bins as f64).floor() as usize;
            histogram[b.min(bins - 1)] += 1;
        }
    }
    Distribution { count: v.len(), min: v.first().copied(), p05: q(0.05), p50: q(0.5), p95: q(0.95), max: v.last().copied(), histogram }
}

/// What makes gains safe to flash.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VerdictRules {
    pub min_pass_rate: f64,
    /// The loop must tolerate at least this gain change either way, dB.
    pub min_gain_margin_db: f64,
    pub min_phase_margin_deg: f64,
    pub min_delay_margin_s: f64,
}

impl Default for VerdictRules {
    fn default() -> Self {
        VerdictRules { min_pass_rate: 0.99, min_gain_margin_db: 3.0, min_phase_margin_deg: 30.0, min_delay_margin_s: 0.001 }
    }
}

/// The campaign's report: everything but `wall_time_s` is a pure function
/// of (rig, gains, seed, runs, limits).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    pub rig: String,
    pub rig_fingerprint: String,
    pub k: [f64; 4],
    pub gains_source: String,
    pub seed: u64,
    pub runs: u64,
    /// `Some("i/n")` for one shard of a campaign.
    pub shard: Option<String>,
    pub limits: CampaignLimits,
    pub rules: VerdictRules,
    pub passed: u64,
    pub failed: u64,
    pub pass_rate: f64,
    /// The margins the verdict judges: K on the per-axis estimator at the
    /// controller's force, on the nominal rig at its latency (the loop as
    /// it was judged before the complete model below).
    pub margins: Margins,
    /// The complete flashed loop (`twin::margins`: the filter, integral and
    /// feed-forward included, a filter build's earlier sample, the rig as
    /// measured): at the controller's force and at the DC motor's input.
    /// Reported, not judged yet (docs/validate.md says why).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loop_margins: Option<LoopMargins>,
    /// A gains file with a catch: the loops of its K and of the blends on
    /// the way to the law's ([`CATCH_SHARES`]), judged as the nominal one.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub catch_margins: Vec<CatchMargins>,
    pub distributions: BTreeMap<String, Distribution>,
    pub kill_reasons: BTreeMap<String, u64>,
    pub safe_to_flash: bool,
    pub verdict_reasons: Vec<String>,
    pub records: Vec<RunRecord>,
    /// Processor in the loop: the firmware ELF every run ran on (absent: SIL).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub firmware: Option<String>,
    /// A swing-up campaign's parameters (absent: balance runs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub swing_up: Option<SwingUpParams>,
    /// The observer, integral and dead band every run balanced with.
    #[serde(default, skip_serializing_if = "controllers::design::BalanceParams::is_empty")]
    pub balance: controllers::design::BalanceParams,
    /// The fast path's re-runs on rapier (absent: the campaign ran on rapier).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cross_check: Option<CrossCheck>,
    /// Seconds of wall clock the campaign took; `None` in a report written
    /// with `--no-wall-time`, whose bytes then depend on the campaign alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_time_s: Option<f64>,
}

impl Report {
    /// Adds the cross-check of an analytic campaign: when the re-runs put
    /// the rapier campaign's pass rate too close to the minimum, or show the
    /// plants differ (`cross_check::summarise`), the gains are not safe to
    /// flash on this evidence.
    pub fn with_cross_check(mut self, runs: Vec<CrossCheckRun>) -> Report {
        let CampaignPlant::Analytic { cross_check_fraction, .. } = self.limits.plant else {
            return self;
        };
        let c = cross_check::summarise(cross_check::effective_fraction(cross_check_fraction, self.runs), runs, &self.records, self.rules.min_pass_rate);
        if !c.disagreements.is_empty() {
            for why in &c.disagreements {
                self.verdict_reasons.push(format!("rapier cross-check: {why}; validate without --plant analytic"));
            }
            self.safe_to_flash = false;
        }
        self.cross_check = Some(c);
        self
    }
}

/// Assemble the report of `campaign` from the records (sorted by index),
/// whatever order or machine they came from.
pub fn report(campaign: &Campaign, shard: Option<(u64, u64)>, mut records: Vec<RunRecord>, wall_time_s: f64) -> Report {
    let Campaign { rig, k, rules, .. } = campaign;
    let (k, rules) = (*k, *rules);
    records.sort_by_key(|r| r.index);
    let passed = records.iter().filter(|r| r.pass).count() as u64;
    let failed = records.len() as u64 - passed;
    let pass_rate = if records.is_empty() { 0.0 } else { passed as f64 / records.len() as f64 };
    let h = rig.hardware.as_ref();
    let judged = LoopSpec::state_feedback(
        k,
        campaign.nominal_period_s(),
        h.map_or(0.0, |h| h.control.latency_s.value),
        h.map_or(10, |h| h.control.velocity_window_samples.value as usize),
    );
    let mg = margins(rig, &judged);
    // Every run builds the same configuration, so a failure here has
    // already failed the runs; the block is then left out.
    let loop_margins = campaign.loop_spec().ok().map(|(plant, spec)| LoopMargins {
        force: margins(&plant, &spec.at_force()),
        motor: matches!(spec.drive, Drive::Motor { .. }).then(|| margins(&plant, &spec)),
    });
    let mut distributions = BTreeMap::new();
    let col = |f: &dyn Fn(&RunRecord) -> Option<f64>| records.iter().filter_map(f).collect::<Vec<f64>>();
    distributions.insert("settle_time_s".to_string(), distribution(&col(&|r| r.settle_time_s), 20));
    distributions.insert("max_abs_x_m".to_string(), distribution(&col(&|r| Some(r.max_abs_x_m)), 20));
    distributions.insert("max_abs_theta_rad".to_string(), distribution(&col(&|r| Some(r.max_abs_theta_rad)), 20));
    distributions.insert("max_abs_force_n".to_string(), distribution(&col(&|r| Some(r.max_abs_force_n)), 20));
    distributions.insert("time_in_saturation_s".to_string(), distribution(&col(&|r| Some(r.time_in_saturation_s)), 20));
    distributions.insert("steady_rms_x_m".to_string(), distribution(&col(&|r| r.steady_rms_x_m), 20));
    distributions.insert("steady_rms_theta_rad".to_string(), distribution(&col(&|r| r.steady_rms_theta_rad), 20));
    if campaign.swing_up.is_some() || campaign.limits.hand.is_some() {
        distributions.insert("time_to_catch_s".to_string(), distribution(&col(&|r| r.time_to_catch_s), 20));
        distributions.insert("track_used_m".to_string(), distribution(&col(&|r| r.track_used_m), 20));
        distributions.insert("catches".to_string(), distribution(&col(&|r| r.catches.map(f64::from)), 20));
    }
    let mut kill_reasons = BTreeMap::new();
    for r in &records {
        if let Some(k) = &r.kill_reason {
            *kill_reasons.entry(k.clone()).or_insert(0) += 1;
        }
    }
    let mut reasons = Vec::new();
    if pass_rate < rules.min_pass_rate {
        reasons.push(format!("pass rate {:.2} % is below {:.2} %", 100.0 * pass_rate, 100.0 * rules.min_pass_rate));
    }
    reasons.extend(margin_reasons(&mg, &rules, None));
    // The catch's K and each blend of the hand-over, frozen in time: the
    // law they run is the seed's (no additions), so the same loop.
    let catch_margins: Vec<CatchMargins> = campaign
        .balance
        .catch
        .as_ref()
        .map(|c| {
            CATCH_SHARES
                .iter()
                .map(|&share| {
                    let blended: [f64; 4] = std::array::from_fn(|i| share * c.k[i] + (1.0 - share) * k[i]);
                    CatchMargins { share, k: blended, margins: margins(rig, &LoopSpec { k: blended, ..judged }) }
                })
                .collect()
        })
        .unwrap_or_default();
    for c in &catch_margins {
        reasons.extend(margin_reasons(&c.margins, &rules, Some(&format!("the catch's loop at share {} of its K", c.share))));
    }
    Report {
        rig: rig.id.clone(),
        rig_fingerprint: rig.fingerprint(),
        k,
        gains_source: campaign.gains_source.clone(),
        seed: campaign.seed,
        runs: campaign.runs,
        shard: shard.map(|(i, n)| format!("{i}/{n}")),
        limits: campaign.limits,
        rules,
        passed,
        failed,
        pass_rate,
        margins: mg,
        catch_margins,
        loop_margins,
        distributions,
        kill_reasons,
        safe_to_flash: reasons.is_empty(),
        verdict_reasons: reasons,
        records,
        firmware: campaign.firmware.as_ref().map(|p| p.display().to_string()),
        swing_up: campaign.swing_up,
        balance: campaign.balance.clone(),
        cross_check: None,
        wall_time_s: Some(wall_time_s),
    }
}

/// Which run indices shard `i` of `n` takes: every n-th from i.
/// The most runs one process holds the records of (a campaign's shard, or
/// a merge): ≈ 0.5 kB each, so 10⁶ is ≈ 0.5 GB. Larger campaigns are split
/// with `--shard i/N` (docs/scale-out.md); more runs than this in one
/// process would take its memory before they took its time.
pub const MAX_RUNS_PER_PROCESS: u64 = 1_000_000;

/// How many of `runs` shard `shard` takes.
pub fn shard_len(runs: u64, shard: Option<(u64, u64)>) -> u64 {
    match shard {
        None => runs,
        Some((i, n)) => runs / n + u64::from(i < runs % n),
    }
}

pub fn shard_indices(runs: u64, shard: Option<(u64, u64)>) -> Vec<u64> {
    match shard {
        None => (0..runs).collect(),
        Some((i, n)) => (0..runs).filter(|r| r % n == i).collect(),
    }
}

/// The shares of the catch's K whose loops are judged: the catch, the
/// hand-over's quarters, and the law's own (share 0, also judged as the
/// nominal loop).
pub const CATCH_SHARES: [f64; 4] = [1.0, 0.75, 0.5, 0.25];

/// The loop of one blend of the catch's K and the law's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CatchMargins {
    /// The catch's share of K (1: the catch's gains alone).
    pub share: f64,
    pub k: [f64; 4],
    pub margins: Margins,
}

/// Why `mg` breaks the verdict's margin rules; `other` names a loop
/// other than the nominal one (the nominal loop's reasons read as they
/// always have).
fn margin_reasons(mg: &Margins, rules: &VerdictRules, other: Option<&str>) -> Vec<String> {
    let mut reasons = Vec::new();
    let what = other.map_or(String::new(), |w| format!("{w}: "));
    if !mg.stable {
        reasons.push(format!("{} is unstable (spectral radius {:.4})", other.unwrap_or("the nominal sampled-data loop"), mg.spectral_radius));
    } else {
        if let Some(db) = mg.gain_margin_lower_db
            && -db < rules.min_gain_margin_db
        {
            reasons.push(format!("{what}gain margin down {:.2} dB is less than {} dB", -db, rules.min_gain_margin_db));
        }
        if let Some(db) = mg.gain_margin_upper_db
            && db < rules.min_gain_margin_db
        {
            reasons.push(format!("{what}gain margin up {db:.2} dB is less than {} dB", rules.min_gain_margin_db));
        }
        if let Some(pm) = mg.phase_margin_deg
            && pm < rules.min_phase_margin_deg
        {
            reasons.push(format!("{what}phase margin {pm:.1}° is less than {}°", rules.min_phase_margin_deg));
        }
        if let Some(dm) = mg.delay_margin_s
            && dm < rules.min_delay_margin_s
        {
            reasons.push(format!("{what}delay margin {:.2} ms is less than {} ms", dm * 1e3, rules.min_delay_margin_s * 1e3));
        }
    }
    reasons
}
