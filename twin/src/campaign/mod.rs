//! Validation of gains before flashing: a Monte Carlo campaign over what is
//! not known exactly about the rig, the linear margins of the sampled-data
//! loop, and a verdict. This module samples and runs one run; [`report`]
//! reduces the runs and gives the verdict, [`runner`] runs indices in
//! parallel, [`merge`] joins shards, [`sweep`] searches Q, [`outputs`]
//! writes the failures as scenarios and the recordings.
//!
//! Run `i` of a campaign draws everything from `Rng::derive(seed, i)`, so a
//! run depends on the campaign seed and its index only: results are the same
//! whatever the number of threads, and any slice of the indices (a shard)
//! can run anywhere and be merged back. Every run is a complete scenario; a
//! failing one is written out as a scenario file that `twin run` replays bit
//! for bit.

use std::collections::BTreeMap;
use std::path::Path;

use controllers::design::SwingUpParams;
use controllers::firmware::{FirmwareNeeds, GainsHash, StartMode};
use model::Rig;
use model::params::Sampling;
use serde::{Deserialize, Serialize};

use crate::error::TwinError;
use crate::margins::LoopSpec;
use crate::rng::Rng;
use crate::scenario::{ActuatorKind, ArithmeticKind, ControllerKind, ControllerSpec, Criteria, Disturbance, Engine, HAND_DAMPING_N_M_S_RAD, HAND_STIFFNESS_N_M_RAD, HandSpec, Initial, OutputSpec, PlantSpec, Scenario, SensorKind, SensorSpec};
use crate::sim::{self, SimSetup};

pub mod cross_check;
mod merge;
mod outputs;
mod report;
mod runner;
mod sweep;
pub mod swing_search;
pub mod tune;

pub use merge::merge;
pub use outputs::write_outputs;
pub use report::{CATCH_SHARES, CatchMargins, Distribution, LoopMargins, MAX_RUNS_PER_PROCESS, Report, VerdictRules, distribution, report, shard_indices, shard_len};
pub use runner::{Progress, run_indices};
pub use sweep::{SweepRow, sweep_q};

/// One campaign: the gains validated on a rig, and how.
#[derive(Debug, Clone)]
pub struct Campaign {
    pub rig: Rig,
    pub k: [f64; 4],
    /// Where K came from, for the report.
    pub gains_source: String,
    pub seed: u64,
    pub runs: u64,
    pub limits: CampaignLimits,
    pub rules: VerdictRules,
    /// Processor in the loop: every run on this firmware ELF in simavr.
    pub firmware: Option<std::path::PathBuf>,
    /// A swing-up campaign: every run starts hanging and pumps with these
    /// parameters, then balances with K (absent: balance runs).
    pub swing_up: Option<SwingUpParams>,
    /// The gains file's observer, integral and dead band, given to every run.
    pub balance: controllers::design::BalanceParams,
}

impl Campaign {
    /// The scenario of run `index`.
    pub fn scenario(&self, index: u64) -> Result<Scenario, TwinError> {
        sample_scenario(&self.rig, self.k, self.swing_up.as_ref(), &self.balance, self.seed, index, &self.limits)
    }

    /// Run `index`, from its scenario to its record.
    pub fn run_one(&self, index: u64) -> Result<RunRecord, TwinError> {
        run_one(&self.rig, &self.scenario(index)?, index, self.firmware.as_deref())
    }

    /// The nominal loop the margins are computed for, and the plant it
    /// runs on: the controller as every run flashes it (the nominal rig's
    /// constants, K, the gains file's balancing additions, the seed's
    /// estimator), at the nominal period and latency, on the rig as
    /// measured (what the runs are sampled about).
    pub fn loop_spec(&self) -> Result<(Rig, LoopSpec), TwinError> {
        let h = self.rig.hardware.as_ref().ok_or_else(|| TwinError::Input(format!("rig '{}': the margins need the hardware profile (rig.toml)", self.rig.id)))?;
        let period_s = self.nominal_period_s();
        let latency_s = nominal_latency_s(h.control.latency_s.value, self.swing_up.is_some(), &self.balance);
        let config = self.flashed_config()?;
        let plant = self.rig.as_measured()?;
        let spec = LoopSpec::of_controller(&plant, &config, period_s, latency_s);
        Ok((plant, spec))
    }

