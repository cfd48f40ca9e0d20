//! Supervisor: start-up sequence, kill rules, absorbing KILLED.

use controllers::actuator::force_to_duty;
use controllers::encoder::{counts_to_m, rad_per_count};
use controllers::lqr::lqr_force_n;
use controllers::supervisor::{running_kill_check, Supervisor};
use controllers::{BoardInputs, Controller, ControllerConfig, Event, KillReason, Mode, StepOutput};
use proptest::prelude::*;

const SEED: ControllerConfig = controllers::fixtures::seed_config();
const PERIOD_US: u32 = 2000;

fn inputs(cart_counts: i32, pendulum_counts: i32, limit_switch_pressed: bool) -> BoardInputs {
    BoardInputs { cart_counts, pendulum_counts, limit_switch_pressed }
}

fn metres_per_count() -> f32 {
    rad_per_count(&SEED.cart_encoder) * SEED.pulley_radius_m
}

/// A controller balancing with x = 0 and θ = 0 at zero counts, stepped once
/// at rest so the estimators are primed.
fn running() -> Controller {
    let mut c = Controller::new_running(SEED, 0, 0);
    let out = c.step(inputs(0, 0, false), 0);
    assert_eq!(out.mode, Mode::Running);
    assert_eq!(out.event, None);
    c
}

fn kill_after(cart_counts: i32, pendulum_counts: i32, switch: bool) -> StepOutput {
    running().step(inputs(cart_counts, pendulum_counts, switch), PERIOD_US)
}

#[test]
fn track_end_kill_fires_just_outside_and_not_inside() {
    // 0.3625 m is 6122.3 counts: 6122 is inside, 6123 outside.
    let limit = SEED.track_kill_m();
    assert!(6122.0 * metres_per_count() <= limit && 6123.0 * metres_per_count() > limit);
    for sign in [1, -1] {
        let inside = kill_after(sign * 6122, 0, false);
        assert_eq!(inside.mode, Mode::Running, "sign {sign}");
        assert_eq!(inside.event, None);
        let outside = kill_after(sign * 6123, 0, false);
        assert_eq!(outside.mode, Mode::Killed(KillReason::TrackEnd), "sign {sign}");
        assert_eq!(outside.event, Some(Event::Killed { from: Mode::Running, reason: KillReason::TrackEnd }));
        assert_eq!(outside.duty, 0);
    }
}

#[test]
fn angle_kill_fires_just_outside_and_not_inside() {
    // 128 counts is exactly π/4 (allowed), 129 is beyond.
    for sign in [1, -1] {
        let inside = kill_after(0, sign * 128, false);
        assert_eq!(inside.mode, Mode::Running, "sign {sign}");
        let outside = kill_after(0, sign * 129, false);
        assert_eq!(outside.mode, Mode::Killed(KillReason::Angle), "sign {sign}");
        assert_eq!(outside.duty, 0);
    }
}

#[test]
fn kill_check_thresholds_on_floats() {
    let x_limit = SEED.track_kill_m();
    let angle = SEED.kill_angle_rad;
    for s in [1.0f32, -1.0] {
        assert_eq!(running_kill_check(s * x_limit, 0.0, &SEED), None);
        assert_eq!(running_kill_check(s * x_limit.next_up(), 0.0, &SEED), Some(KillReason::TrackEnd));
        assert_eq!(running_kill_check(0.0, s * angle, &SEED), None);
        assert_eq!(running_kill_check(0.0, s * angle.next_up(), &SEED), Some(KillReason::Angle));
        assert_eq!(running_kill_check(s * x_limit.next_down(), s * angle.next_down(), &SEED), None);
    }
    assert_eq!(running_kill_check(f32::NAN, 0.0, &SEED), Some(KillReason::TrackEnd));
    assert_eq!(running_kill_check(0.0, f32::NAN, &SEED), Some(KillReason::Angle));
    // Both out: the track end is reported.
    assert_eq!(running_kill_check(1.0, 1.0, &SEED), Some(KillReason::TrackEnd));
}

