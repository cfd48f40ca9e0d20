//! Encoders (x2 decoding, power-on offset, sign, noise) and the limit switch
//! (parry2d query, closing point, hysteresis).

use std::f64::consts::{PI, TAU};

use model::{Rig, State};
use twin::rng::Rng;
use twin::sensors::{Encoder, EncoderNoise, LimitSwitch, Quantisation, SensorMode, SensorNoise, Sensors};

const Q: f64 = TAU / 1024.0;

fn at(theta_rad: f64, x_m: f64) -> State {
    State { theta_rad, theta_dot_rad_s: 0.0, x_m, x_dot_m_s: 0.0 }
}

#[test]
fn the_encoder_counts_edges_of_the_x2_decoding_from_power_on() {
    let mut e = Encoder::new(0.0, 1024, true);
    assert!((e.rad_per_count() - 6.135923e-3).abs() < 1e-9);
    for k in [-700i64, -3, -1, 0, 1, 2, 511, 512, 1023, 1024, 5000] {
        let mid = (k as f64 + 0.5) * Q;
        assert_eq!(e.counts(mid) as i64, k, "mid-count {k}");
        // Edges at exact multiples of the count: just past one counts it.
        let edge = k as f64 * Q;
        assert_eq!(e.counts(edge + 1e-9) as i64, k);
        assert_eq!(e.counts(edge - 1e-9) as i64, k - 1);
    }
    // The counter starts at 0 wherever the shaft is at power-on; the edges
    // stay fixed to the disc.
    let start = 0.3;
    let mut e = Encoder::new(start, 1024, true);
    assert_eq!(e.counts(start), 0);
    let k0 = (start / Q).floor();
    for a in [start + 0.5 * Q, start + 3.7 * Q, start - 0.2 * Q, start - 10.0 * Q, 0.0, -1.0, 2.0] {
        assert_eq!(e.counts(a) as f64, (a / Q).floor() - k0, "angle {a}");
    }
    // Reversed sign: the same edges, counted downward.
    let mut r = Encoder::new(start, 1024, false);
    let mut f = Encoder::new(start, 1024, true);
    for a in [start + 3.7 * Q, start - 10.2 * Q, -2.0] {
        assert_eq!(r.counts(a), -f.counts(a));
    }
    // Full turns are whole multiples of counts_per_rev.
    let mut e = Encoder::new(0.123, 1024, true);
    assert_eq!(e.counts(0.123 + 3.0 * TAU) , 3 * 1024);
}

#[test]
fn the_ideal_quantisation_is_the_nearest_count_to_the_displacement() {
    let start = 0.3;
    let mut e = Encoder::with_quantisation(start, 1024, true, Quantisation::Nearest);
    let mut worst: f64 = 0.0;
    for i in 0..2000 {
        let a = start - 1.0 + i as f64 * 0.001_03;
        let err = e.counts(a) as f64 * Q - (a - start);
        worst = worst.max(err.abs());
    }
    assert!(worst <= 0.5 * Q + 1e-12, "{worst}");
    assert!(worst > 0.45 * Q);
    // The seed's edges, by contrast, read up to one count low going upward.
    let mut e = Encoder::new(0.0, 1024, true);
    let errs: Vec<f64> = (0..2000).map(|i| { let a = i as f64 * 0.001_03; e.counts(a) as f64 * Q - a }).collect();
    assert!(errs.iter().all(|d| *d <= 1e-12 && *d > -Q - 1e-12));
    let mean = errs.iter().sum::<f64>() / errs.len() as f64;
    assert!((mean + 0.5 * Q).abs() < 0.05 * Q, "mean error {mean}, expected −q/2");
}