    /// The controller every run flashes: the nominal rig's constants, K and
    /// the gains file's balancing options, the seed's estimator, at the
    /// nominal period.
    fn flashed_config(&self) -> Result<controllers::ControllerConfig, TwinError> {
        let period_s = self.nominal_period_s();
        controllers::design::design_config(&self.rig, self.k, period_s, &self.balance, self.limits.arithmetic.law()).map_err(|e| match e {
            controllers::design::RealiseError::Rig(e) => TwinError::Config(e),
            controllers::design::RealiseError::Design(e) => TwinError::Input(format!("{}: {e}", self.gains_source)),
        })
    }

    /// The control period the margins are judged at: the campaign's
    /// override, else the rig's, else the seed's 2 ms.
    pub fn nominal_period_s(&self) -> f64 {
        controllers::design::loop_period_s(self.limits.control_period_s, self.rig.hardware.as_ref().map(|h| h.control.period_s.value)).unwrap_or(0.002)
    }

    /// A PIL campaign validates the gains a firmware was built with: it
    /// must start balancing (start-running) and carry the law under
    /// validation (K and the gains file's balancing options).
    pub fn check_firmware(&self) -> Result<(), TwinError> {
        let Some(elf) = &self.firmware else { return Ok(()) };
        let header = crate::board::pil::read_header(elf)?;
        let needs = FirmwareNeeds { start: StartMode::Running, gains: Some(GainsHash::of_config(&self.flashed_config()?)) };
        needs.check(header.start_mode, header.swing_up, header.gains_hash).map_err(|why| {
            TwinError::Input(format!("{}: {why} (a campaign samples balance runs with the K under validation, {})", elf.display(), self.gains_source))
        })
    }

    /// The same gains on `runs` hand lifts ([`CampaignLimits::hand_lift_for_rig`]),
    /// on this campaign's plant and loop period, with its |θ| limit.
    pub fn hand_lifts(&self, runs: u64) -> Campaign {
        let own = &self.limits;
        let limits = CampaignLimits {
            max_abs_theta_rad: own.max_abs_theta_rad,
            physics_dt_s: own.physics_dt_s,
            control_period_s: own.control_period_s,
            plant: own.plant,
            ..CampaignLimits::hand_lift_for_rig(&self.rig)
        };
        Campaign { runs, limits, swing_up: None, ..self.clone() }
    }

    /// The report of `records` (one shard's, or all of them).
    pub fn report(&self, shard: Option<(u64, u64)>, records: Vec<RunRecord>, wall_time_s: f64) -> Report {
        report(self, shard, records, wall_time_s)
    }
}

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
    /// Swing-up runs: caught by this time (hand-lift runs: by the lift's end)...
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub catch_by_s: Option<f64>,
    /// ...and balancing for at least this long at the end.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub balanced_for_s: Option<f64>,
    /// The physics step of every run (absent: the default grid).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub physics_dt_s: Option<f64>,
    /// The nominal control period of every run, s (absent: the rig's): the
    /// period the gains were designed for, e.g. a 1 kHz design on a 2 ms rig.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control_period_s: Option<f64>,
    /// The balancing law's arithmetic every run realises the design with
    /// (absent from a report: float).
    #[serde(default, skip_serializing_if = "ArithmeticKind::is_float")]
    pub arithmetic: ArithmeticKind,
    /// The plant every run steps (absent from a report: rapier).
    #[serde(default, skip_serializing_if = "CampaignPlant::is_rapier")]
    pub plant: CampaignPlant,
    /// A hand-lift campaign: every run starts hanging, waiting for a hand
    /// that lifts the pendulum to the catch (absent: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hand: Option<HandLimits>,
}

