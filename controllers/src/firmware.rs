//! The firmware contract: what the AVR firmware, its build script and the
//! twin's boards (SIL, PIL, replay) must agree on, written once.
//!
//! - the clock ([`F_CPU_HZ`]) and the UART rate ([`BAUD`]);
//! - the pin wiring of the seed board ([`pins`]): which Uno pin carries which
//!   encoder channel, the limit switch, the motor driver's direction and PWM;
//! - the PWM timer: one PWM period is one control period, and the compare
//!   value of a duty ([`pwm_compare`]) with the pin's resulting high time
//!   ([`pwm_high_cycles`]);
//! - the identity of the balancing law a firmware runs ([`GainsHash`]);
//! - what a firmware can run ([`StartMode`], [`FirmwareNeeds::check`]).
//!
//! `no_std` like the rest of the crate: the firmware uses the same constants
//! and checks its fixed-point compare against [`pwm_compare`] at compile time.

use core::fmt;

use crate::catch::CatchGains;
use crate::compensation::{DeadBandFeedForward, IntegralAction};
use crate::config::{Arithmetic, BalanceOptions, ControllerConfig};
use crate::observer::ObserverGains;
use crate::supervisor::Mode;

/// The Uno's crystal, Hz.
pub const F_CPU_HZ: u32 = 16_000_000;
/// The telemetry UART rate: exact at 16 MHz with U2X0 (docs/serial-log.md).
pub const BAUD: u32 = 1_000_000;

/// The least sample-to-PWM lead of a firmware built with the swing-up,
/// µs: its step in SWINGING_UP (the energy, sin and cos, the velocity loop
/// and the pendulum's pull, in f32 library calls) measured mean 9 069 and
/// max 9 743 cycles (609 µs) in simavr over `scenarios/swing-up-startup.toml`,
/// past the 8 000 cycles of the seed's 500 µs; 700 µs = 11 200 cycles.
/// The firmware's build script samples at least this early, and the twin
/// runs swing-up scenarios with this latency, so both model the same loop.
pub const SWING_UP_LEAD_US: u32 = 700;

/// The least sample-to-PWM lead of a firmware whose balancing runs the
/// Kalman filter (`observer.rs`), µs: its RUNNING step (the correction, the
/// law, the dead band and the integral, in f32 library calls) measured mean
/// 9 466 and max 13 315 cycles (832 µs) in simavr over
/// `scenarios/quiet-balance.toml`, past the seed's 500 µs; 900 µs = 14 400
/// cycles. `twin lqr --observer` designs the filter for at least this
/// latency, and the firmware samples as early as the filter's design says,
/// so the twin, the filter and the firmware model one loop.
pub const OBSERVER_LEAD_US: u32 = 900;

/// The RAM a firmware must leave untouched at its deepest stack, bytes of
/// the ATmega328P's 2048: a quarter, so one more feature or a deeper call
/// does not put the stack into `.bss` silently (PIL measures it on every
/// run, and a run that leaves less fails).
pub const MIN_FREE_RAM_BYTES: u32 = 512;

/// A pin of the ATmega328P: its port letter and bit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct PortPin {
    /// `b'B'`, `b'C'` or `b'D'`.
    pub port: u8,
    pub bit: u8,
}

impl PortPin {
    pub const fn new(port: u8, bit: u8) -> PortPin {
        PortPin { port, bit }
    }

    /// The pin's bit in its port's registers.
    pub const fn mask(self) -> u8 {
        1 << self.bit
    }
}

impl fmt::Display for PortPin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "P{}{}", self.port as char, self.bit)
    }
}

/// The seed rig's wiring (docs/firmware.md, "Pins").
pub mod pins {
    use super::PortPin;
    /// D2 = PD2, INT0: cart encoder channel A (the interrupt counts its every change).
    pub const CART_A: PortPin = PortPin::new(b'D', 2);
    /// D4 = PD4: cart encoder channel B (the direction).
    pub const CART_B: PortPin = PortPin::new(b'D', 4);
    /// D3 = PD3, INT1: pendulum encoder channel A.
    pub const PENDULUM_A: PortPin = PortPin::new(b'D', 3);
    /// D5 = PD5: pendulum encoder channel B.
    pub const PENDULUM_B: PortPin = PortPin::new(b'D', 5);
    /// D6 = PD6: the limit switch, HIGH while pressed.
    pub const LIMIT: PortPin = PortPin::new(b'D', 6);
    /// D8 = PB0: the motor driver's direction input.
    pub const DIRECTION: PortPin = PortPin::new(b'B', 0);
    /// D9 = PB1, OC1A: the motor driver's PWM input.
    pub const PWM: PortPin = PortPin::new(b'B', 1);
}

