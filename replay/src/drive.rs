//! Drive the twin with a recorded command: open-loop (the recorded duties
//! through the rig's DC motor into the rapier plant) and closed-loop (the
//! shared controller on the twin's encoders), built on twin's public parts
//! (`Plant`, `Actuator`, `Sensors`) so that nothing in twin's loop changes.

use controllers::{BoardInputs, Controller, Mode, StateEstimate};
use model::{Rig, State};
use twin::actuator::{Actuator, ActuatorCommand, ActuatorKind};
use twin::plant::{Plant, PlantInput, PlantOptions, RapierPlant};
use twin::sensors::{SensorMode, Sensors};

use crate::schedule::{Piece, walk};

/// The twin's prediction at the recorded sample times.
#[derive(Debug, Clone, Default)]
pub struct Prediction {
    /// Cart position relative to the first sample, m, as the twin's cart
    /// encoder reads it.
    pub x_m: Vec<f64>,
    /// Pendulum angle (0 upright), rad, as the twin's pendulum encoder reads
    /// it from the initial angle.
    pub theta_rad: Vec<f64>,
    /// The twin's true state at each sample.
    pub states: Vec<State>,
    /// The duty the twin applied from each sample (closed-loop: the twin's
    /// controller; open-loop: the recorded one).
    pub duty: Vec<i16>,
    /// The twin controller's mode per sample (closed-loop).
    pub modes: Vec<Mode>,
}

/// The twin as open-loop replay builds it: the default plant options with
/// friction on, the motor from the rig, the rig's encoders.
pub struct OpenLoopTwin {
    plant: RapierPlant,
    actuator: Actuator,
    sensors: Sensors,
    m_per_count: f64,
    rad_per_count: f64,
    x_sign: f64,
    theta_sign: f64,
    counts0: (i32, i32),
    theta0: f64,
}

/// The longest piece of held input integrated as one actuator + plant step.
pub const MAX_STEP_S: f64 = twin::plant::rapier_plant::DEFAULT_PHYSICS_DT_S;

impl OpenLoopTwin {
    pub fn new(rig: &Rig, initial: &State) -> Result<OpenLoopTwin, String> {
        let h = rig.hardware.as_ref().ok_or_else(|| format!("rig '{}' has no hardware profile (rig.toml): replay drives the DC motor and reads the encoders", rig.id))?;
        if initial.x_m.abs() > rig.mechanics.travel_half_m {
            return Err(format!("initial x = {:.4} m lies beyond the travel ±{} m", initial.x_m, rig.mechanics.travel_half_m));
        }
        let actuator = Actuator::from_rig(rig, ActuatorKind::DcMotor)?;
        let opts = PlantOptions { extra_cart_mass_kg: actuator.reflected_inertia_kg(), ..PlantOptions::default_for(rig) };
        let mut plant = RapierPlant::new(rig, opts);
        plant.set_state(initial);
        let mut sensors = Sensors::from_rig(rig, initial, SensorMode::Encoders)?;
        let r0 = sensors.read(initial);
        let m_per_count = sensors.m_per_count();
        let rad_per_count = sensors.pendulum_encoder().rad_per_count();
        Ok(OpenLoopTwin {
            plant,
            actuator,
            sensors,
            m_per_count,
            rad_per_count,
            x_sign: if h.cart_encoder.counts_increase_toward_positive_x { 1.0 } else { -1.0 },
            theta_sign: if h.pendulum_encoder.counts_increase_with_theta { 1.0 } else { -1.0 },
            counts0: (r0.cart_counts, r0.pendulum_counts),
            theta0: initial.theta_rad,
        })
    }

    pub fn state(&self) -> State {
        self.plant.state()
    }

    /// Holds `duty` for `h_s`, in equal steps of at most [`MAX_STEP_S`].
    pub fn hold(&mut self, duty: i16, h_s: f64) {
        if !(h_s.is_finite() && h_s > 0.0) {
            return;
        }
        let n = (h_s / MAX_STEP_S - 1e-9).ceil().max(1.0);
        // A gap of many seconds in a log is still integrated, in capped steps.
        let n = n.min(1e7) as u64;
        let dt = h_s / n as f64;
        for _ in 0..n {
            let s = self.plant.state();
            let out = self.actuator.step(ActuatorCommand { duty, force_n: 0.0 }, s.x_dot_m_s, dt);
            self.plant.step(&PlantInput { cart_force_n: out.force_n, ..PlantInput::default() }, dt);
        }
    }

