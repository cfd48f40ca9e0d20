//! The deterministic closed loop: plant, actuator, sensors and board, wired
//! as blocks with typed signals and stepped on one fixed physics grid.
//!
//! Every event — a control tick, a command reaching the actuator after the
//! loop's latency, a push starting or ending, a tap — falls on a physics step,
//! so a run is a pure function of its setup: same inputs, same bits out. Time
//! is the step count times the step; the board sees it as the firmware's
//! `micros()` (a wrapping u32).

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
}

impl RunOutcome {
    pub fn real_time_factor(&self) -> f64 {
        if self.wall_time_s > 0.0 { self.simulated_s / self.wall_time_s } else { f64::INFINITY }
    }
}

/// The largest step that puts `period` and `latency` on the grid: 1 ms, or
/// halved until it divides both; solver iterations scale with it so the
/// effective step (dt / iterations) stays at the chosen accuracy of 0.25 ms
/// (docs/fidelity.md).
fn default_grid(period_s: f64, latency_s: f64) -> (f64, usize) {
    let mut dt = crate::plant::rapier_plant::DEFAULT_PHYSICS_DT_S;
    let per_iteration = dt / crate::plant::rapier_plant::DEFAULT_SOLVER_ITERATIONS as f64;
    for _ in 0..12 {
        if on_grid(period_s, dt) && on_grid(latency_s, dt) {
            break;
        }
        dt *= 0.5;
    }
    let iterations = ((dt / per_iteration) - 1e-9).ceil().max(1.0) as usize;
    (dt, iterations)
}

fn on_grid(t_s: f64, dt_s: f64) -> bool {
    let n = t_s / dt_s;
    (n - n.round()).abs() < 1e-6
}

fn steps_of(t_s: f64, dt_s: f64) -> u64 {
    (t_s / dt_s).round().max(0.0) as u64
}

