//! The DC motor chain against the identified actuator model, the exact RL
//! integration, the current limit, back-EMF braking and the ideal actuator.

use model::Rig;
use twin::actuator::{Actuator, ActuatorKind, DcMotor, DcMotorParams, IdealForce};
use twin::driver::Drive;

fn seed_params() -> DcMotorParams {
    DcMotorParams::from_profile(Rig::seed().hardware.as_ref().unwrap())
}

/// The duty that gives a terminal voltage V exactly is not an integer in
/// general, so these checks drive the chain at the duties' own voltages.
fn duty_voltage(motor: &DcMotor, duty: i16) -> f64 {
    motor.terminal_voltage_v(duty)
}

#[test]
fn without_inductance_the_motor_reproduces_the_identified_model() {
    let rig = Rig::seed();
    let model = rig.actuator_model().unwrap();
    let mut p = seed_params();
    p.inductance_h = 0.0;
    let mut motor = DcMotor::new(p);
    let m_eff = rig.mechanics.cart_mass_kg + motor.reflected_inertia_kg();
    assert!((motor.reflected_inertia_kg() - model.reflected_inertia_kg).abs() < 1e-15);
    // J G²/r² = 1e-7 · 25 / 0.00965² = 0.026846 kg.
    assert!((motor.reflected_inertia_kg() - 0.026846358).abs() < 1e-8, "{}", motor.reflected_inertia_kg());

    let mut checked = 0;
    for duty in [-255i16, -100, -37, -1, 0, 1, 10, 60, 100, 255] {
        for x_dot in [-1.2, -0.3, 0.0, 0.05, 0.7, 2.0] {
            let v = duty_voltage(&motor, duty);
            let out = motor.step(duty, x_dot, 0.002);
            let accel = out.force_n / m_eff;
            let expected = model.c_m_s2_per_v * v + model.d_per_s * x_dot;
            let scale = expected.abs().max(model.c_m_s2_per_v * 0.01);
            assert!(((accel - expected) / scale).abs() < 1e-6, "duty {duty}, ẋ {x_dot}: {accel} vs {expected}");
            assert_eq!(out.voltage_v, v);
            checked += 1;
        }
    }
    assert_eq!(checked, 60);

    // And the motor constants of rig.toml give the builder's identified
    // c = 6.50454 m/s²/V, d = −33.0202 1/s to the 6 digits they carry.
    assert!((model.c_m_s2_per_v / 6.50454 - 1.0).abs() < 1e-6, "{}", model.c_m_s2_per_v);
    assert!((model.d_per_s / -33.0202 - 1.0).abs() < 1e-6, "{}", model.d_per_s);
}

#[test]
fn the_driver_maps_duty_to_the_average_voltage_and_saturates_at_the_supply() {
    let mut p = seed_params();
    let motor = DcMotor::new(p);
    assert_eq!(motor.terminal_voltage_v(0), 0.0);
    assert!((motor.terminal_voltage_v(100) - 100.0 / 255.0 * 24.0).abs() < 1e-12);
    assert!((motor.terminal_voltage_v(-100) + 100.0 / 255.0 * 24.0).abs() < 1e-12);
    assert_eq!(motor.terminal_voltage_v(255), 24.0);
    assert_eq!(motor.terminal_voltage_v(1000), 24.0, "the hardware cannot exceed 100 % duty");
    assert_eq!(motor.terminal_voltage_v(-1000), -24.0);
    // A driver drop shrinks the magnitude but never reverses the sign.
    p.driver_drop_v = 0.5;
    let motor = DcMotor::new(p);
    assert!((motor.terminal_voltage_v(100) - (100.0 / 255.0 * 24.0 - 0.5)).abs() < 1e-12);
    assert!((motor.terminal_voltage_v(-100) + (100.0 / 255.0 * 24.0 - 0.5)).abs() < 1e-12);
    assert_eq!(motor.terminal_voltage_v(5), 0.0, "5/255·24 = 0.47 V < 0.5 V drop");
}

