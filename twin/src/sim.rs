//! The deterministic closed loop: plant, actuator, sensors and board, wired
//! as blocks with typed signals and stepped on one fixed physics grid.
//!
//! Time is exact integer nanoseconds. The physics advances on a fixed step;
//! control ticks, commands reaching the actuator after the loop's latency,
//! pushes and taps happen at their own times, inside a step where they fall
//! there. So a run is a pure function of its setup — same inputs, same bits
//! out — and the period and latency can be anything (a Monte Carlo sample,
//! a measured loop). The board sees the time as the firmware's `micros()`
//! (a wrapping u32).

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::time::Instant;

use controllers::{BoardInputs, ControllerConfig, Gains, KillReason, Mode, StateEstimate};
use model::{Rig, State};

use crate::actuator::{Actuator, ActuatorCommand, ActuatorKind as ActKind};
use crate::board::{Board, EstimatorChoice, SilBoard, controller_config};
use crate::metrics::{Metrics, evaluate, CriterionResult};
use crate::plant::{AnalyticPlant, Plant, PlantInput, PlantOptions, RapierPlant};
use crate::scenario::{ActuatorKind, ControllerKind, Disturbance, Engine, EstimatorKind, HandSpec, Scenario, SensorKind};
use crate::sensors::{EncoderNoise, SensorMode, SensorNoise, Sensors};

/// The bandwidth of the tracking estimator when a scenario picks it.
pub const TRACKING_BANDWIDTH_RAD_S: f64 = 60.0;

/// One physics step's signals, handed to observers (metrics, CSV, recordings).
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    /// Time at the end of the step, s.
    pub t_s: f64,
    /// True state at `t_s` (θ unwrapped).
    pub state: State,
    /// The actuator's force on the cart during the step, N.
    pub force_n: f64,
    /// The duty the actuator is executing (0 for the ideal actuator without a board).
    pub duty: i16,
    pub current_a: f64,
    pub voltage_v: f64,
    /// The board's latest mode and estimate (`None` without a board).
    pub mode: Option<Mode>,
    pub estimate: Option<StateEstimate>,
    pub cart_counts: i32,
    pub pendulum_counts: i32,
    pub limit_switch: bool,
    /// The controller is balancing (RUNNING, or the LQR path).
    pub balancing: bool,
    pub kill_reason: Option<&'static str>,
    /// |duty| at the cap (or |F| at the force limit for the ideal path).
    pub saturated: bool,
    pub disturbance_n: f64,
    pub hand_torque_n_m: f64,
}

/// Receives a run as it happens.
pub trait Observer {
    fn sample(&mut self, s: &Sample);
    /// A mode transition, kill or disturbance, as text at its time.
    fn event(&mut self, _t_s: f64, _text: &str) {}
    /// PIL: one of the firmware's own telemetry records, at its sample time
    /// (twin seconds).
    fn firmware_record(&mut self, _t_s: f64, _r: &controllers::telemetry::Record) {}
}

/// Everything a run needs, resolved from a scenario, a rig and the options.
#[derive(Debug, Clone)]
pub struct RunSetup {
    pub scenario: Scenario,
    /// Where the scenario came from (for messages and relative paths).
    pub scenario_path: PathBuf,
    /// The rig after the scenario's overrides.
    pub rig: Rig,
    pub physics_dt_s: f64,
    pub solver_iterations: usize,
    pub control_period_s: f64,
    pub latency_s: f64,
    /// K for the LQR (absent for `kind = "none"`).
    pub k: Option<[f64; 4]>,
    /// Where K came from, for the summary.
    pub gains_source: String,
    /// Things the user should know (gains for another rig, ...).
    pub warnings: Vec<String>,
    /// The controller constants when the rig has a hardware profile.
    pub config: Option<ControllerConfig>,
    /// The base rig's `[measured]` values the plant runs with (empty: the
    /// plant is the profile as written).
    pub measured: Vec<(String, f64)>,
    /// Processor in the loop: the firmware ELF that runs in simavr as the
    /// board (`None`: the controllers crate runs natively, SIL).
    pub firmware: Option<PathBuf>,
    /// SIL with the motor driven by the PWM pulse train the firmware's timer
    /// makes (full supply for the high time, brake for the rest of each
    /// period) instead of its average: the like-for-like reference a PIL
    /// run is compared with.
    pub pwm_pulses: bool,
    /// PIL: write the firmware's UART bytes, from reset, to this file (a log
    /// `replay` reads like one captured on the rig).
    pub uart_log: Option<PathBuf>,
}