/// What a hand-lift campaign draws about the hand, each uniformly in
/// [lo, hi], and which way it lifts (either, evenly).
///
/// Not measured from people: the ranges are set about the shipped
/// start-up sequence's hand (a 1.5 s lift ending 2° short of upright, let
/// go 50 ms after), out to the lifts the quiet designs were seen to lose
/// (docs/quiet-balance.md: 1.5–3 s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HandLimits {
    pub lift_start_s: [f64; 2],
    pub lift_duration_s: [f64; 2],
    /// Where the lift ends short of upright, rad (below 0: past it).
    pub end_offset_rad: [f64; 2],
    /// How long after the lift ends the hand lets go, s.
    pub release_after_s: [f64; 2],
}

impl HandLimits {
    /// The ranges `twin validate --hand-lift` draws from.
    pub const DEFAULT: HandLimits =
        HandLimits { lift_start_s: [0.5, 1.0], lift_duration_s: [1.5, 3.0], end_offset_rad: [0.025, 0.06], release_after_s: [0.0, 0.2] };

    /// The latest the hand can let go, s.
    pub fn latest_release_s(&self) -> f64 {
        self.lift_start_s[1] + self.lift_duration_s[1] + self.release_after_s[1]
    }
}

/// The plant of a campaign's runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "engine", rename_all = "kebab-case")]
pub enum CampaignPlant {
    /// The rapier2d plant: the twin.
    #[default]
    Rapier,
    /// The fast path: the analytic model with RK4 at `rk4_step_s`, checked
    /// by re-running every failure and `cross_check_fraction` of the other
    /// runs on rapier ([`cross_check`]).
    Analytic { rk4_step_s: f64, cross_check_fraction: f64 },
}

impl CampaignPlant {
    pub fn is_rapier(&self) -> bool {
        *self == CampaignPlant::Rapier
    }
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
            catch_by_s: None,
            balanced_for_s: None,
            physics_dt_s: None,
            control_period_s: None,
            arithmetic: ArithmeticKind::Float,
            plant: CampaignPlant::Rapier,
            hand: None,
        }
    }
}

/// How far short of the track-end kill line a campaign run must stay by
/// default, m (the seed's 0.30 m against its 0.3625 m line).
pub const DEFAULT_X_MARGIN_M: f64 = 0.0625;

impl CampaignLimits {
    /// The defaults for `rig`: |x| must stay [`DEFAULT_X_MARGIN_M`] short of
    /// its track-end kill line, and never above 0.30 m (a longer track does
    /// not make a wider excursion acceptable).
    pub fn for_rig(rig: &Rig) -> CampaignLimits {
        let mut l = CampaignLimits::default();
        if let Some(h) = rig.hardware.as_ref() {
            let kill_m = rig.mechanics.travel_half_m - h.safety.kill_margin_m.value;
            l.max_abs_x_m = (kill_m - DEFAULT_X_MARGIN_M).min(l.max_abs_x_m);
        }
        l
    }

    /// A swing-up campaign's defaults for `rig`: from near hanging at rest
    /// (θ within ±0.05 rad of hanging, |θ̇| ≤ 0.1 rad/s, |x| ≤ 5 cm), the
    /// catch within [`SWING_UP_CATCH_BY_S`], then [`SWING_UP_BALANCE_S`] of
    /// balancing without a kill, |x| inside the balance limit. No tap: the
    /// question is whether it comes up, and stays up.
    pub fn swing_up_for_rig(rig: &Rig) -> CampaignLimits {
        CampaignLimits {
            duration_s: SWING_UP_CATCH_BY_S + SWING_UP_BALANCE_S,
            initial_theta_rad: 0.05,
            initial_theta_dot_rad_s: 0.1,
            initial_x_m: 0.05,
            initial_x_dot_m_s: 0.02,
            tap_n_s: 0.0,
            max_abs_theta_rad: rig.hardware.as_ref().map_or(0.25, |h| h.safety.kill_angle_rad.value),
            catch_by_s: Some(SWING_UP_CATCH_BY_S),
            balanced_for_s: Some(SWING_UP_BALANCE_S),
            physics_dt_s: Some(SWING_UP_PHYSICS_DT_S),
            ..CampaignLimits::for_rig(rig)
        }
    }
}

