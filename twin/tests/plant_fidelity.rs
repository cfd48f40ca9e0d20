//! Fidelity of the rapier plant against the analytic model integrated with a
//! fine RK4 step (the reference), both frictionless with an ideal force.
//!
//! The asserting tests check the chosen default (`PlantOptions::default()`)
//! against the bounds in docs/fidelity.md, computed here, not copied. The
//! cases are `twin::plant::fidelity`'s; the whole table of docs/fidelity.md:
//! `cargo run --release -p twin --example fidelity_table`.

use model::Rig;
use twin::plant::fidelity::{CONTROL_PERIOD_S, DEG30, REFERENCE_STEP_S, at_rest, closed_loop, default_frictionless, free_swing_hanging, swing_energy_j};
use twin::plant::{AnalyticPlant, Plant, PlantInput};

/// The bounds the default must meet (docs/fidelity.md).
const CLOSED_LOOP_BOUND_RAD: f64 = 1e-4;
const FREE_SWING_BOUND_RAD: f64 = 1e-2;

#[test]
fn default_meets_the_closed_loop_bound() {
    let rig = Rig::seed();
    let e = closed_loop(&rig, default_frictionless());
    println!("closed loop at the default: max |Δθ| = {:.3e} rad, max |Δx| = {:.3e} m", e.theta_rad, e.x_m);
    assert!(e.theta_rad <= CLOSED_LOOP_BOUND_RAD, "closed-loop θ error {:.3e} rad exceeds {CLOSED_LOOP_BOUND_RAD:e}", e.theta_rad);
}

#[test]
fn default_meets_the_free_swing_bound_and_keeps_energy() {
    let rig = Rig::seed();
    let e = free_swing_hanging(&rig, default_frictionless());
    let rel = e.energy_j / swing_energy_j(&rig);
    println!(
        "free swing from 30° off hanging at the default: max |Δθ| = {:.3e} rad, max |Δx| = {:.3e} m, max |ΔE| = {:.3e} J ({:.3e} of the swing energy)",
        e.theta_rad, e.x_m, e.energy_j, rel
    );
    assert!(e.theta_rad <= FREE_SWING_BOUND_RAD, "free-swing θ error {:.3e} rad exceeds {FREE_SWING_BOUND_RAD:e}", e.theta_rad);
    // Measured 10 s energy drift at the default: see docs/fidelity.md; the
    // bound leaves a margin over it.
    assert!(rel <= ENERGY_BOUND_OF_SWING, "energy drift {rel:.3e} of the swing energy exceeds {ENERGY_BOUND_OF_SWING:e}");
}

/// Largest |E − E0| over the 10 s frictionless swing from 30° off hanging,
/// as a fraction of m·g·l·(1 − cos 30°), allowed at the default.
const ENERGY_BOUND_OF_SWING: f64 = 1e-2;

#[test]
fn the_reference_is_converged() {
    // Halving the reference step changes nothing that matters next to the bounds.
    let rig = Rig::seed();
    let mut a = AnalyticPlant::from_rig(&rig, false, 0.0, REFERENCE_STEP_S);
    let mut b = AnalyticPlant::from_rig(&rig, false, 0.0, 2.0 * REFERENCE_STEP_S);
    let s0 = at_rest(std::f64::consts::PI - DEG30);
    a.set_state(&s0);
    b.set_state(&s0);
    let mut worst: f64 = 0.0;
    for _ in 0..5000 {
        a.step(&PlantInput::default(), CONTROL_PERIOD_S);
        b.step(&PlantInput::default(), CONTROL_PERIOD_S);
        worst = worst.max((a.state().theta_rad - b.state().theta_rad).abs());
    }
    assert!(worst < 1e-8, "RK4 at 1e-5 s vs 2e-5 s differ by {worst:e} rad");
}
