//! Conventions and behaviour of both plants: signs, unwrapping, stick–slip,
//! end stops, the pendulum impulse, state round trips, the rig's numbers.

use std::f64::consts::PI;

use model::dynamics::horizontal_momentum;
use model::{Rig, State};
use twin::plant::{AnalyticPlant, Plant, PlantInput, PlantOptions, RapierPlant};

fn rapier(rig: &Rig, friction: bool) -> RapierPlant {
    let o = PlantOptions::default();
    RapierPlant::new(rig, if friction { o } else { o.frictionless() })
}

fn analytic(rig: &Rig, friction: bool) -> AnalyticPlant {
    AnalyticPlant::from_rig(rig, friction, 0.0, 1e-5)
}

fn force(f: f64) -> PlantInput {
    PlantInput { cart_force_n: f, cart_disturbance_n: 0.0, pendulum_torque_n_m: 0.0 }
}

fn run(p: &mut dyn Plant, f: f64, seconds: f64) {
    for _ in 0..(seconds / 0.002).round() as usize {
        p.step(&force(f), 0.002);
    }
}

#[test]
fn falls_toward_increasing_theta_and_the_cart_recoils_toward_plus_x() {
    let rig = Rig::seed();
    let plants: Vec<(&str, Box<dyn Plant>)> = vec![("rapier", Box::new(rapier(&rig, false))), ("analytic", Box::new(analytic(&rig, false)))];
    for (name, mut p) in plants {
        p.set_state(&State { theta_rad: 0.1, ..State::default() });
        run(p.as_mut(), 0.0, 0.3);
        let s = p.state();
        assert!(s.theta_rad > 0.15 && s.theta_dot_rad_s > 0.0, "{name}: expected θ to grow from 0.1, got {s:?}");
        assert!(s.x_m > 1e-4 && s.x_dot_m_s > 0.0, "{name}: expected the cart to recoil toward +x, got {s:?}");
    }
}

#[test]
fn force_along_plus_x_moves_the_cart_toward_plus_x_and_tips_the_pendulum_back() {
    let rig = Rig::seed();
    let mut p = rapier(&rig, false);
    run(&mut p, 1.0, 0.05);
    let s = p.state();
    // Pushing the cart along +x leaves the bob behind (toward −x): θ > 0.
    assert!(s.x_dot_m_s > 0.0 && s.theta_rad > 0.0, "{s:?}");
}

#[test]
fn theta_is_unwrapped_across_pi() {
    let rig = Rig::seed();
    let mut r = rapier(&rig, false);
    let mut a = analytic(&rig, false);
    // Hanging with enough speed to go over the top repeatedly, the cart
    // moving so that the horizontal momentum is 0 (it stays off the stops).
    let p = rig.plant();
    let w = 14.0;
    let x_dot = p.pendulum_mass_kg * p.com_distance_m * PI.cos() * w / (p.cart_mass_kg + p.pendulum_mass_kg);
    let start = State { theta_rad: PI, theta_dot_rad_s: w, x_m: 0.0, x_dot_m_s: x_dot };
    r.set_state(&start);
    a.set_state(&start);
    let mut prev = r.state().theta_rad;
    for _ in 0..1000 {
        r.step(&force(0.0), 0.002);
        a.step(&force(0.0), 0.002);
        let th = r.state().theta_rad;
        assert!((th - prev).abs() < 0.2, "θ jumped from {prev} to {th}");
        prev = th;
    }
    assert!(prev > 4.0 * PI, "expected several revolutions, θ = {prev}");
    assert!((prev - a.state().theta_rad).abs() < 0.1, "rapier θ {prev} vs analytic {}", a.state().theta_rad);
}

#[test]
fn set_state_round_trips() {
    let rig = Rig::seed();
    let s = State { theta_rad: 7.0, theta_dot_rad_s: -1.25, x_m: 0.123, x_dot_m_s: 0.5 };
    let mut r = rapier(&rig, true);
    r.set_state(&s);
    assert_eq!(r.state(), s);
    assert!((r.cart_x_m() - 0.123).abs() < 1e-12);
    let mut a = analytic(&rig, true);
    a.set_state(&s);
    assert_eq!(a.state(), s);
    // Twice in a row (coordinates are set by displacement from the current ones).
    r.set_state(&State::default());
    r.set_state(&s);
    assert_eq!(r.state(), s);
}

