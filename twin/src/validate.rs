//! Validation of gains before flashing: a Monte Carlo campaign over what is
//! not known exactly about the rig, the linear margins of the sampled-data
//! loop, and a verdict.
//!
//! Run `i` of a campaign draws everything from `Rng::derive(seed, i)`, so a
//! run depends on the campaign seed and its index only: results are the same
//! whatever the number of threads, and any slice of the indices (a shard)
//! can run anywhere and be merged back. Every run is a complete scenario; a
//! failing one is written out as a scenario file that `twin run` replays bit
//! for bit.

use std::collections::BTreeMap;
use std::path::Path;

use model::Rig;
use model::params::Sampling;
use serde::{Deserialize, Serialize};

use crate::margins::{LoopSpec, Margins, margins};
use crate::rng::Rng;
use crate::scenario::{ActuatorKind, ControllerKind, ControllerSpec, Criteria, Disturbance, Initial, OutputSpec, PlantSpec, Scenario, SensorKind, SensorSpec};
use crate::sim;

/// What a campaign draws besides the rig's parameters, and what a run must do.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CampaignLimits {
    pub duration_s: f64,
    /// Initial |θ| up to this (the catch window: where the firmware takes over).
    pub initial_theta_rad: f64,
    pub initial_theta_dot_rad_s: f64,
    pub initial_x_m: f64,
    pub initial_x_dot_m_s: f64,
    /// Encoder jitter before quantisation up to this (1σ).
    pub theta_noise_rad: f64,
    pub x_noise_m: f64,
    /// One tap on the bob, |impulse| up to this, at a time in [tap_from_s, tap_to_s].
    pub tap_n_s: f64,
    pub tap_from_s: f64,
    pub tap_to_s: f64,
    /// Pass criteria of every run.
    pub max_abs_x_m: f64,
    pub max_abs_theta_rad: f64,
}

impl Default for CampaignLimits {
    fn default() -> Self {
        CampaignLimits {
            duration_s: 10.0,
            initial_theta_rad: 5f64.to_radians(),
            initial_theta_dot_rad_s: 0.2,
            initial_x_m: 0.05,
            initial_x_dot_m_s: 0.05,
            theta_noise_rad: 0.002,
            x_noise_m: 2e-5,
            tap_n_s: 0.01,
            tap_from_s: 2.0,
            tap_to_s: 8.0,
            max_abs_x_m: 0.30,
            max_abs_theta_rad: 0.25,
        }
    }
}

/// One run's outcome, as kept in the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    pub index: u64,
    pub pass: bool,
    pub kill_reason: Option<String>,
    pub settle_time_s: Option<f64>,
    pub max_abs_x_m: f64,
    pub max_abs_theta_rad: f64,
    pub max_abs_force_n: f64,
    pub time_in_saturation_s: f64,
    /// The criteria it failed.
    pub failed: Vec<String>,
}