impl RunSetup {
    /// The same setup with the firmware ELF as the board (PIL). What the
    /// firmware fixes at build time (period, latency, estimator, gains)
    /// cannot follow the scenario: the warnings say which settings it ignores.
    pub fn with_firmware(mut self, elf: &Path) -> Result<RunSetup, String> {
        let sc = &self.scenario;
        let what = "processor-in-the-loop (--firmware)";
        if sc.plant.actuator != ActuatorKind::Motor || sc.sensors.kind != SensorKind::Encoders {
            return Err(format!("{}: {what} needs plant.actuator = \"motor\" and sensors.kind = \"encoders\" (the firmware reads pins and drives PWM)", self.scenario_path.display()));
        }
        if sc.controller.kind == ControllerKind::None {
            return Err(format!("{}: {what} needs a controller (controller.kind = \"lqr\" or \"supervisor\")", self.scenario_path.display()));
        }
        if sc.controller.period_s.is_some() || sc.controller.latency_s.is_some() {
            self.warnings.push("PIL: the firmware's own period and latency apply (the scenario's controller.period_s / latency_s are ignored)".into());
        }
        if sc.sensors.x_noise_m > 0.0 || sc.sensors.theta_noise_rad > 0.0 {
            self.warnings.push("PIL: sensor noise is not applied to the encoder pins".into());
        }
        if sc.controller.estimator != EstimatorKind::BackwardDifference {
            self.warnings.push("PIL: the firmware's estimator runs (backward difference), not the scenario's".into());
        }
        self.firmware = Some(elf.to_path_buf());
        Ok(self)
    }
}

/// What a run produced.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    pub metrics: Metrics,
    pub criteria: Vec<CriterionResult>,
    pub pass: bool,
    pub steps: u64,
    pub wall_time_s: f64,
    pub simulated_s: f64,
    pub events: Vec<(f64, String)>,
    /// What the simulator measured about the firmware (PIL runs).
    pub pil: Option<crate::pil::PilReport>,
}

impl RunOutcome {
    pub fn real_time_factor(&self) -> f64 {
        if self.wall_time_s > 0.0 { self.simulated_s / self.wall_time_s } else { f64::INFINITY }
    }
}

/// Integer nanoseconds: every event time is exact, so runs are bit-for-bit
/// repeatable and no tick drifts against the physics grid.
pub fn to_ns(t_s: f64) -> u64 {
    (t_s * 1e9).round().max(0.0) as u64
}