#[test]
fn with_inductance_the_current_converges_to_the_algebraic_value() {
    let p = seed_params();
    let tau = p.electrical_time_constant_s();
    assert!((tau - 4.99e-5).abs() < 1e-7, "L/R = {tau}");
    let mut algebraic = p;
    algebraic.inductance_h = 0.0;
    for (duty, x_dot) in [(100i16, 0.0), (-60, 0.4), (30, -0.8), (0, 1.0)] {
        let i_alg = DcMotor::new(algebraic).step(duty, x_dot, 1e-3).current_a;
        let mut motor = DcMotor::new(p);
        // 2 ms in steps of 10 µs: 40 time constants.
        let mut last = 0.0;
        for _ in 0..200 {
            last = motor.step(duty, x_dot, 1e-5).current_a;
        }
        assert!((last - i_alg).abs() <= 1e-12 * i_alg.abs().max(1.0), "duty {duty}: {last} vs {i_alg}");
        // One big step lands there too (exact solution, no overshoot).
        let mut motor = DcMotor::new(p);
        let big = motor.step(duty, x_dot, 2e-3).current_a;
        assert!((big - i_alg).abs() <= 1e-12 * i_alg.abs().max(1.0));
    }
}

#[test]
fn the_exact_integration_matches_the_exponential_and_is_stable_for_any_step() {
    let p = seed_params();
    let tau = p.electrical_time_constant_s();
    let motor0 = DcMotor::new(p);
    let v = motor0.terminal_voltage_v(100);
    let i_inf = v / p.resistance_ohm;
    // From rest, at stand-still: i(t) = i∞ (1 − e^(−t/τ)), whatever the split into steps.
    for &h in &[1e-7, 1e-6, 2.5e-5, 5e-5, 1e-4, 1e-3, 0.1, 10.0] {
        let mut motor = DcMotor::new(p);
        let mut t = 0.0;
        for _ in 0..7 {
            let out = motor.step(100, 0.0, h);
            t += h;
            let exact = i_inf * (1.0 - (-t / tau).exp());
            assert!((out.current_a - exact).abs() <= 1e-9 * i_inf, "h {h}, t {t}: {} vs {exact}", out.current_a);
            assert!(out.current_a.is_finite() && out.current_a <= i_inf * (1.0 + 1e-12), "monotone, no overshoot");
            // The force is from the step's mean current: between the end
            // points, and the impulse is exact.
            let mean_exact = i_inf * (1.0 - tau / h * ((-(t - h) / tau).exp() - (-t / tau).exp()));
            let f_exact = motor.force_for_current_n(mean_exact);
            assert!((out.force_n - f_exact).abs() <= 1e-9 * motor.force_for_current_n(i_inf), "h {h}: {} vs {f_exact}", out.force_n);
        }
    }
    // Explicit Euler at h = 4τ would oscillate and diverge (|1 − h/τ| = 3);
    // the exact step stays bounded for absurd steps and alternating drive.
    let mut motor = DcMotor::new(p);
    for k in 0..1000 {
        let duty = if k % 2 == 0 { 255 } else { -255 };
        let out = motor.step(duty, 0.3, 4.0 * tau);
        assert!(out.current_a.abs() <= 24.0 / p.resistance_ohm + 1e-9 + 0.3 * 5.0 / 0.00965 * p.back_emf_v_s_rad / p.resistance_ohm);
    }
}

#[test]
fn the_current_limit_clamps_current_and_force() {
    let mut p = seed_params();
    p.current_limit_a = 0.5;
    // Algebraic: stall current at duty 100 would be 9.41 V / 6.01 Ω = 1.57 A.
    let mut lp = p;
    lp.inductance_h = 0.0;
    let mut motor = DcMotor::new(lp);
    let out = motor.step(100, 0.0, 0.002);
    assert!((out.current_a - 0.5).abs() < 1e-15);
    assert!((out.force_n - motor.force_for_current_n(0.5)).abs() < 1e-12);
    let out = motor.step(-255, 0.5, 0.002);
    assert!((out.current_a + 0.5).abs() < 1e-15);
    // Inside the limit nothing changes: duty 10 at rest is 0.157 A.
    let out = motor.step(10, 0.0, 0.002);
    assert!((out.current_a - 10.0 / 255.0 * 24.0 / p.resistance_ohm).abs() < 1e-12);
    // Braking from speed is limited too.
    let out = motor.step(0, 2.0, 0.002);
    assert!((out.current_a + 0.5).abs() < 1e-15);

    // With inductance: the current rises exponentially to the limit and is
    // held there; the mean over the step accounts for the crossing exactly.
    let tau = p.electrical_time_constant_s();
    let mut motor = DcMotor::new(p);
    let i_inf = motor.terminal_voltage_v(100) / p.resistance_ohm;
    let h = 1e-4;
    let out = motor.step(100, 0.0, h);
    assert!((out.current_a - 0.5).abs() < 1e-15);
    let t_star = -tau * (1.0 - 0.5 / i_inf).ln();
    let integral = i_inf * t_star - i_inf * tau * (1.0 - (-t_star / tau).exp()) + 0.5 * (h - t_star);
    let expected = motor.force_for_current_n(integral / h);
    assert!((out.force_n - expected).abs() < 1e-9, "{} vs {expected}", out.force_n);
    assert!(out.force_n < motor.force_for_current_n(0.5));
    for _ in 0..100 {
        let out = motor.step(100, 0.0, 1e-3);
        assert!(out.current_a.abs() <= 0.5 + 1e-15);
        assert!((out.force_n - motor.force_for_current_n(0.5)).abs() < 1e-12);
    }
    // Reversing: it leaves +0.5 toward the negative steady state and is caught at −0.5.
    let out = motor.step(-100, 0.0, 1e-3);
    assert!((out.current_a + 0.5).abs() < 1e-15);
    assert!(out.force_n > motor.force_for_current_n(-0.5) && out.force_n < 0.0);
}

