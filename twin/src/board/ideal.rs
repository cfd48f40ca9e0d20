//! The ideal board: the controllers crate's LQR law and its RUNNING kill
//! rules on the true state, every control period, with the loop's latency —
//! no quantisation, no estimator. For checks of the plant and the design
//! without the sensing chain.

use controllers::supervisor::running_kill_check;
use controllers::{ControllerConfig, Event, Gains, KillReason, Mode, StateEstimate};

use super::{Board, BoardOutput, ControlReport, World, ticks_in};
use crate::driver::DriveCommand;
use crate::error::TwinError;
use crate::motion::wrap_angle;

#[derive(Debug, Clone)]
pub struct IdealBoard {
    gains: Gains,
    force_limit_n: f32,
    /// The rig's controller constants: kill rules, and force → duty for a
    /// motor; `None` for a bare URDF (force only, no kill rules).
    config: Option<ControllerConfig>,
    /// Whether the actuator is the DC motor (a duty is commanded) or an
    /// ideal force.
    drives_motor: bool,
    period_ns: u64,
    latency_ns: u64,
    next: u64,
    killed: Option<KillReason>,
}

impl IdealBoard {
    pub fn new(gains: Gains, force_limit_n: f32, config: Option<ControllerConfig>, drives_motor: bool, period_ns: u64, latency_ns: u64) -> IdealBoard {
        IdealBoard { gains, force_limit_n, config, drives_motor, period_ns: period_ns.max(1), latency_ns, next: 0, killed: None }
    }
}

impl Board for IdealBoard {
    fn advance(&mut self, world: World<'_>, out: &mut BoardOutput) -> Result<(), TwinError> {
        let motion = world.motion;
        let (period_ns, latency_ns) = (self.period_ns, self.latency_ns);
        ticks_in(&mut self.next, period_ns, motion.t1_ns, |tk| {
            let state = motion.at(tk);
            let est = StateEstimate {
                theta_rad: wrap_angle(state.theta_rad) as f32,
                theta_dot_rad_s: state.theta_dot_rad_s as f32,
                x_m: state.x_m as f32,
                x_dot_m_s: state.x_dot_m_s as f32,
            };
            if self.killed.is_none()
                && let Some(cfg) = &self.config
                && let Some(reason) = running_kill_check(est.x_m, est.theta_rad, cfg)
            {
                self.killed = Some(reason);
                out.events.push((tk, Event::Killed { from: Mode::Running, reason }));
            }
            let (duty, force_n, saturated) = match self.killed {
                Some(_) => (0, 0.0, false),
                None => {
                    let raw = controllers::lqr::lqr_force_raw_n(&self.gains, &est);
                    let force = controllers::lqr::lqr_force_n(&self.gains, &est, self.force_limit_n);
                    match (&self.config, self.drives_motor) {
                        (Some(cfg), true) => {
                            let d = controllers::actuator::force_to_duty(force, est.x_dot_m_s, cfg);
                            (d, force as f64, d.abs() >= cfg.duty_cap)
                        }
                        _ => (0, force as f64, raw.abs() > self.force_limit_n),
                    }
                }
            };
            let effective_ns = tk + latency_ns;
            out.drive.push((effective_ns, DriveCommand::Duty { duty, force_n }));
            out.reports.push(ControlReport {
                sampled_ns: tk,
                effective_ns,
                mode: Some(self.killed.map_or(Mode::Running, Mode::Killed)),
                duty,
                force_n,
                saturated,
                estimate: Some(est),
                readings: None,
                state: Some(state),
            });
            Ok(())
        })
    }
}
