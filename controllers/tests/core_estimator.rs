//! Velocity estimators on synthetic quantised encoder data.
//!
//! Signal: θ(t) = 0.2 rad · sin(2π·1 Hz·t), quantised at 1024 counts/rev
//! (q = 6.136 mrad, with the count edges offset by 0.3 q from zero), sampled
//! every 2 ms for 5 s; the first 0.5 s are skipped. Measured (host, f32):
//!
//! | estimator                       | RMS error | phase lag       | noise (RMS off the 1 Hz fit) |
//! |---------------------------------|-----------|-----------------|------------------------------|
//! | seed backward difference (10)   | 0.150 rad/s | 0.0566 rad (9.0 ms) | 0.141 rad/s |
//! | α-β-γ tracking, triple pole 60 rad/s | 0.053 rad/s | 0.0081 rad (1.3 ms) | 0.045 rad/s |
//!
//! The bounds asserted below leave a margin over those figures.

use controllers::config::VelocityEstimatorKind;
use controllers::encoder::counts_to_rad;
use controllers::estimator::{
    BackwardDifference, TrackingFilter, TrackingGains, VelocityEstimator, TRACKING_SEED_BANDWIDTH_RAD_S,
};
use controllers::EncoderConfig;
use std::f64::consts::TAU;

const PERIOD_US: u32 = 2000;
const SAMPLES: u32 = 2500;
const SKIP: u32 = 250;
const AMPLITUDE_RAD: f64 = 0.2;
const FREQUENCY_HZ: f64 = 1.0;

const ENCODER: EncoderConfig = EncoderConfig { counts_per_rev: 1024, sign: 1 };

fn quantised_theta(t_s: f64) -> i32 {
    let q = TAU / 1024.0;
    let theta = AMPLITUDE_RAD * (TAU * FREQUENCY_HZ * t_s).sin();
    (theta / q + 0.3).floor() as i32
}

struct Figures {
    rms_error: f64,
    phase_lag_rad: f64,
    noise_rms: f64,
}

/// Runs an estimator over the signal, starting the clock at `t0_us`, and
/// returns its figures plus the raw outputs (for bit comparisons).
fn run(estimator: &mut VelocityEstimator, t0_us: u32) -> (Figures, Vec<f32>) {
    let mut outputs = Vec::new();
    let mut kept = Vec::new();
    for i in 0..SAMPLES {
        let t_s = i as f64 * PERIOD_US as f64 * 1e-6;
        let now_us = t0_us.wrapping_add(i * PERIOD_US);
        let theta = counts_to_rad(quantised_theta(t_s), 0, &ENCODER);
        let v = if i == 0 {
            estimator.refill(theta, now_us);
            estimator.velocity()
        } else {
            estimator.update(theta, now_us)
        };
        outputs.push(v);
        if i >= SKIP {
            let true_v = AMPLITUDE_RAD * TAU * FREQUENCY_HZ * (TAU * FREQUENCY_HZ * t_s).cos();
            kept.push((t_s, v as f64, true_v));
        }
    }
    let n = kept.len() as f64;
    let rms_error = (kept.iter().map(|(_, v, tv)| (v - tv).powi(2)).sum::<f64>() / n).sqrt();
    // Least-squares fit v ≈ a·cos + b·sin: the phase of (a, b) against the
    // true cos is the lag, what is left over is the noise.
    let (mut vc, mut vs, mut cc, mut ss) = (0.0, 0.0, 0.0, 0.0);
    for &(t, v, _) in &kept {
        let (s, c) = (TAU * FREQUENCY_HZ * t).sin_cos();
        vc += v * c;
        vs += v * s;
        cc += c * c;
        ss += s * s;
    }
    let (a, b) = (vc / cc, vs / ss);
    let noise_rms = (kept
        .iter()
        .map(|&(t, v, _)| {
            let (s, c) = (TAU * FREQUENCY_HZ * t).sin_cos();
            (v - a * c - b * s).powi(2)
        })
        .sum::<f64>()
        / n)
        .sqrt();
    let phase_lag_rad = (-b).atan2(a).abs();
    (Figures { rms_error, phase_lag_rad, noise_rms }, outputs)
}

fn seed_estimator() -> VelocityEstimator {
    VelocityEstimator::new(controllers::fixtures::seed_config().velocity_estimator)
}

fn tracking_estimator() -> VelocityEstimator {
    VelocityEstimator::new(controllers::fixtures::seed_config_with_tracking().velocity_estimator)
}

#[test]
fn seed_backward_difference_tracks_within_bounds() {
    let (f, _) = run(&mut seed_estimator(), 0);
    println!("backward difference: rms {:.4} lag {:.4} noise {:.4}", f.rms_error, f.phase_lag_rad, f.noise_rms);
    assert!(f.rms_error < 0.2, "rms {}", f.rms_error);
    // 9 intervals of 2 ms: half the span, 9 ms, is 0.0565 rad at 1 Hz.
    assert!((f.phase_lag_rad - 0.0565).abs() < 0.01, "lag {}", f.phase_lag_rad);
}

#[test]
fn tracking_filter_tracks_within_bounds() {
    let (f, _) = run(&mut tracking_estimator(), 0);
    println!("tracking: rms {:.4} lag {:.4} noise {:.4}", f.rms_error, f.phase_lag_rad, f.noise_rms);
    assert!(f.rms_error < 0.08, "rms {}", f.rms_error);
    assert!(f.phase_lag_rad < 0.02, "lag {}", f.phase_lag_rad);
}

