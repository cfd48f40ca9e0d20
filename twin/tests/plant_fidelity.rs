//! Fidelity of the rapier plant against the analytic model integrated with a
//! fine RK4 step (the reference), both frictionless with an ideal force.
//!
//! The asserting tests check the chosen default (`PlantOptions::default_for`)
//! against the bounds in docs/fidelity.md, computed here, not copied. The
//! ignored `fidelity_table` prints the whole table of docs/fidelity.md:
//! `cargo test -p twin --release --test plant_fidelity -- --ignored --nocapture`

use model::{Rig, State};
use twin::plant::{AnalyticPlant, Plant, PlantInput, PlantOptions, RapierPlant};

/// RK4 step of the reference, s.
const REFERENCE_STEP_S: f64 = 1e-5;
/// 30° in radians.
const DEG30: f64 = 0.5236;
/// The seed rig's continuous-time LQR gains, F = −K·(θ, θ̇, x, ẋ).
const K: [f64; 4] = [9.58986, 2.10880, -1.0, -1.61837];
/// The closed loop's controller period (zero-order hold), s.
const CONTROL_PERIOD_S: f64 = 0.002;
const DURATION_S: f64 = 10.0;

/// The bounds the default must meet (docs/fidelity.md).
const CLOSED_LOOP_BOUND_RAD: f64 = 1e-4;
const FREE_SWING_BOUND_RAD: f64 = 1e-2;

#[derive(Debug, Clone, Copy, Default)]
struct Errors {
    theta_rad: f64,
    x_m: f64,
    /// Largest |E − E0| of the rapier run, J.
    energy_j: f64,
}

fn reference(rig: &Rig) -> AnalyticPlant {
    AnalyticPlant::from_rig(rig, false, 0.0, REFERENCE_STEP_S)
}

fn lqr(s: &State) -> f64 {
    -(K[0] * s.theta_rad + K[1] * s.theta_dot_rad_s + K[2] * s.x_m + K[3] * s.x_dot_m_s)
}

/// Run both plants from `start` for `DURATION_S`, the force from `control`
/// held over each period of `period_s`, comparing states at the period ends.
fn compare(rig: &Rig, opts: PlantOptions, start: State, period_s: f64, control: impl Fn(&State) -> f64) -> Errors {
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

fn at_rest(theta: f64) -> State {
    State { theta_rad: theta, ..State::default() }
}

fn free_swing_hanging(rig: &Rig, opts: PlantOptions) -> Errors {
    compare(rig, opts, at_rest(std::f64::consts::PI - DEG30), opts.physics_dt_s.max(CONTROL_PERIOD_S), |_| 0.0)
}

fn free_swing_upright(rig: &Rig, opts: PlantOptions) -> Errors {
    compare(rig, opts, at_rest(DEG30), opts.physics_dt_s.max(CONTROL_PERIOD_S), |_| 0.0)
}

fn closed_loop(rig: &Rig, opts: PlantOptions) -> Errors {
    compare(rig, opts, at_rest(0.1745), opts.physics_dt_s.max(CONTROL_PERIOD_S), lqr)
}

/// The swing's energy scale: m·g·l·(1 − cos 30°), the energy above hanging rest.
fn swing_energy_j(rig: &Rig) -> f64 {
    let p = rig.plant();
    p.pendulum_mass_kg * p.gravity_m_s2 * p.com_distance_m * (1.0 - DEG30.cos())
}

fn default_frictionless(rig: &Rig) -> PlantOptions {
    PlantOptions::default_for(rig).frictionless()
}

#[test]
fn default_meets_the_closed_loop_bound() {
    let rig = Rig::seed();
    let e = closed_loop(&rig, default_frictionless(&rig));
    println!("closed loop at the default: max |Δθ| = {:.3e} rad, max |Δx| = {:.3e} m", e.theta_rad, e.x_m);
    assert!(e.theta_rad <= CLOSED_LOOP_BOUND_RAD, "closed-loop θ error {:.3e} rad exceeds {CLOSED_LOOP_BOUND_RAD:e}", e.theta_rad);
}

#[test]
fn default_meets_the_free_swing_bound_and_keeps_energy() {
    let rig = Rig::seed();
    let e = free_swing_hanging(&rig, default_frictionless(&rig));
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

#[test]
#[ignore = "prints the table of docs/fidelity.md; slow"]
fn fidelity_table() {
    let rig = Rig::seed();
    let base = default_frictionless(&rig);
    let swing_e = swing_energy_j(&rig);
    println!("| physics dt (ms) | iterations | LQR max |Δθ| (rad) | LQR max |Δx| (m) | swing-from-hanging max |Δθ| (rad) | max |Δx| (m) | max |ΔE|/E_swing | fall-from-upright max |Δθ| (rad) | max |Δx| (m) |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for dt_ms in [4.0, 2.0, 1.0, 0.5, 0.25] {
        for it in [1usize, 2, 4, 8, 16] {
            let opts = PlantOptions { physics_dt_s: dt_ms * 1e-3, solver_iterations: it, ..base };
            let c = closed_loop(&rig, opts);
            let h = free_swing_hanging(&rig, opts);
            let u = free_swing_upright(&rig, opts);
            println!(
                "| {dt_ms} | {it} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.2e} |",
                c.theta_rad, c.x_m, h.theta_rad, h.x_m, h.energy_j / swing_e, u.theta_rad, u.x_m
            );
        }
    }
}
