//! The one call per control period that the firmware's main loop and the
//! twin both make: counts and the switch in, a signed duty out.

use crate::actuator::{clamp_duty, force_to_duty_scaled};
use crate::compensation::Integrator;
use crate::lqr::{lqr_force_raw_n, saturate_force_n};
use crate::observer::Observer;
use crate::swing_up::swing_up_accel;
pub use crate::board::BoardInputs;
use crate::config::{Arithmetic, ControllerConfig};
use crate::derived::DerivedConstants;
use crate::counts_law::{CountsEstimator, CountsLaw};
use crate::encoder::signed_counts;
use crate::estimator::{SharedTiming, StateEstimate, VelocityEstimator};
use crate::supervisor::{Command, Event, Mode, Supervisor};

/// Everything one step decides.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutput {
    /// Signed PWM duty; positive pushes the cart toward +x. Always within
    /// ±cap, and 0 whenever the mode is Killed.
    pub duty: i16,
    /// The mode after this step.
    pub mode: Mode,
    /// The transition or kill that happened in this step, if any.
    pub event: Option<Event>,
    /// θ, x from the counts and zeros after this step; velocities from the
    /// configured estimator.
    pub estimate: StateEstimate,
    /// The saturated LQR force in Running, the swing-up's motor force in
    /// SwingingUp, 0 otherwise.
    pub force_n: f32,
    /// The pendulum's energy the swing-up law saw (units of m·g·l above
    /// hanging; 2 is upright at rest); 0 outside SwingingUp.
    pub swing_energy: f32,
}

/// What the board acts on after a step ([`Controller::step_board`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BoardOutput {
    /// As [`StepOutput::duty`].
    pub duty: i16,
    pub mode: Mode,
    pub event: Option<Event>,
}

/// Supervisor, estimators and control law; small and `Copy`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Controller {
    config: ControllerConfig,
    /// `config.derived()`, computed once here: no step divides by a constant.
    derived: DerivedConstants,
    supervisor: Supervisor,
    /// The velocity estimators, in f32 or in counts as the law's
    /// arithmetic asks.
    estimation: Estimation,
    /// False until the first step has filled the estimators.
    primed: bool,
    /// The balancing filter's state (idle unless the configuration has one).
    observer: Observer,
    /// The force the last balancing step told the filter, whose prior is
    /// still to be computed ([`Controller::finish_step`]).
    pending_prior_force_n: Option<f32>,
    /// The integral action's sum (0 unless balancing with one).
    integrator: Integrator,
}

impl Controller {
    /// Power-up: starts in Homing.
    pub const fn new(config: ControllerConfig) -> Self {
        Self::with_supervisor(config, Supervisor::new())
    }

    /// Starts directly in Running, for scenarios that begin balancing: x = 0
    /// at `cart_zero_counts` (the track centre), θ = 0 at
    /// `pendulum_zero_counts` (the true upright). Kill rules still apply.
    pub const fn new_running(config: ControllerConfig, cart_zero_counts: i32, pendulum_zero_counts: i32) -> Self {
        Self::with_supervisor(config, Supervisor::new_running(cart_zero_counts, pendulum_zero_counts))
    }

    /// Starts in SwingingUp with the pendulum's zero upright (see
    /// [`Supervisor::new_swinging`]).
    pub const fn new_swinging(config: ControllerConfig, cart_zero_counts: i32, pendulum_upright_counts: i32) -> Self {
        Self::with_supervisor(config, Supervisor::new_swinging(cart_zero_counts, pendulum_upright_counts))
    }

    /// Starts in WaitingLift with θ's zero hanging (see
    /// [`Supervisor::new_waiting_lift`]): the catch from a hand without the
    /// homing before it.
    pub const fn new_waiting_lift(config: ControllerConfig, cart_zero_counts: i32, pendulum_hanging_counts: i32) -> Self {
        Self::with_supervisor(config, Supervisor::new_waiting_lift(cart_zero_counts, pendulum_hanging_counts))
    }

    const fn with_supervisor(config: ControllerConfig, supervisor: Supervisor) -> Self {
        Self {
            config,
            derived: DerivedConstants::new(&config),
            supervisor,
            estimation: Estimation::new(&config),
            primed: false,
            observer: Observer::new(),
            pending_prior_force_n: None,
            integrator: Integrator::new(),
        }
    }

