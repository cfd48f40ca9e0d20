//! The embedded seed rig: its parameters, its dynamics, its linearisation.

use model::dynamics::{self, PlantParams, State};
use model::linear::{self, Equilibrium, Stability};
use model::Rig;

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(1e-300)
}

#[test]
fn seed_rig_carries_the_published_parameters() {
    let rig = Rig::seed();
    let m = &rig.mechanics;
    assert_eq!(m.cart_mass_kg, 0.103);
    assert_eq!(m.pendulum_mass_kg, 0.066);
    assert!(close(m.com_distance_m, 0.43, 1e-12), "l = {}", m.com_distance_m);
    assert!(m.inertia_com_kg_m2 <= 1e-9, "point mass: I = {}", m.inertia_com_kg_m2);
    assert!(close(m.travel_half_m, 0.4625, 1e-12));
    assert_eq!(rig.gravity_m_s2, 9.8);
    // θ follows the hinge joint one to one (axis −y), x the slider.
    assert_eq!(m.pendulum_joint.sign, 1.0);
    assert_eq!(m.pendulum_joint.offset, 0.0);
    assert_eq!(m.cart_joint.sign, 1.0);
    assert_eq!(m.cart_joint.offset, 0.0);
    // Rail, two stops; cart; rod and bob, in visual and collision.
    assert_eq!(m.geometry.fixed_collision.len(), 2);
    assert_eq!(m.geometry.cart_collision.len(), 1);
    assert_eq!(m.geometry.pendulum_collision.len(), 2);
    assert_eq!(m.geometry.fixed_visual.len(), 3);
    let hw = rig.hardware.as_ref().expect("the seed rig has a hardware profile");
    assert_eq!(hw.supply.voltage_v.value, 24.0);
    assert_eq!(hw.cart_encoder.counts_per_rev.value, 1024.0);
    assert!(close(hw.travel_half_m(), 0.4625, 1e-12));
}

#[test]
fn motor_constants_reproduce_the_identified_cart_model() {
    // The builder's fit: ẍ = c·V + d·ẋ, c = 6.50454 m/s² per V, d = −33.0202 s⁻¹.
    let a = Rig::seed().actuator_model().expect("seed has a motor");
    assert!(close(a.c_m_s2_per_v, 6.50454, 2e-6), "c = {}", a.c_m_s2_per_v);
    assert!(close(a.d_per_s, -33.0202, 2e-6), "d = {}", a.d_per_s);
    // The same from the fit's own form v = a·V·(1 − e^(−b t)): c = a·b, d = −b.
    assert!(close(a.c_m_s2_per_v, 0.196987 * 33.0202, 1e-5));
}

#[test]
fn upright_eigenvalues_and_controllability_match_the_published_analysis() {
    let rig = Rig::seed();
    let lin = linear::linearise(&rig.plant(), Equilibrium::Upright);
    let an = linear::analyse(&lin);
    let re: Vec<f64> = an.eigenvalues.iter().map(|e| e.re).collect();
    assert_eq!(an.eigenvalues.len(), 4);
    assert!(an.eigenvalues.iter().all(|e| e.im == 0.0), "{:?}", an.eigenvalues);
    assert!((re[0] + 6.11510).abs() < 5e-6, "{re:?}");
    assert_eq!(re[1], 0.0);
    assert_eq!(re[2], 0.0);
    assert!((re[3] - 6.11510).abs() < 5e-6, "{re:?}");
    assert_eq!(an.stability, Stability::Unstable);
    assert_eq!(an.unstable_count, 1);
    assert_eq!(an.controllability_rank, 4);
}