#[test]
fn limit_switch_kills_outside_homing_and_backing_off() {
    let out = kill_after(0, 0, true);
    assert_eq!(out.mode, Mode::Killed(KillReason::LimitSwitch));
    assert_eq!(KillReason::LimitSwitch.as_str(), "limit_switch");
    assert_eq!(KillReason::TrackEnd.as_str(), "track_end");
    assert_eq!(KillReason::Angle.as_str(), "angle");

    // Homing: pressing is the expected end of the phase, not a kill.
    let mut c = Controller::new(SEED);
    assert_eq!(c.step(inputs(0, 0, true), 0).mode, Mode::BackingOff);
    assert_eq!(c.step(inputs(0, 0, true), PERIOD_US).mode, Mode::BackingOff);
    // Centring: the switch must not close again.
    assert_eq!(c.step(inputs(-10, 0, false), 2 * PERIOD_US).mode, Mode::Centring);
    let out = c.step(inputs(-20, 0, true), 3 * PERIOD_US);
    assert_eq!(out.event, Some(Event::Killed { from: Mode::Centring, reason: KillReason::LimitSwitch }));
}

/// Drives the start-up sequence with scripted encoder readings and returns
/// the events seen, checking the duty of every phase on the way.
#[test]
fn scripted_start_up_from_hanging() {
    let mut c = Controller::new(SEED);
    let mut now_us: u32 = 0;
    let mut events = Vec::new();
    let mut step = |c: &mut Controller, cart: i32, pend: i32, switch: bool, now_us: &mut u32| {
        let out = c.step(inputs(cart, pend, switch), *now_us);
        *now_us = now_us.wrapping_add(PERIOD_US);
        if let Some(e) = out.event {
            events.push(e);
        }
        assert!(out.duty.abs() <= SEED.duty_cap);
        out
    };
    let hanging = 37; // pendulum counts at rest after power-up

    // Homing: +10 toward the switch.
    let mut cart = 0;
    for _ in 0..50 {
        let out = step(&mut c, cart, hanging, false, &mut now_us);
        assert_eq!((out.mode, out.duty), (Mode::Homing, 10));
        cart += 20;
    }
    // The switch closes: back off at −10 while it stays closed.
    let out = step(&mut c, cart, hanging, true, &mut now_us);
    assert_eq!((out.mode, out.duty), (Mode::BackingOff, -10));
    for _ in 0..5 {
        cart -= 3;
        let out = step(&mut c, cart, hanging, true, &mut now_us);
        assert_eq!((out.mode, out.duty), (Mode::BackingOff, -10));
    }
    // Switch opens: this count is x = +0.4625 m.
    cart -= 3;
    let switch_open_counts = cart;
    let out = step(&mut c, cart, hanging, false, &mut now_us);
    assert_eq!((out.mode, out.duty), (Mode::Centring, -10));
    assert_eq!(out.estimate.x_m, 0.4625);
    assert_eq!(out.estimate.x_dot_m_s, 0.0, "refilled after the x zero shift");
    // Centre: the first count at which x ≤ 0 (≈7811 counts from the switch).
    let centre_counts = (7700..7900)
        .find(|n| counts_to_m(switch_open_counts - n, switch_open_counts, 0.4625, &SEED.cart_encoder, SEED.pulley_radius_m) <= 0.0)
        .unwrap();
    let last_before_centre = switch_open_counts - (centre_counts - 1);
    while cart > last_before_centre {
        cart = (cart - 50).max(last_before_centre);
        let out = step(&mut c, cart, hanging, false, &mut now_us);
        assert_eq!((out.mode, out.duty), (Mode::Centring, -10));
        assert!(out.estimate.x_m > 0.0);
    }
    cart -= 1;
    let out = step(&mut c, cart, hanging, false, &mut now_us);
    assert!(out.estimate.x_m <= 0.0);
    assert_eq!((out.mode, out.duty), (Mode::WaitingStill, 0));

    // Swinging by 6 counts (2.1°, outside the 1° band) for 3 s: no zeroing.
    for k in 0..1500 {
        // Half-period 36 ms: not a divisor of the 100 ms sampling, so the
        // samples see both sides of the swing.
        let swing = if (k / 18) % 2 == 0 { 3 } else { -3 };
        let out = step(&mut c, cart, hanging + swing, false, &mut now_us);
        assert_eq!((out.mode, out.duty), (Mode::WaitingStill, 0), "step {k}");
    }
    // Still within ±1 count: 20 samples at 100 ms (≈2 s) then zero and jog.
    let mut steps_still = 0;
    let jog_start = loop {
        let wobble = if steps_still % 3 == 0 { 1 } else { 0 };
        let out = step(&mut c, cart, hanging + wobble, false, &mut now_us);
        steps_still += 1;
        assert_eq!(out.mode, Mode::WaitingStill);
        if out.duty != 0 {
            assert_eq!(out.duty, -5);
            // θ is now zero at this reading of the hanging pendulum.
            assert_eq!(out.estimate.theta_rad, 0.0);
            break steps_still;
        }
        assert!(steps_still < 1300, "never settled");
    };
    // The first sample of the still phase could be the last swinging one, so
    // 20 or 21 samples of 100 ms: 1.9 s to 2.1 s of steps.
    assert!((900..=1100).contains(&jog_start), "settled after {jog_start} steps");
    let zero = hanging + if (jog_start - 1) % 3 == 0 { 1 } else { 0 };
    // −5 for 100 ms, +5 for 100 ms.
    let mut duties = Vec::new();
    loop {
        let out = step(&mut c, cart, zero, false, &mut now_us);
        if out.mode != Mode::WaitingStill {
            assert_eq!((out.mode, out.duty), (Mode::WaitingLift, 0));
            break;
        }
        duties.push(out.duty);
        assert!(duties.len() < 200);
    }
    let negatives = duties.iter().filter(|&&d| d == -5).count();
    let positives = duties.iter().filter(|&&d| d == 5).count();
    assert_eq!(negatives + positives, duties.len());
    assert!(duties.windows(2).all(|w| w[0] <= w[1]), "−5 first, then +5");
    // 100 ms each at 2 ms: 50 steps of −5 (the first was the zeroing step,
    // seen above) and 50 of +5.
    assert_eq!((negatives + 1, positives), (50, 50));

    // Lift: 497 counts from hanging is not yet within 5° of upright.
    for counts in (0..=497).step_by(7).chain([497]) {
        let out = step(&mut c, cart, zero + counts, false, &mut now_us);
        assert_eq!((out.mode, out.duty), (Mode::WaitingLift, 0), "{counts}");
    }
    let out = step(&mut c, cart, zero + 498, false, &mut now_us);
    assert_eq!(out.mode, Mode::Running);
    // Shifted by π: 498 counts from hanging is −14 counts from upright.
    assert_eq!(out.estimate.theta_rad, -14.0 * rad_per_count(&SEED.pendulum_encoder));
    assert_eq!(out.estimate.theta_dot_rad_s, 0.0, "refilled after the θ shift");
    let expected_force = lqr_force_n(&SEED.gains, &out.estimate, SEED.force_limit_n);
    assert_eq!(out.force_n, expected_force);
    assert_eq!(out.duty, force_to_duty(expected_force, out.estimate.x_dot_m_s, &SEED));
    // θ < 0 puts the bob toward +x: the law pushes the cart toward +x.
    assert!(out.force_n > 0.0 && out.duty > 0, "{out:?}");

    let transitions: Vec<(Mode, Mode)> = events
        .iter()
        .map(|e| match *e {
            Event::Transition { from, to } => (from, to),
            Event::Killed { .. } => panic!("unexpected kill {e:?}"),
        })
        .collect();
    assert_eq!(
        transitions,
        vec![
            (Mode::Homing, Mode::BackingOff),
            (Mode::BackingOff, Mode::Centring),
            (Mode::Centring, Mode::WaitingStill),
            (Mode::WaitingStill, Mode::WaitingLift),
            (Mode::WaitingLift, Mode::Running),
        ]
    );
    assert_eq!(Mode::Running.as_str(), "running");
}

