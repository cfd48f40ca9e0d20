//! The seed firmware's start-up and safety state machine.
//!
//! Homing → BackingOff → Centring → WaitingStill (sample, zero θ at hanging,
//! jog) → WaitingLift → Running, with Killed(reason) reachable from every
//! mode and never left. All timing is from the caller's `now_us` with
//! `wrapping_sub`; nothing here blocks.

use crate::actuator::clamp_duty;
use crate::config::{ControllerConfig, DerivedConstants};
use crate::controller::BoardInputs;
use crate::fbits;
use crate::encoder::{counts_to_m, counts_to_m_scaled, counts_to_rad, counts_to_rad_scaled, shift_zero_half_turn, zero_here};

/// Why the motor was switched off for good.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum KillReason {
    /// The limit switch closed outside Homing/BackingOff.
    LimitSwitch,
    /// Running with |x| > half-travel − margin.
    TrackEnd,
    /// Running with |θ| > the kill angle.
    Angle,
}

impl KillReason {
    /// Stable names for telemetry and logs; do not change them.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::LimitSwitch => "limit_switch",
            Self::TrackEnd => "track_end",
            Self::Angle => "angle",
        }
    }
}

/// The supervisor's modes, in start-up order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Mode {
    /// Drive at +homing duty until the limit switch closes.
    Homing,
    /// Drive at −homing duty until the switch opens; then x = +half-travel.
    BackingOff,
    /// Drive at −centring duty until x ≤ 0.
    Centring,
    /// Sample θ until it is still, zero θ at hanging, then jog −/+.
    WaitingStill,
    /// Motor off until the pendulum is lifted to near upright.
    WaitingLift,
    /// Balancing with the LQR law.
    Running,
    /// Motor off for good.
    Killed(KillReason),
}

impl Mode {
    /// Stable names for telemetry ("killed" for every kill reason).
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Homing => "homing",
            Self::BackingOff => "backing_off",
            Self::Centring => "centring",
            Self::WaitingStill => "waiting_still",
            Self::WaitingLift => "waiting_lift",
            Self::Running => "running",
            Self::Killed(_) => "killed",
        }
    }

    pub const fn is_killed(self) -> bool {
        matches!(self, Self::Killed(_))
    }
}

/// Something that happened in one step: at most one per step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Event {
    /// A normal start-up transition.
    Transition { from: Mode, to: Mode },
    /// The step that switched the motor off for good.
    Killed { from: Mode, reason: KillReason },
}

/// What the motor should do this step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Command {
    /// A fixed duty (already clamped to the cap).
    Duty(i16),
    /// Run the balance law.
    Balance,
}

/// The zero offsets that turn raw counts into θ and x.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Zeros {
    /// Cart counts at which x = `cart_offset_m`.
    pub cart_zero_counts: i32,
    /// x at `cart_zero_counts`: +half-travel after homing, 0 when started
    /// directly in Running with the zero at the centre.
    pub cart_offset_m: f32,
    /// Pendulum counts at which θ = 0 (hanging until the lift, then upright).
    pub pendulum_zero_counts: i32,
}

impl Zeros {
    pub fn x_m(&self, cart_counts: i32, config: &ControllerConfig) -> f32 {
        counts_to_m(
            cart_counts,
            self.cart_zero_counts,
            self.cart_offset_m,
            &config.cart_encoder,
            config.pulley_radius_m,
        )
    }

    pub fn theta_rad(&self, pendulum_counts: i32, config: &ControllerConfig) -> f32 {
        counts_to_rad(pendulum_counts, self.pendulum_zero_counts, &config.pendulum_encoder)
    }

