//! The margins' loop model against the controller itself: the flashed
//! `controllers::Controller`, stepped on a linear plant with a gain at the
//! motor's input (or at its force, for the force-input loop), must turn
//! unstable just past the gain edges the margins report and stay stable
//! just inside them, for the seed's law and for the balancing additions
//! (integral, dead band, Kalman filter).
//!
//! The plant here is integrated on its own (exact zero-order hold over the
//! two parts of each period the latency splits it into), and the controller
//! is the f32 code the firmware runs, so nothing of `twin::margins`'s
//! state space is shared with the check. Encoders and PWM are made fine
//! (2²² counts a turn, 128× the duty counts) so the quantisation the
//! linear model leaves out stays far below the motion.

use std::path::PathBuf;

use controllers::design::{EstimatorChoice, controller_config, gains_choice};
use controllers::{BoardInputs, Controller, ControllerConfig};
use model::Rig;
use model::linear::{Equilibrium, linearise};
use nalgebra::{DMatrix, DVector};
use twin::margins::{LoopSpec, margins};

const PERIOD_S: f64 = 0.002;

fn gains_file(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../model/rigs/seed").join(name)
}

/// The seed's controller for `file`, with fine encoders and PWM.
fn fine_config(rig: &Rig, file: &str) -> (ControllerConfig, f64) {
    fine_config_with(rig, file, EstimatorChoice::BackwardDifference)
}

fn fine_config_with(rig: &Rig, file: &str, estimator: EstimatorChoice) -> (ControllerConfig, f64) {
    let g = gains_choice::load(&gains_file(file)).unwrap();
    let mut config = controller_config(rig, g.k, PERIOD_S, estimator).unwrap();
    config.cart_encoder.counts_per_rev = 1 << 22;
    config.pendulum_encoder.counts_per_rev = 1 << 22;
    config.pwm_max *= 128;
    config.duty_cap *= 128;
    g.balance.apply(rig, PERIOD_S, &mut config).unwrap();
    let h = rig.hardware.as_ref().unwrap();
    let latency_s = g.balance.observer.as_ref().map_or(h.control.latency_s.value, |o| h.control.latency_s.value.max(o.latency_s));
    (config, latency_s)
}

/// (transition, input integral) over τ for ẋ = A·x + B·u.
fn hold(a: &DMatrix<f64>, b: &DVector<f64>, tau: f64) -> (DMatrix<f64>, DVector<f64>) {
    let mut m = DMatrix::zeros(5, 5);
    m.view_mut((0, 0), (4, 4)).copy_from(&(a * tau));
    m.view_mut((0, 4), (4, 1)).copy_from(&(b * tau));
    let e = m.exp();
    (e.view((0, 0), (4, 4)).into_owned(), e.column(4).rows(0, 4).into_owned())
}

/// The peak |θ| over the last second of 12 s of balancing, relative to the
/// start, with the plant's input scaled by `gain`: the motor's (`motor`) or
/// the controller's force applied as it is; stops early (returning the
/// ratio) once it has grown 20×.
fn growth(rig: &Rig, config: &ControllerConfig, latency_s: f64, gain: f64, motor: bool) -> f64 {
    let h = rig.hardware.as_ref().unwrap();
    let (gear, kt, ke, r_ohm, r_m) = (
        h.transmission.gear_ratio.value,
        h.motor.torque_constant_n_m_a.value,
        h.motor.back_emf_v_s_rad.value,
        h.motor.resistance_ohm.value,
        h.transmission.pulley_radius_m.value,
    );
    // The motor: F = (G·Kt/(R·r))·V − (G²·Kt·Ke/(R·r²))·ẋ, its rotor's
    // inertia on the cart.
    let mut p = rig.plant();
    if motor {
        p.cart_mass_kg += h.motor.rotor_inertia_kg_m2.value * gear * gear / (r_m * r_m);
    }
    let lin = linearise(&p, Equilibrium::Upright);
    let mut a = DMatrix::from_fn(4, 4, |r, c| lin.a[(r, c)]);
    let b = DVector::from_fn(4, |r, _| lin.b[r]);
    let drag = if motor { gear * gear * kt * ke / (r_ohm * r_m * r_m) } else { 0.0 };
    for r in 0..4 {
        a[(r, 3)] -= b[r] * drag;
    }
    let newton_per_duty = gear * kt / (r_ohm * r_m) * h.supply.voltage_v.value / f64::from(config.pwm_max);
    let (early, early_in) = hold(&a, &b, latency_s);
    let (late, late_in) = hold(&a, &b, PERIOD_S - latency_s);

    let rad_per_count = std::f64::consts::TAU / f64::from(config.pendulum_encoder.counts_per_rev);
    let m_per_count = rad_per_count * f64::from(config.pulley_radius_m);
    let mut controller = Controller::new_running(*config, 0, 0);
    // 4 mN of θ feedback: ≈ 8 duty counts at 128× the PWM's resolution,
    // and well inside a dead-band ramp (0.1 N on the seed's designs) after
    // the 20× growth that ends a run.
    let start_rad = 0.004 / f64::from(config.gains.k[0]).abs();
    let mut s = DVector::from_vec(vec![start_rad, 0.0, 0.0, 0.0]);
    let mut u_old = 0.0;
    let steps = (12.0 / PERIOD_S) as usize;
    let mut peak_last = 0.0f64;
    for k in 0..steps {
        let inputs = BoardInputs {
            cart_counts: (s[2] / m_per_count).round() as i32,
            pendulum_counts: (s[0] / rad_per_count).round() as i32,
            limit_switch_pressed: false,
        };
        let out = controller.step(inputs, (k as u64 * 2000) as u32);
        assert!(!out.mode.is_killed(), "killed at step {k}: {out:?}");
        controller.finish_step();
        let u_new = if motor { gain * newton_per_duty * f64::from(out.duty) } else { gain * f64::from(out.force_n) };
        s = &late * (&early * &s + &early_in * u_old) + &late_in * u_new;
        u_old = u_new;
        let ratio = s[0].abs() / start_rad;
        if ratio > 20.0 {
            return ratio;
        }
        if k >= steps - (1.0 / PERIOD_S) as usize {
            peak_last = peak_last.max(ratio);
        }
    }
    peak_last
}