/// Resolve a scenario against a rig: overrides, gains, timing. `gains_override`
/// is the command line's `--gains`, which beats the scenario's own.
pub fn prepare(scenario: &Scenario, scenario_path: &Path, base_rig: &Rig, gains_override: Option<&Path>) -> Result<RunSetup, String> {
    // The world is the rig as measured ([measured] in rig.toml); overrides
    // apply on top of it. The controller is built from `base_rig` below.
    let mut rig = base_rig.as_measured().map_err(|e| format!("{}: {e}", scenario_path.display()))?;
    for (key, value) in &scenario.overrides {
        rig = rig.overridden(key, *value).map_err(|e| format!("{}: [overrides] {e}", scenario_path.display()))?;
    }
    if let Some(g) = scenario.plant.gravity_m_s2 {
        rig = rig.with_gravity(g);
    }
    let needs_hw = |what: &str| -> Result<(), String> {
        if rig.hardware.is_none() {
            Err(format!(
                "{}: {what} needs the rig's hardware profile (rig.toml) but the rig '{}' is a bare URDF; use --rig DIR, or ideal-force / ideal sensors / inline k",
                scenario_path.display(), rig.id))
        } else {
            Ok(())
        }
    };
    if scenario.plant.actuator == ActuatorKind::Motor {
        needs_hw("actuator = \"motor\"")?;
    }
    if scenario.sensors.kind == SensorKind::Encoders && scenario.controller.kind != ControllerKind::None {
        needs_hw("sensors.kind = \"encoders\"")?;
    }
    if scenario.controller.kind == ControllerKind::Supervisor {
        needs_hw("controller.kind = \"supervisor\"")?;
        if scenario.plant.actuator != ActuatorKind::Motor {
            return Err(format!("{}: the supervisor commands PWM duties: expected plant.actuator = \"motor\"", scenario_path.display()));
        }
    }

    let mut warnings = Vec::new();
    let mut design_period = None;
    let (k, gains_source) = if scenario.controller.kind == ControllerKind::None {
        (None, "none".to_string())
    } else if let Some(path) = gains_override {
        let g = crate::gains::load(path)?;
        warnings.extend(crate::gains::mismatch_warning(&g, path, base_rig));
        design_period = g.period_s;
        (Some(g.k), path.display().to_string())
    } else if let Some(k) = scenario.controller.k {
        (Some(k), "inline k".to_string())
    } else if let Some(path) = scenario.gains_path(scenario_path) {
        let g = crate::gains::load(&path)?;
        warnings.extend(crate::gains::mismatch_warning(&g, &path, base_rig));
        design_period = g.period_s;
        (Some(g.k), path.display().to_string())
    } else if let Some((path, text)) = &rig.default_gains {
        let g = controllers::design::GainsFile::from_toml_str(text, &path.display().to_string()).map_err(|e| e.to_string())?;
        warnings.extend(crate::gains::mismatch_warning(&g, path, base_rig));
        design_period = g.period_s;
        (Some(g.k), path.display().to_string())
    } else {
        return Err(format!(
            "{}: controller.kind = \"lqr\" needs gains: give controller.k, controller.gains, --gains FILE, or a rig whose rig.toml names a gains file",
            scenario_path.display()));
    };

    let rig_period = rig.hardware.as_ref().map(|h| h.control.period_s.value);
    let control_period_s = scenario.controller.period_s.or(design_period).or(rig_period).unwrap_or_else(|| {
        // A bare URDF with inline gains and no period: control every physics step.
        scenario.plant.physics_dt_s.unwrap_or(crate::plant::rapier_plant::DEFAULT_PHYSICS_DT_S)
    });
    let latency_s = scenario.controller.latency_s.unwrap_or_else(|| rig.hardware.as_ref().map_or(0.0, |h| h.control.latency_s.value));
    let physics_dt_s = scenario.plant.physics_dt_s.unwrap_or(crate::plant::rapier_plant::DEFAULT_PHYSICS_DT_S);
    let solver_iterations = scenario.plant.solver_iterations.unwrap_or(crate::plant::rapier_plant::DEFAULT_SOLVER_ITERATIONS);
    if to_ns(physics_dt_s) == 0 || to_ns(control_period_s) == 0 {
        return Err(format!("{}: the physics step and the control period must be at least 1 ns", scenario_path.display()));
    }
    if latency_s >= control_period_s + 1e-12 && scenario.controller.kind != ControllerKind::None {
        warnings.push(format!("latency {latency_s} s is not shorter than the control period {control_period_s} s: commands queue up"));
    }

    let config = match (&base_rig.hardware, k) {
        (Some(_), Some(k)) => {
            let est = match scenario.controller.estimator {
                EstimatorKind::BackwardDifference => EstimatorChoice::BackwardDifference,
                EstimatorKind::Tracking => EstimatorChoice::TrackingBandwidth { bandwidth_rad_s: TRACKING_BANDWIDTH_RAD_S },
            };
            // The firmware is built from the nominal rig: overrides change the
            // world the controller meets, never the constants it was flashed with.
            let mut c = controller_config(base_rig, k, control_period_s, est).map_err(|e| e.to_string())?;
            c.gains.x_ref_m = scenario.controller.x_ref_m as f32;
            Some(c)
        }
        _ => None,
    };
    Ok(RunSetup {
        scenario: scenario.clone(),
        scenario_path: scenario_path.to_path_buf(),
        rig,
        physics_dt_s,
        solver_iterations,
        control_period_s,
        latency_s,
        k,
        gains_source,
        warnings,
        config,
        measured: base_rig.measured_values().map(|(_, v)| v.into_iter().map(|(k, x)| (k.to_string(), x)).collect()).unwrap_or_default(),
        firmware: None,
        pwm_pulses: false,
        uart_log: None,
    })
}

