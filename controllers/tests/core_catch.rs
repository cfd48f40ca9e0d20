//! The catch (`[balance.catch]`): the catch's K while it holds, K going
//! linearly to the law's over the ramp, the law's own after, whatever the
//! µs clock does; the additions wait for the hand-over; bad tables are
//! refused, naming the key; and the same on the integer law.

use controllers::design::{BalanceParams, apply_arithmetic, CatchParams, DeadBandParams, EstimatorChoice, GainsFile, IntegralParams, controller_config, design_lqi};
use controllers::lqr::lqr_force_n;
use controllers::{BoardInputs, Controller, ControllerConfig, Gains};
use model::Rig;

/// model/rigs/seed/gains-quiet.toml's K and the builder's (gains.toml).
const QUIET_K: [f64; 4] = [45.89559130397889, 9.523148541539245, -29.947519056504014, -16.71371094926551];
const BUILDER_K: [f64; 4] = [9.357766274195555, 2.0523758438969937, -0.968794973879031, -1.5688420814093345];
const PERIOD_US: u32 = 2000;

fn catch(hold_s: f64, ramp_s: f64) -> CatchParams {
    CatchParams { k: BUILDER_K, hold_s, ramp_s, from: None }
}

fn config(k: [f64; 4], params: &BalanceParams) -> ControllerConfig {
    let rig = Rig::seed();
    let mut c = controller_config(&rig, k, 0.002, EstimatorChoice::BackwardDifference).unwrap();
    params.apply(&rig, 0.002, &mut c).unwrap();
    c
}

/// A slow wobble about upright, in counts, off centre in x.
fn inputs(i: u32) -> BoardInputs {
    let t = i as f64 * 0.002;
    BoardInputs {
        pendulum_counts: (8.0 * (2.0 * t).sin()).round() as i32,
        cart_counts: 200 + (300.0 * (0.7 * t).sin()).round() as i32,
        limit_switch_pressed: false,
    }
}

#[test]
fn the_catch_holds_then_ramps_to_the_law_and_the_law_is_the_seeds_after() {
    let (hold_s, ramp_s) = (1.0, 2.0);
    let with = config(QUIET_K, &BalanceParams { catch: Some(catch(hold_s, ramp_s)), ..Default::default() });
    let mut c = Controller::new_running(with, 0, 0);
    let mut catch_only = Controller::new_running(config(BUILDER_K, &BalanceParams::default()), 0, 0);
    let mut law_only = Controller::new_running(config(QUIET_K, &BalanceParams::default()), 0, 0);
    let law_k = QUIET_K.map(|v| v as f32);
    let catch_k = BUILDER_K.map(|v| v as f32);
    let t0_us = 5_000u32;
    let (mut held, mut ramped, mut after) = (0, 0, 0);
    for i in 0..3000 {
        let since_us = i * PERIOD_US;
        let now = t0_us + since_us;
        let a = c.step(inputs(i), now);
        let gentle = catch_only.step(inputs(i), now);
        let quiet = law_only.step(inputs(i), now);
        // The three see the same counts at the same instants: one estimate.
        assert_eq!(a.estimate, quiet.estimate, "step {i}");
        let since_s = f64::from(since_us) * 1e-6;
        if since_s < hold_s {
            assert_eq!((a.duty, a.force_n.to_bits()), (gentle.duty, gentle.force_n.to_bits()), "step {i}: the catch's K");
            held += 1;
        } else if since_s < hold_s + ramp_s {
            let share = (1.0 - (since_s - hold_s) / ramp_s) as f32;
            let k: [f32; 4] = core::array::from_fn(|j| law_k[j] + share * (catch_k[j] - law_k[j]));
            let expected = lqr_force_n(&Gains { k, x_ref_m: 0.0 }, &a.estimate, with.force_limit_n);
            assert!((a.force_n - expected).abs() <= 1e-4 * (1.0 + expected.abs()), "step {i}: {} against {expected} at share {share}", a.force_n);
            ramped += 1;
        } else {
            assert_eq!((a.duty, a.force_n.to_bits()), (quiet.duty, quiet.force_n.to_bits()), "step {i}: the law's K, bit for bit");
            after += 1;
        }
    }
    assert_eq!((held, ramped, after), (500, 1000, 1500));
}