#[test]
fn encoder_noise_is_off_by_default_seeded_and_behaves_as_documented() {
    let sweep: Vec<f64> = (0..3000).map(|i| i as f64 * 0.37 * Q).collect();
    let clean: Vec<i32> = { let mut e = Encoder::new(0.0, 1024, true); sweep.iter().map(|a| e.counts(*a)).collect() };
    let none = Encoder::new(0.0, 1024, true).with_noise(EncoderNoise::NONE, Rng::new(1));
    let with_none: Vec<i32> = { let mut e = none; sweep.iter().map(|a| e.counts(*a)).collect() };
    assert_eq!(clean, with_none);

    // Jitter: the same seed gives the same counts; the errors stay near the
    // clean ones (σ = a quarter count: a few counts at most).
    let jitter = EncoderNoise { angle_jitter_rad: 0.25 * Q, missed_count_probability: 0.0 };
    let run = |seed| { let mut e = Encoder::new(0.0, 1024, true).with_noise(jitter, Rng::new(seed)); sweep.iter().map(|a| e.counts(*a)).collect::<Vec<i32>>() };
    let a = run(11);
    assert_eq!(a, run(11));
    assert_ne!(a, run(12));
    assert_ne!(a, clean);
    assert!(a.iter().zip(&clean).all(|(n, c)| (n - c).abs() <= 2));
    let differing = a.iter().zip(&clean).filter(|(n, c)| n != c).count();
    assert!(differing > 300 && differing < 1500, "{differing} of 3000 readings moved by the jitter");

    // Missed counts: lost for good, about p of the edges crossed.
    let missing = EncoderNoise { angle_jitter_rad: 0.0, missed_count_probability: 0.1 };
    let mut e = Encoder::new(0.0, 1024, true).with_noise(missing, Rng::new(3));
    let mut last = 0;
    for a in &sweep {
        last = e.counts(*a);
    }
    let truth = *clean.last().unwrap();
    let missed = truth - last;
    // 1109 edges, p = 0.1: 111 ± 10.
    assert!((80..=145).contains(&missed), "missed {missed} of {truth}");
    // Back down to the start: misses on the way down cancel those on the way
    // up on average, so the counter's error is a random walk (σ ≈ √(2·111) ≈ 15).
    for a in sweep.iter().rev() {
        last = e.counts(*a);
    }
    assert!(last.abs() < 70, "{last}");
}

#[test]
fn the_seed_switch_closes_at_the_right_place_and_opens_with_hysteresis() {
    let rig = Rig::seed();
    let mut s = LimitSwitch::from_rig(&rig).unwrap();
    // position 0.4625 m, actuation travel 2 mm, hysteresis 0.5 mm.
    let close = 0.4625 - 0.002;
    assert!((s.closing_x_m() - close).abs() < 1e-15);
    assert!((s.release_x_m() - (close - 0.0005)).abs() < 1e-15);
    assert_eq!(s.side(), 1.0);

    assert!(!s.update(0.0), "never pressed at the centre");
    assert!(!s.update(close - 1e-9));
    assert!(s.update(close + 1e-9), "closes within 1e-9 m of the closing point");
    // Hysteresis: stays closed until 0.5 mm back beyond the closing point.
    assert!(s.update(close - 1e-9));
    assert!(s.update(close - 0.0003));
    assert!(s.update(close - 0.0005 + 1e-9));
    assert!(!s.update(close - 0.0005 - 1e-9), "opens 0.5 mm back");
    // Between the two points it stays open until the closing point again.
    assert!(!s.update(close - 0.0002));
    assert!(!s.update(close - 1e-9));
    assert!(s.update(close + 1e-9));
    // Fully pressed and beyond (a plant overshoot) still reads pressed.
    assert!(s.update(0.4625));
    assert!(s.update(0.49));
    assert!(!s.update(0.0));

    // A fine sweep finds exactly one closing and one opening.
    let mut s = LimitSwitch::from_rig(&rig).unwrap();
    let n = 40_000;
    let xs: Vec<f64> = (0..=n).map(|i| 0.455 + i as f64 * 1e-6 / 4.0).collect();
    let up: Vec<bool> = xs.iter().map(|x| s.update(*x)).collect();
    let first = up.iter().position(|p| *p).unwrap();
    assert!(xs[first] >= close && xs[first - 1] < close);
    assert!(up[first..].iter().all(|p| *p));
    let down: Vec<bool> = xs.iter().rev().map(|x| s.update(*x)).collect();
    let open = down.iter().position(|p| !*p).unwrap();
    let x_open = xs[n - open];
    // (The sweep's grid has a point on the release x itself, up to rounding.)
    let release = close - 0.0005;
    assert!(x_open < release + 1e-12 && xs[n - open + 1] > release - 1e-12, "{x_open}");
    assert!(xs[first] < close + 1e-6);
}