#[test]
fn the_world_carries_the_rigs_numbers() {
    let rig = Rig::seed();
    let p = rig.plant();
    let r = rapier(&rig, true);
    let w = r.world();
    let cart = &w.bodies[r.cart_body()];
    let pend = &w.bodies[r.pendulum_body()];
    assert!((cart.mass() - p.cart_mass_kg).abs() < 1e-12, "cart mass {}", cart.mass());
    assert!((pend.mass() - p.pendulum_mass_kg).abs() < 1e-12, "pendulum mass {}", pend.mass());
    let inertia = pend.mass_properties().effective_angular_inertia();
    assert!((inertia - p.inertia_com_kg_m2).abs() < 1e-15, "pendulum inertia {inertia}");
    // One collider per collision shape in the rig, none of which collides.
    let g = &rig.mechanics.geometry;
    let n = g.fixed_collision.len() + g.cart_collision.len() + g.pendulum_collision.len();
    assert_eq!(w.colliders.len(), n);
    for (_, c) in w.colliders.iter() {
        assert!(c.collision_groups().filter.is_empty() && c.solver_groups().filter.is_empty());
        assert_eq!(c.density(), 0.0);
    }
    assert_eq!(r.cart_shapes().len(), g.cart_collision.len());
}

#[test]
fn a_small_inertia_and_a_zero_cart_inertia_step_fine() {
    // The seed pendulum has I = 1e-9 kg·m²; it must swing like the model.
    let rig = Rig::seed();
    assert!(rig.plant().inertia_com_kg_m2 <= 1e-8);
    let mut r = rapier(&rig, false);
    r.set_state(&State { theta_rad: PI - 0.5, ..State::default() });
    run(&mut r, 0.0, 2.0);
    assert!(r.state().theta_rad.is_finite() && (r.state().theta_rad - PI).abs() < 0.6);
}

#[test]
fn below_the_coulomb_level_the_cart_stays_put_and_above_it_slides_like_the_model() {
    let rig = Rig::seed();
    let fc = rig.plant().cart_coulomb_n;
    assert!(fc > 0.0, "the seed rig has belt friction");
    let hanging = State { theta_rad: PI, ..State::default() };
    for frac in [0.5, 0.9] {
        let mut r = rapier(&rig, true);
        r.set_state(&hanging);
        run(&mut r, frac * fc, 2.0);
        let s = r.state();
        println!("{frac}·Fc for 2 s: {s:?}");
        assert!(s.x_m.abs() < 1e-9 && s.x_dot_m_s.abs() < 1e-9, "at {frac}·Fc the cart crept: {s:?}");
    }
    // Above the level it slides; compare with the analytic model (Karnopp stick band).
    for frac in [1.5, 3.0] {
        let mut r = rapier(&rig, true);
        let mut a = analytic(&rig, true);
        r.set_state(&hanging);
        a.set_state(&hanging);
        run(&mut r, frac * fc, 0.5);
        run(&mut a, frac * fc, 0.5);
        let (sr, sa) = (r.state(), a.state());
        println!("{frac}·Fc for 0.5 s: rapier {sr:?}, analytic {sa:?}");
        assert!(sr.x_m > 1e-4, "at {frac}·Fc the cart should slide: {sr:?}");
        assert!((sr.x_m - sa.x_m).abs() < 2e-3 * sa.x_m.abs() + 1e-5, "rapier x {} vs analytic {}", sr.x_m, sa.x_m);
    }
    // Stick after slip: push, then release; friction stops the cart and holds it.
    let mut r = rapier(&rig, true);
    r.set_state(&State { theta_rad: PI, x_dot_m_s: 0.05, ..State::default() });
    run(&mut r, 0.0, 1.0);
    let x1 = r.state().x_m;
    run(&mut r, 0.5 * fc, 1.0);
    let s = r.state();
    assert!(x1 > 0.0 && (s.x_m - x1).abs() < 1e-6, "after stopping, the cart moved from {x1} to {}", s.x_m);
}

