//! The deterministic closed loop: plant, actuator, driver, sensors and
//! board, wired as blocks with typed signals and stepped on one fixed
//! physics grid.
//!
//! [`Sim`] is a run: the immutable [`SimSetup`] it was made from and the
//! mutable [`SimData`] that [`Sim::step`] advances by one physics step
//! (MuJoCo's mjModel and mjData). [`Sim::run`] steps to the end and
//! gives the [`RunOutcome`]; metrics, traces and recordings are
//! [`Observer`]s of the samples.
//!
//! One step [t0, t1): taps act at t0; the board runs over the step on the
//! step's motion and the world's sensors, and says what it drives and
//! when; the driver and actuator are integrated piecewise across every
//! change within the step, so the plant gets the step's exact average
//! force (exact impulse); pushes and the hand add their forces; the plant
//! steps; the sample at t1 carries the board's latest report and the one
//! in effect at the driver. Time is exact integer nanoseconds
//! ([`crate::time`]).

use std::collections::VecDeque;
use std::time::Instant;

use controllers::{Gains, Mode};
use model::State;

use crate::actuator::{Actuator, ActuatorKind as ActKind, ActuatorOutput};
use crate::board::{Board, BoardOutput, ControlReport, IdealBoard, SilBoard, TickSchedule, Unpowered, World};
use crate::disturbance::{Disturbances, hand_torque};
use crate::driver::{Driver, DutyOffsets};
use crate::error::TwinError;
use crate::metrics::{CriterionResult, Metrics, evaluate};
use crate::motion::StepMotion;
use crate::plant::{AnalyticPlant, Plant, PlantInput, PlantOptions, RapierPlant};
use crate::scenario::{ActuatorKind, ControllerKind, Engine};
use crate::sensors::{EncoderNoise, SensorMode, SensorNoise, Sensors};
use crate::time::{secs, to_ns};

mod setup;

pub use crate::sample::{EventKind, Fanout, Observer, Sample, SimEvent};
pub use setup::{BoardSpec, SimSetup, TRACKING_BANDWIDTH_RAD_S};

/// What a run produced.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    pub metrics: Metrics,
    pub criteria: Vec<CriterionResult>,
    pub pass: bool,
    pub steps: u64,
    pub wall_time_s: f64,
    pub simulated_s: f64,
    pub events: Vec<SimEvent>,
    /// What the simulator measured about the firmware (PIL runs).
    pub pil: Option<crate::board::pil::PilReport>,
}

impl RunOutcome {
    pub fn real_time_factor(&self) -> f64 {
        if self.wall_time_s > 0.0 { self.simulated_s / self.wall_time_s } else { f64::INFINITY }
    }
}

/// A run's mutable state.
pub struct SimData {
    plant: Box<dyn Plant>,
    actuator: Actuator,
    driver: Driver,
    sensors: Option<Sensors>,
    board: Box<dyn Board>,
    disturbances: Disturbances,
    announced: Vec<bool>,
    hang_theta: f64,
    /// The next physics step's index.
    n: u64,
    dt_ns: u64,
    end_ns: u64,
    /// When the run stops: its end, or a while after a kill.
    stop_ns: u64,
    /// The previous step's starting state, for the accelerations a mid-step sample needs.
    previous: Option<State>,
    /// Reports not yet in effect at the driver.
    pending: VecDeque<ControlReport>,
    latest: Option<ControlReport>,
    active: Option<ControlReport>,
    out: BoardOutput,
    events: Vec<SimEvent>,
    last_output: ActuatorOutput,
}

/// One run: its setup and its state.
pub struct Sim<'s> {
    pub setup: &'s SimSetup,
    pub data: SimData,
}