/// How commands are made.
enum ControlPath {
    None,
    /// The LQR law on the true state (ideal sensors): the controllers crate's
    /// law and kill rules, without quantisation or estimator.
    IdealLqr { gains: Gains, force_limit_n: f32, config: Option<ControllerConfig>, killed: Option<KillReason> },
    /// The firmware's logic on encoder counts (software in the loop).
    Board { board: SilBoard, sensors: Sensors, mode: Mode },
    /// The firmware ELF in simavr, on pins (processor in the loop).
    Firmware { board: Box<crate::pil::FirmwareBoard>, duty_cap: i16 },
}

/// The PWM pin's high time for a duty, ns, when the run models pulses
/// (`None`: the average is applied). The firmware's timer: compare value
/// round(|duty| · period_cycles / pwm_max), high for compare + 1 cycles from
/// the period start, and all period at full duty (the compare never matches).
fn pulse_high_ns(setup: &RunSetup, duty: i16, period_ns: u64) -> Option<u64> {
    if !setup.pwm_pulses || duty == 0 {
        return None;
    }
    let config = setup.config?;
    let full = config.pwm_max.max(1) as u64;
    let period_cycles = period_ns * 2 / 125;
    let m = (duty.unsigned_abs() as u64).min(full);
    if m == full {
        return Some(period_ns);
    }
    let ocr = (2 * m * period_cycles + full) / (2 * full);
    Some(((ocr + 1) * 125 / 2).min(period_ns))
}

/// The state `lead_s` after `s`, extrapolated with the last step's
/// accelerations (second order in the lead).
fn extrapolate(s: &State, theta_dd: f64, x_dd: f64, lead_s: f64) -> State {
    if lead_s == 0.0 {
        return *s;
    }
    State {
        theta_rad: s.theta_rad + lead_s * s.theta_dot_rad_s + 0.5 * lead_s * lead_s * theta_dd,
        theta_dot_rad_s: s.theta_dot_rad_s + lead_s * theta_dd,
        x_m: s.x_m + lead_s * s.x_dot_m_s + 0.5 * lead_s * lead_s * x_dd,
        x_dot_m_s: s.x_dot_m_s + lead_s * x_dd,
    }
}

/// One command from the controller side, and what it reports.
#[derive(Clone, Copy)]
struct Tick {
    command: ActuatorCommand,
    mode: Option<Mode>,
    estimate: Option<StateEstimate>,
    readings: (i32, i32, bool),
    kill: Option<KillReason>,
    saturated: bool,
}

fn wrap_angle(theta: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let w = theta - two_pi * (theta / two_pi).round();
    if w <= -std::f64::consts::PI { w + two_pi } else { w }
}

fn hand_torque(h: &HandSpec, hang_theta: f64, t_s: f64, s: &State) -> f64 {
    if t_s >= h.release_s {
        return 0.0;
    }
    let up = hang_theta - h.direction * std::f64::consts::PI;
    let end = up + h.direction * h.end_offset_rad;
    let tau = ((t_s - h.lift_start_s) / h.lift_duration_s).clamp(0.0, 1.0);
    let blend = 0.5 - 0.5 * (std::f64::consts::PI * tau).cos();
    let target = hang_theta + (end - hang_theta) * blend;
    -h.stiffness_n_m_rad * (s.theta_rad - target) - h.damping_n_m_s_rad * s.theta_dot_rad_s
}