#[test]
fn the_end_stops_are_hard_and_inelastic() {
    let rig = Rig::seed();
    let travel = rig.mechanics.travel_half_m;
    // A hard hit: from the centre, 1 N toward +x for 1 s, then −1 N for 1 s.
    // The impacts kick the pendulum over the top; both plants must agree and
    // the cart must not pass the stops.
    let mut r = rapier(&rig, false);
    let mut a = analytic(&rig, false);
    let hanging = State { theta_rad: PI, ..State::default() };
    r.set_state(&hanging);
    a.set_state(&hanging);
    let (mut worst_over, mut worst_dx): (f64, f64) = (0.0, 0.0);
    for f in [1.0, -1.0] {
        for _ in 0..500 {
            r.step(&force(f), 0.002);
            a.step(&force(f), 0.002);
            let (sr, sa) = (r.state(), a.state());
            worst_over = worst_over.max(sr.x_m.abs() - travel);
            worst_dx = worst_dx.max((sr.x_m - sa.x_m).abs());
            assert!(sa.x_m.abs() <= travel);
        }
    }
    println!("hard hits: worst overshoot {worst_over:.2e} m, worst |x_rapier − x_analytic| {worst_dx:.2e} m");
    assert!(worst_over < 1e-6, "the cart went {worst_over:.2e} m past a stop");
    assert!(worst_dx < 1e-3, "rapier and the model disagree by {worst_dx:.2e} m around the stops");

    // A gentle arrival: 1 mm from the +x stop, pushed with 1 N; it must stay
    // there, at rest, while the pendulum swings, then leave when pulled back.
    let near = State { theta_rad: PI, x_m: travel - 1e-3, ..State::default() };
    r.set_state(&near);
    a.set_state(&near);
    for _ in 0..1000 {
        r.step(&force(1.0), 0.002);
        a.step(&force(1.0), 0.002);
    }
    let (sr, sa) = (r.state(), a.state());
    println!("held at the stop: rapier {sr:?}, analytic {sa:?}");
    assert!((sr.x_m - travel).abs() < 1e-6 && sr.x_dot_m_s.abs() < 1e-6, "rapier cart not resting at the stop: {sr:?}");
    assert_eq!((sa.x_m, sa.x_dot_m_s), (travel, 0.0));
    assert!((sr.theta_rad - sa.theta_rad).abs() < 1e-3, "pendulum at the stop: rapier {} vs analytic {}", sr.theta_rad, sa.theta_rad);
    for _ in 0..100 {
        r.step(&force(-1.0), 0.002);
        a.step(&force(-1.0), 0.002);
    }
    let (sr, sa) = (r.state(), a.state());
    assert!(sr.x_m < travel - 1e-3 && sa.x_m < travel - 1e-3, "pulled back, the cart should leave the stop: rapier {sr:?}, analytic {sa:?}");
}

#[test]
fn a_stop_impact_takes_the_carts_speed_through_the_mass_matrix() {
    // The analytic stop: a perfectly inelastic impulse on the cart coordinate
    // cancels ẋ and changes θ̇ by (M12/M22)·ẋ with M12 = −m·l·cosθ: the bob
    // keeps moving when the cart stops.
    let rig = Rig::seed();
    let p = rig.plant();
    let travel = rig.mechanics.travel_half_m;
    let mut a = AnalyticPlant::from_rig(&rig, false, 0.0, 1e-5);
    // Hanging, cart arriving at the +x stop at 0.4 m/s.
    a.set_state(&State { theta_rad: PI, theta_dot_rad_s: 0.0, x_m: travel - 1e-6, x_dot_m_s: 0.4 });
    a.step(&force(0.0), 1e-4);
    let s = a.state();
    let (ml, m22) = (p.pendulum_mass_kg * p.com_distance_m, p.pendulum_mass_kg * p.com_distance_m.powi(2) + p.inertia_com_kg_m2);
    let expected = (-ml * PI.cos() / m22) * 0.4;
    assert_eq!(s.x_dot_m_s, 0.0);
    assert_eq!(s.x_m, travel);
    assert!(expected > 0.0, "hanging, the bob swings on toward +x: θ̇ > 0");
    assert!((s.theta_dot_rad_s - expected).abs() < 0.02 * expected, "θ̇ after impact {} (expected {expected})", s.theta_dot_rad_s);
}

