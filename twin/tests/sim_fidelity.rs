//! The whole loop (`sim::prepare` + `sim::run`) on the rapier plant against
//! the same loop on the analytic reference, at the default physics settings:
//! the plant-level bounds of docs/fidelity.md must survive the control loop
//! (f32 controller, zero-order hold, the scenario's step grid).
//!
//! Print the measured figures:
//! `cargo test -p twin --release --test sim_fidelity -- --nocapture`

use std::path::Path;

use model::Rig;
use twin::scenario::{Engine, Scenario};
use twin::sim::{self, Observer, SimSetup, Sample};

#[derive(Default)]
struct Trace(Vec<Sample>);
impl Observer for Trace {
    fn sample(&mut self, s: &Sample) {
        self.0.push(*s);
    }
}

fn run(text: &str, engine: Engine) -> (SimSetup, Vec<Sample>) {
    let path = Path::new("fidelity.toml");
    let mut sc = Scenario::parse(path, text).unwrap();
    sc.plant.engine = engine;
    let setup = SimSetup::prepare(&sc, path, &Rig::seed(), None).unwrap();
    let mut trace = Trace::default();
    let out = sim::run(&setup, &mut [&mut trace]).unwrap();
    assert_eq!(out.steps as usize, trace.0.len());
    (setup, trace.0)
}

/// max |Δθ|, max |Δx| over the two runs' sample streams, sample by sample.
fn errors(a: &[Sample], b: &[Sample]) -> (f64, f64) {
    assert_eq!(a.len(), b.len());
    let mut e = (0.0f64, 0.0f64);
    for (p, q) in a.iter().zip(b) {
        assert_eq!(p.t_s.to_bits(), q.t_s.to_bits(), "both runs on the same grid");
        e.0 = e.0.max((p.state.theta_rad - q.state.theta_rad).abs());
        e.1 = e.1.max((p.state.x_m - q.state.x_m).abs());
    }
    e
}

fn lqr_from_10_degrees(period_s: f64) -> String {
    format!(
        "name = \"lqr\"\nduration_s = 10.0\n[initial]\ntheta_rad = 0.17453292519943295\n\
         [plant]\nactuator = \"ideal-force\"\nfriction = false\n\
         [controller]\nkind = \"lqr\"\nk = [9.58986, 2.10880, -1.0, -1.61837]\nperiod_s = {period_s}\nlatency_s = 0.0\n\
         [sensors]\nkind = \"ideal\"\n"
    )
}

/// LQR from 10°, control every 2 ms (the rig's period) and every physics step.
#[test]
fn the_closed_loop_on_rapier_tracks_the_analytic_loop() {
    for period in [0.002, 0.001] {
        let text = lqr_from_10_degrees(period);
        let (setup, r) = run(&text, Engine::Rapier);
        let (setup_a, a) = run(&text, Engine::Analytic);
        // The default grid: 1 ms × 4 iterations (dt / iterations = 0.25 ms).
        assert_eq!((setup.physics_dt_s, setup.solver_iterations), (0.001, 4));
        assert_eq!(setup_a.physics_dt_s, setup.physics_dt_s);
        let (dth, dx) = errors(&r, &a);
        println!("closed loop LQR from 10°, control every {} ms, 10 s: max |Δθ| = {dth:.3e} rad, max |Δx| = {dx:.3e} m", period * 1e3);
        // Both runs balanced (the comparison is of two working loops).
        assert!(r.last().unwrap().state.theta_rad.abs() < 1e-3 && a.last().unwrap().state.theta_rad.abs() < 1e-3);
        assert!(dth < 1e-4, "Δθ = {dth:.3e} rad");
        // x: the plant-level figure at this h is 1.30e-4 m (docs/fidelity.md),
        // the error is first order in h with Δx/Δθ ≈ 1.42 in every row of
        // the plant table; 2e-4 m is that ratio times the θ bound, rounded up.
        assert!(dx < 2e-4, "Δx = {dx:.3e} m");
        // ... and neither is suspiciously zero (the two plants really ran).
        assert!(dth > 1e-7 && dx > 1e-7, "Δθ = {dth:.3e}, Δx = {dx:.3e}");
    }
}