#[test]
fn the_catch_clock_survives_the_microsecond_wrap_and_does_not_come_back() {
    let with = config(QUIET_K, &BalanceParams { catch: Some(catch(1.0, 2.0)), ..Default::default() });
    let mut c = Controller::new_running(with, 0, 0);
    let mut catch_only = Controller::new_running(config(BUILDER_K, &BalanceParams::default()), 0, 0);
    let mut law_only = Controller::new_running(config(QUIET_K, &BalanceParams::default()), 0, 0);
    // The hold spans the wrap of the µs clock: still the catch's K.
    let t0_us = u32::MAX - 300_000;
    let mut now = t0_us;
    for i in 0..1600 {
        now = t0_us.wrapping_add(i * PERIOD_US);
        let (a, gentle, quiet) = (c.step(inputs(i), now), catch_only.step(inputs(i), now), law_only.step(inputs(i), now));
        if i < 500 {
            assert_eq!((a.duty, a.force_n.to_bits()), (gentle.duty, gentle.force_n.to_bits()), "step {i} across the wrap");
        } else if i >= 1500 {
            // Past the ramp: the law's K.
            assert_eq!((a.duty, a.force_n.to_bits()), (quiet.duty, quiet.force_n.to_bits()), "step {i}");
        }
    }
    // One whole turn of the clock later (71.6 min): the time since the
    // catch reads as small again, and the law's K must stay.
    for i in 1600..2000 {
        let later = now.wrapping_add((i - 1599) * PERIOD_US).wrapping_add(u32::MAX - 3_000_000);
        let (a, quiet) = (c.step(inputs(i), later), law_only.step(inputs(i), later));
        assert_eq!((a.duty, a.force_n.to_bits()), (quiet.duty, quiet.force_n.to_bits()), "step {i}, a clock turn later");
    }
}

#[test]
fn the_integral_waits_for_the_hand_over() {
    let rig = Rig::seed();
    let (k, k_i) = design_lqi(&rig, [1.0, 1.0, 300.0, 10.0], 300.0, 0.002).unwrap();
    let params = BalanceParams {
        integral: Some(IntegralParams { q_i: 300.0, k_i, limit_n: 0.5 }),
        dead_band: Some(DeadBandParams::from_rig(&rig, &controller_config(&rig, k, 0.002, EstimatorChoice::BackwardDifference).unwrap(), 0.1).unwrap()),
        catch: Some(catch(1.0, 2.0)),
        ..Default::default()
    };
    let mut c = Controller::new_running(config(k, &params), 0, 0);
    let mut catch_only = Controller::new_running(config(BUILDER_K, &BalanceParams::default()), 0, 0);
    for i in 0..2000 {
        let now = 5_000 + i * PERIOD_US;
        let a = c.step(inputs(i), now);
        let gentle = catch_only.step(inputs(i), now);
        if i < 500 {
            // No feed-forward either: the seed's law with the catch's K.
            assert_eq!(a.duty, gentle.duty, "step {i}");
        }
        if i < 1500 {
            assert_eq!(c.integral_m_s(), 0.0, "step {i}: the integral sums only after the ramp");
        }
    }
    // The cart sits 200 counts off centre on average: after the hand-over the sum grows.
    assert!(c.integral_m_s().abs() > 0.0);
}

#[test]
fn bad_catch_tables_are_refused_naming_the_key() {
    let rig = Rig::seed();
    let mut c = controller_config(&rig, QUIET_K, 0.002, EstimatorChoice::BackwardDifference).unwrap();
    for (bad, key) in [
        (CatchParams { hold_s: 0.0, ..catch(1.0, 2.0) }, "balance.catch.hold_s"),
        (CatchParams { hold_s: 61.0, ..catch(1.0, 2.0) }, "balance.catch.hold_s"),
        (CatchParams { ramp_s: -1.0, ..catch(1.0, 2.0) }, "balance.catch.ramp_s"),
        (CatchParams { k: [f64::NAN, 1.0, 1.0, 1.0], ..catch(1.0, 2.0) }, "balance.catch.k"),
    ] {
        let p = BalanceParams { catch: Some(bad), ..Default::default() };
        let e = p.apply(&rig, 0.002, &mut c).unwrap_err();
        assert!(e.starts_with(key), "{key}: {e}");
    }
}