    /// The work of the last step that can wait until its duty is out: the
    /// balancing filter's prior for the next sample. The firmware calls it
    /// after writing the PWM, so it adds nothing to the loop's latency;
    /// [`Controller::step`] does it first if nobody did, so calling it or not
    /// changes no result.
    pub fn finish_step(&mut self) {
        if let (Some(force_n), Some(gains)) = (self.pending_prior_force_n.take(), self.config.balance.observer.as_ref()) {
            self.observer.predict(gains, force_n);
        }
    }

    /// The integer law's [`Controller::finish_step`]: its integral's sum
    /// takes the last balancing sample's error. A call of its own, so that
    /// the float builds' code stays as it was (the firmware calls the one
    /// its law needs); [`Controller::step`] does it first if nobody did.
    pub fn finish_integer_step(&mut self) {
        if let Estimation::Counts(c) = &mut self.estimation {
            c.finish();
        }
    }

    /// The integral action's sum, m·s (0 unless balancing with one).
    pub fn integral_m_s(&self) -> f32 {
        match &self.estimation {
            Estimation::Counts(c) => c.integral_m_s(self.derived.x_m_per_count, self.config.control_period_s),
            Estimation::Float(_) => self.integrator.z_m_s(),
        }
    }

    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// The constants derived from the configuration at construction.
    pub fn derived(&self) -> &DerivedConstants {
        &self.derived
    }

    pub fn mode(&self) -> Mode {
        self.supervisor.mode()
    }

    pub fn supervisor(&self) -> &Supervisor {
        &self.supervisor
    }

    /// One control period. `now_us` is the sample's time stamp in µs (it may
    /// wrap): the firmware's tick instant, the twin's clock at the sample.
    pub fn step(&mut self, inputs: BoardInputs, now_us: u32) -> StepOutput {
        self.advance::<EITHER_LAW>(inputs, now_us)
    }

    /// [`Controller::step`] for a board whose law's arithmetic is fixed
    /// when it is built (`INTEGER_LAW`: its configuration's
    /// `balance.arithmetic` is `Integer`): the same step, and only what the
    /// board acts on. The compiler then keeps one law's code in the step
    /// and drops what nothing reads (the estimate and force the twin logs;
    /// the integer law's f32 velocities). Measured on the AVR: with both
    /// laws in one step the float law's step took 167 cycles more (register
    /// pressure), and the integer law's ≈ 300 more with its code out of
    /// line (docs/firmware.md).
    ///
    /// A controller of the other arithmetic (only possible if it was not
    /// built from the configuration the board was built for) drives nothing.
    pub fn step_board<const INTEGER_LAW: bool>(&mut self, inputs: BoardInputs, now_us: u32) -> BoardOutput {
        if self.estimation.is_integer() != INTEGER_LAW {
            return BoardOutput { duty: 0, mode: self.mode(), event: None };
        }
        let out = if INTEGER_LAW { self.advance::<INTEGER_ONLY>(inputs, now_us) } else { self.advance::<FLOAT_ONLY>(inputs, now_us) };
        BoardOutput { duty: out.duty, mode: out.mode, event: out.event }
    }

