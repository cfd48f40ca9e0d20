//! x2 quadrature decoding and counts → units.

use controllers::encoder::{
    counts_to_m, counts_to_rad, quadrature_x2_step, rad_per_count, shift_zero_half_turn, QuadratureX2Decoder,
};
use controllers::EncoderConfig;
use std::f32::consts::PI;

const PLUS: EncoderConfig = EncoderConfig { counts_per_rev: 1024, sign: 1 };
const MINUS: EncoderConfig = EncoderConfig { counts_per_rev: 1024, sign: -1 };

/// Levels (A, B) of a quadrature encoder at phase step `k` (A leads B).
fn levels(k: i32) -> (bool, bool) {
    match k.rem_euclid(4) {
        0 => (false, false),
        1 => (true, false),
        2 => (true, true),
        _ => (false, true),
    }
}

#[test]
fn step_direction_table() {
    // A rising with B low, A falling with B high: forward.
    assert_eq!(quadrature_x2_step(true, false), 1);
    assert_eq!(quadrature_x2_step(false, true), 1);
    // A rising with B high, A falling with B low: reverse.
    assert_eq!(quadrature_x2_step(true, true), -1);
    assert_eq!(quadrature_x2_step(false, false), -1);
}

#[test]
fn one_revolution_of_512_pulses_is_1024_counts() {
    let mut decoder = QuadratureX2Decoder::new(false);
    // 512 pulses = 2048 quadrature states; only the A edges count.
    for k in 1..=2048 {
        let (a, b) = levels(k);
        decoder.update(a, b);
    }
    assert_eq!(decoder.counts, 1024);
    for k in (0..2048).rev() {
        let (a, b) = levels(k);
        decoder.update(a, b);
    }
    assert_eq!(decoder.counts, 0);
    // B edges alone never count.
    decoder.update(false, true);
    decoder.update(false, false);
    assert_eq!(decoder.counts, 0);
}

#[test]
fn counts_to_units() {
    assert_eq!(counts_to_rad(512, 0, &PLUS), PI);
    assert_eq!(counts_to_rad(0, 512, &MINUS), PI);
    assert_eq!(counts_to_rad(128, 0, &PLUS), core::f32::consts::FRAC_PI_4);
    assert!((rad_per_count(&PLUS) - 0.006_135_923).abs() < 1e-9);
    // One count of cart travel ≈ 59.2 µm.
    let m = counts_to_m(1, 0, 0.0, &PLUS, 0.00965);
    assert!((m - 5.921e-5).abs() < 1e-8, "{m}");
    // Offset: the zero count sits at +half-travel.
    assert_eq!(counts_to_m(100, 100, 0.4625, &PLUS, 0.00965), 0.4625);
    let x = counts_to_m(0, 1024, 0.4625, &PLUS, 0.00965);
    assert!((x - (0.4625 - 0.00965 * 2.0 * PI)).abs() < 1e-6);
    // A counter that wrapped still gives the short difference.
    assert_eq!(counts_to_rad(i32::MIN, i32::MAX, &PLUS), rad_per_count(&PLUS));
}

#[test]
fn half_turn_shift_makes_upright_zero_with_the_sign_kept() {
    for encoder in [PLUS, MINUS] {
        let hanging_zero = 37;
        let sign = encoder.sign as i32;
        // Lifted to θ_h = +(π − 10 counts): upright reads −10 counts.
        let counts = hanging_zero + sign * (512 - 10);
        let zero = shift_zero_half_turn(counts, hanging_zero, &encoder);
        assert_eq!(counts_to_rad(counts, zero, &encoder), -10.0 * rad_per_count(&encoder));
        // Lifted the other way to θ_h = −(π − 7 counts): upright reads +7.
        let counts = hanging_zero - sign * (512 - 7);
        let zero = shift_zero_half_turn(counts, hanging_zero, &encoder);
        assert_eq!(counts_to_rad(counts, zero, &encoder), 7.0 * rad_per_count(&encoder));
    }
}
