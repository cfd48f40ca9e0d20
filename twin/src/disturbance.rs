//! What acts on the rig from outside during a scenario: pushes on the
//! cart, taps on the pendulum, and the scripted hand of the start-up
//! sequence that lifts the pendulum and lets go.

use model::State;

use crate::scenario::{Disturbance, HandSpec};
use crate::time::to_ns;

/// A scenario's pushes and taps on the run's timeline.
#[derive(Debug, Clone)]
pub struct Disturbances {
    /// (start ns, end ns, force N) of each push.
    pushes: Vec<(u64, u64, f64)>,
    /// (physics step index, impulse N·s) of each tap: a tap acts at the
    /// step boundary nearest its time.
    taps: Vec<(u64, f64)>,
}

/// A push's force over one step, and the pushes that began in it.
#[derive(Debug, Clone, Default)]
pub struct PushForce {
    /// The step's average push, N.
    pub force_n: f64,
    /// (start ns, force N, duration ns) of the pushes first felt in the step.
    pub started: Vec<(u64, f64, u64)>,
}

impl Disturbances {
    pub fn new(list: &[Disturbance], dt_ns: u64) -> Disturbances {
        let pushes = list
            .iter()
            .filter_map(|d| match d {
                Disturbance::CartForce { start_s, duration_s, force_n } => Some((to_ns(*start_s), to_ns(*start_s + *duration_s), *force_n)),
                _ => None,
            })
            .collect();
        let taps = list
            .iter()
            .filter_map(|d| match d {
                Disturbance::PendulumImpulse { at_s, impulse_n_s } => Some(((to_ns(*at_s) + dt_ns / 2) / dt_ns, *impulse_n_s)),
                _ => None,
            })
            .collect();
        Disturbances { pushes, taps }
    }

    /// The taps at the start of step `n`.
    pub fn taps_at(&self, n: u64) -> impl Iterator<Item = f64> + '_ {
        self.taps.iter().filter(move |(at, _)| *at == n).map(|(_, j)| *j)
    }

    /// The pushes' average force over [t0, t1); `announced` remembers which
    /// were already felt (one flag per push).
    pub fn push_over(&self, t0_ns: u64, t1_ns: u64, announced: &mut Vec<bool>) -> PushForce {
        announced.resize(self.pushes.len(), false);
        let mut out = PushForce::default();
        for (i, &(a, b, f)) in self.pushes.iter().enumerate() {
            let overlap = b.min(t1_ns).saturating_sub(a.max(t0_ns));
            out.force_n += f * overlap as f64 / (t1_ns - t0_ns) as f64;
            if overlap > 0 && !announced[i] {
                announced[i] = true;
                out.started.push((a, f, b - a));
            }
        }
        out
    }
}

/// The hand's torque on the pendulum at `t_s`: a PD grip toward a target
/// that moves from hanging to (near) upright along a half cosine.
pub fn hand_torque(h: &HandSpec, hang_theta: f64, t_s: f64, s: &State) -> f64 {
    if t_s >= h.release_s {
        return 0.0;
    }
    let up = hang_theta - h.direction * std::f64::consts::PI;
    let end = up + h.direction * h.end_offset_rad;
    let tau = ((t_s - h.lift_start_s) / h.lift_duration_s).clamp(0.0, 1.0);
    let blend = 0.5 - 0.5 * (std::f64::consts::PI * tau).cos();
    let target = hang_theta + (end - hang_theta) * blend;
    -h.stiffness_n_m_rad * (s.theta_rad - target) - h.damping_n_m_s_rad * s.theta_dot_rad_s
}