    /// The step itself, inlined into both callers so each keeps only what
    /// it reads. `LAW` says which arithmetic the caller knows it runs
    /// (`EITHER_LAW`: whichever the controller holds): the other one's arms
    /// below are then dead code, and their fall-backs never run.
    #[inline(always)]
    fn advance<const LAW: u8>(&mut self, inputs: BoardInputs, now_us: u32) -> StepOutput {
        let integer = match LAW {
            FLOAT_ONLY => false,
            INTEGER_ONLY => true,
            _ => self.estimation.is_integer(),
        };
        self.finish_step();
        if integer {
            self.finish_integer_step();
        }
        let config = &self.config;
        let derived = &self.derived;
        // Positions once, with the zeros before the step: the supervisor's
        // kill rules and transitions judge exactly these.
        let measured = self.supervisor.zeros().positions(&inputs, config, derived);
        let supervised = self.supervisor.step_measured(&inputs, measured, now_us, config, derived);

        // Positions with the zeros as they are after this step's transition
        // (the same unless the transition moved a zero).
        let positions = if supervised.zeros_changed || supervised.pendulum_turns != 0 {
            self.supervisor.zeros().positions(&inputs, config, derived)
        } else {
            measured
        };
        let (theta_rad, x_m) = (positions.theta_rad, positions.x_m);

        // A zero shift is a jump in the measured position, not motion: start
        // the estimators again there (the seed refills its buffers).
        if supervised.pendulum_turns != 0 {
            // A catch after whole turns: θ jumped by exactly −turns·2π while
            // the pendulum moves; keep its velocity.
            let counts = supervised.pendulum_turns.wrapping_mul(config.pendulum_encoder.counts_per_rev);
            let delta_rad = -(counts as f32) * derived.theta_rad_per_count;
            match &mut self.estimation {
                Estimation::Float(f) if !integer => f.theta.shift(delta_rad),
                Estimation::Counts(c) if integer => c.shift_theta(counts.wrapping_neg()),
                _ => {}
            }
            self.observer.shift_theta(delta_rad);
        }
        let restart = !self.primed || supervised.zeros_changed;
        // The float estimators' velocities now; the count windows' only
        // where something reads them (the swing-up, the twin): the board's
        // step ([`Controller::step_board`]) reads neither, so on the AVR
        // the f32 conversions drop out of the integer law's step.
        let (theta_dot_rad_s, x_dot_m_s) = match &mut self.estimation {
            Estimation::Float(f) if !integer && restart => {
                f.theta.refill(theta_rad, now_us);
                f.x.refill(x_m, now_us);
                // The last restart before balancing is the catch (its zero
                // shift), or the first step of a board that starts there.
                f.restarted_us = now_us;
                f.handed_over = false;
                (f.theta.velocity(), f.x.velocity())
            }
            Estimation::Float(f) if !integer => (f.theta.update_shared(theta_rad, now_us, &mut f.timing), f.x.update_shared(x_m, now_us, &mut f.timing)),
            Estimation::Counts(c) if integer => {
                let zeros = self.supervisor.zeros();
                let theta_counts = signed_counts(inputs.pendulum_counts, zeros.pendulum_zero_counts, &config.pendulum_encoder);
                let x_counts = signed_counts(inputs.cart_counts, zeros.cart_zero_counts, &config.cart_encoder);
                if restart {
                    // The supervisor's cart zeros: x = 0 before homing, +half-travel after.
                    c.refill(theta_counts, x_counts, zeros.cart_offset_m != 0.0);
                } else {
                    c.update(theta_counts, x_counts);
                }
                // Filled in below where something reads them.
                (0.0, 0.0)
            }
            _ => (0.0, 0.0),
        };
        if restart {
            self.observer.restart();
            self.primed = true;
        }
        let mut estimate = StateEstimate { theta_rad, theta_dot_rad_s, x_m, x_dot_m_s };

        let mut swing_energy = 0.0;
        let balancing = matches!(supervised.command, Command::Balance);
        // The catch's gains while they hold (the float law; the integer
        // law keeps its catch's clock in counts, `counts_catch.rs`).
        let catch_share = if integer || !balancing {
            None
        } else {
            match (&mut self.estimation, config.balance.catch.as_ref()) {
                (Estimation::Float(f), Some(c)) if !f.handed_over => match c.share(now_us.wrapping_sub(f.restarted_us)) {
                    Some(share) => Some(share),
                    None => {
                        f.handed_over = true;
                        None
                    }
                },
                _ => None,
            }
        };
        let (duty, force_n) = match supervised.command {
            Command::Balance => match &mut self.estimation {
                Estimation::Counts(c) if integer => {
                    // The same law in integers; its force only for the twin.
                    c.balance()
                }
                Estimation::Float(_) if !integer => {
                    // The catch holds: its K alone, no additions (they wait
                    // for the hand-over; the filter is told the force and
                    // starts afresh there). Else the law's K, with its
                    // additions when it has any; the seed's law without.
                    let stage = match catch_share {
                        Some(share) => FloatStage::Catch { share },
                        None if config.balance.has_additions() => FloatStage::Additions,
                        None => FloatStage::Plain,
                    };
                    let mut stages = FloatStages {
                        config,
                        derived,
                        stage,
                        estimate,
                        theta_rad,
                        x_m,
                        observer: &mut self.observer,
                        integrator: &self.integrator,
                        friction_n: 0.0,
                    };
                    let (duty, force_n) = crate::law::balance(&mut stages);
                    let friction_n = stages.friction_n;
                    estimate = stages.estimate;
                    // What the duty sets going for the next sample.
                    match stage {
                        FloatStage::Catch { .. } => {
                            if let Some(o) = config.balance.observer.as_ref() {
                                self.observer.idle(o.applied_force_n(duty, x_dot_m_s));
                            }
                        }
                        FloatStage::Additions => {
                            if let Some(action) = config.balance.integral.as_ref() {
                                let cap = derived.actuator.duty_cap_counts;
                                let at_cap = if duty >= cap { 1 } else if duty <= -cap { -1 } else { 0 };
                                // The measured x, not the estimate: a force the filter's
                                // model lacks biases its x̂, and the integral must null
                                // where the cart really is.
                                self.integrator.advance(action, x_m - config.gains.x_ref_m, at_cap);
                            }
                            if let Some(o) = config.balance.observer.as_ref() {
                                // The filter's model has no friction: tell it the force
                                // left after the friction the feed-forward pays for.
                                self.pending_prior_force_n = Some(o.applied_force_n(duty, estimate.x_dot_m_s) - friction_n);
                            }
                        }
                        FloatStage::Plain => {}
                    }
                    (duty, force_n)
                }
                // (A board built for the other arithmetic: see step_board.)
                _ => (0, 0.0),
            },
            Command::SwingUp => match config.swing_up.as_ref() {
                Some(su) => {
                    // The law wants θ the short way from upright: the
                    // supervisor wrapped it in counts, exact whatever turns
                    // were made.
                    let (theta_dot_rad_s, x_dot_m_s) = if integer { self.estimation.velocities(derived, config.control_period_s) } else { (theta_dot_rad_s, x_dot_m_s) };
                    let command = swing_up_accel(su, supervised.swing_theta_rad, theta_dot_rad_s, x_m, x_dot_m_s);
                    self.supervisor.set_swing_energy(command.energy);
                    swing_energy = command.energy;
                    let force_n = command.force_n;
                    let duty = force_to_duty_scaled(force_n, x_dot_m_s, &derived.actuator);
                    let cap = su.max_duty;
                    (if duty > cap { cap } else if duty < -cap { -cap } else { duty }, force_n)
                }
                None => (0, 0.0),
            },
            Command::Duty(duty) => (clamp_duty(duty, config), 0.0),
        };
        // Belt and braces: a killed controller never drives the motor.
        let duty = if supervised.mode.is_killed() { 0 } else { duty };
        if !balancing {
            self.integrator.reset();
            if let Estimation::Counts(c) = &mut self.estimation {
                if integer {
                    c.reset_integral();
                }
            }
            if let Some(gains) = config.balance.observer.as_ref() {
                self.observer.idle(gains.applied_force_n(duty, x_dot_m_s));
            }
        } else if supervised.mode.is_killed() {
            self.pending_prior_force_n = None;
        }

        if integer {
            // (The integer law has no filter: `idle` above did not read
            // the velocities.)
            (estimate.theta_dot_rad_s, estimate.x_dot_m_s) = self.estimation.velocities(derived, config.control_period_s);
        }
        StepOutput { duty, mode: supervised.mode, event: supervised.event, estimate, force_n, swing_energy }
    }
}