#[test]
fn a_gains_file_reads_its_catch_table_and_refuses_an_unknown_key_with_its_place() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../model/rigs/seed/gains-quiet-catch.toml")).unwrap();
    let file = GainsFile::from_toml_str(&text, "gains-quiet-catch.toml").unwrap();
    let c = file.balance.catch.as_ref().expect("the shipped file has a catch");
    assert_eq!(c.k, BUILDER_K);
    assert_eq!((c.hold_s, c.ramp_s), (1.0, 2.0));
    let bad = text.replace("ramp_s = 2.0", "ramp = 2.0");
    let e = GainsFile::from_toml_str(&bad, "g.toml").unwrap_err().to_string();
    assert!(e.contains("g.toml") && e.contains("ramp"), "{e}");
}

// The catch on the integer law (`counts_catch.rs`): the catch's K for the
// hold, the law's after the ramp, both to the bit of the integer laws of
// those K; within a duty count of the float catch all the way; the
// integral waits for the hand-over; a catch the integers cannot hold is
// refused, naming the table.

/// `params`' design on `k`, realised on the integer law.
fn integer_config(k: [f64; 4], params: &BalanceParams) -> ControllerConfig {
    let mut c = config(k, params);
    apply_arithmetic(controllers::Arithmetic::Integer, &mut c).unwrap();
    c
}

#[test]
fn the_integer_catch_holds_ramps_and_hands_over_as_the_float_catch_does() {
    let with = BalanceParams { catch: Some(catch(1.0, 2.0)), ..Default::default() };
    let mut n = Controller::new_running(integer_config(QUIET_K, &with), 0, 0);
    let mut f = Controller::new_running(config(QUIET_K, &with), 0, 0);
    // The integer laws of each K alone.
    let mut gentle = Controller::new_running(integer_config(BUILDER_K, &BalanceParams::default()), 0, 0);
    let mut quiet = Controller::new_running(integer_config(QUIET_K, &BalanceParams::default()), 0, 0);
    let (mut held, mut ramped, mut after, mut differing, mut moved) = (0, 0, 0, 0, 0);
    for i in 0..3000u32 {
        let now = 5_000 + i * PERIOD_US;
        let (a, b) = (n.step(inputs(i), now), f.step(inputs(i), now));
        let (g, q) = (gentle.step(inputs(i), now), quiet.step(inputs(i), now));
        assert!((a.duty - b.duty).abs() <= 1, "step {i}: integer {} vs float {}", a.duty, b.duty);
        assert!((a.force_n - b.force_n).abs() <= 2e-3, "step {i}: force {} vs {}", a.force_n, b.force_n);
        differing += usize::from(a.duty != b.duty);
        if i < 500 {
            assert_eq!((a.duty, a.force_n.to_bits()), (g.duty, g.force_n.to_bits()), "step {i}: the catch's K, to the bit");
            held += 1;
        } else if i < 1500 {
            // Strictly between the two laws' forces (the law is linear in K).
            let (lo, hi) = if g.force_n < q.force_n { (g.force_n, q.force_n) } else { (q.force_n, g.force_n) };
            assert!(a.force_n >= lo - 2e-3 && a.force_n <= hi + 2e-3, "step {i}: {} outside [{lo}, {hi}]", a.force_n);
            moved += usize::from(a.force_n != g.force_n && a.force_n != q.force_n);
            ramped += 1;
        } else {
            assert_eq!((a.duty, a.force_n.to_bits()), (q.duty, q.force_n.to_bits()), "step {i}: the law's K, to the bit");
            after += 1;
        }
    }
    println!("integer vs float catch: {differing} of 3000 duties differ by one count; {moved} of {ramped} ramp forces between the laws'");
    assert_eq!((held, ramped, after), (500, 1000, 1500));
    assert!(moved * 10 > ramped * 9, "the ramp blends: {moved} of {ramped}");
    assert!(differing * 100 < 3000, "{differing} of 3000");
}

