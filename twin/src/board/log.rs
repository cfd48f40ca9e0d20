//! A recorded log as the board: its duties reach the driver at its own
//! sample times plus the latency, and at each sample the world's encoders
//! are read, as the rig's were (open-loop replay).

use super::{Board, BoardOutput, ControlReport, World};
use crate::driver::DriveCommand;
use crate::error::TwinError;

pub struct LogBoard {
    /// (sample instant ns, duty written then), in time order, pulled as the
    /// run reaches them (a log being read holds only the next one).
    samples: std::iter::Peekable<Box<dyn Iterator<Item = (u64, i16)>>>,
    latency_ns: u64,
    /// The duty already acting at the start (a window cut from the middle of
    /// a log: the previous sample's command holds until the latency has
    /// passed), not yet written.
    initial_duty: Option<i16>,
}

impl LogBoard {
    pub fn new(samples: impl IntoIterator<Item = (u64, i16)> + 'static, latency_ns: u64) -> LogBoard {
        let samples: Box<dyn Iterator<Item = (u64, i16)>> = Box::new(samples.into_iter());
        LogBoard { samples: samples.peekable(), latency_ns, initial_duty: None }
    }

    /// Starts with `duty` acting (instead of 0) until the first sample's
    /// command takes over.
    pub fn with_initial_duty(mut self, duty: i16) -> LogBoard {
        self.initial_duty = Some(duty);
        self
    }
}

impl std::fmt::Debug for LogBoard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LogBoard").field("latency_ns", &self.latency_ns).finish_non_exhaustive()
    }
}

impl Board for LogBoard {
    fn advance(&mut self, mut world: World<'_>, out: &mut BoardOutput) -> Result<(), TwinError> {
        if let Some(duty) = self.initial_duty.take() {
            out.drive.push((0, DriveCommand::Duty { duty, force_n: 0.0 }));
        }
        while let Some((t, duty)) = self.samples.next_if(|(t, _)| *t < world.motion.t1_ns) {
            let state = world.motion.at(t);
            let readings = world.sensors.as_deref_mut().map(|s| s.read(&state));
            let effective_ns = t + self.latency_ns;
            out.drive.push((effective_ns, DriveCommand::Duty { duty, force_n: 0.0 }));
            out.reports.push(ControlReport { sampled_ns: t, effective_ns, mode: None, duty, force_n: 0.0, saturated: false, estimate: None, readings, state: Some(state) });
        }
        Ok(())
    }
}