/// Resolve a scenario against a rig: overrides, gains, timing. `gains_override`
/// is the command line's `--gains`, which beats the scenario's own.
pub fn prepare(scenario: &Scenario, scenario_path: &Path, base_rig: &Rig, gains_override: Option<&Path>) -> Result<RunSetup, String> {
    let mut rig = base_rig.clone();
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
        warnings.extend(crate::gains::mismatch_warning(&g, path, &rig));
        design_period = g.period_s;
        (Some(g.k), path.display().to_string())
    } else if let Some(k) = scenario.controller.k {
        (Some(k), "inline k".to_string())
    } else if let Some(path) = scenario.gains_path(scenario_path) {
        let g = crate::gains::load(&path)?;
        warnings.extend(crate::gains::mismatch_warning(&g, &path, &rig));
        design_period = g.period_s;
        (Some(g.k), path.display().to_string())
    } else if let Some((path, text)) = &rig.default_gains {
        let g = controllers::design::GainsFile::from_toml_str(text, &path.display().to_string()).map_err(|e| e.to_string())?;
        warnings.extend(crate::gains::mismatch_warning(&g, path, &rig));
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
    let (grid_dt, grid_iterations) = default_grid(control_period_s, latency_s);
    let physics_dt_s = scenario.plant.physics_dt_s.unwrap_or(grid_dt);
    let solver_iterations = scenario.plant.solver_iterations.unwrap_or(if scenario.plant.physics_dt_s.is_some() {
        crate::plant::rapier_plant::DEFAULT_SOLVER_ITERATIONS
    } else {
        grid_iterations
    });
    for (what, t) in [("the control period", control_period_s), ("the latency", latency_s)] {
        if !on_grid(t, physics_dt_s) {
            return Err(format!(
                "{}: {what} {t} s is not a whole number of physics steps of {physics_dt_s} s: every event must fall on a step; change plant.physics_dt_s",
                scenario_path.display()));
        }
    }
    if latency_s >= control_period_s + 1e-12 && scenario.controller.kind != ControllerKind::None {
        warnings.push(format!("latency {latency_s} s is not shorter than the control period {control_period_s} s: commands queue up"));
    }

    let config = match (&rig.hardware, k) {
        (Some(_), Some(k)) => {
            let est = match scenario.controller.estimator {
                EstimatorKind::BackwardDifference => EstimatorChoice::BackwardDifference,
                EstimatorKind::Tracking => EstimatorChoice::TrackingBandwidth { bandwidth_rad_s: TRACKING_BANDWIDTH_RAD_S },
            };
            let mut c = controller_config(&rig, k, control_period_s, est)?;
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

    let total_steps = steps_of(sc.duration_s, dt);
    let control_every = steps_of(setup.control_period_s, dt).max(1);
    let latency_steps = steps_of(setup.latency_s, dt);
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
    // Disturbances on the step grid.
    let pushes: Vec<(u64, u64, f64)> = sc.disturbances.iter().filter_map(|d| match d {
        Disturbance::CartForce { start_s, duration_s, force_n } => Some((steps_of(*start_s, dt), steps_of(*start_s + *duration_s, dt).max(steps_of(*start_s, dt) + 1), *force_n)),
        _ => None,
    }).collect();
    let taps: Vec<(u64, f64)> = sc.disturbances.iter().filter_map(|d| match d {
        Disturbance::PendulumImpulse { at_s, impulse_n_s } => Some((steps_of(*at_s, dt), *impulse_n_s)),
        _ => None,
    }).collect();
    // A killed run goes on for this long (the fall is worth seeing), then stops.
    let after_kill_steps = steps_of(1.0, dt);
    let mut stop_at = total_steps;

    let wall = Instant::now();
    let mut n: u64 = 0;
    while n < stop_at {
        let t_now = n as f64 * dt;
        let state = plant.state();
        // Control tick: sample, compute; the command acts after the latency.
        if n % control_every == 0 {
            let now_us = ((t_now * 1e6).round() as u64 & 0xffff_ffff) as u32;
            let tick = control_tick(&mut path, &state, now_us, &actuator, setup);
            if let Some((from, to, reason)) = tick.1 {
                let text = match reason {
                    Some(r) => format!("KILLED ({}) from {}", r.as_str(), from),
                    None => format!("mode {from} → {to}"),
                };
                emit(&mut events, observers, t_now, text);
            }
            pending.push_back((n + latency_steps, tick.0));
            latest = tick.0;
        }
        while let Some((due, _)) = pending.front() {
            if *due > n {
                break;
            }
            active = pending.pop_front().map(|p| p.1).unwrap_or(active);
        }
        for &(at, j) in &taps {
            if at == n {
                plant.apply_pendulum_impulse(j);
                emit(&mut events, observers, t_now, format!("tap on the pendulum: {j:+} N·s"));
            }
        }
        let mut disturbance = 0.0;
        for &(a, b, f) in &pushes {
            if n >= a && n < b {
                disturbance += f;
            }
            if n == a {
                emit(&mut events, observers, t_now, format!("push on the cart: {f:+} N for {:.3} s", (b - a) as f64 * dt));
            }
        }
        let hand = sc.hand.as_ref().map_or(0.0, |h| hand_torque(h, hang_theta, t_now, &state));
        let out = actuator.step(active.command, state.x_dot_m_s, dt);
        plant.step(&PlantInput { cart_force_n: out.force_n, cart_disturbance_n: disturbance, pendulum_torque_n_m: hand }, dt);
        n += 1;
        let after = plant.state();
        if !(after.theta_rad.is_finite() && after.x_m.is_finite()) {
            return Err(format!("the simulation diverged at t = {:.4} s (non-finite state)", n as f64 * dt));
        }
        let balancing = match latest.mode {
            Some(m) => m == Mode::Running,
            None => !matches!(path, ControlPath::None) && latest.kill.is_none(),
        };
        let sample = Sample {
            t_s: n as f64 * dt,
            state: after,
            force_n: out.force_n,
            duty: active.command.duty,
            current_a: out.current_a,
            voltage_v: out.voltage_v,
            mode: latest.mode,
            estimate: latest.estimate,
            cart_counts: latest.readings.0,
            pendulum_counts: latest.readings.1,
            limit_switch: latest.readings.2,
            balancing,
            kill_reason: latest.kill.map(|k| k.as_str()),
            saturated: active.saturated,
            disturbance_n: disturbance,
            hand_torque_n_m: hand,
        };
        let metric_sample = Sample { state: State { theta_rad: wrap_angle(after.theta_rad), ..after }, ..sample };
        metrics.observe(&metric_sample, dt);
        for o in observers.iter_mut() {
            o.sample(&sample);
        }
        if latest.kill.is_some() && stop_at == total_steps {
            stop_at = (n + after_kill_steps).min(total_steps);
        }
    }
    let wall_time_s = wall.elapsed().as_secs_f64();
    let criteria = evaluate(&sc.criteria, &metrics);
    let pass = criteria.iter().all(|c| c.pass);
    Ok(RunOutcome { metrics, criteria, pass, steps: n, wall_time_s, simulated_s: n as f64 * dt, events })
}

type Transition = (String, String, Option<KillReason>);

fn control_tick(path: &mut ControlPath, state: &State, now_us: u32, actuator: &Actuator, setup: &RunSetup) -> (Tick, Option<Transition>) {
    match path {
        ControlPath::None => (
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