#[test]
fn a_free_swing_about_hanging_on_rapier_tracks_the_analytic_plant() {
    let text = "name = \"swing\"\nduration_s = 10.0\n[initial]\ntheta_rad = 2.6179938779914944\n\
                [plant]\nactuator = \"ideal-force\"\nfriction = false\n[controller]\nkind = \"none\"\n";
    let (setup, r) = run(text, Engine::Rapier);
    let (_, a) = run(text, Engine::Analytic);
    assert_eq!((setup.physics_dt_s, setup.solver_iterations), (0.001, 4), "the default accuracy: 1 ms × 4 iterations");
    assert!(setup.k.is_none());
    assert!(r.iter().all(|s| s.force_n == 0.0 && s.duty == 0));
    let (dth, dx) = errors(&r, &a);
    println!("free swing 30° about hanging, 10 s: max |Δθ| = {dth:.3e} rad, max |Δx| = {dx:.3e} m");
    // It swung: θ went to the other side of hanging.
    let min = r.iter().map(|s| s.state.theta_rad).fold(f64::MAX, f64::min);
    let max = r.iter().map(|s| s.state.theta_rad).fold(f64::MIN, f64::max);
    assert!(min < std::f64::consts::PI - 0.4 && max > std::f64::consts::PI + 0.4, "θ in [{min}, {max}]");
    assert!(dth < 1e-2, "Δθ = {dth:.3e} rad");
    assert!(dth > 1e-6);
}

/// The swing-up (scenarios/swing-up.toml, friction off so both plants are
/// the same mechanism): the rapier run's own force sequence, replayed step
/// by step into the RK4 reference from the same start, must stay within
/// 1e-2 rad of the rapier trajectory until the catch on the scenario's own
/// grid. This is the large-angle case the first-order rapier step is
/// weakest at: at the default 1 ms × 4 it reaches 1.2e-2 rad, so the
/// swing-up scenarios and campaigns step at 0.5 ms.
#[test]
fn the_swing_up_on_rapier_tracks_the_reference_until_the_catch() {
    use twin::plant::{AnalyticPlant, Plant, PlantInput};
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    let path = dir.join("swing-up.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let rig = Rig::load_dir(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../model/rigs/seed")).unwrap();
    let own_dt = Scenario::parse(&path, &text).unwrap().plant.physics_dt_s.expect("the swing-up scenario sets its physics step");
    let mut rows = Vec::new();
    for dt in [0.001, 0.0005, 0.00025] {
        let mut sc = Scenario::parse(&path, &text).unwrap();
        sc.plant.friction = false;
        sc.plant.physics_dt_s = Some(dt);
        let setup = SimSetup::prepare(&sc, &path, &rig, None).unwrap();
        let mut trace = Trace::default();
        let out = sim::run(&setup, &mut [&mut trace]).unwrap();
        let caught = out.metrics.balancing_from_s.expect("the swing-up caught the pendulum");
        // The rotor's inertia rides on the cart in both plants.
        let rotor = twin::actuator::Actuator::from_rig(&setup.rig, twin::actuator::ActuatorKind::DcMotor).unwrap().reflected_inertia_kg();
        let mut reference = AnalyticPlant::from_rig(&setup.rig, false, rotor, 1e-5);
        let i = &sc.initial;
        reference.set_state(&model::State { theta_rad: i.theta_rad, theta_dot_rad_s: i.theta_dot_rad_s, x_m: i.x_m, x_dot_m_s: i.x_dot_m_s });
        let mut worst = 0.0f64;
        for s in &trace.0 {
            reference.step(&PlantInput { cart_force_n: s.force_n, cart_disturbance_n: s.disturbance_n, pendulum_torque_n_m: s.hand_torque_n_m }, s.dt_s);
            if s.t_s > caught {
                break;
            }
            worst = worst.max((reference.state().theta_rad - s.state.theta_rad).abs());
        }
        println!("swing-up, friction off, physics {} ms × {}: caught at {caught:.3} s; max |Δθ| to the reference until the catch {worst:.3e} rad", dt * 1e3, setup.solver_iterations);
        rows.push((dt, worst));
    }
    let own = rows.iter().find(|(dt, _)| *dt == own_dt).expect("the scenario's step is one of the rows");
    assert!(own.1 <= 1e-2, "{rows:?}");
    // The error is the integrator's: first order, it halves with the step.
    assert!(rows[1].1 < 0.7 * rows[0].1 && rows[2].1 < 0.7 * rows[1].1, "{rows:?}");
}
