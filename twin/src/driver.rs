//! The motor driver's inputs: what every board drives, turned into what the
//! motor sees, by one model.
//!
//! A board drives the driver in one of two ways ([`DriveCommand`]):
//!
//! - it writes a duty (the PWM compare register and the direction pin), as
//!   the controllers crate does natively, an ideal board or a recorded log;
//! - it drives the two pins themselves, as the firmware does in simavr.
//!
//! What reaches the motor is a signed duty in counts at the terminals,
//! piecewise constant in time ([`Drive`]). A written duty becomes either its
//! average over the PWM period ([`PwmModel::Average`], the default: the
//! electrical time constant is far below the period) or the pulse train the
//! firmware's timer makes ([`PwmModel::Pulses`]): full supply from each
//! period start for the high time of the contract's compare formula
//! (`controllers::firmware::pwm_high_cycles`), the driver's brake for the
//! rest. Pins give the same pulse train as they are driven: full duty while
//! the PWM pin is high, in the direction the direction pin gives.
//!
//! One PWM period is one control period (the firmware's Timer1 runs both),
//! and a written duty takes effect at a period start.

use std::collections::VecDeque;

use controllers::firmware::{F_CPU_HZ, pwm_high_cycles};

/// What a board drives, from a time on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DriveCommand {
    /// A duty written (signed counts, + toward +x) and the controller's
    /// force, N, for an ideal-force actuator.
    Duty { duty: i16, force_n: f64 },
    /// The driver's PWM and direction pins, as a processor drives them.
    Pins { pwm_high: bool, direction_high: bool },
}

/// What the motor sees: the signed duty at its terminals and the
/// controller's force (read by the ideal-force actuator only).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Drive {
    pub duty: i16,
    pub force_n: f64,
}

/// How a written duty reaches the motor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PwmModel {
    /// The duty's average over the period.
    #[default]
    Average,
    /// The timer's pulse train.
    Pulses,
}

/// The pulse train of the last written duty.
#[derive(Debug, Clone, Copy)]
struct Pulses {
    /// Start of the current PWM period, ns.
    period_start_ns: u64,
    high_ns: u64,
    /// Full duty in the written direction.
    level: i16,
}

/// The driver: the queue of what the board drove, and the drive now.
#[derive(Debug, Clone)]
pub struct Driver {
    model: PwmModel,
    /// Full-scale duty, counts (the PWM's resolution).
    full_duty: i16,
    period_ns: u64,
    direction_low_is_positive_x: bool,
    queue: VecDeque<(u64, DriveCommand)>,
    drive: Drive,
    pulses: Option<Pulses>,
    offsets: DutyOffsets,
}

/// Counts a driver adds to the magnitude of every non-zero written duty,
/// per direction (dead-band compensation built into some drivers; rig.toml
/// `driver.offset_*_counts`). Pins driven directly (PIL) bypass it: there
/// the firmware's own pulses reach the motor.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DutyOffsets {
    pub positive_counts: i16,
    pub negative_counts: i16,
}

impl DutyOffsets {
    /// `duty` with its direction's offset added, within ±`full`.
    pub fn apply(&self, duty: i16, full: i16) -> i16 {
        match duty.signum() {
            1 => duty.saturating_add(self.positive_counts).min(full),
            -1 => duty.saturating_sub(self.negative_counts).max(-full),
            _ => 0,
        }
    }
}

/// Nanoseconds of AVR time from a cycle count at the contract's 16 MHz
/// (62.5 ns per cycle).
pub const fn cycles_to_ns(c: u64) -> u64 {
    c * 125 / 2
}

pub const fn ns_to_cycles(ns: u64) -> u64 {
    ns * 2 / 125
}

const _: () = assert!(F_CPU_HZ == 16_000_000, "cycles_to_ns and ns_to_cycles assume the Uno's 16 MHz");

