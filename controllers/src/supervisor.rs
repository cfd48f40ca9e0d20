//! The seed firmware's start-up and safety state machine.
//!
//! Homing → BackingOff → Centring → WaitingStill (sample, zero θ at hanging,
//! jog) → WaitingLift → Running, with Killed(reason) reachable from every
//! mode and never left. With a swing-up configured, WaitingStill is followed
//! by SwingingUp instead of WaitingLift: SwingingUp → Running at the catch,
//! and Running → SwingingUp when a fresh catch is lost (the angle leaves the
//! kill limit within the catch grace; later it kills as usual). All timing is
//! from the caller's `now_us` with `wrapping_sub`; nothing here blocks.

use crate::actuator::clamp_duty;
use crate::board::BoardInputs;
use crate::config::ControllerConfig;
use crate::derived::DerivedConstants;
use crate::fbits;
use crate::encoder::{counts_to_m, counts_to_m_scaled, counts_to_rad, counts_to_rad_scaled, shift_zero_half_turn, signed_counts, zero_here};
use crate::swing_up::{in_catch, wrap_counts};

/// Why the motor was switched off for good.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum KillReason {
    /// The limit switch closed outside Homing/BackingOff.
    LimitSwitch,
    /// Running or SwingingUp with |x| > half-travel − margin.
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
    /// Pumping the pendulum's energy up to the catch (θ from upright).
    SwingingUp,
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
            Self::SwingingUp => "swinging_up",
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
    /// Run the swing-up law.
    SwingUp,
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
    /// Whole turns the pendulum's zero moved at a catch (θ jumped by
    /// −turns·2π): the estimators are shifted, not refilled, since the
    /// pendulum is moving.
    pub pendulum_turns: i32,
    /// In SwingingUp: θ from upright the short way (wrapped in counts),
    /// which the swing-up law takes; 0 in other modes.
    pub swing_theta_rad: f32,
}

/// Most stillness samples the fixed buffer can hold: the most any rig here
/// asks for (the seed's 20; pendule-pi 5, lab-mpc 10). Every sample is 4
/// bytes of the ATmega328P's RAM, which the balancing filter needs more
/// (32 left too little headroom with it: docs/firmware.md).
pub const MAX_STILL_SAMPLES: usize = 20;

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
    ///
    /// Each is held as its offset from `still_base` in an i16 (half the
    /// RAM of the counts): a sample more than i16::MAX counts (32 turns of
    /// the seed's pendulum) from the base starts the sampling again from it,
    /// which changes no verdict — no window of consecutive samples that
    /// holds it can lie within a band of a few counts.
    still_samples: [i16; MAX_STILL_SAMPLES],
    /// The counts the ring's offsets are taken from: the first sample.
    still_base: i32,
    still_next: usize,
    still_count: usize,
    /// Time of the latest stillness sample, or the start of the jog phase.
    phase_time_us: u32,
    /// The latest swing-up energy (units of m·g·l above hanging), fed back
    /// by the controller after its swing-up step: the catch judges it.
    swing_energy: f32,
    /// In the grace after a catch, since `caught_at_us`.
    catch_fresh: bool,
    caught_at_us: u32,
    /// This sample's wrapped θ while swinging (set by the catch check).
    swing_theta_rad: f32,
}