    /// The encoders now: raw counts, and x, θ from them.
    pub fn read(&mut self) -> (BoardInputs, f64, f64) {
        let s = self.plant.state();
        let r = self.sensors.read(&s);
        let x = (r.cart_counts.wrapping_sub(self.counts0.0)) as f64 * self.m_per_count * self.x_sign;
        let th = self.theta0 + (r.pendulum_counts.wrapping_sub(self.counts0.1)) as f64 * self.rad_per_count * self.theta_sign;
        (r.into(), x, th)
    }
}

/// Open-loop: the recorded duties, `latency_s` after their samples, from
/// `initial`.
pub fn open_loop(rig: &Rig, initial: &State, t_s: &[f64], duty: &[i16], latency_s: f64) -> Result<Prediction, String> {
    let mut tw = OpenLoopTwin::new(rig, initial)?;
    let n = t_s.len();
    let mut p = Prediction { x_m: vec![0.0; n], theta_rad: vec![0.0; n], states: vec![State::default(); n], duty: duty.to_vec(), modes: Vec::new() };
    let mut failed = None;
    walk(t_s, duty, latency_s, |piece| match piece {
        Piece::Hold { h_s, duty } => tw.hold(duty, h_s),
        Piece::Sample { index } => {
            let (_, x, th) = tw.read();
            let s = tw.state();
            if failed.is_none() && !(s.x_m.is_finite() && s.theta_rad.is_finite()) {
                failed = Some(index);
            }
            p.x_m[index] = x;
            p.theta_rad[index] = th;
            p.states[index] = s;
        }
    });
    if let Some(i) = failed {
        return Err(format!("the twin diverged (non-finite state) at sample {i}, t = {:.4} s", t_s[i] - t_s[0]));
    }
    Ok(p)
}

/// Closed-loop from a recorded sample on: the twin's encoders feed a copy of
/// the controller as it was at that sample (`controller`), whose duty
/// drives the twin `latency_s` later. `now_us` are the recorded micros()
/// per sample (the controller's clock); `counts_at_start` the recorded
/// counts at the first sample, so the twin's counts continue the recording's.
pub fn closed_loop(
    rig: &Rig,
    initial: &State,
    controller: Controller,
    t_s: &[f64],
    now_us: &[u32],
    counts_at_start: (i32, i32),
    latency_s: f64,
) -> Result<Prediction, String> {
    let mut tw = OpenLoopTwin::new(rig, initial)?;
    let mut ctl = controller;
    let n = t_s.len().min(now_us.len());
    let mut p = Prediction { x_m: vec![0.0; n], theta_rad: vec![0.0; n], states: vec![State::default(); n], duty: vec![0; n], modes: vec![ctl.mode(); n] };
    let offset = {
        let (inputs, _, _) = tw.read();
        (counts_at_start.0.wrapping_sub(inputs.cart_counts), counts_at_start.1.wrapping_sub(inputs.pendulum_counts))
    };
    // The command of sample i acts from t_i + latency: integrate sample by
    // sample, switching inside the interval when the latency falls there.
    let latency = latency_s.max(0.0);
    let mut active: i16 = 0;
    let mut pending: std::collections::VecDeque<(f64, i16)> = std::collections::VecDeque::new();
    let mut now = t_s.first().copied().unwrap_or(0.0);
    for i in 0..n {
        // Advance to t_i, applying due commands.
        while now < t_s[i] {
            let next = pending.front().map_or(f64::INFINITY, |c| c.0);
            let end = t_s[i].min(next);
            if end > now {
                tw.hold(active, end - now);
                now = end;
            }
            while let Some(&(due, d)) = pending.front() {
                if due <= now {
                    active = d;
                    pending.pop_front();
                } else {
                    break;
                }
            }
        }
        let (mut inputs, x, th) = tw.read();
        inputs.cart_counts = inputs.cart_counts.wrapping_add(offset.0);
        inputs.pendulum_counts = inputs.pendulum_counts.wrapping_add(offset.1);
        let s = tw.state();
        if !(s.x_m.is_finite() && s.theta_rad.is_finite()) {
            return Err(format!("the twin diverged (non-finite state) at sample {i}"));
        }
        let out = ctl.step(inputs, now_us[i]);
        p.x_m[i] = x;
        p.theta_rad[i] = th;
        p.states[i] = s;
        p.duty[i] = out.duty;
        p.modes[i] = out.mode;
        pending.push_back((t_s[i] + latency, out.duty));
        while let Some(&(due, d)) = pending.front() {
            if due <= now {
                active = d;
                pending.pop_front();
            } else {
                break;
            }
        }
    }
    Ok(p)
}

/// The controller's estimate as a plant state.
pub fn state_of(e: &StateEstimate) -> State {
    State { theta_rad: e.theta_rad as f64, theta_dot_rad_s: e.theta_dot_rad_s as f64, x_m: e.x_m as f64, x_dot_m_s: e.x_dot_m_s as f64 }
}
