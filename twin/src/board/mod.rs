//! The board: whatever sits behind the Arduino's pins, and the loop's only
//! interface to the controller side.
//!
//! Once per physics step the loop hands the board the step's motion and
//! the world's sensors ([`World`]); the board runs over the step and says,
//! in [`BoardOutput`], what it drives at the motor driver and when
//! ([`DriveCommand`]), what each of its control steps saw and decided
//! ([`ControlReport`]: mode, estimate, readings, duty, saturation), the
//! supervisor's events, and the firmware's own telemetry when it has any.
//! Every board reports through these same typed values:
//!
//! - [`Unpowered`]: no controller, the motor off;
//! - [`IdealBoard`]: the controllers crate's LQR law and kill rules on the
//!   true state (no quantisation, no estimator);
//! - [`SilBoard`]: the controllers crate compiled for the host (software in
//!   the loop), on the world's encoder counts, with its own tick schedule
//!   and latency;
//! - [`LogBoard`]: a recorded log's duties, at its own sample times;
//! - `pil::FirmwareBoard`: the firmware ELF in simavr, on the pins
//!   (feature `pil` for the simulator itself).

use controllers::{Event, Mode, StateEstimate};
use model::State;

use crate::driver::DriveCommand;
use crate::error::TwinError;
use crate::motion::StepMotion;
use crate::sensors::{SensorReadings, Sensors};

mod ideal;
mod log;
pub mod pil;
mod sil;

pub use ideal::IdealBoard;
pub use log::LogBoard;
pub use sil::{SilBoard, TickSchedule, TickSource};

/// What a board sees of the world during one physics step.
pub struct World<'a> {
    pub motion: StepMotion,
    /// The rig's encoders and limit switch (`None` for a bare URDF).
    pub sensors: Option<&'a mut Sensors>,
}

/// One control step of a board: what it sampled and decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlReport {
    /// When the inputs were sampled, ns.
    pub sampled_ns: u64,
    /// When the duty decided from them reaches the driver, ns.
    pub effective_ns: u64,
    /// The supervisor's mode after the step (`None`: the board has no
    /// supervisor, e.g. a recorded log without modes).
    pub mode: Option<Mode>,
    /// The signed duty decided, counts.
    pub duty: i16,
    /// The controller's force, N (the LQR force in RUNNING, else 0).
    pub force_n: f64,
    /// |duty| at the duty cap while balancing (|F| at the force limit for
    /// an ideal-force actuator).
    pub saturated: bool,
    pub estimate: Option<StateEstimate>,
    pub readings: Option<SensorReadings>,
    /// The true state at the sample instant (`None` where the board only
    /// learns of the sample later, from the firmware's telemetry).
    pub state: Option<State>,
}

/// What one physics step of a board produced; the loop empties it.
#[derive(Debug, Default)]
pub struct BoardOutput {
    pub drive: Vec<(u64, DriveCommand)>,
    pub reports: Vec<ControlReport>,
    /// The supervisor's transitions and kills, at their times (ns).
    pub events: Vec<(u64, Event)>,
    /// The firmware's own telemetry records, at their sample times (s).
    pub telemetry: Vec<(f64, controllers::telemetry::Record)>,
}

impl BoardOutput {
    pub fn clear(&mut self) {
        self.drive.clear();
        self.reports.clear();
        self.events.clear();
        self.telemetry.clear();
    }
}

/// The controller side of the loop.
pub trait Board {
    /// Runs the board over the step `world.motion` spans.
    fn advance(&mut self, world: World<'_>, out: &mut BoardOutput) -> Result<(), TwinError>;

    /// What the simulator measured about the firmware over the run (PIL
    /// boards); `None` for boards that run natively.
    fn finish(&mut self) -> Result<Option<pil::PilReport>, TwinError> {
        Ok(None)
    }
}

/// No controller: nothing is driven, nothing reported.
#[derive(Debug, Clone, Copy, Default)]
pub struct Unpowered;

impl Board for Unpowered {
    fn advance(&mut self, _world: World<'_>, _out: &mut BoardOutput) -> Result<(), TwinError> {
        Ok(())
    }
}

/// The instants k·period inside [t0, t1), k counted from `next`.
pub(crate) fn ticks_in(next: &mut u64, period_ns: u64, t1_ns: u64, mut each: impl FnMut(u64) -> Result<(), TwinError>) -> Result<(), TwinError> {
    while *next * period_ns < t1_ns {
        let tk = *next * period_ns;
        *next += 1;
        each(tk)?;
    }
    Ok(())
}