    /// θ and x of `inputs` with the precomputed per-count scales: the same
    /// bits as [`Zeros::theta_rad`] and [`Zeros::x_m`], without a division.
    #[inline]
    pub fn positions(&self, inputs: &BoardInputs, config: &ControllerConfig, derived: &DerivedConstants) -> Positions {
        Positions {
            theta_rad: counts_to_rad_scaled(
                inputs.pendulum_counts,
                self.pendulum_zero_counts,
                &config.pendulum_encoder,
                derived.theta_rad_per_count,
            ),
            x_m: counts_to_m_scaled(
                inputs.cart_counts,
                self.cart_zero_counts,
                self.cart_offset_m,
                &config.cart_encoder,
                derived.x_m_per_count,
            ),
        }
    }
}

/// θ and x of one sample, computed with the zeros as they were before the
/// supervisor's step (the values its kill rules and transitions judge).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Positions {
    pub theta_rad: f32,
    pub x_m: f32,
}

/// Result of one supervisor step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SupervisorOutput {
    pub mode: Mode,
    pub command: Command,
    pub event: Option<Event>,
    /// The zeros moved this step: velocity estimators must be refilled.
    pub zeros_changed: bool,
}

/// Most stillness samples the fixed buffer can hold.
pub const MAX_STILL_SAMPLES: usize = 32;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum StillPhase {
    Sampling,
    JogNegative,
    JogPositive,
}

/// The kill rule that applies in Running, as a pure function: `None` when
/// the state is inside the limits. Thresholds are strict: exactly at the
/// limit is still allowed. The track end is checked before the angle.
pub fn running_kill_check(x_m: f32, theta_rad: f32, config: &ControllerConfig) -> Option<KillReason> {
    running_kill_check_limits(x_m, theta_rad, config.track_kill_m(), config.kill_angle_rad)
}

/// [`running_kill_check`] with the track limit precomputed
/// ([`DerivedConstants::track_kill_m`]).
#[inline]
pub fn running_kill_check_limits(x_m: f32, theta_rad: f32, track_kill_m: f32, kill_angle_rad: f32) -> Option<KillReason> {
    // NaN compares false: treat it as out of limits so it cannot slip through.
    // `abs_le` is `fabsf(v) <= limit` decided on the bits (no float compare
    // call on the AVR), NaN included.
    let x_ok = fbits::abs_le(x_m, track_kill_m);
    let theta_ok = fbits::abs_le(theta_rad, kill_angle_rad);
    if !x_ok {
        Some(KillReason::TrackEnd)
    } else if !theta_ok {
        Some(KillReason::Angle)
    } else {
        None
    }
}

/// The start-up and safety state machine.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Supervisor {
    mode: Mode,
    zeros: Zeros,
    still_phase: StillPhase,
    /// Ring of the latest pendulum counts sampled (θ's zero does not move
    /// while they are taken); `still_next` < MAX_STILL_SAMPLES always.
    /// Counts, not θ: the band check is then integer compares, which the
    /// AVR does in a few cycles where a soft-float compare takes ~100 — with
    /// f32 the check took the step to 8154 cycles, past the 8000-cycle
    /// latency budget (measured in processor-in-the-loop, docs/pil.md).
    still_samples: [i32; MAX_STILL_SAMPLES],
    still_next: usize,
    still_count: usize,
    /// Time of the latest stillness sample, or the start of the jog phase.
    phase_time_us: u32,
}

impl Supervisor {
    /// Power-up: Homing, all zeros at the power-up counts (0).
    pub const fn new() -> Self {
        Self::with_mode(Mode::Homing, Zeros { cart_zero_counts: 0, cart_offset_m: 0.0, pendulum_zero_counts: 0 })
    }

    /// Starts balancing at once: x = 0 at `cart_zero_counts` (the centre),
    /// θ = 0 at `pendulum_zero_counts` (upright). Kill rules apply as usual.
    pub const fn new_running(cart_zero_counts: i32, pendulum_zero_counts: i32) -> Self {
        Self::with_mode(
            Mode::Running,
            Zeros { cart_zero_counts, cart_offset_m: 0.0, pendulum_zero_counts },
        )
    }

