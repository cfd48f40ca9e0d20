//! The bit-pattern float tests give exactly the IEEE comparison results, and
//! the bit-pattern saturations match the float formulas they replaced.

use controllers::actuator::{effective_duty_cap, force_to_duty, ActuatorScales};
use controllers::fbits::{abs_bits, abs_le, is_finite, is_nan, is_negative};
use controllers::lqr::saturate_force_n;
use proptest::prelude::*;

const SPECIALS: [f32; 14] = [
    0.0,
    -0.0,
    1.0,
    -1.0,
    f32::MIN_POSITIVE,
    -f32::MIN_POSITIVE,
    1e-45,
    -1e-45,
    f32::MAX,
    f32::MIN,
    f32::INFINITY,
    f32::NEG_INFINITY,
    f32::NAN,
    0.3625,
];

fn values() -> impl Strategy<Value = f32> {
    prop_oneof![any::<u32>().prop_map(f32::from_bits), proptest::sample::select(SPECIALS.to_vec()), -30.0f32..30.0]
}

/// The float formula saturate_force_n had before it moved to the bits.
fn saturate_by_floats(force_n: f32, limit_n: f32) -> f32 {
    if force_n.is_nan() || limit_n.is_nan() || limit_n < 0.0 {
        return 0.0;
    }
    if force_n > limit_n {
        limit_n
    } else if force_n < -limit_n {
        -limit_n
    } else {
        force_n
    }
}

fn check(x: f32, limit: f32) {
    assert_eq!(is_nan(x), x.is_nan(), "{x:?}");
    assert_eq!(is_finite(x), x.is_finite(), "{x:?}");
    assert_eq!(is_negative(x), x < 0.0, "{x:?}");
    assert_eq!(abs_bits(x), x.abs().to_bits(), "{x:?}");
    assert_eq!(abs_le(x, limit), libm::fabsf(x) <= limit, "{x:?} {limit:?}");
    assert_eq!(saturate_force_n(x, limit).to_bits(), saturate_by_floats(x, limit).to_bits(), "{x:?} {limit:?}");
}

#[test]
fn specials_against_ieee() {
    for x in SPECIALS {
        for limit in SPECIALS {
            check(x, limit);
        }
    }
}

/// The float clamp and `as` truncation force_to_duty had, on a given
/// pre-truncation duty.
fn clamp_by_floats(duty: f32, cap: f32) -> i16 {
    if !duty.is_finite() {
        return 0;
    }
    let clamped = if duty > cap {
        cap
    } else if duty < -cap {
        -cap
    } else {
        duty
    };
    clamped as i16
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4096))]

    #[test]
    fn random_against_ieee(x in values(), limit in values()) {
        check(x, limit);
    }

    #[test]
    fn duty_clamp_matches_the_float_clamp(force in values(), x_dot in values()) {
        let config = controllers::fixtures::seed_config();
        let scales = ActuatorScales::new(&config);
        let duty = force * scales.duty_per_n - x_dot * scales.duty_per_m_s;
        let cap = effective_duty_cap(&config) as f32;
        prop_assert_eq!(force_to_duty(force, x_dot, &config), clamp_by_floats(duty, cap));
    }
}