#[test]
fn the_switch_is_never_pressed_over_the_working_travel_or_at_the_far_end() {
    let mut s = LimitSwitch::from_rig(&Rig::seed()).unwrap();
    for i in 0..=9200 {
        let x = -0.4625 + i as f64 * 1e-4;
        assert!(!s.update(x), "pressed at {x}");
    }
    // Stateless query agrees.
    assert!(!s.touches_closing_region(0.46));
    assert!(s.touches_closing_region(0.461));
}

#[test]
fn a_switch_at_the_negative_end_mirrors() {
    let rig = Rig::seed();
    let shapes = rig.mechanics.geometry.cart_collision.clone();
    let mut s = LimitSwitch::new(&shapes, -0.4, 0.002, 0.001).unwrap();
    assert_eq!(s.side(), -1.0);
    assert!((s.closing_x_m() + 0.398).abs() < 1e-15);
    assert!(!s.update(-0.398 + 1e-9));
    assert!(s.update(-0.398 - 1e-9));
    assert!(s.update(-0.3975));
    assert!(!s.update(-0.3969));
    assert!(!s.update(0.4));
}

#[test]
fn sensors_read_the_mechanism_as_the_board_would() {
    let rig = Rig::seed();
    // Power-on: cart somewhere left of centre, pendulum hanging.
    let power_on = at(PI, -0.1);
    let mut s = Sensors::from_rig(&rig, &power_on, SensorMode::Encoders).unwrap();
    let r0 = s.read(&power_on);
    assert_eq!((r0.cart_counts, r0.pendulum_counts, r0.limit_switch_pressed), (0, 0, false));
    let m_per_count = s.m_per_count();
    assert!((m_per_count - 0.00965 * Q).abs() < 1e-15);
    assert!((m_per_count - 59.2e-6).abs() < 0.1e-6);

    // The cart moves +10 mm: counts = floor((x)/r/q) − floor(x0/r/q).
    let r = s.read(&at(PI, -0.09));
    let expected = (-0.09 / 0.00965 / Q).floor() - (-0.1 / 0.00965 / Q).floor();
    assert_eq!(r.cart_counts as f64, expected);
    assert!((r.cart_counts as f64 * m_per_count - 0.01).abs() < m_per_count);
    // The pendulum lifted to upright: θ goes π → 0, half a turn down.
    let r = s.read(&at(0.0, -0.09));
    assert_eq!(r.pendulum_counts, -512);
    let r = s.read(&at(0.05, -0.09));
    assert_eq!(r.pendulum_counts, -512 + 8, "0.05 rad = 8.15 counts");
    // To the switch.
    let r = s.read(&at(0.0, 0.461));
    assert!(r.limit_switch_pressed);
    let inputs: controllers::BoardInputs = r.into();
    assert!(inputs.limit_switch_pressed);
    assert_eq!(inputs.cart_counts, r.cart_counts);

    // Ideal mode: nearest counts.
    let mut s = Sensors::from_rig(&rig, &at(0.0, 0.0), SensorMode::Ideal).unwrap();
    let r = s.read(&at(0.05, 0.001));
    assert_eq!(r.pendulum_counts, 8);
    assert_eq!(r.cart_counts, (0.001 / m_per_count).round() as i32);
    assert_eq!(s.read(&at(-0.05, -0.001)).pendulum_counts, -8);

    // Noisy sensors are reproducible from the seed.
    let noise = SensorNoise { cart: EncoderNoise { angle_jitter_rad: Q, missed_count_probability: 0.0 }, pendulum: EncoderNoise { angle_jitter_rad: Q, missed_count_probability: 0.01 } };
    let readings = |seed| {
        let mut s = Sensors::from_rig(&rig, &at(0.0, 0.0), SensorMode::Encoders).unwrap().with_noise(noise, seed);
        (0..200).map(|i| s.read(&at(0.001 * i as f64, 0.0005 * i as f64))).collect::<Vec<_>>()
    };
    assert_eq!(readings(5), readings(5));
    assert_ne!(readings(5), readings(6));
}

#[test]
fn a_bare_urdf_has_no_sensors() {
    let mut rig = Rig::seed();
    rig.hardware = None;
    let e = Sensors::from_rig(&rig, &at(0.0, 0.0), SensorMode::Encoders).unwrap_err();
    assert!(e.contains("no hardware profile"), "{e}");
    assert!(LimitSwitch::from_rig(&rig).is_err());
}