impl<'s> Sim<'s> {
    /// A run of `setup` with the board it names.
    pub fn new(setup: &'s SimSetup) -> Result<Sim<'s>, TwinError> {
        Sim::build(setup, None)
    }

    /// A run of `setup` with `board` as the controller side (a recorded log,
    /// a controller taken over from a recording).
    pub fn with_board(setup: &'s SimSetup, board: Box<dyn Board>) -> Result<Sim<'s>, TwinError> {
        Sim::build(setup, Some(board))
    }

    fn build(setup: &'s SimSetup, board: Option<Box<dyn Board>>) -> Result<Sim<'s>, TwinError> {
        let sc = &setup.scenario;
        let rig = &setup.rig;
        let dt = setup.physics_dt_s;
        let act_kind = match sc.plant.actuator {
            ActuatorKind::IdealForce => ActKind::IdealForce,
            ActuatorKind::Motor => ActKind::DcMotor,
        };
        let actuator = Actuator::from_rig(rig, act_kind).map_err(TwinError::Input)?;
        let extra_mass = actuator.reflected_inertia_kg();
        let initial = State { theta_rad: sc.initial.theta_rad, theta_dot_rad_s: sc.initial.theta_dot_rad_s, x_m: sc.initial.x_m, x_dot_m_s: sc.initial.x_dot_m_s };
        if initial.x_m.abs() > rig.mechanics.travel_half_m {
            return Err(TwinError::Input(format!("{}: initial.x_m = {} lies beyond the travel ±{} m", setup.scenario_path.display(), initial.x_m, rig.mechanics.travel_half_m)));
        }
        let mut plant: Box<dyn Plant> = match sc.plant.engine {
            Engine::Rapier => {
                let opts = PlantOptions { friction: sc.plant.friction, extra_cart_mass_kg: extra_mass, physics_dt_s: dt, solver_iterations: setup.solver_iterations, ..PlantOptions::default() };
                Box::new(RapierPlant::new(rig, opts))
            }
            Engine::Analytic => Box::new(AnalyticPlant::from_rig(rig, sc.plant.friction, extra_mass, sc.plant.rk4_step_s.unwrap_or((dt / 40.0).min(2.5e-5)))),
        };
        plant.set_state(&initial);

        // The world's sensors, switched on at the initial state.
        let mut sensors = match &rig.hardware {
            Some(h) => {
                let clean = Sensors::from_rig(rig, &initial, SensorMode::Encoders).map_err(TwinError::Input)?;
                let noise = SensorNoise {
                    // The cart's jitter is given in metres of travel: on the shaft of
                    // the world's pulley.
                    cart: EncoderNoise { angle_jitter_rad: sc.sensors.x_noise_m / h.transmission.pulley_radius_m.value, missed_count_probability: 0.0 },
                    pendulum: EncoderNoise { angle_jitter_rad: sc.sensors.theta_noise_rad, missed_count_probability: 0.0 },
                };
                Some((clean.clone(), clean.with_noise(noise, sc.sensors.seed)))
            }
            None => None,
        };
        let period_ns = to_ns(setup.control_period_s).max(1);
        let latency_ns = to_ns(setup.latency_s);
        let board: Box<dyn Board> = match (board, &setup.board) {
            (Some(b), _) => b,
            (None, BoardSpec::Unpowered) => Box::new(Unpowered),
            (None, BoardSpec::Ideal) => {
                let k = setup.k.ok_or_else(|| TwinError::Input("the ideal board needs gains".into()))?;
                let gains = Gains { k: k.map(|v| v as f32), x_ref_m: sc.controller.x_ref_m as f32 };
                let force_limit_n = setup.config.map_or_else(|| rig.mechanics.effort_limit_n.unwrap_or(f64::MAX) as f32, |c| c.force_limit_n);
                Box::new(IdealBoard::new(gains, force_limit_n, setup.config, act_kind == ActKind::DcMotor, period_ns, latency_ns))
            }
            (None, BoardSpec::Sil) => {
                let config = setup.config.ok_or_else(|| TwinError::Input("the software-in-the-loop board needs the rig's hardware profile".into()))?;
                let (clean, _) = sensors.as_ref().ok_or_else(|| TwinError::Input("the software-in-the-loop board needs the rig's sensors".into()))?;
                let schedule = TickSchedule::Every { period_ns };
                // The firmware's zeros where they belong: x = 0 at the
                // centre, θ = 0 upright.
                let zero = || {
                    let z = clean.clone().read(&State::default());
                    (z.cart_counts, z.pendulum_counts)
                };
                Box::new(match sc.controller.kind {
                    // Caught at the initial state.
                    ControllerKind::Lqr => SilBoard::running(config, zero(), schedule, latency_ns),
                    // Zeroed hanging at the centre, pumping from the initial state.
                    ControllerKind::SwingUp => SilBoard::swinging(config, zero(), schedule, latency_ns),
                    // Zeroed hanging at the centre, waiting for the hand.
                    ControllerKind::WaitingLift => {
                        let (cart, _) = zero();
                        let hanging = clean.clone().read(&State { theta_rad: std::f64::consts::PI, ..State::default() });
                        SilBoard::waiting_lift(config, (cart, hanging.pendulum_counts), schedule, latency_ns)
                    }
                    ControllerKind::Supervisor | ControllerKind::None => SilBoard::powered_up(config, schedule, latency_ns),
                })
            }
            (None, BoardSpec::Firmware { elf, uart_log }) => firmware_board(setup, elf, uart_log.as_deref(), &initial, sensors.as_mut().map(|(_, s)| s))?,
        };
        let h = rig.hardware.as_ref();
        let full_duty = h.map_or(255, |h| h.pwm.resolution_counts.value as i16);
        let full_duty = setup.config.map_or(full_duty, |c| c.pwm_max);
        let offsets = h.map_or(DutyOffsets::default(), |h| DutyOffsets {
            positive_counts: h.driver.offset_positive_counts.value as i16,
            negative_counts: h.driver.offset_negative_counts.value as i16,
        });
        let driver = Driver::new(setup.pwm, full_duty, period_ns, h.is_none_or(|h| h.driver.direction_low_is_positive_x)).with_offsets(offsets);
        let dt_ns = to_ns(dt);
        let end_ns = to_ns(sc.duration_s);
        Ok(Sim {
            setup,
            data: SimData {
                plant,
                actuator,
                driver,
                sensors: sensors.map(|(_, s)| s),
                board,
                disturbances: Disturbances::new(&sc.disturbances, dt_ns),
                announced: Vec::new(),
                hang_theta: initial.theta_rad,
                n: 0,
                dt_ns,
                end_ns,
                stop_ns: end_ns,
                previous: None,
                pending: VecDeque::new(),
                latest: None,
                active: None,
                out: BoardOutput::default(),
                events: Vec::new(),
                last_output: ActuatorOutput::default(),
            },
        })
    }

    /// The true state now.
    pub fn state(&self) -> State {
        self.data.plant.state()
    }

    /// Twin time now, ns.
    pub fn now_ns(&self) -> u64 {
        self.data.n * self.data.dt_ns
    }

    /// Whether the run has reached its end (or a second after a kill).
    pub fn done(&self) -> bool {
        self.now_ns() >= self.data.stop_ns
    }

    fn emit(&mut self, observer: &mut dyn Observer, t_s: f64, kind: EventKind) {
        let e = SimEvent { t_s, kind };
        observer.event(&e);
        self.data.events.push(e);
    }

    /// Advances one physics step, telling `observer` what happened; `false`
    /// once the run is over (nothing is done then).
    pub fn step(&mut self, observer: &mut dyn Observer) -> Result<bool, TwinError> {
        if self.done() {
            return Ok(false);
        }
        let d = &mut self.data;
        let dt_ns = d.dt_ns;
        let dt = self.setup.physics_dt_s;
        let t0 = d.n * dt_ns;
        let t1 = t0 + dt_ns;
        let mut state = d.plant.state();
        let mut tapped = false;
        let taps: Vec<f64> = d.disturbances.taps_at(d.n).collect();
        for j in taps {
            self.data.plant.apply_pendulum_impulse(j);
            tapped = true;
            self.emit(observer, secs(t0), EventKind::Tap { impulse_n_s: j });
        }
        let d = &mut self.data;
        if tapped {
            state = d.plant.state();
        }
        // Accelerations over the last step (none across a tap, an impulse).
        let (theta_dd, x_dd) = match d.previous {
            Some(p) if !tapped => ((state.theta_dot_rad_s - p.theta_dot_rad_s) / dt, (state.x_dot_m_s - p.x_dot_m_s) / dt),
            _ => (0.0, 0.0),
        };
        let motion = StepMotion { t0_ns: t0, t1_ns: t1, start: state, theta_dd, x_dd };

        // The board over the step.
        d.out.clear();
        d.board.advance(World { motion, sensors: d.sensors.as_mut() }, &mut d.out)?;
        for (t, r) in &d.out.telemetry {
            observer.firmware_record(*t, r);
        }
        for &(at, command) in &d.out.drive {
            d.driver.push(at, command);
        }
        for r in &d.out.reports {
            observer.control(r);
            d.latest = Some(*r);
            d.pending.push_back(*r);
        }
        let board_events: Vec<(u64, controllers::Event)> = d.out.events.clone();
        for (t, e) in board_events {
            self.emit(observer, secs(t), EventKind::Board(e));
        }
        let d = &mut self.data;

        // The driver and actuator, piecewise across every change in the step.
        let mut impulse = 0.0;
        let mut seg_start = t0;
        loop {
            d.driver.advance_to(seg_start);
            let seg_end = d.driver.next_change_after(seg_start).map_or(t1, |t| t.min(t1));
            if seg_end > seg_start {
                let h = secs(seg_end - seg_start);
                d.last_output = d.actuator.step(d.driver.drive(), state.x_dot_m_s, h);
                impulse += d.last_output.force_n * h;
            }
            seg_start = seg_end;
            if seg_start >= t1 {
                break;
            }
        }
        // The control step in effect at the driver by the step's end.
        while d.pending.front().is_some_and(|r| r.effective_ns < t1) {
            d.active = d.pending.pop_front();
        }
        let force_n = impulse / dt;
        let push = d.disturbances.push_over(t0, t1, &mut d.announced);
        for &(a, f, dur) in &push.started {
            self.emit(observer, secs(a), EventKind::Push { force_n: f, duration_s: secs(dur) });
        }
        let d = &mut self.data;
        let hand = self.setup.scenario.hand.as_ref().map_or(0.0, |h| hand_torque(h, d.hang_theta, secs(t0), &state));
        d.previous = Some(state);
        // The rig's constant bias on the cart (rails' tilt, cable) acts like
        // a disturbance: outside the motor, in both plants alike.
        let bias = self.setup.rig.hardware.as_ref().map_or(0.0, |h| h.track.bias_force_n.value);
        d.plant.step(&PlantInput { cart_force_n: force_n, cart_disturbance_n: push.force_n + bias, pendulum_torque_n_m: hand }, dt);
        d.n += 1;
        let after = d.plant.state();
        if let Some(what) = diverged(&after, self.setup.rig.mechanics.travel_half_m) {
            return Err(TwinError::Diverged { t_s: secs(t1), what });
        }
        let latest = d.latest;
        let active = d.active;
        let mode = latest.and_then(|r| r.mode);
        let kill = match mode {
            Some(Mode::Killed(k)) => Some(k),
            _ => None,
        };
        let readings = latest.and_then(|r| r.readings).unwrap_or_default();
        let sample = Sample {
            t_s: secs(t1),
            dt_s: dt,
            state: after,
            force_n,
            duty: active.map_or(0, |r| r.duty),
            current_a: d.last_output.current_a,
            voltage_v: d.last_output.voltage_v,
            mode,
            estimate: latest.and_then(|r| r.estimate),
            cart_counts: readings.cart_counts,
            pendulum_counts: readings.pendulum_counts,
            limit_switch: readings.limit_switch_pressed,
            balancing: mode == Some(Mode::Running),
            kill_reason: kill.map(|k| k.as_str()),
            saturated: active.is_some_and(|r| r.saturated),
            disturbance_n: push.force_n,
            hand_torque_n_m: hand,
        };
        observer.sample(&sample);
        if kill.is_some()
            && d.stop_ns == d.end_ns
            && let Some(linger) = self.setup.linger_after_kill_s
        {
            d.stop_ns = (t1 + to_ns(linger)).min(d.end_ns);
        }
        Ok(true)
    }

    /// Steps to the end, feeding every observer, and checks the scenario's
    /// criteria.
    pub fn run(mut self, observers: &mut [&mut dyn Observer]) -> Result<RunOutcome, TwinError> {
        let sc = &self.setup.scenario;
        let mut metrics = Metrics::new(&sc.criteria, sc.controller.x_ref_m);
        let wall = Instant::now();
        {
            let mut all: Vec<&mut dyn Observer> = Vec::with_capacity(observers.len() + 1);
            all.push(&mut metrics);
            for o in observers.iter_mut() {
                all.push(&mut **o);
            }
            let mut fan = Fanout(&mut all);
            while self.step(&mut fan)? {}
        }
        let wall_time_s = wall.elapsed().as_secs_f64();
        let mut criteria = evaluate(&sc.criteria, &metrics);
        let pil = self.data.board.finish()?;
        if let Some(p) = &pil {
            // Every firmware run: the stack must leave its headroom, and
            // every step must have written its duty by the deadline.
            let min = controllers::firmware::MIN_FREE_RAM_BYTES;
            criteria.push(CriterionResult {
                name: "firmware_ram_free_bytes".into(),
                pass: p.ram_free_bytes >= min,
                value: serde_json::json!(p.ram_free_bytes),
                limit: serde_json::json!(min),
            });
            criteria.push(CriterionResult {
                name: "firmware_missed_deadlines".into(),
                pass: p.missed_deadlines == 0,
                value: serde_json::json!(p.missed_deadlines),
                limit: serde_json::json!(0),
            });
        }
        let pass = criteria.iter().all(|c| c.pass);
        let steps = self.data.n;
        Ok(RunOutcome { metrics, criteria, pass, steps, wall_time_s, simulated_s: secs(steps * self.data.dt_ns), events: self.data.events, pil })
    }
}

/// How far past an end stop the cart may be before the plant is taken to
/// have broken, m: far beyond any penetration of a hard stop (≲ 1 mm).
pub const BEYOND_END_STOP_M: f64 = 0.1;

/// Why a state is not one the mechanism can be in, if it is not.
fn diverged(s: &State, travel_half_m: f64) -> Option<String> {
    if ![s.theta_rad, s.theta_dot_rad_s, s.x_m, s.x_dot_m_s].iter().all(|v| v.is_finite()) {
        return Some("non-finite state".into());
    }
    (s.x_m.abs() > travel_half_m + BEYOND_END_STOP_M).then(|| format!("the cart at x = {:.4e} m, beyond its end stops at ±{travel_half_m} m", s.x_m))
}

/// Runs `setup` to the end with its own board.
pub fn run(setup: &SimSetup, observers: &mut [&mut dyn Observer]) -> Result<RunOutcome, TwinError> {
    Sim::new(setup)?.run(observers)
}

/// The firmware in simavr as the board, booted to the run's t = 0.
fn firmware_board(setup: &SimSetup, elf: &std::path::Path, uart_log: Option<&std::path::Path>, initial: &State, sensors: Option<&mut Sensors>) -> Result<Box<dyn Board>, TwinError> {
    let needs = setup.firmware_needs().map_err(|why| TwinError::Input(format!("{}: processor-in-the-loop (--firmware): {why}", setup.scenario_path.display())))?;
    let sensors = sensors.ok_or_else(|| TwinError::Input("processor-in-the-loop needs the rig's hardware profile".into()))?;
    let duty_cap = setup.config.map_or(i16::MAX, |c| c.duty_cap);
    let full_duty = setup.config.map_or(255, |c| c.pwm_max);
    let mut board = crate::board::pil::FirmwareBoard::start(elf, initial, &needs, sensors, duty_cap, full_duty)?;
    if let Some(p) = uart_log {
        board.log_uart_to(p)?;
    }
    Ok(Box::new(board))
}