    const fn with_mode(mode: Mode, zeros: Zeros) -> Self {
        Self {
            mode,
            zeros,
            still_phase: StillPhase::Sampling,
            still_samples: [0; MAX_STILL_SAMPLES],
            still_next: 0,
            still_count: 0,
            phase_time_us: 0,
        }
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    pub fn zeros(&self) -> Zeros {
        self.zeros
    }

    /// One supervisor step: kill rules, at most one transition, the command.
    pub fn step(&mut self, inputs: &BoardInputs, now_us: u32, config: &ControllerConfig) -> SupervisorOutput {
        let derived = config.derived();
        let positions = self.zeros.positions(inputs, config, &derived);
        self.step_measured(inputs, positions, now_us, config, &derived)
    }

    /// [`Supervisor::step`] for a caller that has already computed this
    /// sample's `positions` with the current zeros (`self.zeros()`, before
    /// the step) and holds `config.derived()`: the controller, which needs
    /// the positions anyway, so the kill check does not recompute them.
    pub fn step_measured(
        &mut self,
        inputs: &BoardInputs,
        positions: Positions,
        now_us: u32,
        config: &ControllerConfig,
        derived: &DerivedConstants,
    ) -> SupervisorOutput {
        let from = self.mode;
        let mut zeros_changed = false;
        let mut event = None;

        if !from.is_killed() {
            if let Some(reason) = self.kill_reason(inputs, positions, config, derived) {
                self.mode = Mode::Killed(reason);
                event = Some(Event::Killed { from, reason });
            } else {
                zeros_changed = self.advance(inputs, positions, now_us, config, derived);
                if self.mode != from {
                    event = Some(Event::Transition { from, to: self.mode });
                }
            }
        }

        SupervisorOutput { mode: self.mode, command: self.command(config), event, zeros_changed }
    }

    fn kill_reason(
        &self,
        inputs: &BoardInputs,
        positions: Positions,
        config: &ControllerConfig,
        derived: &DerivedConstants,
    ) -> Option<KillReason> {
        let switch_allowed = matches!(self.mode, Mode::Homing | Mode::BackingOff);
        if inputs.limit_switch_pressed && !switch_allowed {
            return Some(KillReason::LimitSwitch);
        }
        if self.mode == Mode::Running {
            return running_kill_check_limits(positions.x_m, positions.theta_rad, derived.track_kill_m, config.kill_angle_rad);
        }
        None
    }

    /// The start-up transitions; returns whether the zeros moved. Every
    /// position it judges is taken with the zeros as they were on entry,
    /// i.e. `positions`.
    fn advance(&mut self, inputs: &BoardInputs, positions: Positions, now_us: u32, config: &ControllerConfig, derived: &DerivedConstants) -> bool {
        match self.mode {
            Mode::Homing => {
                if inputs.limit_switch_pressed {
                    self.mode = Mode::BackingOff;
                }
                false
            }
            Mode::BackingOff => {
                if inputs.limit_switch_pressed {
                    return false;
                }
                // The switch has just opened: here the cart is at the end of
                // its usable travel, x = +half-travel.
                self.zeros.cart_zero_counts = zero_here(inputs.cart_counts);
                self.zeros.cart_offset_m = config.half_travel_m;
                self.mode = Mode::Centring;
                true
            }
            Mode::Centring => {
                if positions.x_m <= 0.0 {
                    self.mode = Mode::WaitingStill;
                    self.start_still_sampling(inputs.pendulum_counts, now_us);
                }
                false
            }
            Mode::WaitingStill => self.advance_still(inputs, now_us, config, derived.theta_rad_per_count),
            Mode::WaitingLift => {
                let theta_from_hanging = positions.theta_rad;
                let lift_rad = core::f32::consts::PI - config.lift_window_rad;
                if libm::fabsf(theta_from_hanging) > lift_rad {
                    self.zeros.pendulum_zero_counts = shift_zero_half_turn(
                        inputs.pendulum_counts,
                        self.zeros.pendulum_zero_counts,
                        &config.pendulum_encoder,
                    );
                    self.mode = Mode::Running;
                    true
                } else {
                    false
                }
            }
            Mode::Running | Mode::Killed(_) => false,
        }
    }

    fn start_still_sampling(&mut self, pendulum_counts: i32, now_us: u32) {
        self.still_phase = StillPhase::Sampling;
        self.still_next = 0;
        self.still_count = 0;
        self.push_still_sample(pendulum_counts);
        self.phase_time_us = now_us;
    }

    fn push_still_sample(&mut self, pendulum_counts: i32) {
        // `% MAX` keeps the index provably in bounds.
        let slot = self.still_next % MAX_STILL_SAMPLES;
        self.still_samples[slot] = pendulum_counts;
        self.still_next = (slot + 1) % MAX_STILL_SAMPLES;
        if self.still_count < MAX_STILL_SAMPLES {
            self.still_count += 1;
        }
    }

    /// Samples required, limited to what the buffer holds and at least one.
    fn still_samples_required(config: &ControllerConfig) -> usize {
        let wanted = config.still_samples as usize;
        wanted.clamp(1, MAX_STILL_SAMPLES)
    }

    /// Whether the latest `required` samples span no more than the band.
    fn is_still(&self, config: &ControllerConfig, rad_per_count: f32) -> bool {
        let required = Self::still_samples_required(config);
        if self.still_count < required {
            return false;
        }
        let mut lowest = i32::MAX;
        let mut highest = i32::MIN;
        // Walk back from the newest sample; indices stay in bounds by `%`.
        for age in 1..=required {
            let slot = (self.still_next + MAX_STILL_SAMPLES - age) % MAX_STILL_SAMPLES;
            let counts = self.still_samples[slot];
            if counts < lowest {
                lowest = counts;
            }
            if counts > highest {
                highest = counts;
            }
        }
        // The span in counts (≤ a few thousand) is exact in f32.
        (highest.wrapping_sub(lowest) as f32) * rad_per_count <= config.still_band_rad
    }

    fn advance_still(&mut self, inputs: &BoardInputs, now_us: u32, config: &ControllerConfig, rad_per_count: f32) -> bool {
        let elapsed_us = now_us.wrapping_sub(self.phase_time_us);
        match self.still_phase {
            StillPhase::Sampling => {
                if elapsed_us < config.still_sample_period_us {
                    return false;
                }
                self.push_still_sample(inputs.pendulum_counts);
                self.phase_time_us = now_us;
                if self.is_still(config, rad_per_count) {
                    // Hanging still: this is θ = 0 (hanging) until the lift.
                    self.zeros.pendulum_zero_counts = zero_here(inputs.pendulum_counts);
                    self.still_phase = StillPhase::JogNegative;
                    return true;
                }
                false
            }
            StillPhase::JogNegative => {
                if elapsed_us >= config.jog_duration_us {
                    self.still_phase = StillPhase::JogPositive;
                    self.phase_time_us = now_us;
                }
                false
            }
            StillPhase::JogPositive => {
                if elapsed_us >= config.jog_duration_us {
                    self.mode = Mode::WaitingLift;
                }
                false
            }
        }
    }

    fn command(&self, config: &ControllerConfig) -> Command {
        let duty = match self.mode {
            Mode::Homing => config.homing_duty,
            Mode::BackingOff => config.homing_duty.saturating_neg(),
            Mode::Centring => config.centring_duty.saturating_neg(),
            Mode::WaitingStill => match self.still_phase {
                StillPhase::Sampling => 0,
                StillPhase::JogNegative => config.jog_duty.saturating_neg(),
                StillPhase::JogPositive => config.jog_duty,
            },
            Mode::Running => return Command::Balance,
            Mode::WaitingLift | Mode::Killed(_) => 0,
        };
        Command::Duty(clamp_duty(duty, config))
    }
}

impl Default for Supervisor {
    fn default() -> Self {
        Self::new()
    }
}
