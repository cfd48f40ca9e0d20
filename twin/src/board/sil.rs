//! Software in the loop: the firmware's controller, compiled for the host,
//! on the world's encoder counts.
//!
//! The board keeps the firmware's timing: it samples at its tick schedule
//! (every control period from t = 0, or a recorded log's own sample times)
//! and its duty reaches the driver the latency later.

use controllers::{BoardInputs, Controller, ControllerConfig, Mode};

use super::{Board, BoardOutput, ControlReport, World};
use crate::driver::DriveCommand;
use crate::error::TwinError;
use crate::sensors::SensorReadings;
use crate::time::micros;

/// When a board samples.
#[derive(Debug)]
pub enum TickSchedule {
    /// Every `period_ns` from t = 0; the board's clock is the twin's
    /// (micros() of the tick).
    Every { period_ns: u64 },
    /// At the instants (ns) with the micros() readings a source hands out:
    /// a recorded log's sample times and the clock the firmware had at each.
    At(TickSource),
}

impl TickSchedule {
    /// At the instants `ticks` gives, in time order (a list, or a log being
    /// read: the board pulls one instant ahead and holds nothing else).
    pub fn at(ticks: impl IntoIterator<Item = (u64, u32)> + 'static) -> TickSchedule {
        TickSchedule::At(TickSource::new(ticks))
    }
}

/// Sample instants pulled one at a time, with the next one kept to compare
/// with the step's end.
pub struct TickSource {
    ahead: Option<(u64, u32)>,
    rest: Box<dyn Iterator<Item = (u64, u32)>>,
}

impl TickSource {
    pub fn new(ticks: impl IntoIterator<Item = (u64, u32)> + 'static) -> TickSource {
        let mut rest: Box<dyn Iterator<Item = (u64, u32)>> = Box::new(ticks.into_iter());
        TickSource { ahead: rest.next(), rest }
    }

    /// The next instant if it is before `t1_ns`, taken.
    fn take_before(&mut self, t1_ns: u64) -> Option<(u64, u32)> {
        let tick = self.ahead.filter(|&(tk, _)| tk < t1_ns)?;
        self.ahead = self.rest.next();
        Some(tick)
    }
}

impl std::fmt::Debug for TickSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TickSource").field("ahead", &self.ahead).finish_non_exhaustive()
    }
}

#[derive(Debug)]
pub struct SilBoard {
    controller: Controller,
    schedule: TickSchedule,
    next: usize,
    latency_ns: u64,
    duty_cap: i16,
    /// The swing-up's own cap (its `max_duty`), the duty cap without one.
    swing_cap: i16,
    /// Added to the world's counts (a controller taken over mid-run reads
    /// the counters the recording had).
    count_offset: (i32, i32),
}

impl SilBoard {
    /// The controller as it is, sampling on `schedule`.
    pub fn new(controller: Controller, schedule: TickSchedule, latency_ns: u64) -> SilBoard {
        let duty_cap = controller.config().duty_cap;
        let swing_cap = controller.config().swing_up.as_ref().map_or(duty_cap, |s| s.max_duty.min(duty_cap));
        SilBoard { controller, schedule, next: 0, latency_ns, duty_cap, swing_cap, count_offset: (0, 0) }
    }

    /// Power-up: the controller starts in Homing, as the firmware does.
    pub fn powered_up(config: ControllerConfig, schedule: TickSchedule, latency_ns: u64) -> SilBoard {
        SilBoard::new(Controller::new(config), schedule, latency_ns)
    }

    /// Balancing at once (`Controller::new_running`): x = 0 and θ = 0 at
    /// `zero_counts` (cart, pendulum).
    pub fn running(config: ControllerConfig, zero_counts: (i32, i32), schedule: TickSchedule, latency_ns: u64) -> SilBoard {
        SilBoard::new(Controller::new_running(config, zero_counts.0, zero_counts.1), schedule, latency_ns)
    }

    /// Pumping at once (`Controller::new_swinging`): x = 0 and θ = 0
    /// (upright) at `zero_counts` (cart, pendulum).
    pub fn swinging(config: ControllerConfig, zero_counts: (i32, i32), schedule: TickSchedule, latency_ns: u64) -> SilBoard {
        SilBoard::new(Controller::new_swinging(config, zero_counts.0, zero_counts.1), schedule, latency_ns)
    }

    /// Waiting for the lift (`Controller::new_waiting_lift`): x = 0 and θ =
    /// 0 (hanging) at `zero_counts` (cart, pendulum).
    pub fn waiting_lift(config: ControllerConfig, zero_counts: (i32, i32), schedule: TickSchedule, latency_ns: u64) -> SilBoard {
        SilBoard::new(Controller::new_waiting_lift(config, zero_counts.0, zero_counts.1), schedule, latency_ns)
    }

    /// Reads the world's counts shifted by `offset` (cart, pendulum).
    pub fn with_count_offset(mut self, offset: (i32, i32)) -> SilBoard {
        self.count_offset = offset;
        self
    }

    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// The next sample instant before `t1_ns` and its clock reading.
    fn next_tick(&mut self, t1_ns: u64) -> Option<(u64, u32)> {
        let tick = match &mut self.schedule {
            TickSchedule::Every { period_ns } => {
                let tk = self.next as u64 * *period_ns;
                (tk < t1_ns).then(|| (tk, micros(tk)))
            }
            TickSchedule::At(source) => source.take_before(t1_ns),
        };
        if tick.is_some() {
            self.next += 1;
        }
        tick
    }
}

impl Board for SilBoard {
    fn advance(&mut self, mut world: World<'_>, out: &mut BoardOutput) -> Result<(), TwinError> {
        while let Some((tk, now_us)) = self.next_tick(world.motion.t1_ns) {
            let state = world.motion.at(tk);
            let sensors = world.sensors.as_deref_mut().ok_or_else(|| TwinError::Input("the software-in-the-loop board reads encoders: the rig needs its hardware profile (rig.toml)".into()))?;
            let r = sensors.read(&state);
            let inputs = BoardInputs {
                cart_counts: r.cart_counts.wrapping_add(self.count_offset.0),
                pendulum_counts: r.pendulum_counts.wrapping_add(self.count_offset.1),
                limit_switch_pressed: r.limit_switch_pressed,
            };
            let step = self.controller.step(inputs, now_us);
            let effective_ns = tk + self.latency_ns;
            out.drive.push((effective_ns, DriveCommand::Duty { duty: step.duty, force_n: step.force_n as f64 }));
            if let Some(e) = step.event {
                out.events.push((tk, e));
            }
            out.reports.push(ControlReport {
                sampled_ns: tk,
                effective_ns,
                mode: Some(step.mode),
                duty: step.duty,
                force_n: step.force_n as f64,
                saturated: match step.mode {
                    Mode::Running => step.duty.abs() >= self.duty_cap,
                    Mode::SwingingUp => step.duty.abs() >= self.swing_cap,
                    _ => false,
                },
                estimate: Some(step.estimate),
                readings: Some(SensorReadings { cart_counts: inputs.cart_counts, pendulum_counts: inputs.pendulum_counts, limit_switch_pressed: inputs.limit_switch_pressed }),
                state: Some(state),
            });
        }
        Ok(())
    }
}