/// The scenario of run `index`: everything drawn from (seed, index).
pub fn sample_scenario(rig: &Rig, k: [f64; 4], seed: u64, index: u64, lim: &CampaignLimits) -> Result<Scenario, String> {
    // Sample around the rig as measured: that is the best estimate of the
    // real plant, and [measured] values lie inside the declared tolerances.
    let measured = rig.as_measured().map_err(|e| e.to_string())?;
    let rig = &measured;
    let h = rig.hardware.as_ref().ok_or("a campaign needs the rig's hardware profile (rig.toml): tolerances come from there")?;
    let mut rng = Rng::derive(seed, index);
    let mut overrides = BTreeMap::new();
    // The rig's parameter table says what is sampled, in its order.
    for def in model::params::PARAMS {
        match def.sampling {
            Sampling::Fixed => {}
            Sampling::Uniform => {
                let (v, tol) = rig.nominal_and_tol(def.key).ok_or_else(|| format!("rig '{}' has no value for {}", rig.id, def.key))?;
                // Within value ± tol, never below 0 (friction, inertia).
                overrides.insert(def.key.to_string(), rng.uniform((v - tol).max(0.0), v + tol));
            }
            Sampling::SameAs(other) => {
                let v = *overrides.get(other).ok_or_else(|| format!("{} follows {other}, which is not sampled before it", def.key))?;
                overrides.insert(def.key.to_string(), v);
            }
        }
    }
    let period = h.control.period_s.value + rng.uniform(-h.control.period_s.tol, h.control.period_s.tol);
    let latency = (h.control.latency_s.value + rng.uniform(-h.control.latency_s.tol, h.control.latency_s.tol)).clamp(0.0, period);
    let initial = Initial {
        theta_rad: rng.uniform(-lim.initial_theta_rad, lim.initial_theta_rad),
        theta_dot_rad_s: rng.uniform(-lim.initial_theta_dot_rad_s, lim.initial_theta_dot_rad_s),
        x_m: rng.uniform(-lim.initial_x_m, lim.initial_x_m),
        x_dot_m_s: rng.uniform(-lim.initial_x_dot_m_s, lim.initial_x_dot_m_s),
    };
    let sensors = SensorSpec {
        kind: SensorKind::Encoders,
        theta_noise_rad: rng.uniform(0.0, lim.theta_noise_rad),
        x_noise_m: rng.uniform(0.0, lim.x_noise_m),
        seed: rng.next_u64(),
    };
    let tap = Disturbance::PendulumImpulse { at_s: rng.uniform(lim.tap_from_s, lim.tap_to_s), impulse_n_s: rng.uniform(-lim.tap_n_s, lim.tap_n_s) };
    Ok(Scenario {
        name: format!("campaign seed {seed} run {index}"),
        description: "a Monte Carlo sample of `twin validate`: the rig's parameters within their tolerances, the initial state, sensor noise, loop timing and a tap".to_string(),
        duration_s: lim.duration_s,
        initial,
        plant: PlantSpec { actuator: ActuatorKind::Motor, friction: true, ..PlantSpec::default() },
        controller: ControllerSpec { kind: ControllerKind::Lqr, k: Some(k), gains: None, period_s: Some(period), latency_s: Some(latency), ..ControllerSpec::default() },
        sensors,
        disturbances: vec![tap],
        hand: None,
        overrides,
        criteria: Criteria {
            must_not_be_killed: Some(true),
            max_abs_x_m: Some(lim.max_abs_x_m),
            max_abs_theta_rad: Some(lim.max_abs_theta_rad),
            ..Criteria::default()
        },
        output: OutputSpec::default(),
    })
}

/// Run one sampled scenario (on `firmware` in simavr when given: its own
/// period, latency and estimator then apply, and the sampled sensor noise
/// does not reach its pins).
pub fn run_one(rig: &Rig, sc: &Scenario, index: u64, firmware: Option<&Path>) -> Result<RunRecord, String> {
    let mut setup = sim::prepare(sc, Path::new(&format!("run-{index}")), rig, None)?;
    if let Some(elf) = firmware {
        setup = setup.with_firmware(elf)?;
    }
    let o = sim::run(&setup, &mut [])?;
    let m = &o.metrics;
    Ok(RunRecord {
        index,
        pass: o.pass,
        kill_reason: m.kill_reason.clone(),
        settle_time_s: m.settle_time_s(),
        max_abs_x_m: m.max_abs_x_m,
        max_abs_theta_rad: m.max_abs_theta_rad,
        max_abs_force_n: m.max_abs_force_n,
        time_in_saturation_s: m.saturated_s,
        failed: o.criteria.iter().filter(|c| !c.pass).map(|c| c.name.clone()).collect(),
    })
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
    pub margins: Margins,
    pub distributions: BTreeMap<String, Distribution>,
    pub kill_reasons: BTreeMap<String, u64>,
    pub safe_to_flash: bool,
    pub verdict_reasons: Vec<String>,
    pub records: Vec<RunRecord>,
    /// Processor in the loop: the firmware ELF every run ran on (absent: SIL).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub firmware: Option<String>,
    pub wall_time_s: f64,
}