#[test]
fn without_a_ramp_the_law_takes_over_straight_after_the_hold() {
    let with = BalanceParams { catch: Some(catch(0.5, 0.0)), ..Default::default() };
    let mut n = Controller::new_running(integer_config(QUIET_K, &with), 0, 0);
    let mut gentle = Controller::new_running(integer_config(BUILDER_K, &BalanceParams::default()), 0, 0);
    let mut quiet = Controller::new_running(integer_config(QUIET_K, &BalanceParams::default()), 0, 0);
    for i in 0..600u32 {
        let now = i * PERIOD_US;
        let (a, g, q) = (n.step(inputs(i), now), gentle.step(inputs(i), now), quiet.step(inputs(i), now));
        let expected = if i < 250 { g } else { q };
        assert_eq!((a.duty, a.force_n.to_bits()), (expected.duty, expected.force_n.to_bits()), "step {i}");
    }
}

#[test]
fn the_integer_integral_and_feed_forward_wait_for_the_hand_over() {
    let rig = Rig::seed();
    let (k, k_i) = design_lqi(&rig, [1.0, 1.0, 300.0, 10.0], 300.0, 0.002).unwrap();
    let plain = controller_config(&rig, k, 0.002, EstimatorChoice::BackwardDifference).unwrap();
    let params = BalanceParams {
        integral: Some(IntegralParams { q_i: 300.0, k_i, limit_n: 0.5 }),
        dead_band: Some(DeadBandParams::from_rig(&rig, &plain, 0.1).unwrap()),
        catch: Some(catch(1.0, 2.0)),
        ..Default::default()
    };
    let mut n = Controller::new_running(integer_config(k, &params), 0, 0);
    let mut f = Controller::new_running(config(k, &params), 0, 0);
    let mut gentle = Controller::new_running(integer_config(BUILDER_K, &BalanceParams::default()), 0, 0);
    let mut differing = 0;
    for i in 0..4000u32 {
        let now = 5_000 + i * PERIOD_US;
        let (a, b, g) = (n.step(inputs(i), now), f.step(inputs(i), now), gentle.step(inputs(i), now));
        // The firmware's order: the work after the duty, then the next step.
        n.finish_integer_step();
        if i < 500 {
            // No feed-forward and no integral: the catch's K alone.
            assert_eq!(a.duty, g.duty, "step {i}");
        }
        if i < 1500 {
            assert_eq!(n.integral_m_s(), 0.0, "step {i}: the sum waits for the hand-over");
        }
        assert!((a.duty - b.duty).abs() <= 1, "step {i}: integer {} vs float {}", a.duty, b.duty);
        differing += usize::from(a.duty != b.duty);
    }
    // The cart sits 200 counts off centre on average: after the hand-over
    // the sum grows, in both arithmetics alike.
    let (zn, zf) = (n.integral_m_s(), f.integral_m_s());
    assert!(zn.abs() > 0.0 && (zn - zf).abs() <= 1e-3 * zf.abs() + 1e-6, "integer z {zn} vs float {zf}");
    println!("integer vs float LQI catch: {differing} of 4000 duties differ by one count");
    assert!(differing * 50 < 4000, "{differing} of 4000");
}

#[test]
fn a_catch_the_integers_cannot_hold_is_refused_naming_the_table() {
    // K fifty times the builder's: the quiet law alone folds (above), the
    // blend from this catch would overflow an i32 within the kill rules.
    let far = BalanceParams { catch: Some(CatchParams { k: BUILDER_K.map(|v| v * 50.0), hold_s: 1.0, ramp_s: 2.0, from: None }), ..Default::default() };
    let rig = Rig::seed();
    let mut c = controller_config(&rig, QUIET_K, 0.002, EstimatorChoice::BackwardDifference).unwrap();
    // The same catch in f32 builds (its margins are `twin validate`'s to judge).
    far.apply(&rig, 0.002, &mut c).unwrap();
    let e = apply_arithmetic(controllers::Arithmetic::Integer, &mut c).unwrap_err();
    assert!(e.contains("arithmetic = \"integer\"") && e.contains("too large") && e.contains("[balance.catch] k"), "{e}");
}