#[test]
fn point_mass_a_and_b_have_the_textbook_form() {
    let p = Rig::seed().plant().frictionless();
    let p = PlantParams { inertia_com_kg_m2: 0.0, ..p };
    let (m1, m2, l, g) = (p.cart_mass_kg, p.pendulum_mass_kg, p.com_distance_m, p.gravity_m_s2);
    let lin = linear::linearise(&p, Equilibrium::Upright);
    let expect_a = [
        [0.0, 1.0, 0.0, 0.0],
        [g * (m1 + m2) / (l * m1), 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [g * m2 / m1, 0.0, 0.0, 0.0],
    ];
    let expect_b = [0.0, 1.0 / (l * m1), 0.0, 1.0 / m1];
    for r in 0..4 {
        for c in 0..4 {
            assert!((lin.a[(r, c)] - expect_a[r][c]).abs() <= 1e-12 * expect_a[r][c].abs().max(1.0), "A[{r},{c}]");
        }
        assert!((lin.b[r] - expect_b[r]).abs() <= 1e-12 * expect_b[r].abs().max(1.0), "B[{r}]");
    }
}

#[test]
fn analytic_linearisation_matches_a_numerical_jacobian_at_both_equilibria() {
    // A plant with every smooth term switched on, inertia included.
    let p = PlantParams {
        inertia_com_kg_m2: 2.3e-3,
        cart_viscous_n_s_m: 0.7,
        pivot_damping_n_m_s_rad: 3e-3,
        ..Rig::seed().plant()
    };
    for eq in [Equilibrium::Upright, Equilibrium::Hanging] {
        let an = linear::linearise(&p, eq);
        let num = linear::numerical_jacobian(&p, eq, 1e-6);
        let scale = an.a.norm();
        assert!((an.a - num.a).norm() < 1e-7 * scale, "{eq:?}: A\n{}\nvs\n{}", an.a, num.a);
        assert!((an.b - num.b).norm() < 1e-7 * an.b.norm(), "{eq:?}: B {} vs {}", an.b, num.b);
    }
}

#[test]
fn hanging_equilibrium_oscillates_and_is_not_asymptotically_stable() {
    let p = Rig::seed().plant();
    let an = linear::analyse(&linear::linearise(&p, Equilibrium::Hanging));
    // Pendulum mode ±iω with ω² = g(M+m)/(M l) for the point mass; the cart's double zero.
    let w = (p.gravity_m_s2 * (p.cart_mass_kg + p.pendulum_mass_kg) / (p.cart_mass_kg * p.com_distance_m)).sqrt();
    let imag: Vec<f64> = an.eigenvalues.iter().map(|e| e.im).collect();
    assert!(an.eigenvalues.iter().all(|e| e.re.abs() < 1e-9), "{:?}", an.eigenvalues);
    assert!(imag.iter().any(|&i| (i - w).abs() < 1e-4 * w) && imag.iter().any(|&i| (i + w).abs() < 1e-4 * w), "{imag:?} vs ±{w}");
    // The free cart drifts (a double zero with one eigenvector): not bounded.
    assert_eq!(an.stability, Stability::Unstable);
    assert_eq!(an.unstable_count, 0);
    assert_eq!(an.controllability_rank, 4);
}

#[test]
fn damped_hanging_pendulum_decays_except_the_free_cart_position() {
    // The verdict must also be able to say "bounded": with pivot damping and
    // viscous belt friction every mode decays except the cart's position,
    // which nothing pulls back (a simple zero eigenvalue).
    let p = PlantParams { cart_viscous_n_s_m: 5.0, pivot_damping_n_m_s_rad: 1e-3, ..Rig::seed().plant() };
    let lin = linear::linearise(&p, Equilibrium::Hanging);
    let an = linear::analyse(&lin);
    // x itself has no restoring force: one eigenvalue stays at 0 (simple), the rest decay.
    assert_eq!(an.stability, Stability::MarginallyStable, "{:?}", an.eigenvalues);
    assert_eq!(an.eigenvalues.iter().filter(|e| e.re < -1e-9).count(), 3);
}

fn free_swing(p: &PlantParams, h: f64) -> (f64, f64) {
    let mut s = State { theta_rad: 30f64.to_radians(), ..State::default() };
    let e0 = dynamics::energy_j(p, &s);
    let p0_scale = p.pendulum_mass_kg * p.com_distance_m * 5.0; // momentum scale of the swing
    let (mut max_de, mut max_dp) = (0.0f64, 0.0f64);
    let steps = (10.0 / h).round() as usize;
    for _ in 0..steps {
        s = dynamics::rk4_step(p, &s, 0.0, h);
        max_de = max_de.max(((dynamics::energy_j(p, &s) - e0) / e0).abs());
        max_dp = max_dp.max((dynamics::horizontal_momentum(p, &s) / p0_scale).abs());
    }
    (max_de, max_dp)
}

#[test]
fn free_swing_conserves_energy_and_horizontal_momentum() {
    // Inertia included, so the general equations are what is tested.
    let p = PlantParams { inertia_com_kg_m2: 1.0e-3, ..Rig::seed().plant().frictionless() };
    let (de, dp) = free_swing(&p, 1e-4);
    assert!(de < 1e-9, "relative energy drift {de:e}");
    assert!(dp < 1e-9, "relative momentum drift {dp:e}");
    // The check is sharp enough to see a coarse step fail it.
    let (de_coarse, _) = free_swing(&p, 2e-2);
    assert!(de_coarse > 1e-9, "a 20 ms RK4 step should drift: {de_coarse:e}");
}

#[test]
fn point_mass_limit_equals_the_closed_forms() {
    let p = PlantParams { inertia_com_kg_m2: 0.0, ..Rig::seed().plant().frictionless() };
    let (m1, m2, l, g) = (p.cart_mass_kg, p.pendulum_mass_kg, p.com_distance_m, p.gravity_m_s2);
    for &(theta, theta_dot, force) in &[(0.3, -1.2, 0.7), (2.5, 4.0, -3.0), (-1.0, 0.5, 0.0), (3.1, -7.0, 10.0)] {
        let s = State { theta_rad: theta, theta_dot_rad_s: theta_dot, x_m: 0.1, x_dot_m_s: -0.4 };
        let (theta_dd, x_dd) = dynamics::accelerations(&p, &s, force);
        // The seed's ẍ with its missing g restored.
        let t2 = 2.0 * theta;
        let x_dd_seed = (2.0 * force + m2 * g * t2.sin() - 2.0 * m2 * l * theta_dot * theta_dot * theta.sin())
            / (2.0 * m1 + m2 - m2 * t2.cos());
        // The point-mass pendulum's own equation: l·θ̈ = g·sinθ + ẍ·cosθ.
        let theta_dd_seed = (g * theta.sin() + x_dd_seed * theta.cos()) / l;
        assert!((x_dd - x_dd_seed).abs() < 1e-12 * x_dd_seed.abs().max(1.0), "ẍ {x_dd} vs {x_dd_seed}");
        assert!((theta_dd - theta_dd_seed).abs() < 1e-12 * theta_dd_seed.abs().max(1.0), "θ̈ {theta_dd} vs {theta_dd_seed}");
    }
}

#[test]
fn below_the_coulomb_level_the_cart_stays_put() {
    let p = PlantParams { pendulum_mass_kg: 1e-6, ..Rig::seed().plant() };
    let fc = p.cart_coulomb_n;
    assert!(fc > 0.0);
    let mut s = State { theta_rad: 0.0, ..State::default() };
    for _ in 0..1000 {
        s = dynamics::rk4_step(&p, &s, 0.9 * fc, 1e-3);
    }
    assert_eq!(s.x_m, 0.0, "a force below the dry friction level must not move the cart");
    for _ in 0..1000 {
        s = dynamics::rk4_step(&p, &s, 1.5 * fc, 1e-3);
    }
    assert!(s.x_m > 1e-3, "above it the cart slides: x = {}", s.x_m);
}