/// Timer1's compare value for a duty of `magnitude` counts of `pwm_max`:
/// the same fraction of the period, rounded to the nearest cycle.
pub const fn pwm_compare(magnitude: u32, pwm_max: u32, period_cycles: u32) -> u32 {
    let m = if magnitude > pwm_max { pwm_max } else { magnitude };
    ((2 * m as u64 * period_cycles as u64 + pwm_max as u64) / (2 * pwm_max as u64)) as u32
}

/// How long the PWM pin is high in one period, cycles, for a duty of
/// `magnitude` counts: none at 0 (the firmware disconnects OC1A), the whole
/// period at full duty (the compare never matches), else from the period
/// start until the compare match clears it, compare + 1 cycles (fast PWM).
pub const fn pwm_high_cycles(magnitude: u32, pwm_max: u32, period_cycles: u32) -> u32 {
    if magnitude == 0 {
        return 0;
    }
    if magnitude >= pwm_max {
        return period_cycles;
    }
    let high = pwm_compare(magnitude, pwm_max, period_cycles) + 1;
    if high > period_cycles { period_cycles } else { high }
}

/// The balancing law a firmware was built with, as the log header's
/// `gains=`: FNV-1a (32 bit) over the little-endian bytes of the four f32
/// gains, then, only for a law that is more than the seed's, a tag and the
/// constants of each addition, of the integer arithmetic and of the catch. The seed's law
/// (f32, no addition) keeps the hash of K alone, so logs captured on a rig
/// before the additions existed still name their gains; two firmwares with
/// one K and different laws (the quiet gains in f32 and folded into
/// integers, with and without the integral) no longer look the same to the
/// checks that pair a firmware with a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct GainsHash(pub u32);

/// FNV-1a, 32 bit, fed field by field.
struct Fnv1a(u32);

impl Fnv1a {
    const fn new() -> Self {
        Fnv1a(0x811c_9dc5)
    }

    fn byte(&mut self, b: u8) {
        self.0 ^= b as u32;
        self.0 = self.0.wrapping_mul(0x0100_0193);
    }

    fn f32(&mut self, v: f32) {
        for b in v.to_bits().to_le_bytes() {
            self.byte(b);
        }
    }

    fn f32s(&mut self, vs: &[f32]) {
        for v in vs {
            self.f32(*v);
        }
    }
}

impl GainsHash {
    /// K alone: the hash of the seed's law, and the first part of every
    /// other law's.
    pub fn of(k: &[f32; 4]) -> GainsHash {
        let mut h = Fnv1a::new();
        h.f32s(k);
        GainsHash(h.0)
    }

    /// The law a controller with these constants runs: K, then each of the
    /// balancing options that is present, behind its own tag byte so that
    /// no two sets of options can give one byte string.
    pub fn of_law(k: &[f32; 4], balance: &BalanceOptions) -> GainsHash {
        let mut h = Fnv1a::new();
        h.f32s(k);
        // Destructured, so that a field added to an addition cannot be left
        // out of its hash without a compile error.
        if let Some(ObserverGains { phi, gamma_new, gamma_old, correction, force_per_duty_n, force_per_m_s }) = &balance.observer {
            h.byte(b'O');
            phi.iter().for_each(|row| h.f32s(row));
            h.f32s(gamma_new);
            h.f32s(gamma_old);
            correction.iter().for_each(|row| h.f32s(row));
            h.f32s(&[*force_per_duty_n, *force_per_m_s]);
        }
        if let Some(IntegralAction { k_i, period_s, z_limit_m_s }) = &balance.integral {
            h.byte(b'I');
            h.f32s(&[*k_i, *period_s, *z_limit_m_s]);
        }
        if let Some(DeadBandFeedForward { offset_n, coulomb_n, per_band_n }) = &balance.dead_band {
            h.byte(b'D');
            h.f32s(&[*offset_n, *coulomb_n, *per_band_n]);
        }
        match balance.arithmetic {
            Arithmetic::Float => {}
            Arithmetic::Integer => h.byte(b'Z'),
        }
        if let Some(CatchGains { k, hold_us, ramp_us }) = &balance.catch {
            h.byte(b'C');
            h.f32s(k);
            hold_us.to_le_bytes().into_iter().chain(ramp_us.to_le_bytes()).for_each(|b| h.byte(b));
        }
        GainsHash(h.0)
    }