#[test]
fn lift_the_other_way_also_reaches_running() {
    let mut s = Supervisor::new();
    let config = SEED;
    let mut now = 0u32;
    let mut go = |s: &mut Supervisor, cart: i32, pend: i32, sw: bool| {
        now = now.wrapping_add(PERIOD_US);
        s.step(&inputs(cart, pend, sw), now, &config)
    };
    go(&mut s, 0, 0, true);
    go(&mut s, 0, 0, false);
    assert_eq!(s.mode(), Mode::Centring);
    go(&mut s, -8000, 0, false);
    assert_eq!(s.mode(), Mode::WaitingStill);
    while s.mode() == Mode::WaitingStill {
        go(&mut s, -8000, 0, false);
    }
    assert_eq!(s.mode(), Mode::WaitingLift);
    go(&mut s, -8000, -497, false);
    assert_eq!(s.mode(), Mode::WaitingLift);
    let out = go(&mut s, -8000, -500, false);
    assert!(out.zeros_changed);
    assert_eq!(s.mode(), Mode::Running);
    // −500 from hanging is +12 counts from upright (bob toward −x).
    assert_eq!(s.zeros().theta_rad(-500, &config), 12.0 * rad_per_count(&config.pendulum_encoder));
}

#[test]
fn still_sampling_survives_a_clock_wrap() {
    let mut s = Supervisor::new();
    let mut now = u32::MAX - 1_000_000;
    s.step(&inputs(0, 0, true), now, &SEED);
    now = now.wrapping_add(PERIOD_US);
    s.step(&inputs(0, 0, false), now, &SEED);
    now = now.wrapping_add(PERIOD_US);
    s.step(&inputs(-8000, 0, false), now, &SEED);
    assert_eq!(s.mode(), Mode::WaitingStill);
    let mut steps = 0;
    while s.mode() == Mode::WaitingStill {
        now = now.wrapping_add(PERIOD_US);
        s.step(&inputs(-8000, 0, false), now, &SEED);
        steps += 1;
        assert!(steps < 2000);
    }
    // 19 more samples at 100 ms, then 2 × 100 ms of jog: about 2.1 s.
    assert!((1040..=1060).contains(&steps), "{steps}");
}