impl CampaignLimits {
    /// A hand-lift campaign's defaults for `rig`: the start-up sequence
    /// over, the pendulum hanging still and zeroed, the cart within 2 cm of
    /// the centre; a hand ([`HandLimits::DEFAULT`]) lifts it to the catch;
    /// [`HAND_LIFT_BALANCE_S`] of balancing after the hand lets go at the
    /// latest. A run passes when the catch holds: no kill (the track end's
    /// included, so |x| may use the track up to the kill line) and |θ|
    /// within the balance campaign's limit. No tap: the question is the
    /// catch; how the cart then settles is the balance campaign's.
    pub fn hand_lift_for_rig(rig: &Rig) -> CampaignLimits {
        let hand = HandLimits::DEFAULT;
        let balance = CampaignLimits::for_rig(rig);
        let kill_line_m = rig.hardware.as_ref().map_or(balance.max_abs_x_m, |h| rig.mechanics.travel_half_m - h.safety.kill_margin_m.value);
        CampaignLimits {
            duration_s: hand.latest_release_s() + HAND_LIFT_BALANCE_S,
            initial_theta_rad: 0.0,
            initial_theta_dot_rad_s: 0.0,
            initial_x_m: 0.02,
            initial_x_dot_m_s: 0.0,
            tap_n_s: 0.0,
            max_abs_x_m: kill_line_m,
            hand: Some(hand),
            ..balance
        }
    }
}

/// A hand-lift run balances at least this long after the latest release, s
/// (the steady window then holds 5 s or more).
pub const HAND_LIFT_BALANCE_S: f64 = 10.0;

/// The physics step of swing-up runs: before the seed's catch the rapier
/// plant drifts 3.1e-2 rad from the RK4 reference at the default 1 ms,
/// 1.6e-2 at 0.5 ms and 7.7e-3 at 0.25 ms (first order;
/// twin/tests/sim_fidelity.rs, docs/swing-up.md).
pub const SWING_UP_PHYSICS_DT_S: f64 = 0.00025;

/// The physics step `twin swingup` searches on: twice as fast, the error
/// still well inside the design's margins; its check and the validation
/// run at [`SWING_UP_PHYSICS_DT_S`].
pub const SWING_UP_SEARCH_PHYSICS_DT_S: f64 = 0.0005;

/// A swing-up run must catch within this time, s.
pub const SWING_UP_CATCH_BY_S: f64 = 15.0;
/// ...and then balance this long, s (the "balanced for 10 s").
pub const SWING_UP_BALANCE_S: f64 = 10.0;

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
    /// Swing-up and hand-lift runs: when the (first) catch came, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_to_catch_s: Option<f64>,
    /// Swing-up and hand-lift runs: max |x| over the whole run, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub track_used_m: Option<f64>,
    /// Swing-up and hand-lift runs: how many catches (more than one: a catch was lost).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub catches: Option<u32>,
    /// RMS of x and θ from 5 s after the latest catch to the end (absent:
    /// killed, or not balanced that long).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steady_rms_x_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steady_rms_theta_rad: Option<f64>,
}

/// The sample-to-PWM latency the firmware has (`controllers::design::
/// sample_lead_s`, the rule its build and `sim::setup` apply).
fn nominal_latency_s(rig_latency_s: f64, swings_up: bool, balance: &controllers::design::BalanceParams) -> f64 {
    controllers::design::sample_lead_s(rig_latency_s, swings_up, balance.observer.as_ref().map(|o| o.latency_s))
}

