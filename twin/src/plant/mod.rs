//! The mechanical plant: rail, cart, pendulum. Two implementations behind one
//! interface: the rapier2d multibody world (the twin) and the analytic model
//! integrated with RK4 (the reference the twin is measured against).

use model::State;

/// What acts on the mechanism during one physics step, held constant over it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PlantInput {
    /// The actuator's force on the cart along +x, N.
    pub cart_force_n: f64,
    /// An external disturbance force on the cart along +x, N (scenario pushes).
    pub cart_disturbance_n: f64,
    /// An external torque on the pendulum, N·m, in the direction of
    /// increasing θ (the scripted hand of the start-up sequence).
    pub pendulum_torque_n_m: f64,
}

/// The mechanism, stepped by the loop. Implementations own their state; the
/// rig they were built from never changes during a run.
pub trait Plant {
    /// The current state in project conventions; θ is unwrapped (continuous
    /// across ±π), x from the track centre.
    fn state(&self) -> State;
    /// Put the mechanism in `s` (at rest if the velocities are 0).
    fn set_state(&mut self, s: &State);
    /// Advance by `dt_s` seconds with `input` held constant.
    fn step(&mut self, input: &PlantInput, dt_s: f64);
    /// An instantaneous horizontal impulse (N·s, along +x) at the pendulum's
    /// centre of mass: a tap on the pendulum.
    fn apply_pendulum_impulse(&mut self, impulse_n_s: f64);
}

pub mod analytic_plant;
pub mod fidelity;
pub mod rapier_plant;

pub use analytic_plant::AnalyticPlant;
pub use rapier_plant::{PlantOptions, RapierPlant};