/// Which of the float law's forms a balancing step runs.
#[derive(Clone, Copy, PartialEq)]
enum FloatStage {
    /// The seed firmware's law: −K·state, limited, to duty.
    Plain,
    /// The catch's K (its share blended with the law's), no additions.
    Catch { share: f32 },
    /// The law's K with the filter, the integral and the feed-forward it has.
    Additions,
}

/// The law's stages in f32 ([`crate::law::Stages`]), operation for
/// operation as the seed firmware and the additions always ran them.
struct FloatStages<'a> {
    config: &'a ControllerConfig,
    derived: &'a DerivedConstants,
    stage: FloatStage,
    /// The per-axis estimate in; the filter's correction of it out.
    estimate: StateEstimate,
    theta_rad: f32,
    x_m: f32,
    observer: &'a mut Observer,
    integrator: &'a Integrator,
    /// The Coulomb part of the feed-forward this step (the filter's model
    /// has no friction).
    friction_n: f32,
}

impl crate::law::Stages for FloatStages<'_> {
    type Force = f32;

    #[inline(always)]
    fn feedback(&mut self) -> f32 {
        let config = self.config;
        match self.stage {
            FloatStage::Plain => lqr_force_raw_n(&config.gains, &self.estimate),
            FloatStage::Catch { share } => match config.balance.catch {
                Some(c) => c.force_raw_n(&config.gains, &self.estimate, share),
                None => 0.0,
            },
            FloatStage::Additions => match config.balance.observer.as_ref() {
                Some(gains) => {
                    self.estimate = self.observer.correct(gains, self.theta_rad, self.x_m, self.estimate);
                    // Cancel the force the filter sees the model lacks.
                    lqr_force_raw_n(&config.gains, &self.estimate) - self.observer.disturbance_n()
                }
                None => lqr_force_raw_n(&config.gains, &self.estimate),
            },
        }
    }

    #[inline(always)]
    fn integral(&self) -> Option<f32> {
        match (self.stage, self.config.balance.integral.as_ref()) {
            (FloatStage::Additions, Some(action)) => Some(self.integrator.force_n(action)),
            _ => None,
        }
    }

    /// With additions, the feed-forward is always added (0 without a dead
    /// band), as the law always did: the sum's sign of zero is kept.
    #[inline(always)]
    fn feed_forward(&mut self, request: f32) -> Option<f32> {
        if self.stage != FloatStage::Additions {
            return None;
        }
        Some(match self.config.balance.dead_band.as_ref() {
            Some(ff) => {
                let share = ff.share(request);
                self.friction_n = ff.coulomb_n * share;
                ff.offset_n * share
            }
            None => 0.0,
        })
    }

    #[inline(always)]
    fn sum(a: f32, b: f32) -> f32 {
        a + b
    }

    #[inline(always)]
    fn limit(&self, request: f32) -> f32 {
        saturate_force_n(request, self.config.force_limit_n)
    }

    #[inline(always)]
    fn duty(&self, force: f32) -> i16 {
        force_to_duty_scaled(force, self.estimate.x_dot_m_s, &self.derived.actuator)
    }
}