/// How an advance moved the zeros.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum ZeroMove {
    None,
    /// A jump the estimators must not see as motion: refill them.
    Jump,
    /// The pendulum zero moved by whole turns while the pendulum moves.
    Turns(i32),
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

    /// Starts pumping at once, as if the start-up sequence had just zeroed
    /// θ hanging at the centre: x = 0 at `cart_zero_counts`, θ = 0 (upright)
    /// at `pendulum_upright_counts`. Needs `config.swing_up`; without it the
    /// motor stays off.
    pub const fn new_swinging(cart_zero_counts: i32, pendulum_upright_counts: i32) -> Self {
        Self::with_mode(
            Mode::SwingingUp,
            Zeros { cart_zero_counts, cart_offset_m: 0.0, pendulum_zero_counts: pendulum_upright_counts },
        )
    }

    /// Starts where the start-up sequence ends without a swing-up: homed,
    /// centred, θ zeroed hanging, motor off until a hand lifts the pendulum
    /// into the catch window. x = 0 at `cart_zero_counts`, θ = 0 (hanging)
    /// at `pendulum_hanging_counts`; the catch moves θ's zero half a turn
    /// to upright, as after the sequence.
    pub const fn new_waiting_lift(cart_zero_counts: i32, pendulum_hanging_counts: i32) -> Self {
        Self::with_mode(
            Mode::WaitingLift,
            Zeros { cart_zero_counts, cart_offset_m: 0.0, pendulum_zero_counts: pendulum_hanging_counts },
        )
    }

    const fn with_mode(mode: Mode, zeros: Zeros) -> Self {
        Self {
            mode,
            zeros,
            still_phase: StillPhase::Sampling,
            still_samples: [0; MAX_STILL_SAMPLES],
            still_base: 0,
            still_next: 0,
            still_count: 0,
            phase_time_us: 0,
            swing_energy: 0.0,
            catch_fresh: false,
            caught_at_us: 0,
            swing_theta_rad: 0.0,
        }
    }

    /// Tells the supervisor the energy the swing-up law saw this step.
    pub fn set_swing_energy(&mut self, energy: f32) {
        self.swing_energy = energy;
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
        let mut moved = ZeroMove::None;
        let mut event = None;

        if !from.is_killed() {
            match self.kill_reason(inputs, positions, config, derived) {
                Some(KillReason::Angle) if self.catch_lost_allowed(now_us, config) => {
                    // Still on the track: pump again instead of giving up.
                    self.mode = Mode::SwingingUp;
                    self.catch_fresh = false;
                    event = Some(Event::Transition { from, to: self.mode });
                }
                Some(reason) => {
                    self.mode = Mode::Killed(reason);
                    event = Some(Event::Killed { from, reason });
                }
                None => {
                    moved = self.advance(inputs, positions, now_us, config, derived);
                    if self.mode != from {
                        event = Some(Event::Transition { from, to: self.mode });
                    }
                }
            }
        }

        let (zeros_changed, pendulum_turns) = match moved {
            ZeroMove::None => (false, 0),
            ZeroMove::Jump => (true, 0),
            ZeroMove::Turns(t) => (false, t),
        };
        // Entered this step (after the jog, or a lost catch): the catch
        // check did not run, so take this sample's angle here.
        if self.mode == Mode::SwingingUp && from != Mode::SwingingUp {
            self.swing_theta_rad = self.wrapped_theta_rad(inputs, config, derived).1;
        }
        let swing_theta_rad = if self.mode == Mode::SwingingUp { self.swing_theta_rad } else { 0.0 };
        SupervisorOutput { mode: self.mode, command: self.command(config), event, zeros_changed, pendulum_turns, swing_theta_rad }
    }

    /// A lost catch returns to pumping: Running, swing-up configured, and
    /// within the grace after the catch.
    fn catch_lost_allowed(&self, now_us: u32, config: &ControllerConfig) -> bool {
        match config.swing_up.as_ref() {
            Some(su) => self.mode == Mode::Running && self.catch_fresh && now_us.wrapping_sub(self.caught_at_us) < su.catch_grace_us,
            None => false,
        }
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
        match self.mode {
            Mode::Running => running_kill_check_limits(positions.x_m, positions.theta_rad, derived.track_kill_m, config.kill_angle_rad),
            // Swinging, the pendulum goes everywhere: only the track counts.
            Mode::SwingingUp if !fbits::abs_le(positions.x_m, derived.track_kill_m) => Some(KillReason::TrackEnd),
            _ => None,
        }
    }

    /// The start-up transitions; returns how the zeros moved. Every
    /// position it judges is taken with the zeros as they were on entry,
    /// i.e. `positions`.
    fn advance(&mut self, inputs: &BoardInputs, positions: Positions, now_us: u32, config: &ControllerConfig, derived: &DerivedConstants) -> ZeroMove {
        let jumped = |moved: bool| if moved { ZeroMove::Jump } else { ZeroMove::None };
        match self.mode {
            Mode::Homing => {
                if inputs.limit_switch_pressed {
                    self.mode = Mode::BackingOff;
                }
                ZeroMove::None
            }
            Mode::BackingOff => {
                if inputs.limit_switch_pressed {
                    return ZeroMove::None;
                }
                // The switch has just opened: here the cart is at the end of
                // its usable travel, x = +half-travel.
                self.zeros.cart_zero_counts = zero_here(inputs.cart_counts);
                self.zeros.cart_offset_m = config.half_travel_m;
                self.mode = Mode::Centring;
                ZeroMove::Jump
            }
            Mode::Centring => {
                if positions.x_m <= 0.0 {
                    self.mode = Mode::WaitingStill;
                    self.start_still_sampling(inputs.pendulum_counts, now_us);
                }
                ZeroMove::None
            }
            Mode::WaitingStill => jumped(self.advance_still(inputs, now_us, config, derived.theta_rad_per_count)),
            Mode::SwingingUp => self.advance_swing(inputs, now_us, config, derived),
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
                    ZeroMove::Jump
                } else {
                    ZeroMove::None
                }
            }
            Mode::Running => {
                if self.catch_fresh && config.swing_up.as_ref().is_some_and(|su| now_us.wrapping_sub(self.caught_at_us) >= su.catch_grace_us) {
                    self.catch_fresh = false;
                }
                ZeroMove::None
            }
            Mode::Killed(_) => ZeroMove::None,
        }
    }

    /// SwingingUp: the catch when the wrapped angle and the last energy are
    /// inside the window. The zero moves by the whole turns made while
    /// swinging, so Running sees θ the short way from upright.
    fn advance_swing(&mut self, inputs: &BoardInputs, now_us: u32, config: &ControllerConfig, derived: &DerivedConstants) -> ZeroMove {
        let Some(su) = config.swing_up.as_ref() else { return ZeroMove::None };
        let cpr = config.pendulum_encoder.counts_per_rev;
        let ((signed, wrapped), theta_rad) = self.wrapped_theta_rad(inputs, config, derived);
        self.swing_theta_rad = theta_rad;
        if !in_catch(su, theta_rad, self.swing_energy) {
            return ZeroMove::None;
        }
        self.mode = Mode::Running;
        self.catch_fresh = true;
        self.caught_at_us = now_us;
        let turns = if cpr > 0 { signed.wrapping_sub(wrapped) / cpr } else { 0 };
        if turns == 0 {
            return ZeroMove::None;
        }
        // signed' = signed − turns·cpr, so zero' = zero + sign·turns·cpr.
        let step = turns.wrapping_mul(cpr);
        self.zeros.pendulum_zero_counts = if config.pendulum_encoder.sign < 0 {
            self.zeros.pendulum_zero_counts.wrapping_sub(step)
        } else {
            self.zeros.pendulum_zero_counts.wrapping_add(step)
        };
        ZeroMove::Turns(turns)
    }

    /// ((signed counts from the zero, the same wrapped the short way), the
    /// wrapped angle in rad).
    fn wrapped_theta_rad(&self, inputs: &BoardInputs, config: &ControllerConfig, derived: &DerivedConstants) -> ((i32, i32), f32) {
        let signed = signed_counts(inputs.pendulum_counts, self.zeros.pendulum_zero_counts, &config.pendulum_encoder);
        let wrapped = wrap_counts(signed, config.pendulum_encoder.counts_per_rev);
        ((signed, wrapped), wrapped as f32 * derived.theta_rad_per_count)
    }

    fn start_still_sampling(&mut self, pendulum_counts: i32, now_us: u32) {
        self.still_phase = StillPhase::Sampling;
        self.still_next = 0;
        self.still_count = 0;
        self.still_base = pendulum_counts;
        self.push_still_sample(pendulum_counts);
        self.phase_time_us = now_us;
    }

    fn push_still_sample(&mut self, pendulum_counts: i32) {
        let offset = match i16::try_from(pendulum_counts.wrapping_sub(self.still_base)) {
            Ok(offset) => offset,
            Err(_) => {
                // Too far from the base to be still with anything before it.
                self.still_base = pendulum_counts;
                self.still_next = 0;
                self.still_count = 0;
                0
            }
        };
        // `% MAX` keeps the index provably in bounds.
        let slot = self.still_next % MAX_STILL_SAMPLES;
        self.still_samples[slot] = offset;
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
        let mut lowest = i16::MAX;
        let mut highest = i16::MIN;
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
        (i32::from(highest) - i32::from(lowest)) as f32 * rad_per_count <= config.still_band_rad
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
                if elapsed_us < config.jog_duration_us {
                    return false;
                }
                if config.swing_up.is_none() {
                    self.mode = Mode::WaitingLift;
                    return false;
                }
                // Swing-up: θ from upright from here on (hanging reads ±π),
                // so the catch and the LQR share one zero.
                self.zeros.pendulum_zero_counts = shift_zero_half_turn(
                    inputs.pendulum_counts,
                    self.zeros.pendulum_zero_counts,
                    &config.pendulum_encoder,
                );
                self.swing_energy = 0.0;
                self.mode = Mode::SwingingUp;
                true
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
            Mode::SwingingUp => return Command::SwingUp,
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