    /// [`GainsHash::of_law`] of a controller's constants.
    pub fn of_config(config: &ControllerConfig) -> GainsHash {
        GainsHash::of_law(&config.gains.k, &config.balance)
    }
}

/// Eight lower-case hex digits, as in the log header.
impl fmt::Display for GainsHash {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:08x}", self.0)
    }
}

/// How a firmware build starts, which decides the runs it can do.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StartMode {
    /// As flashed: homing, the start-up sequence, the catch by hand.
    Homing,
    /// As flashed with the swing-up: homing, the start-up sequence, then
    /// the firmware raises the pendulum itself (header `lift=swing_up`).
    SwingUp,
    /// `start-running`: balancing from reset with the rig held upright and
    /// centred (processor-in-the-loop balance runs only; never flashed).
    Running,
}

impl StartMode {
    /// From the mode a firmware's header says it starts in and whether it
    /// swings up (its `lift=swing_up`).
    pub fn of(mode: Mode, swings_up: bool) -> Option<StartMode> {
        match (mode, swings_up) {
            (Mode::Homing, false) => Some(StartMode::Homing),
            (Mode::Homing, true) => Some(StartMode::SwingUp),
            (Mode::Running, _) => Some(StartMode::Running),
            _ => None,
        }
    }

    pub const fn as_str(self) -> &'static str {
        match self {
            StartMode::SwingUp => "homing (swing-up)",
            _ => self.mode().as_str(),
        }
    }

    /// The supervisor's mode at reset.
    pub const fn mode(self) -> Mode {
        match self {
            StartMode::Homing | StartMode::SwingUp => Mode::Homing,
            StartMode::Running => Mode::Running,
        }
    }

    /// Whether the firmware swings the pendulum up after the start-up.
    pub const fn swings_up(self) -> bool {
        matches!(self, StartMode::SwingUp)
    }
}

/// What a run needs of the firmware it runs on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FirmwareNeeds {
    pub start: StartMode,
    /// The gains the run means to exercise, when it names them.
    pub gains: Option<GainsHash>,
}

/// Why a firmware cannot do a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Incompatible {
    /// The firmware starts in a mode the run cannot use (`found`: the
    /// header's start mode and lift).
    StartMode { needed: StartMode, found: Option<StartMode> },
    /// The firmware carries other gains than the run means to exercise.
    Gains { needed: GainsHash, found: GainsHash },
}

impl fmt::Display for Incompatible {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Incompatible::StartMode { needed: StartMode::Running, found } => write!(
                f,
                "it starts in {}; a run that balances from t = 0 needs a firmware that starts in RUNNING (cargo feature start-running, firmware-avr/build-pil.sh → balance.elf)",
                found.map_or("an unknown mode", StartMode::as_str)
            ),
            Incompatible::StartMode { needed: StartMode::Homing, found } => write!(
                f,
                "it starts in {}; the start-up sequence with a lift by hand needs the firmware as flashed (starts in HOMING, firmware-avr/build-pil.sh → startup.elf)",
                found.map_or("an unknown mode", StartMode::as_str)
            ),
            Incompatible::StartMode { needed: StartMode::SwingUp, found } => write!(
                f,
                "it starts in {}; the start-up sequence with the swing-up needs a firmware built with it (cargo feature swing-up, firmware-avr/build-pil.sh → swingup.elf)",
                found.map_or("an unknown mode", StartMode::as_str)
            ),
            Incompatible::Gains { needed, found } => write!(
                f,
                "its gains (hash {found}: K and the balancing options, arithmetic included) are not the gains of the run (hash {needed}): build it from the run's gains file (FIRMWARE_GAINS) or give the gains file it was built from"
            ),
        }
    }
}

impl FirmwareNeeds {
    /// Whether a firmware that starts in `start_mode` with `gains` (its
    /// header) can do the run: the one check every path (run, suite,
    /// validate, replay) makes.
    pub fn check(&self, start_mode: Mode, swings_up: bool, gains: GainsHash) -> Result<(), Incompatible> {
        let found = StartMode::of(start_mode, swings_up);
        if found != Some(self.start) {
            return Err(Incompatible::StartMode { needed: self.start, found });
        }
        if let Some(needed) = self.gains
            && needed != gains
        {
            return Err(Incompatible::Gains { needed, found: gains });
        }
        Ok(())
    }
}
