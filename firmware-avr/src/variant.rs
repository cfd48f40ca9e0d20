//! What a build's features choose, as constants. The loop reads these, so a
//! variant is an `if` on a constant that the compiler folds away, not a
//! `cfg` on each line: every variant's code is type-checked in every build.
//!
//! The shipped builds are rows of `firmware-avr/variants.toml` (the start
//! mode, the arithmetic, the must-fail faults); the measurement builds
//! (`bench-*`, `sim`) are `simavr-smoke.sh`'s and are never flashed.

use controllers::Mode;

/// `start-running` or `bench-running`: balancing from reset, with x = 0 and
/// θ = 0 at the power-up counts.
pub const START_RUNNING: bool = cfg!(any(feature = "bench-running", feature = "start-running"));

/// The mode the controller starts in (the header says it).
pub const START_MODE: Mode = if START_RUNNING { Mode::Running } else { Mode::Homing };

/// `bench-running`: synthetic encoder counts instead of the pins.
pub const BENCH_INPUTS: bool = cfg!(feature = "bench-running");

/// What the record's `step_cycles` field carries.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum StepCycles {
    /// The control step, from the sample to the duty written.
    Step,
    /// `bench-loop-cycles`: the previous cycle's whole loop body.
    Loop,
    /// `bench-encode-cycles`: the previous record's encoding alone.
    Encode,
}

pub const STEP_CYCLES: StepCycles = if cfg!(feature = "bench-loop-cycles") {
    StepCycles::Loop
} else if cfg!(feature = "bench-encode-cycles") {
    StepCycles::Encode
} else {
    StepCycles::Step
};

const _: () = assert!(
    !(cfg!(feature = "bench-loop-cycles") && cfg!(feature = "bench-encode-cycles")),
    "bench-loop-cycles and bench-encode-cycles both fill step_cycles: choose one"
);

/// `sim`: halt cleanly (motor off, UART drained, sleep with interrupts off,
/// which ends simavr) after this many control cycles.
pub const HALT_AFTER_CYCLES: Option<u32> = if cfg!(feature = "sim") { Some(crate::SIM_CYCLES) } else { None };