/// Assemble the report from the records (sorted by index), whatever order
/// or machine they came from.
#[allow(clippy::too_many_arguments)]
pub fn report(
    rig: &Rig,
    k: [f64; 4],
    gains_source: &str,
    seed: u64,
    runs: u64,
    shard: Option<String>,
    limits: CampaignLimits,
    rules: VerdictRules,
    mut records: Vec<RunRecord>,
    wall_time_s: f64,
) -> Report {
    records.sort_by_key(|r| r.index);
    let passed = records.iter().filter(|r| r.pass).count() as u64;
    let failed = records.len() as u64 - passed;
    let pass_rate = if records.is_empty() { 0.0 } else { passed as f64 / records.len() as f64 };
    let h = rig.hardware.as_ref();
    let spec = LoopSpec {
        k,
        period_s: h.map_or(0.002, |h| h.control.period_s.value),
        latency_s: h.map_or(0.0, |h| h.control.latency_s.value),
        velocity_window: h.map_or(10, |h| h.control.velocity_window_samples.value as usize),
    };
    let mg = margins(rig, &spec);
    let mut distributions = BTreeMap::new();
    let col = |f: &dyn Fn(&RunRecord) -> Option<f64>| records.iter().filter_map(f).collect::<Vec<f64>>();
    distributions.insert("settle_time_s".to_string(), distribution(&col(&|r| r.settle_time_s), 20));
    distributions.insert("max_abs_x_m".to_string(), distribution(&col(&|r| Some(r.max_abs_x_m)), 20));
    distributions.insert("max_abs_theta_rad".to_string(), distribution(&col(&|r| Some(r.max_abs_theta_rad)), 20));
    distributions.insert("max_abs_force_n".to_string(), distribution(&col(&|r| Some(r.max_abs_force_n)), 20));
    distributions.insert("time_in_saturation_s".to_string(), distribution(&col(&|r| Some(r.time_in_saturation_s)), 20));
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
    if !mg.stable {
        reasons.push(format!("the nominal sampled-data loop is unstable (spectral radius {:.4})", mg.spectral_radius));
    } else {
        if let Some(db) = mg.gain_margin_lower_db
            && -db < rules.min_gain_margin_db
        {
            reasons.push(format!("gain margin down {:.2} dB is less than {} dB", -db, rules.min_gain_margin_db));
        }
        if let Some(db) = mg.gain_margin_upper_db
            && db < rules.min_gain_margin_db
        {
            reasons.push(format!("gain margin up {db:.2} dB is less than {} dB", rules.min_gain_margin_db));
        }
        if let Some(pm) = mg.phase_margin_deg
            && pm < rules.min_phase_margin_deg
        {
            reasons.push(format!("phase margin {pm:.1}° is less than {}°", rules.min_phase_margin_deg));
        }
        if let Some(dm) = mg.delay_margin_s
            && dm < rules.min_delay_margin_s
        {
            reasons.push(format!("delay margin {:.2} ms is less than {} ms", dm * 1e3, rules.min_delay_margin_s * 1e3));
        }
    }
    Report {
        rig: rig.id.clone(),
        rig_fingerprint: rig.fingerprint(),
        k,
        gains_source: gains_source.to_string(),
        seed,
        runs,
        shard,
        limits,
        rules,
        passed,
        failed,
        pass_rate,
        margins: mg,
        distributions,
        kill_reasons,
        safe_to_flash: reasons.is_empty(),
        verdict_reasons: reasons,
        records,
        firmware: None,
        wall_time_s,
    }
}

/// Which run indices shard `i` of `n` takes: every n-th from i.
pub fn shard_indices(runs: u64, shard: Option<(u64, u64)>) -> Vec<u64> {
    match shard {
        None => (0..runs).collect(),
        Some((i, n)) => (0..runs).filter(|r| r % n == i).collect(),
    }
}