/// The PWM pin's high time for a duty of `magnitude` counts of `full`, ns,
/// in a period of `period_ns`.
pub fn pwm_high_ns(magnitude: u16, full: i16, period_ns: u64) -> u64 {
    let period_cycles = ns_to_cycles(period_ns);
    let high = pwm_high_cycles(magnitude as u32, full.max(1) as u32, period_cycles as u32) as u64;
    if high >= period_cycles { period_ns } else { cycles_to_ns(high).min(period_ns) }
}

impl Driver {
    /// `full_duty`: the PWM's resolution in counts; `period_ns`: the PWM
    /// (= control) period; `direction_low_is_positive_x`: the rig's wiring.
    pub fn new(model: PwmModel, full_duty: i16, period_ns: u64, direction_low_is_positive_x: bool) -> Driver {
        Driver {
            model,
            full_duty,
            period_ns: period_ns.max(1),
            direction_low_is_positive_x,
            queue: VecDeque::new(),
            drive: Drive::default(),
            pulses: None,
            offsets: DutyOffsets::default(),
        }
    }

    /// The driver adds `offsets` to every written non-zero duty.
    pub fn with_offsets(mut self, offsets: DutyOffsets) -> Driver {
        self.offsets = offsets;
        self
    }

    /// Queues what a board drives from `at_ns` on (in time order).
    pub fn push(&mut self, at_ns: u64, command: DriveCommand) {
        self.queue.push_back((at_ns, command));
    }

    /// The drive now.
    pub fn drive(&self) -> Drive {
        self.drive
    }

    /// Applies everything due at or before `t_ns`.
    pub fn advance_to(&mut self, t_ns: u64) {
        loop {
            let pulse_edge = self.next_pulse_edge().filter(|&e| e <= t_ns);
            let command_at = self.queue.front().map(|(at, _)| *at).filter(|&at| at <= t_ns);
            match (pulse_edge, command_at) {
                (Some(e), Some(c)) if e < c => self.pulse_edge(),
                (_, Some(_)) => {
                    if let Some((at, command)) = self.queue.pop_front() {
                        self.apply(at, command);
                    }
                }
                (Some(_), None) => self.pulse_edge(),
                (None, None) => return,
            }
        }
    }

    /// The first time after `t_ns` at which the drive changes: the next
    /// queued command or pulse edge.
    pub fn next_change_after(&self, t_ns: u64) -> Option<u64> {
        let command = self.queue.front().map(|(at, _)| *at);
        let edge = self.next_pulse_edge().filter(|&e| e > t_ns);
        match (command, edge) {
            (Some(c), Some(e)) => Some(c.min(e)),
            (c, e) => c.or(e),
        }
    }

    /// The pulse train's next level change not applied yet: the fall in a
    /// high phase, the next period's rise in a low one; none at full duty
    /// (high all period, every period).
    fn next_pulse_edge(&self) -> Option<u64> {
        let p = self.pulses?;
        if p.high_ns >= self.period_ns {
            return None;
        }
        Some(if self.drive.duty != 0 { p.period_start_ns + p.high_ns } else { p.period_start_ns + self.period_ns })
    }

    fn pulse_edge(&mut self) {
        let Some(p) = self.pulses.as_mut() else { return };
        if self.drive.duty != 0 {
            self.drive.duty = 0;
        } else {
            // A new period of the same duty: high again from its start.
            p.period_start_ns += self.period_ns;
            self.drive.duty = p.level;
        }
    }

