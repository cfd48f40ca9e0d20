//! How closely the rapier plant follows the analytic model integrated with
//! a fine RK4 step (the reference), both frictionless with an ideal force:
//! the cases docs/fidelity.md tabulates. `twin/tests/plant_fidelity.rs`
//! checks the default against its bounds; `cargo run --release -p twin
//! --example fidelity_table` prints the whole table.

use model::{Rig, State};

use super::{AnalyticPlant, Plant, PlantInput, PlantOptions, RapierPlant};

/// RK4 step of the reference, s.
pub const REFERENCE_STEP_S: f64 = 1e-5;
/// 30° in radians.
pub const DEG30: f64 = 0.5236;
/// The seed rig's continuous-time LQR gains, F = −K·(θ, θ̇, x, ẋ).
pub const K: [f64; 4] = [9.58986, 2.10880, -1.0, -1.61837];
/// The closed loop's controller period (zero-order hold), s.
pub const CONTROL_PERIOD_S: f64 = 0.002;
pub const DURATION_S: f64 = 10.0;

#[derive(Debug, Clone, Copy, Default)]
pub struct Errors {
    pub theta_rad: f64,
    pub x_m: f64,
    /// Largest |E − E0| of the rapier run, J.
    pub energy_j: f64,
}

pub fn reference(rig: &Rig) -> AnalyticPlant {
    AnalyticPlant::from_rig(rig, false, 0.0, REFERENCE_STEP_S)
}

pub fn lqr(s: &State) -> f64 {
    -(K[0] * s.theta_rad + K[1] * s.theta_dot_rad_s + K[2] * s.x_m + K[3] * s.x_dot_m_s)
}

/// Run both plants from `start` for `DURATION_S`, the force from `control`
/// held over each period of `period_s`, comparing states at the period ends.
pub fn compare(rig: &Rig, opts: PlantOptions, start: State, period_s: f64, control: impl Fn(&State) -> f64) -> Errors {
    let mut twin = RapierPlant::new(rig, opts);
    let mut refp = reference(rig);
    twin.set_state(&start);
    refp.set_state(&start);
    let e0 = twin.energy_j();
    let n = (DURATION_S / period_s).round() as usize;
    let mut err = Errors::default();
    for _ in 0..n {
        let (a, b) = (twin.state(), refp.state());
        let input = |s: &State| PlantInput { cart_force_n: control(s), cart_disturbance_n: 0.0, pendulum_torque_n_m: 0.0 };
        twin.step(&input(&a), period_s);
        refp.step(&input(&b), period_s);
        let (a, b) = (twin.state(), refp.state());
        err.theta_rad = err.theta_rad.max((a.theta_rad - b.theta_rad).abs());
        err.x_m = err.x_m.max((a.x_m - b.x_m).abs());
        err.energy_j = err.energy_j.max((twin.energy_j() - e0).abs());
    }
    err
}

pub fn at_rest(theta: f64) -> State {
    State { theta_rad: theta, ..State::default() }
}

pub fn free_swing_hanging(rig: &Rig, opts: PlantOptions) -> Errors {
    compare(rig, opts, at_rest(std::f64::consts::PI - DEG30), opts.physics_dt_s.max(CONTROL_PERIOD_S), |_| 0.0)
}

pub fn free_swing_upright(rig: &Rig, opts: PlantOptions) -> Errors {
    compare(rig, opts, at_rest(DEG30), opts.physics_dt_s.max(CONTROL_PERIOD_S), |_| 0.0)
}

pub fn closed_loop(rig: &Rig, opts: PlantOptions) -> Errors {
    compare(rig, opts, at_rest(0.1745), opts.physics_dt_s.max(CONTROL_PERIOD_S), lqr)
}

/// The swing's energy scale: m·g·l·(1 − cos 30°), the energy above hanging rest.
pub fn swing_energy_j(rig: &Rig) -> f64 {
    let p = rig.plant();
    p.pendulum_mass_kg * p.gravity_m_s2 * p.com_distance_m * (1.0 - DEG30.cos())
}

/// The twin's default plant without friction: what the cases measure.
pub fn default_frictionless() -> PlantOptions {
    PlantOptions::default().frictionless()
}