/// Run a prepared setup to the end, feeding every observer.
pub fn run(setup: &RunSetup, observers: &mut [&mut dyn Observer]) -> Result<RunOutcome, String> {
    let sc = &setup.scenario;
    let rig = &setup.rig;
    let dt = setup.physics_dt_s;
    let act_kind = match sc.plant.actuator {
        ActuatorKind::IdealForce => ActKind::IdealForce,
        ActuatorKind::Motor => ActKind::DcMotor,
    };
    let mut actuator = Actuator::from_rig(rig, act_kind)?;
    let extra_mass = actuator.reflected_inertia_kg();
    let initial = State {
        theta_rad: sc.initial.theta_rad,
        theta_dot_rad_s: sc.initial.theta_dot_rad_s,
        x_m: sc.initial.x_m,
        x_dot_m_s: sc.initial.x_dot_m_s,
    };
    if initial.x_m.abs() > rig.mechanics.travel_half_m {
        return Err(format!("{}: initial.x_m = {} lies beyond the travel ±{} m", setup.scenario_path.display(), initial.x_m, rig.mechanics.travel_half_m));
    }
    let mut plant: Box<dyn Plant> = match sc.plant.engine {
        Engine::Rapier => {
            let opts = PlantOptions {
                friction: sc.plant.friction,
                extra_cart_mass_kg: extra_mass,
                physics_dt_s: dt,
                solver_iterations: setup.solver_iterations,
                ..PlantOptions::default_for(rig)
            };
            Box::new(RapierPlant::new(rig, opts))
        }
        Engine::Analytic => Box::new(AnalyticPlant::from_rig(rig, sc.plant.friction, extra_mass, (dt / 40.0).min(2.5e-5))),
    };
    plant.set_state(&initial);

    let mut path = match (sc.controller.kind, sc.sensors.kind) {
        (kind, _) if setup.firmware.is_some() => {
            let elf = setup.firmware.as_deref().ok_or("no firmware")?;
            let mut board = crate::pil::FirmwareBoard::start(elf, rig, &initial, kind == ControllerKind::Lqr)?;
            if let Some(p) = &setup.uart_log {
                board.log_uart_to(p)?;
            }
            let duty_cap = setup.config.map_or(i16::MAX, |c| c.duty_cap);
            ControlPath::Firmware { board: Box::new(board), duty_cap }
        }
        (ControllerKind::None, _) => ControlPath::None,
        (_, SensorKind::Ideal) => {
            let k = setup.k.ok_or("the LQR path needs gains")?;
            let gains = Gains { k: k.map(|v| v as f32), x_ref_m: sc.controller.x_ref_m as f32 };
            let force_limit_n = setup.config.map_or_else(|| rig.mechanics.effort_limit_n.unwrap_or(f64::MAX) as f32, |c| c.force_limit_n);
            ControlPath::IdealLqr { gains, force_limit_n, config: setup.config, killed: None }
        }
        (kind, SensorKind::Encoders) => {
            let config = setup.config.ok_or("the encoder path needs the rig's hardware profile")?;
            let clean = Sensors::from_rig(rig, &initial, SensorMode::Encoders)?;
            let noise = SensorNoise {
                cart: EncoderNoise { angle_jitter_rad: sc.sensors.x_noise_m / config.pulley_radius_m as f64, missed_count_probability: 0.0 },
                pendulum: EncoderNoise { angle_jitter_rad: sc.sensors.theta_noise_rad, missed_count_probability: 0.0 },
            };
            let board = if kind == ControllerKind::Lqr {
                // Caught at the initial state with the firmware's zeros where
                // they belong: x = 0 at the centre, θ = 0 upright.
                let mut probe = clean.clone();
                let zero = probe.read(&State::default());
                SilBoard::new_running(config, zero.cart_counts, zero.pendulum_counts)
            } else {
                SilBoard::new(config)
            };
            let sensors = clean.with_noise(noise, sc.sensors.seed);
            let mode = board.mode();
            ControlPath::Board { board, sensors, mode }
        }
    };

    // One exact timeline in integer nanoseconds: physics steps of dt_ns,
    // control ticks every period_ns, commands reaching the actuator
    // latency_ns later. Ticks and command switches may fall inside a physics
    // step: a tick samples the state extrapolated from the step's start (first
    // order, far below one encoder count at these steps), and the actuator is
    // integrated piecewise across a switch so the plant gets the step's
    // average force (exact impulse).
    let dt_ns = to_ns(dt);
    let period_ns = to_ns(setup.control_period_s).max(1);
    let latency_ns = to_ns(setup.latency_s);
    let end_ns = to_ns(sc.duration_s);
    let secs = |ns: u64| ns as f64 * 1e-9;
    let mut pending: VecDeque<(u64, Tick)> = VecDeque::new();
    let mut active = Tick {
        command: ActuatorCommand::default(),
        mode: match &path { ControlPath::Board { mode, .. } => Some(*mode), _ => None },
        estimate: None,
        readings: (0, 0, false),
        kill: None,
        saturated: false,
    };
    let mut latest = active;
    let hang_theta = initial.theta_rad;
    let mut metrics = Metrics::new(&sc.criteria, sc.controller.x_ref_m);
    let mut events: Vec<(f64, String)> = Vec::new();
    let emit = |events: &mut Vec<(f64, String)>, observers: &mut [&mut dyn Observer], t: f64, text: String| {
        for o in observers.iter_mut() {
            o.event(t, &text);
        }
        events.push((t, text));
    };
    let pushes: Vec<(u64, u64, f64)> = sc.disturbances.iter().filter_map(|d| match d {
        Disturbance::CartForce { start_s, duration_s, force_n } => Some((to_ns(*start_s), to_ns(*start_s + *duration_s), *force_n)),
        _ => None,
    }).collect();
    // A tap acts at the step boundary nearest its time.
    let taps: Vec<(u64, f64)> = sc.disturbances.iter().filter_map(|d| match d {
        Disturbance::PendulumImpulse { at_s, impulse_n_s } => Some(((to_ns(*at_s) + dt_ns / 2) / dt_ns, *impulse_n_s)),
        _ => None,
    }).collect();
    // A killed run goes on for a second (the fall is worth seeing), then stops.
    let mut stop_ns = end_ns;
    let mut next_tick_k: u64 = 0;
    let mut announced_pushes = vec![false; pushes.len()];

    let pil = matches!(path, ControlPath::Firmware { .. });
    let wall = Instant::now();
    let mut n: u64 = 0;
    // The previous step's state, for the accelerations a mid-step sample needs.
    let mut previous: Option<State> = None;
    loop {
        let t0 = n * dt_ns;
        if t0 >= stop_ns {
            break;
        }
        let t1 = t0 + dt_ns;
        let state = plant.state();
        for &(at, j) in &taps {
            if at == n {
                plant.apply_pendulum_impulse(j);
                emit(&mut events, observers, secs(t0), format!("tap on the pendulum: {j:+} N·s"));
            }
        }
        let tapped = taps.iter().any(|&(at, _)| at == n);
        let state = if tapped { plant.state() } else { state };
        // Accelerations over the last step (none across a tap, an impulse).
        let (theta_dd, x_dd) = match previous {
            Some(p) if !tapped => ((state.theta_dot_rad_s - p.theta_dot_rad_s) / dt, (state.x_dot_m_s - p.x_dot_m_s) / dt),
            _ => (0.0, 0.0),
        };
        // The firmware in simavr: pins driven from the predicted motion,
        // its PWM pulses become actuator commands at their own times.
        if let ControlPath::Firmware { board, duty_cap } = &mut path {
            let step = board.advance(t0, t1, |lead| extrapolate(&state, theta_dd, x_dd, lead))?;
            for r in &step.records {
                let t = board.record_time_s(r);
                for o in observers.iter_mut() {
                    o.firmware_record(t, r);
                }
                latest.mode = Some(r.mode);
                latest.readings = (r.cart_counts, r.pendulum_counts, r.limit_switch);
                latest.kill = match r.mode {
                    Mode::Killed(k) => Some(k),
                    _ => None,
                };
                latest.saturated = r.mode == Mode::Running && r.duty.abs() >= *duty_cap;
                latest.command.duty = r.duty;
            }
            for e in &step.events {
                let (text, _) = crate::pil::event_text(&e.event);
                emit(&mut events, observers, secs(t1), text);
            }
            for (at, duty) in step.commands {
                pending.push_back((at, Tick { command: ActuatorCommand { duty, force_n: 0.0 }, ..latest }));
            }
        }
        // Control ticks inside this step: sample, compute; each command acts
        // after the latency.
        while !pil && next_tick_k * period_ns < t1 {
            let tk = next_tick_k * period_ns;
            next_tick_k += 1;
            // A tick inside the step samples the state extrapolated to its
            // time with the last step's accelerations (second order in the lead).
            let sampled = extrapolate(&state, theta_dd, x_dd, secs(tk - t0));
            let now_us = ((tk / 1000) & 0xffff_ffff) as u32;
            let tick = control_tick(&mut path, &sampled, now_us, &actuator, setup);
            if let Some((from, to, reason)) = tick.1 {
                let text = match reason {
                    Some(r) => format!("KILLED ({}) from {}", r.as_str(), from),
                    None => format!("mode {from} → {to}"),
                };
                emit(&mut events, observers, secs(tk), text);
            }
            let due = tk + latency_ns;
            match pulse_high_ns(setup, tick.0.command.duty, period_ns) {
                Some(high_ns) => {
                    let full = setup.config.map_or(255, |c| c.pwm_max);
                    let on = ActuatorCommand { duty: full * tick.0.command.duty.signum(), ..tick.0.command };
                    pending.push_back((due, Tick { command: on, ..tick.0 }));
                    if high_ns < period_ns {
                        let off = ActuatorCommand { duty: 0, ..tick.0.command };
                        pending.push_back((due + high_ns, Tick { command: off, ..tick.0 }));
                    }
                }
                None => pending.push_back((due, tick.0)),
            }
            latest = tick.0;
        }
        // The actuator, piecewise across command switches within the step.
        let mut impulse = 0.0;
        let mut seg_start = t0;
        let mut out = crate::actuator::ActuatorOutput { force_n: 0.0, current_a: 0.0, voltage_v: 0.0 };
        loop {
            while let Some((due, _)) = pending.front() {
                if *due > seg_start {
                    break;
                }
                if let Some((_, t)) = pending.pop_front() {
                    active = t;
                }
            }
            let seg_end = pending.front().map_or(t1, |(due, _)| (*due).min(t1));
            if seg_end > seg_start {
                let h = secs(seg_end - seg_start);
                out = actuator.step(active.command, state.x_dot_m_s, h);
                impulse += out.force_n * h;
            }
            seg_start = seg_end;
            if seg_start >= t1 {
                break;
            }
        }
        let force_n = impulse / dt;
        let mut disturbance = 0.0;
        for (i, &(a, b, f)) in pushes.iter().enumerate() {
            let overlap = b.min(t1).saturating_sub(a.max(t0));
            disturbance += f * overlap as f64 / dt_ns as f64;
            if overlap > 0 && !announced_pushes[i] {
                announced_pushes[i] = true;
                emit(&mut events, observers, secs(a), format!("push on the cart: {f:+} N for {:.3} s", secs(b - a)));
            }
        }
        let hand = sc.hand.as_ref().map_or(0.0, |h| hand_torque(h, hang_theta, secs(t0), &state));
        previous = Some(state);
        plant.step(&PlantInput { cart_force_n: force_n, cart_disturbance_n: disturbance, pendulum_torque_n_m: hand }, dt);
        n += 1;
        let after = plant.state();
        if !(after.theta_rad.is_finite() && after.x_m.is_finite()) {
            return Err(format!("the simulation diverged at t = {:.4} s (non-finite state)", secs(t1)));
        }
        let balancing = match latest.mode {
            Some(m) => m == Mode::Running,
            // PIL before the firmware's first record: not balancing yet.
            None => !matches!(path, ControlPath::None | ControlPath::Firmware { .. }) && latest.kill.is_none(),
        };
        let sample = Sample {
            t_s: secs(t1),
            state: after,
            force_n,
            // Pulses on the pins (PIL, or SIL with pwm_pulses): the duty the
            // controller commanded, not the pulse level.
            duty: if pil || setup.pwm_pulses { latest.command.duty } else { active.command.duty },
            current_a: out.current_a,
            voltage_v: out.voltage_v,
            mode: latest.mode,
            estimate: latest.estimate,
            cart_counts: latest.readings.0,
            pendulum_counts: latest.readings.1,
            limit_switch: latest.readings.2,
            balancing,
            kill_reason: latest.kill.map(|k| k.as_str()),
            saturated: if pil { latest.saturated } else { active.saturated },
            disturbance_n: disturbance,
            hand_torque_n_m: hand,
        };
        let metric_sample = Sample { state: State { theta_rad: wrap_angle(after.theta_rad), ..after }, ..sample };
        metrics.observe(&metric_sample, dt);
        for o in observers.iter_mut() {
            o.sample(&sample);
        }
        if latest.kill.is_some() && stop_ns == end_ns {
            stop_ns = (t1 + 1_000_000_000).min(end_ns);
        }
    }
    let wall_time_s = wall.elapsed().as_secs_f64();
    let criteria = evaluate(&sc.criteria, &metrics);
    let pass = criteria.iter().all(|c| c.pass);
    let pil_report = match &mut path {
        ControlPath::Firmware { board, .. } => Some(board.finish()?),
        _ => None,
    };
    Ok(RunOutcome { metrics, criteria, pass, steps: n, wall_time_s, simulated_s: secs(n * dt_ns), events, pil: pil_report })
}

