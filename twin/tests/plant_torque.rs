//! The external pendulum torque (the scripted hand) acts the same way in
//! both plants: in the direction of increasing θ.

use model::{Rig, State};
use twin::plant::{AnalyticPlant, Plant, PlantInput, PlantOptions, RapierPlant};

#[test]
fn a_torque_turns_the_pendulum_toward_increasing_theta_in_both_plants() {
    let rig = Rig::seed();
    let opts = PlantOptions::default().frictionless();
    let mut rapier = RapierPlant::new(&rig, opts);
    let mut analytic = AnalyticPlant::from_rig(&rig, false, 0.0, 1e-5);
    let hanging = State { theta_rad: std::f64::consts::PI, ..State::default() };
    rapier.set_state(&hanging);
    analytic.set_state(&hanging);
    let input = PlantInput { pendulum_torque_n_m: 0.02, ..PlantInput::default() };
    for _ in 0..200 {
        rapier.step(&input, 0.001);
        analytic.step(&input, 0.001);
    }
    let (r, a) = (rapier.state(), analytic.state());
    // Static deflection τ/(m·g·l) = 0.072 rad; after 0.2 s it is on its way there.
    assert!(a.theta_rad > std::f64::consts::PI + 0.03, "analytic θ {}", a.theta_rad);
    assert!((r.theta_rad - a.theta_rad).abs() < 2e-3 * (a.theta_rad - std::f64::consts::PI), "rapier {} vs analytic {}", r.theta_rad, a.theta_rad);
    // A pure torque does no work on the cart's coordinate directly, but the
    // swinging bob pushes the free cart back: both plants agree on that too.
    assert!((r.x_m - a.x_m).abs() < 1e-4, "x: rapier {} vs analytic {}", r.x_m, a.x_m);
}