/// Just inside each gain edge the controller settles; just outside it
/// does not: at the motor's input and, for the force-input loop, at the
/// force.
fn check_edges(file: &str) {
    check_edges_with(file, EstimatorChoice::BackwardDifference);
}

fn check_edges_with(file: &str, estimator: EstimatorChoice) {
    let rig = Rig::seed();
    let (config, latency_s) = fine_config_with(&rig, file, estimator);
    let motor_spec = LoopSpec::of_controller(&rig, &config, PERIOD_S, latency_s);
    for (spec, motor) in [(motor_spec, true), (motor_spec.at_force(), false)] {
        let m = margins(&rig, &spec);
        let what = if motor { "motor input" } else { "force input" };
        assert!(m.stable, "{file}, {what}: {m:?}");
        let at = |g: f64| growth(&rig, &config, latency_s, g, motor);
        assert!(at(1.0) < 0.5, "{file}, {what}: the nominal loop does not settle ({})", at(1.0));
        let lower = m.gain_lower.expect("a lower gain edge");
        assert!(at(lower * 1.25) < 0.5, "{file}, {what}: 1.25 × the lower edge {lower:.3} should settle: {}", at(lower * 1.25));
        assert!(at(lower * 0.8) > 2.0, "{file}, {what}: 0.8 × the lower edge {lower:.3} should not settle: {}", at(lower * 0.8));
        let upper = m.gain_upper.expect("an upper gain edge");
        assert!(at(upper * 0.8) < 0.5, "{file}, {what}: 0.8 × the upper edge {upper:.3} should settle: {}", at(upper * 0.8));
        assert!(at(upper * 1.25) > 2.0, "{file}, {what}: 1.25 × the upper edge {upper:.3} should not settle: {}", at(upper * 1.25));
    }
}

#[test]
fn the_seed_law_turns_unstable_at_its_reported_gain_edges() {
    check_edges("gains.toml");
}

#[test]
fn the_seed_law_on_the_tracking_filter_turns_unstable_at_its_reported_gain_edges() {
    check_edges_with("gains.toml", EstimatorChoice::TrackingBandwidth { bandwidth_rad_s: 60.0 });
}

#[test]
fn integral_and_dead_band_turn_unstable_at_their_reported_gain_edges() {
    check_edges("gains-quiet-lqi.toml");
}

#[test]
fn the_kalman_filter_loop_turns_unstable_at_its_reported_gain_edges() {
    check_edges("gains-quiet-observer.toml");
}

#[test]
fn the_balancing_additions_change_the_margins() {
    // The same K with and without the filter, integral and feed-forward:
    // the margins must see them (they used to be computed for K alone).
    let rig = Rig::seed();
    let (with, latency_s) = fine_config(&rig, "gains-quiet-observer.toml");
    let mut without = with;
    without.balance = controllers::BalanceOptions::NONE;
    let m_with = margins(&rig, &LoopSpec::of_controller(&rig, &with, PERIOD_S, latency_s));
    let m_without = margins(&rig, &LoopSpec::of_controller(&rig, &without, PERIOD_S, latency_s));
    let (a, b) = (m_with.gain_lower.unwrap(), m_without.gain_lower.unwrap());
    assert!((a - b).abs() > 0.05 * b, "lower edges {a} and {b}");
}