type Transition = (String, String, Option<KillReason>);

fn control_tick(path: &mut ControlPath, state: &State, now_us: u32, actuator: &Actuator, setup: &RunSetup) -> (Tick, Option<Transition>) {
    match path {
        // The firmware keeps its own time: it has no ticks to be called for.
        ControlPath::None | ControlPath::Firmware { .. } => (
            Tick { command: ActuatorCommand::default(), mode: None, estimate: None, readings: (0, 0, false), kill: None, saturated: false },
            None,
        ),
        ControlPath::IdealLqr { gains, force_limit_n, config, killed } => {
            let est = StateEstimate {
                theta_rad: wrap_angle(state.theta_rad) as f32,
                theta_dot_rad_s: state.theta_dot_rad_s as f32,
                x_m: state.x_m as f32,
                x_dot_m_s: state.x_dot_m_s as f32,
            };
            let mut transition = None;
            if killed.is_none()
                && let Some(cfg) = config
                && let Some(reason) = controllers::supervisor::running_kill_check(est.x_m, est.theta_rad, cfg)
            {
                *killed = Some(reason);
                transition = Some(("RUNNING".to_string(), "KILLED".to_string(), Some(reason)));
            }
            if killed.is_some() {
                let t = Tick { command: ActuatorCommand::default(), mode: None, estimate: Some(est), readings: (0, 0, false), kill: *killed, saturated: false };
                return (t, transition);
            }
            let raw = controllers::lqr::lqr_force_raw_n(gains, &est);
            let force = controllers::lqr::lqr_force_n(gains, &est, *force_limit_n);
            let (duty, saturated) = match (actuator.kind(), config) {
                (ActKind::DcMotor, Some(cfg)) => {
                    let d = controllers::actuator::force_to_duty(force, est.x_dot_m_s, cfg);
                    (d, d.abs() >= cfg.duty_cap)
                }
                _ => (0, raw.abs() > *force_limit_n),
            };
            let _ = setup;
            let t = Tick { command: ActuatorCommand { duty, force_n: force as f64 }, mode: None, estimate: Some(est), readings: (0, 0, false), kill: None, saturated };
            (t, None)
        }
        ControlPath::Board { board, sensors, mode } => {
            let r = sensors.read(state);
            let inputs: BoardInputs = r.into();
            let step = board.step(inputs, now_us);
            let mut transition = None;
            if step.mode != *mode {
                let reason = match step.mode {
                    Mode::Killed(k) => Some(k),
                    _ => None,
                };
                transition = Some((mode.as_str().to_string(), step.mode.as_str().to_string(), reason));
                *mode = step.mode;
            }
            let kill = match step.mode {
                Mode::Killed(k) => Some(k),
                _ => None,
            };
            let cap = board.controller().config().duty_cap;
            let t = Tick {
                command: ActuatorCommand { duty: step.duty, force_n: step.force_n as f64 },
                mode: Some(step.mode),
                estimate: Some(step.estimate),
                readings: (r.cart_counts, r.pendulum_counts, r.limit_switch_pressed),
                kill,
                saturated: step.mode == Mode::Running && step.duty.abs() >= cap,
            };
            (t, transition)
        }
    }
}