#[test]
fn duty_zero_at_speed_brakes_through_the_back_emf() {
    let rig = Rig::seed();
    let model = rig.actuator_model().unwrap();
    let p = seed_params();
    let mut motor = DcMotor::new(p);
    let m_eff = rig.mechanics.cart_mass_kg + motor.reflected_inertia_kg();
    for x_dot in [0.5, -0.5, 1.0] {
        // Settle the current (≫ L/R), then read the braking force.
        motor.step(0, x_dot, 0.01);
        let out = motor.step(0, x_dot, 0.002);
        assert_eq!(out.voltage_v, 0.0);
        assert!(out.force_n * x_dot < 0.0, "braking opposes the motion: F {} at ẋ {x_dot}", out.force_n);
        let expected = m_eff * model.d_per_s * x_dot;
        assert!((out.force_n / expected - 1.0).abs() < 1e-9, "{} vs {expected}", out.force_n);
        // −i = Ke·ω/R: the shorted motor is a generator into its resistance.
        let omega = motor.motor_speed_rad_s(x_dot);
        assert!((out.current_a + p.back_emf_v_s_rad * omega / p.resistance_ohm).abs() < 1e-12);
    }
    // At rest, duty 0 gives nothing.
    let out = DcMotor::new(p).step(0, 0.0, 0.002);
    assert_eq!(out.force_n, 0.0);
    assert_eq!(out.current_a, 0.0);
}

#[test]
fn the_ideal_actuator_passes_the_force_through_within_the_effort_limit() {
    let rig = Rig::seed();
    let mut ideal = IdealForce::from_rig(&rig);
    assert_eq!(ideal.effort_limit_n, Some(16.079));
    for f in [-3.0, -0.01, 0.0, 0.5, 6.3, 16.079] {
        let out = ideal.step(f);
        assert_eq!(out.force_n, f);
        assert_eq!(out.current_a, 0.0);
    }
    assert_eq!(ideal.step(40.0).force_n, 16.079);
    assert_eq!(ideal.step(-40.0).force_n, -16.079);
    assert_eq!(ideal.step(f64::NAN).force_n, 0.0);
    let mut unlimited = IdealForce { effort_limit_n: None };
    assert_eq!(unlimited.step(1e4).force_n, 1e4);

    // Through the enum: each kind reads its own field of the drive.
    let mut a = Actuator::from_rig(&rig, ActuatorKind::IdealForce).unwrap();
    assert_eq!(a.reflected_inertia_kg(), 0.0);
    let out = a.step(Drive { duty: 100, force_n: -1.25 }, 0.3, 0.002);
    assert_eq!(out.force_n, -1.25);
    let mut m = Actuator::from_rig(&rig, ActuatorKind::DcMotor).unwrap();
    assert_eq!(m.kind(), ActuatorKind::DcMotor);
    let out = m.step(Drive { duty: 100, force_n: -1.25 }, 0.0, 0.002);
    assert!(out.force_n > 0.0, "the motor follows the duty, not the force");
    assert!(m.reflected_inertia_kg() > 0.02);
}

#[test]
fn a_bare_urdf_has_no_motor() {
    let mut rig = Rig::seed();
    rig.hardware = None;
    let e = DcMotor::from_rig(&rig).unwrap_err();
    assert!(e.contains("no hardware profile") && e.contains("seed"), "{e}");
    assert!(Actuator::from_rig(&rig, ActuatorKind::IdealForce).is_ok());
}