/// The scenario of run `index`: everything drawn from (seed, index).
pub fn sample_scenario(
    rig: &Rig,
    k: [f64; 4],
    swing_up: Option<&SwingUpParams>,
    balance: &controllers::design::BalanceParams,
    seed: u64,
    index: u64,
    lim: &CampaignLimits,
) -> Result<Scenario, TwinError> {
    // Sample around the rig as measured: that is the best estimate of the
    // real plant. Identified values (with standard errors) are drawn
    // jointly from their own uncertainty (model::spread), the rest within
    // the profile's tolerances.
    let spread = rig.identified_spread();
    let measured = rig.as_measured()?;
    let rig = &measured;
    let h = rig.hardware.as_ref().ok_or_else(|| TwinError::Input("a campaign needs the rig's hardware profile (rig.toml): tolerances come from there".into()))?;
    let mut rng = Rng::derive(seed, index);
    let mut identified = BTreeMap::new();
    if let Some(sp) = &spread {
        let l = sp.cholesky().map_err(|e| TwinError::Input(format!("rig '{}': {e}", rig.id)))?;
        for (k, v) in sp.keys.iter().zip(sp.draw(&l, || rng.gaussian())) {
            // Never below 0, except what may have either sign (a bias force).
            let signed = model::params::find(k).is_some_and(|d| d.rule.signed());
            identified.insert(k.clone(), if signed { v } else { v.max(0.0) });
        }
    }
    let mut overrides = BTreeMap::new();
    // The rig's parameter table says what is sampled, in its order.
    for def in model::params::PARAMS {
        match def.sampling {
            // Identified values are drawn jointly, also those the profile
            // holds fixed (a rig's bias force).
            Sampling::Uniform | Sampling::Fixed if identified.contains_key(def.key) => {
                overrides.insert(def.key.to_string(), identified[def.key]);
            }
            Sampling::Fixed => {}
            Sampling::Uniform => {
                let (v, tol) = rig.nominal_and_tol(def.key).ok_or_else(|| TwinError::Input(format!("rig '{}' has no value for {}", rig.id, def.key)))?;
                // Within value ± tol, never below 0 (friction, inertia).
                overrides.insert(def.key.to_string(), rng.uniform((v - tol).max(0.0), v + tol));
            }
            Sampling::SameAs(other) => {
                let drawn = *overrides.get(other).ok_or_else(|| TwinError::Input(format!("{} follows {other}, which is not sampled before it", def.key)))?;
                let nominal = |key: &str| rig.nominal_and_tol(key).map(|(v, _)| v).ok_or_else(|| TwinError::Input(format!("rig '{}' has no value for {key}", rig.id)));
                // The same relative deviation (exactly the draw when the two
                // nominal values are equal: the ratio is 1).
                overrides.insert(def.key.to_string(), drawn * (nominal(def.key)? / nominal(other)?));
            }
        }
    }
    // The clock's tolerance is relative: the same share of another period.
    let nominal_period = controllers::design::loop_period_s(lim.control_period_s, Some(h.control.period_s.value)).unwrap_or(h.control.period_s.value);
    let period_tol = h.control.period_s.tol * nominal_period / h.control.period_s.value;
    let period = nominal_period + rng.uniform(-period_tol, period_tol);
    let nominal_latency = nominal_latency_s(h.control.latency_s.value, swing_up.is_some(), balance);
    let latency = (nominal_latency + rng.uniform(-h.control.latency_s.tol, h.control.latency_s.tol)).clamp(0.0, period);
    if swing_up.is_some() && lim.hand.is_some() {
        return Err(TwinError::Input("a campaign swings up or waits for a hand, not both".into()));
    }
    // A swing-up or a hand's lift starts about hanging (θ = π from
    // upright); the draws are the same as a balance run's, in the same
    // order, the hand's after them.
    let theta_about = if swing_up.is_some() || lim.hand.is_some() { std::f64::consts::PI } else { 0.0 };
    let initial = Initial {
        theta_rad: theta_about + rng.uniform(-lim.initial_theta_rad, lim.initial_theta_rad),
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
    let hand = lim.hand.map(|hl| {
        let lift_start_s = rng.uniform(hl.lift_start_s[0], hl.lift_start_s[1]);
        let lift_duration_s = rng.uniform(hl.lift_duration_s[0], hl.lift_duration_s[1]);
        let end_offset_rad = rng.uniform(hl.end_offset_rad[0], hl.end_offset_rad[1]);
        let release_s = lift_start_s + lift_duration_s + rng.uniform(hl.release_after_s[0], hl.release_after_s[1]);
        let direction = if rng.bernoulli(0.5) { 1.0 } else { -1.0 };
        HandSpec { lift_start_s, lift_duration_s, release_s, direction, end_offset_rad, stiffness_n_m_rad: HAND_STIFFNESS_N_M_RAD, damping_n_m_s_rad: HAND_DAMPING_N_M_S_RAD }
    });
    let (kind, what) = match (swing_up, &hand) {
        (Some(_), _) => (ControllerKind::SwingUp, "from near hanging, the swing-up, the catch and balancing"),
        (None, Some(_)) => (ControllerKind::WaitingLift, "hanging still and zeroed, a hand's lift, the catch and balancing"),
        (None, None) => (ControllerKind::Lqr, "and a tap"),
    };
    // A hand's lift ends inside the catch window: caught by then.
    let running_by_s = lim.catch_by_s.or(hand.as_ref().map(|h| h.lift_start_s + h.lift_duration_s));
    Ok(Scenario {
        name: format!("campaign seed {seed} run {index}"),
        description: format!("a Monte Carlo sample of `twin validate`: the rig's parameters within their tolerances, the initial state, sensor noise, loop timing {what}"),
        duration_s: lim.duration_s,
        initial,
        plant: match lim.plant {
            CampaignPlant::Rapier => PlantSpec { actuator: ActuatorKind::Motor, friction: true, physics_dt_s: lim.physics_dt_s, ..PlantSpec::default() },
            CampaignPlant::Analytic { rk4_step_s, .. } => {
                PlantSpec { actuator: ActuatorKind::Motor, friction: true, physics_dt_s: lim.physics_dt_s, engine: Engine::Analytic, rk4_step_s: Some(rk4_step_s), ..PlantSpec::default() }
            }
        },
        controller: ControllerSpec {
            kind,
            k: Some(k),
            gains: None,
            period_s: Some(period),
            latency_s: Some(latency),
            swing_up_gains: swing_up.copied(),
            balance: balance.clone(),
            arithmetic: lim.arithmetic,
            ..ControllerSpec::default()
        },
        sensors,
        disturbances: if lim.tap_n_s > 0.0 { vec![tap] } else { Vec::new() },
        hand,
        overrides,
        criteria: Criteria {
            must_not_be_killed: Some(true),
            max_abs_x_m: Some(lim.max_abs_x_m),
            max_abs_theta_rad: Some(lim.max_abs_theta_rad),
            running_by_s,
            balanced_for_s: lim.balanced_for_s,
            ..Criteria::default()
        },
        // A draw states no outcome: the campaign judges it.
        expect: None,
        output: OutputSpec::default(),
    })
}

/// Run one sampled scenario (on `firmware` in simavr when given: its own
/// period, latency and estimator then apply; the sampled encoder noise
/// reaches its pins).
pub fn run_one(rig: &Rig, sc: &Scenario, index: u64, firmware: Option<&Path>) -> Result<RunRecord, TwinError> {
    let mut setup = SimSetup::prepare(sc, Path::new(&format!("run-{index}")), rig, None)?;
    if let Some(elf) = firmware {
        setup = setup.with_firmware(elf)?;
        // The firmware's law is checked once, against the law at the
        // nominal period ([`Campaign::check_firmware`]). A run's own config
        // is built at its sampled clock, so an integral's or a filter's
        // constants in it differ from the flashed ones in the last bits,
        // and its hash with them.
        setup.gains_chosen = false;
    }
    let o = sim::run(&setup, &mut [])?;
    let m = &o.metrics;
    // Runs that start before balancing keep when and how often they caught.
    let swings_up = matches!(sc.controller.kind, ControllerKind::SwingUp | ControllerKind::WaitingLift);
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
        time_to_catch_s: swings_up.then_some(m.balancing_from_s).flatten(),
        track_used_m: swings_up.then_some(m.track_used_m),
        catches: swings_up.then_some(m.catches),
        steady_rms_x_m: m.steady_rms_x_m(),
        steady_rms_theta_rad: m.steady_rms_theta_rad(),
    })
}