    fn apply(&mut self, at_ns: u64, command: DriveCommand) {
        match command {
            DriveCommand::Duty { duty, force_n } => {
                self.drive.force_n = force_n;
                let duty = self.offsets.apply(duty, self.full_duty);
                match self.model {
                    PwmModel::Average => {
                        self.drive.duty = duty;
                        self.pulses = None;
                    }
                    PwmModel::Pulses if duty == 0 => {
                        self.drive.duty = 0;
                        self.pulses = None;
                    }
                    PwmModel::Pulses => {
                        let level = self.full_duty * duty.signum();
                        let high_ns = pwm_high_ns(duty.unsigned_abs(), self.full_duty, self.period_ns);
                        self.pulses = Some(Pulses { period_start_ns: at_ns, high_ns, level });
                        self.drive.duty = level;
                    }
                }
            }
            DriveCommand::Pins { pwm_high, direction_high } => {
                self.pulses = None;
                self.drive.force_n = 0.0;
                self.drive.duty = if !pwm_high {
                    0
                } else if direction_high != self.direction_low_is_positive_x {
                    self.full_duty
                } else {
                    -self.full_duty
                };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The drive over [0, end) as (start, duty) pieces.
    fn pieces(d: &mut Driver, end: u64) -> Vec<(u64, i16)> {
        let mut out = Vec::new();
        let mut t = 0;
        loop {
            d.advance_to(t);
            if out.last().map(|(_, v)| *v) != Some(d.drive().duty) {
                out.push((t, d.drive().duty));
            }
            match d.next_change_after(t) {
                Some(n) if n < end => t = n,
                _ => return out,
            }
        }
    }

    #[test]
    fn offsets_widen_non_zero_duties_per_direction_and_stay_in_range() {
        let o = DutyOffsets { positive_counts: 17, negative_counts: 13 };
        assert_eq!((o.apply(0, 255), o.apply(10, 255), o.apply(-10, 255)), (0, 27, -23));
        assert_eq!((o.apply(250, 255), o.apply(-250, 255)), (255, -255));
        let mut d = Driver::new(PwmModel::Average, 255, 2_000_000, true).with_offsets(o);
        d.push(0, DriveCommand::Duty { duty: 1, force_n: 0.0 });
        d.advance_to(0);
        assert_eq!(d.drive().duty, 18);
    }

    #[test]
    fn an_average_duty_holds_until_the_next_write() {
        let mut d = Driver::new(PwmModel::Average, 255, 2_000_000, true);
        d.push(500_000, DriveCommand::Duty { duty: 40, force_n: 1.0 });
        d.push(2_500_000, DriveCommand::Duty { duty: -7, force_n: -0.2 });
        assert_eq!(pieces(&mut d, 10_000_000), vec![(0, 0), (500_000, 40), (2_500_000, -7)]);
        assert_eq!(d.drive().force_n, -0.2);
    }

    #[test]
    fn pulses_follow_the_compare_formula_and_repeat_each_period() {
        let period = 2_000_000;
        let mut d = Driver::new(PwmModel::Pulses, 255, period, true);
        d.push(0, DriveCommand::Duty { duty: -51, force_n: 0.0 });
        // 51/255 of 32 000 cycles = 6 400, high 6 401 cycles = 400 062 ns.
        let high = pwm_high_ns(51, 255, period);
        assert_eq!(high, 400_062);
        let p = pieces(&mut d, 3 * period);
        assert_eq!(p, vec![(0, -255), (high, 0), (period, -255), (period + high, 0), (2 * period, -255), (2 * period + high, 0)]);
        // Full duty: high all period, no fall.
        let mut full = Driver::new(PwmModel::Pulses, 255, period, true);
        full.push(0, DriveCommand::Duty { duty: 255, force_n: 0.0 });
        assert_eq!(pieces(&mut full, 3 * period), vec![(0, 255)]);
    }

    #[test]
    fn pins_map_through_the_wiring() {
        for (low_is_plus, dir_high, want) in [(true, false, 255), (true, true, -255), (false, true, 255), (false, false, -255)] {
            let mut d = Driver::new(PwmModel::Average, 255, 2_000_000, low_is_plus);
            d.push(10, DriveCommand::Pins { pwm_high: true, direction_high: dir_high });
            d.push(20, DriveCommand::Pins { pwm_high: false, direction_high: dir_high });
            assert_eq!(pieces(&mut d, 100), vec![(0, 0), (10, want), (20, 0)]);
        }
    }
}
