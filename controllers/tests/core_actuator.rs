//! Force → duty inverse and the LQR law.

use controllers::actuator::{clamp_duty, duty_to_volts, force_to_duty, force_to_volts};
use controllers::lqr::{lqr_force_n, lqr_force_raw_n, saturate_force_n};
use controllers::{ControllerConfig, Gains, StateEstimate};
use proptest::prelude::*;

const SEED: ControllerConfig = controllers::fixtures::seed_config();

/// The seed formula written out in f64: V = (F/m1 − d·ẋ)/c, duty = V/24·255.
fn hand_duty_f64(force_n: f64, x_dot_m_s: f64) -> f64 {
    let volts = (force_n / 0.103 - (-33.0202) * x_dot_m_s) / 6.50454;
    volts / 24.0 * 255.0
}

#[test]
fn inverse_matches_the_hand_formula() {
    // (force, velocity, duty by hand: truncated toward zero)
    let cases = [
        (0.0, 0.0, 0),
        (1.0, 0.0, 15),    // 15.859 → 15
        (-1.0, 0.0, -15),  // −15.859 → −15 (toward zero, not −16)
        (0.5, 0.1, 13),    // 13.323 → 13
        (-0.5, -0.1, -13),
        (0.0, 0.3, 16),    // 16.181 → 16
        (0.2, -0.05, 0),   // 0.475 → 0: the back-EMF term nearly cancels F
        (-0.06, 0.0, 0),   // −0.952 → 0: inside the ±0.063 N dead band
        (0.07, 0.0, 1),    // 1.110 → 1
        (10.0, 0.0, 100),  // 158.6 → cap
        (-10.0, 0.0, -100),
    ];
    for (force_n, x_dot_m_s, expected) in cases {
        let duty = force_to_duty(force_n, x_dot_m_s, &SEED);
        assert_eq!(duty, expected, "F = {force_n} N, ẋ = {x_dot_m_s} m/s");
        let hand = hand_duty_f64(force_n as f64, x_dot_m_s as f64);
        let hand_int = hand.trunc().clamp(-100.0, 100.0) as i16;
        assert_eq!(duty, hand_int, "F = {force_n} N, ẋ = {x_dot_m_s} m/s, hand {hand}");
    }
}

#[test]
fn voltage_inverse_reproduces_the_requested_acceleration() {
    // Plugging V back into ẍ = c·V + d·ẋ must give F/m1.
    let (force_n, x_dot_m_s) = (0.8f32, 0.2f32);
    let volts = force_to_volts(force_n, x_dot_m_s, &SEED);
    let accel = SEED.actuator_c_m_s2_per_v * volts + SEED.actuator_d_per_s * x_dot_m_s;
    assert!((accel - force_n / SEED.cart_mass_kg).abs() < 1e-4);
    assert!((duty_to_volts(255, &SEED) - 24.0).abs() < 1e-6);
    assert!((duty_to_volts(-100, &SEED) + 9.411765).abs() < 1e-5);
}

#[test]
fn non_finite_inputs_give_zero_duty() {
    for (f, v) in [
        (f32::NAN, 0.0),
        (0.0, f32::NAN),
        (f32::INFINITY, 0.0),
        (f32::NEG_INFINITY, 0.0),
        (0.0, f32::INFINITY),
        (f32::INFINITY, f32::INFINITY),
    ] {
        assert_eq!(force_to_duty(f, v, &SEED), 0, "F {f} v {v}");
    }
}

#[test]
fn cap_never_above_pwm_max() {
    let mut config = SEED;
    config.duty_cap = 400;
    assert_eq!(force_to_duty(1e9, 0.0, &config), 255);
    assert_eq!(clamp_duty(i16::MIN, &config), -255);
    config.duty_cap = -3;
    assert_eq!(force_to_duty(1e9, 0.0, &config), 0);
}

fn any_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        any::<f32>(),
        -50.0f32..50.0,
        Just(f32::NAN),
        Just(f32::INFINITY),
        Just(f32::NEG_INFINITY),
        Just(f32::MAX),
        Just(f32::MIN),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4000))]

    #[test]
    fn duty_never_exceeds_the_cap(force_n in any_f32(), x_dot_m_s in any_f32()) {
        let duty = force_to_duty(force_n, x_dot_m_s, &SEED);
        prop_assert!((-100..=100).contains(&duty), "duty {}", duty);
        if !force_n.is_finite() || !x_dot_m_s.is_finite() {
            // A non-finite input makes V non-finite (or NaN): always 0.
            prop_assert_eq!(duty, 0);
        }
    }

    #[test]
    fn duty_is_the_truncated_hand_value(force_n in -8.0f32..8.0, x_dot_m_s in -0.5f32..0.5) {
        let duty = force_to_duty(force_n, x_dot_m_s, &SEED) as f64;
        let hand = hand_duty_f64(force_n as f64, x_dot_m_s as f64).clamp(-100.0, 100.0);
        // f32 vs f64 rounding may move a value sitting on an integer by one.
        prop_assert!((duty - hand.trunc()).abs() <= 1.0);
        prop_assert!(duty.abs() <= hand.abs() + 1e-3, "truncation is toward zero");
    }

    #[test]
    fn lqr_force_respects_its_limit(
        theta in any_f32(), theta_dot in any_f32(), x in any_f32(), x_dot in any_f32()
    ) {
        let state = StateEstimate { theta_rad: theta, theta_dot_rad_s: theta_dot, x_m: x, x_dot_m_s: x_dot };
        let force = lqr_force_n(&SEED.gains, &state, SEED.force_limit_n);
        prop_assert!(force.is_finite());
        prop_assert!(force.abs() <= SEED.force_limit_n);
    }
}

#[test]
fn lqr_law_sign_and_value() {
    let gains = Gains { k: [9.35777, 2.05238, -0.968795, -1.56884], x_ref_m: 0.05 };
    let state = StateEstimate { theta_rad: 0.1, theta_dot_rad_s: -0.2, x_m: 0.15, x_dot_m_s: 0.3 };
    let expected = -(9.35777 * 0.1 + 2.05238 * -0.2 + -0.968795 * (0.15 - 0.05) + -1.56884 * 0.3);
    assert!((lqr_force_raw_n(&gains, &state) - expected).abs() < 1e-6);
    // θ > 0 (bob toward −x) must push the cart toward −x to get under it.
    let lean = StateEstimate { theta_rad: 0.05, ..StateEstimate::default() };
    assert!(lqr_force_n(&SEED.gains, &lean, 20.0) < 0.0);
    assert_eq!(saturate_force_n(25.0, 20.0), 20.0);
    assert_eq!(saturate_force_n(-25.0, 20.0), -20.0);
    assert_eq!(saturate_force_n(f32::NAN, 20.0), 0.0);
    assert_eq!(saturate_force_n(3.0, 20.0), 3.0);
}