fn any_inputs() -> impl Strategy<Value = (i32, i32, bool, u32)> {
    (
        prop_oneof![any::<i32>(), -9000i32..9000],
        prop_oneof![any::<i32>(), -600i32..600],
        any::<bool>(),
        prop_oneof![Just(PERIOD_US), 0u32..200_000, any::<u32>()],
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn killed_is_absorbing_with_zero_duty(
        first in prop_oneof![Just((0, 0, true)), Just((7000, 0, false)), Just((0, 200, false))],
        sequence in proptest::collection::vec(any_inputs(), 1..300),
        tracking in any::<bool>(),
    ) {
        let config = if tracking { controllers::fixtures::seed_config_with_tracking() } else { SEED };
        let mut c = Controller::new_running(config, 0, 0);
        let out = c.step(inputs(first.0, first.1, first.2), 0);
        let Mode::Killed(reason) = out.mode else { panic!("not killed: {out:?}") };
        prop_assert_eq!(out.duty, 0);
        let mut now = 0u32;
        for (cart, pend, sw, dt) in sequence {
            now = now.wrapping_add(dt);
            let out = c.step(inputs(cart, pend, sw), now);
            prop_assert_eq!(out.mode, Mode::Killed(reason));
            prop_assert_eq!(out.duty, 0);
            prop_assert_eq!(out.event, None);
            prop_assert_eq!(out.force_n, 0.0);
        }
    }

    #[test]
    fn from_power_up_any_sequence_keeps_duty_capped_and_kill_absorbing(
        sequence in proptest::collection::vec(any_inputs(), 1..400),
        tracking in any::<bool>(),
    ) {
        let config = if tracking { controllers::fixtures::seed_config_with_tracking() } else { SEED };
        let mut c = Controller::new(config);
        let mut now = 0u32;
        let mut killed: Option<KillReason> = None;
        for (cart, pend, sw, dt) in sequence {
            now = now.wrapping_add(dt);
            let out = c.step(inputs(cart, pend, sw), now);
            prop_assert!(out.duty.abs() <= config.duty_cap);
            if let Some(reason) = killed {
                prop_assert_eq!(out.mode, Mode::Killed(reason));
                prop_assert_eq!(out.duty, 0);
            } else if let Mode::Killed(reason) = out.mode {
                prop_assert_eq!(out.duty, 0);
                let is_kill_event = matches!(out.event, Some(Event::Killed { .. }));
                prop_assert!(is_kill_event);
                killed = Some(reason);
            }
        }
    }
}

/// A supervisor through homing and centring (the switch found, the cart
/// back 8000 counts), waiting for the pendulum to be still.
fn waiting_still() -> (Supervisor, u32) {
    let mut s = Supervisor::new();
    let mut now = 0u32;
    for (cart, switch) in [(0, true), (0, false), (-8000, false)] {
        s.step(&inputs(cart, 0, switch), now, &SEED);
        now += PERIOD_US;
    }
    assert_eq!(s.mode(), Mode::WaitingStill);
    (s, now - PERIOD_US)
}

/// The stillness ring holds offsets from its first sample in i16: a
/// pendulum resting 40 turns of counts from where sampling began (past the
/// i16 range) must still be found still, after the samples it really
/// rested for, and never sooner.
#[test]
fn stillness_far_from_the_first_sample_is_judged_on_the_samples_after_it() {
    let run = |far: i32| {
        let (mut s, mut now) = waiting_still();
        // Half a second hanging at 0, then at rest `far` counts away.
        for _ in 0..250 {
            now += PERIOD_US;
            s.step(&inputs(-8000, 0, false), now, &SEED);
        }
        let mut steps: i64 = 0;
        while s.mode() == Mode::WaitingStill {
            now += PERIOD_US;
            s.step(&inputs(-8000, far, false), now, &SEED);
            steps += 1;
            assert!(steps < 5000, "never still at {far}");
        }
        steps
    };
    let near = run(3000);
    let far = run(40 * 1024);
    // Both wait for 20 samples at rest (≈2 s of 2 ms steps) then jog.
    assert!((1040..=1160).contains(&near), "{near}");
    assert!((1040..=1160).contains(&far), "{far}");
    assert!((near - far).abs() <= 50, "{near} vs {far}");
}

/// Counts 64 turns apart are the same i16: the ring must not take a
/// pendulum jumping between them for one at rest.
#[test]
fn counts_an_i16_wrap_apart_are_not_still() {
    let (mut s, mut now) = waiting_still();
    for k in 0..2500 {
        now += PERIOD_US;
        // Sampled every 100 ms = 50 steps: alternate per sample.
        let pend = if (k / 50) % 2 == 0 { 0 } else { 65_536 };
        s.step(&inputs(-8000, pend, false), now, &SEED);
        assert_eq!(s.mode(), Mode::WaitingStill, "step {k}");
    }
}

#[test]
fn started_waiting_for_the_lift_the_motor_is_off_until_the_catch_window_then_the_law_runs() {
    // Zeroed hanging at 37 counts, the cart's zero at 100 counts.
    let (cart_zero, hanging) = (100, 37);
    let mut c = Controller::new_waiting_lift(SEED, cart_zero, hanging);
    assert_eq!(c.mode(), Mode::WaitingLift);
    let mut now_us = 0u32;
    // Swinging about hanging and lifted to 497 counts: still waiting, motor off.
    for counts in [0, 30, -30, 200, 400, 497, -497] {
        let out = c.step(inputs(cart_zero + 40, hanging + counts, false), now_us);
        now_us += PERIOD_US;
        assert_eq!((out.mode, out.duty, out.event), (Mode::WaitingLift, 0, None), "{counts} counts from hanging");
    }
    let out = c.step(inputs(cart_zero + 40, hanging + 498, false), now_us);
    assert_eq!(out.event, Some(Event::Transition { from: Mode::WaitingLift, to: Mode::Running }));
    // θ from upright now (498 from hanging is −14 from upright), x from the given zero.
    assert_eq!(out.estimate.theta_rad, -14.0 * rad_per_count(&SEED.pendulum_encoder));
    assert_eq!(out.estimate.x_m, counts_to_m(cart_zero + 40, cart_zero, 0.0, &SEED.cart_encoder, SEED.pulley_radius_m));
    assert_eq!(out.estimate.theta_dot_rad_s, 0.0, "refilled at the catch");
    let expected = lqr_force_n(&SEED.gains, &out.estimate, SEED.force_limit_n);
    assert_eq!(out.force_n, expected);
    assert_eq!(out.duty, force_to_duty(expected, out.estimate.x_dot_m_s, &SEED));
    // The kill rules of Running apply from there.
    let out = c.step(inputs(cart_zero + 40, hanging + 512 + 129, false), now_us + PERIOD_US);
    assert_eq!(out.mode, Mode::Killed(KillReason::Angle));
}