#[test]
fn the_pendulum_impulse_matches_between_plants_and_adds_its_momentum() {
    let rig = Rig::seed();
    let p = rig.plant().frictionless();
    for theta in [0.0, 0.3, PI - 0.2, 2.0] {
        let s0 = State { theta_rad: theta, theta_dot_rad_s: 0.2, x_m: 0.0, x_dot_m_s: -0.1 };
        let mut r = rapier(&rig, false);
        let mut a = analytic(&rig, false);
        r.set_state(&s0);
        a.set_state(&s0);
        r.apply_pendulum_impulse(0.01);
        a.apply_pendulum_impulse(0.01);
        let (sr, sa) = (r.state(), a.state());
        assert!((sr.theta_dot_rad_s - sa.theta_dot_rad_s).abs() < 1e-9 && (sr.x_dot_m_s - sa.x_dot_m_s).abs() < 1e-9, "θ = {theta}: rapier {sr:?}, analytic {sa:?}");
        let dp = horizontal_momentum(&p, &sa) - horizontal_momentum(&p, &s0);
        assert!((dp - 0.01).abs() < 1e-12, "momentum change {dp}");
        // The positions do not jump.
        assert_eq!((sr.theta_rad, sr.x_m), (s0.theta_rad, s0.x_m));
    }
}

/// Largest |horizontal momentum| allowed over 5 s of a frictionless free
/// swing started with none (kg·m/s). Measured at the default: 2.0e-5, the
/// first-order integration error (the swing carries ~7e-2 kg·m/s in each body).
const MOMENTUM_BOUND: f64 = 1e-4;

#[test]
fn frictionless_free_cart_conserves_horizontal_momentum() {
    let rig = Rig::seed();
    let p = rig.plant().frictionless();
    let mut r = rapier(&rig, false);
    let s0 = State { theta_rad: PI - 0.5, ..State::default() };
    r.set_state(&s0);
    let mut worst: f64 = 0.0;
    for _ in 0..2500 {
        r.step(&force(0.0), 0.002);
        worst = worst.max(horizontal_momentum(&p, &r.state()).abs());
    }
    println!("largest |p_x| over 5 s: {worst:.3e} kg·m/s");
    assert!(worst < MOMENTUM_BOUND, "horizontal momentum drifted to {worst:e} kg·m/s");
}

#[test]
fn the_extra_cart_mass_slows_the_cart_like_a_heavier_cart() {
    let rig = Rig::seed();
    let extra = 0.05;
    let opts = PlantOptions { extra_cart_mass_kg: extra, ..PlantOptions::default().frictionless() };
    let mut r = RapierPlant::new(&rig, opts);
    let mut a = AnalyticPlant::from_rig(&rig, false, extra, 1e-5);
    let s0 = State { theta_rad: PI, ..State::default() };
    r.set_state(&s0);
    a.set_state(&s0);
    run(&mut r, 0.5, 0.5);
    run(&mut a, 0.5, 0.5);
    let (sr, sa) = (r.state(), a.state());
    assert!((sr.x_m - sa.x_m).abs() < 1e-3 * sa.x_m.abs(), "rapier {sr:?} vs analytic {sa:?}");
}

#[test]
fn a_settled_loop_flushes_to_exact_zeros() {
    let rig = Rig::seed();
    let mut r = rapier(&rig, false);
    r.set_state(&State { theta_rad: 1e-149, theta_dot_rad_s: -2e-151, x_m: 3e-152, x_dot_m_s: 0.0 });
    r.step(&force(0.0), 0.002);
    let s = r.state();
    // Anything this small is flushed; nothing subnormal survives.
    for v in s.to_array() {
        assert!(v == 0.0 || v.abs() >= 1e-150, "{s:?}");
    }
}
