//! The controller with the balancing additions: the filter's prior may be
//! computed after the duty is out or at the next step, with the same bits;
//! the filter starts from the per-axis estimate; the integral and the
//! filter stop outside Running.

use controllers::design::{BalanceParams, DeadBandParams, EstimatorChoice, IntegralParams, controller_config, design_lqi, design_observer, rig_noise};
use controllers::{BoardInputs, Controller, ControllerConfig, Mode};
use model::Rig;

fn config(observer: bool, integral: bool, dead_band: bool) -> ControllerConfig {
    let rig = Rig::seed();
    let q = [1.0, 1.0, 1000.0, 10.0];
    let (k, k_i) = design_lqi(&rig, q, 300.0, 0.002).unwrap();
    let mut c = controller_config(&rig, k, 0.002, EstimatorChoice::BackwardDifference).unwrap();
    let mut p = BalanceParams::default();
    if observer {
        p.observer = Some(design_observer(&rig, &c, 0.002, &rig_noise(&rig, &c).unwrap()).unwrap().params);
    }
    if integral {
        p.integral = Some(IntegralParams { q_i: 300.0, k_i, limit_n: 0.5 });
    }
    if dead_band {
        p.dead_band = Some(DeadBandParams::from_rig(&rig, &c, 0.1).unwrap());
    }
    p.apply(&rig, 0.002, &mut c).unwrap();
    c
}

/// A slow wobble, in counts: θ ±8 counts, x ±300 counts.
fn inputs(i: u32) -> BoardInputs {
    let t = i as f64 * 0.002;
    BoardInputs {
        pendulum_counts: (8.0 * (2.0 * t).sin()).round() as i32,
        cart_counts: (300.0 * (0.7 * t).sin()).round() as i32,
        limit_switch_pressed: false,
    }
}

#[test]
fn finishing_the_step_early_or_late_gives_the_same_bits() {
    let c = config(true, true, true);
    let mut early = Controller::new_running(c, 0, 0);
    let mut late = Controller::new_running(c, 0, 0);
    for i in 0..3000 {
        let now = 1000 + 2000 * i;
        let a = early.step(inputs(i), now);
        early.finish_step();
        let b = late.step(inputs(i), now);
        assert_eq!(a.duty, b.duty, "step {i}");
        assert_eq!(a.force_n.to_bits(), b.force_n.to_bits(), "step {i}");
        assert_eq!(a.estimate.theta_dot_rad_s.to_bits(), b.estimate.theta_dot_rad_s.to_bits(), "step {i}");
        assert_eq!(a.estimate.x_m.to_bits(), b.estimate.x_m.to_bits(), "step {i}");
    }
    assert_eq!(early.integral_m_s().to_bits(), late.integral_m_s().to_bits());
}

#[test]
fn the_filter_starts_from_the_backward_difference_and_then_differs_from_it() {
    let with = config(true, false, false);
    let without = config(false, false, false);
    let mut a = Controller::new_running(with, 0, 0);
    let mut b = Controller::new_running(without, 0, 0);
    let first_a = a.step(inputs(0), 1000);
    let first_b = b.step(inputs(0), 1000);
    assert_eq!(first_a, first_b, "the first balancing step has no prior: the per-axis estimate");
    let mut differs = false;
    for i in 1..500 {
        let now = 1000 + 2000 * i;
        let ea = a.step(inputs(i), now).estimate;
        let eb = b.step(inputs(i), now).estimate;
        differs |= ea.theta_dot_rad_s != eb.theta_dot_rad_s;
        assert!(ea.theta_rad.is_finite() && ea.theta_dot_rad_s.is_finite() && ea.x_dot_m_s.is_finite(), "step {i}: {ea:?}");
    }
    // (How closely it tracks a real plant is measured in closed loop by the
    // twin: twin/tests/quiet_balance.rs.)
    assert!(differs);
}

#[test]
fn the_integral_sums_the_measured_offset_and_is_cleared_when_killed() {
    let c = config(false, true, false);
    let mut ctl = Controller::new_running(c, 0, 0);
    // The cart held 100 counts (5.9 mm) off centre, the pendulum upright.
    let held = BoardInputs { pendulum_counts: 0, cart_counts: 100, limit_switch_pressed: false };
    for i in 0..500 {
        ctl.step(held, 1000 + 2000 * i);
    }
    let x_m = 100.0 * ctl.derived().x_m_per_count;
    let z = ctl.integral_m_s();
    let want = 0.002 * x_m * 500.0;
    assert!((z - want).abs() < 1e-4 * want, "z {z} vs {want}");
    // Tipped past the kill angle: killed, duty 0, the integral cleared.
    let tipped = BoardInputs { pendulum_counts: 200, cart_counts: 100, limit_switch_pressed: false };
    let out = ctl.step(tipped, 1000 + 2000 * 500);
    assert!(matches!(out.mode, Mode::Killed(_)), "{:?}", out.mode);
    ctl.step(tipped, 1000 + 2000 * 501);
    assert_eq!(ctl.integral_m_s(), 0.0);
}

#[test]
fn the_dead_band_feed_forward_adds_its_offset_to_a_large_request() {
    let plain = config(false, false, false);
    let ff = config(false, false, true);
    let offset = ff.balance.dead_band.unwrap().offset_n;
    let mut a = Controller::new_running(plain, 0, 0);
    let mut b = Controller::new_running(ff, 0, 0);
    // The cart 1000 counts off: a request of several newtons.
    let off = BoardInputs { pendulum_counts: 0, cart_counts: 1000, limit_switch_pressed: false };
    let fa = a.step(off, 1000).force_n;
    let fb = b.step(off, 1000).force_n;
    assert!(fa.abs() > 1.0);
    assert!(((fb - fa) - offset * fa.signum()).abs() < 1e-5, "{fa} {fb} {offset}");
}