/// `advance`'s `LAW`: the caller knows the float law runs, the integer
/// law runs, or either may.
const EITHER_LAW: u8 = 0;
const FLOAT_ONLY: u8 = 1;
const INTEGER_ONLY: u8 = 2;

/// The controller's velocity estimators: f32 positions and times (every
/// law but the integer one), or count windows (the integer law).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Estimation {
    Float(FloatEstimators),
    Counts(CountsEstimator),
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct FloatEstimators {
    theta: VelocityEstimator,
    x: VelocityEstimator,
    /// 1/span (and the tracking filter's 1/dt) shared by both estimators,
    /// which sample at the same instants.
    timing: SharedTiming,
    /// When they last started afresh, µs: the catch's clock.
    restarted_us: u32,
    /// The catch's gains have handed over since then (so that the µs clock
    /// wrapping after 71 minutes of balancing does not bring them back).
    handed_over: bool,
}

impl Estimation {
    const fn is_integer(&self) -> bool {
        matches!(self, Self::Counts(_))
    }

    /// The count windows' θ̇ and ẋ of the latest sample (the float
    /// estimators return theirs from their update).
    fn velocities(&self, derived: &DerivedConstants, period_s: f32) -> (f32, f32) {
        match self {
            Self::Counts(c) => c.velocities(derived.theta_rad_per_count, derived.x_m_per_count, period_s),
            Self::Float(_) => (0.0, 0.0),
        }
    }

    /// Panics for an integer law that does not fold: `design` refuses such
    /// a configuration when it builds it (`BalanceParams::apply`), and the
    /// firmware folds at compile time, so a build fails instead.
    const fn new(config: &ControllerConfig) -> Self {
        match config.balance.arithmetic {
            Arithmetic::Float => Self::Float(FloatEstimators {
                theta: VelocityEstimator::new(config.velocity_estimator),
                x: VelocityEstimator::new(config.velocity_estimator),
                timing: SharedTiming::new(),
                restarted_us: 0,
                handed_over: false,
            }),
            Arithmetic::Integer => match CountsLaw::fold(config) {
                Ok(law) => Self::Counts(CountsEstimator::new(law, config)),
                Err(_) => panic!("balance.arithmetic = integer: the configuration does not fold into the integer law (CountsLaw::fold says why)"),
            },
        }
    }
}