#[test]
fn tracking_filter_beats_the_seed_on_noise_and_lag() {
    let (seed, _) = run(&mut seed_estimator(), 0);
    let (better, _) = run(&mut tracking_estimator(), 0);
    assert!(better.noise_rms < 0.5 * seed.noise_rms, "noise {} vs {}", better.noise_rms, seed.noise_rms);
    assert!(better.phase_lag_rad < 0.5 * seed.phase_lag_rad, "lag {} vs {}", better.phase_lag_rad, seed.phase_lag_rad);
    assert!(better.rms_error < 0.5 * seed.rms_error, "rms {} vs {}", better.rms_error, seed.rms_error);
}

#[test]
fn clock_wrap_does_not_change_any_estimate() {
    // Start 1 s before micros() wraps: the run crosses the wrap at sample 500.
    let t0_us = u32::MAX - 999_999;
    for make in [seed_estimator as fn() -> VelocityEstimator, tracking_estimator] {
        let (_, reference) = run(&mut make(), 0);
        let (_, wrapped) = run(&mut make(), t0_us);
        assert_eq!(reference.len(), wrapped.len());
        for (i, (a, b)) in reference.iter().zip(&wrapped).enumerate() {
            assert_eq!(a.to_bits(), b.to_bits(), "sample {i}: {a} vs {b}");
            assert!(a.is_finite());
        }
    }
}

#[test]
fn a_wrap_between_two_samples_gives_the_true_slope() {
    let mut bd = BackwardDifference::new();
    let t0 = u32::MAX - 5000;
    bd.refill(0.0, t0);
    let mut v = 0.0;
    for i in 1..=20u32 {
        v = bd.update(0.001 * i as f32, t0.wrapping_add(i * 2000));
    }
    // 1 mm per 2 ms = 0.5 m/s.
    assert!((v - 0.5).abs() < 1e-4, "{v}");
}

#[test]
fn constant_velocity_is_recovered() {
    for kind in [
        VelocityEstimatorKind::BackwardDifference { samples: 10 },
        VelocityEstimatorKind::Tracking(TrackingGains::SEED_2MS),
    ] {
        let mut e = VelocityEstimator::new(kind);
        e.refill(0.0, 0);
        let mut v = 0.0;
        for i in 1..=500u32 {
            v = e.update(0.25 * (i as f32 * 0.002), i * 2000);
        }
        assert!((v - 0.25).abs() < 1e-3, "{kind:?}: {v}");
    }
}

#[test]
fn refill_restarts_at_rest() {
    for kind in [
        VelocityEstimatorKind::BackwardDifference { samples: 10 },
        VelocityEstimatorKind::Tracking(TrackingGains::SEED_2MS),
    ] {
        let mut e = VelocityEstimator::new(kind);
        e.refill(0.0, 0);
        for i in 1..=50u32 {
            e.update(i as f32 * 0.01, i * 2000);
        }
        assert!(e.velocity() > 1.0);
        // A zero shift by π: after a refill the jump must not read as motion.
        e.refill(3.0, 102_000);
        assert_eq!(e.velocity(), 0.0);
        let v = e.update(3.0, 104_000);
        assert_eq!(v, 0.0, "{kind:?}");
    }
}

#[test]
fn repeated_timestamp_does_not_divide_by_zero() {
    let mut bd = BackwardDifference::new();
    bd.refill(1.0, 7);
    assert_eq!(bd.update(2.0, 7), 0.0);
    let mut tf = TrackingFilter::new(TrackingGains::SEED_2MS);
    tf.refill(1.0, 7);
    assert_eq!(tf.update(2.0, 7), 0.0);
}

#[test]
fn seed_tracking_gains_match_their_bandwidth() {
    let computed = TrackingGains::from_bandwidth(TRACKING_SEED_BANDWIDTH_RAD_S, 0.002);
    let seed = TrackingGains::SEED_2MS;
    assert!((computed.alpha - seed.alpha).abs() < 1e-6);
    assert!((computed.beta - seed.beta).abs() < 1e-6);
    assert!((computed.gamma - seed.gamma).abs() < 1e-7);
    // The filter must be stable: α, β, γ of a pole inside the unit circle.
    assert!(seed.alpha > 0.0 && seed.alpha < 1.0);
}

#[test]
fn tracking_filter_position_follows_the_signal() {
    let mut tf = TrackingFilter::new(TrackingGains::SEED_2MS);
    tf.refill(0.0, 0);
    for i in 1..=1000u32 {
        tf.update(0.1, i * 2000);
    }
    assert!((tf.position() - 0.1).abs() < 1e-5);
    assert!(tf.velocity().abs() < 1e-4);
}

#[test]
fn a_shorter_backward_difference_spans_its_own_window() {
    // x = t² sampled every 10 ms: over 2 samples the estimate is the slope
    // of the last interval, over 3 of the last two, over 10 of the last nine.
    let x = |k: u32| (k as f32 * 0.01) * (k as f32 * 0.01);
    for samples in [2u8, 3, 10] {
        let mut bd = BackwardDifference::with_samples(samples);
        bd.refill(0.0, 0);
        let mut v = 0.0;
        for k in 1..=20u32 {
            v = bd.update(x(k), k * 10_000);
        }
        let span = samples as u32 - 1;
        let expected = (x(20) - x(20 - span)) / (span as f32 * 0.01);
        assert!((v - expected).abs() < 1e-4, "{samples} samples: {v} vs {expected}");
    }
    // Out-of-range windows are held to the ring: 1 → 2, 12 → 10.
    assert_eq!(BackwardDifference::with_samples(1), BackwardDifference::with_samples(2));
    assert_eq!(BackwardDifference::with_samples(12), BackwardDifference::new());
}
