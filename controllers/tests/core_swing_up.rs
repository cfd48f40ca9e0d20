//! The supervisor's swing-up path: WaitingStill → SwingingUp → Running,
//! the lost catch, the kill rules while swinging, whole turns, and the
//! swing-up's duty.

use controllers::encoder::rad_per_count;
use controllers::supervisor::Supervisor;
use controllers::swing_up::{SwingUpConfig, energy};
use controllers::{BoardInputs, Controller, ControllerConfig, Event, KillReason, Mode};
use proptest::prelude::*;

const PERIOD_US: u32 = 2000;

fn swing_up() -> SwingUpConfig {
    // The seed's point-mass pendulum (J = m2·l²).
    SwingUpConfig {
        half_inv_natural_freq_sq_s2: 0.43 / (2.0 * 9.8),
        loop_force_per_m_s: 0.103 * 20.0,
        pendulum_moment_kg_m: 0.066 * 0.43,
        gravity_pull_n: 0.066 * 9.8,
        energy_target: 2.0,
        energy_gain_m_s: 1.0,
        pump_speed_m_s: 0.5,
        cart_band_m: 0.15,
        cart_gain_per_s: 1.0,
        wall_gain_per_s: 20.0,
        catch_window_rad: 0.3,
        catch_energy_band: 0.5,
        catch_grace_us: 1_000_000,
        max_duty: 80,
    }
}

fn config() -> ControllerConfig {
    let mut c = controllers::fixtures::seed_config();
    c.swing_up = Some(swing_up());
    c
}

fn inputs(cart_counts: i32, pendulum_counts: i32) -> BoardInputs {
    BoardInputs { cart_counts, pendulum_counts, limit_switch_pressed: false }
}

/// Counts of `theta` from upright with the zero at 0.
fn counts(theta_rad: f32) -> i32 {
    (theta_rad / rad_per_count(&config().pendulum_encoder)).round() as i32
}

/// Steps `c` through `theta(k)` at one period each from `now`, returning
/// the outputs.
fn drive(c: &mut Controller, now: &mut u32, n: usize, mut pend: impl FnMut(usize) -> i32) -> Vec<controllers::StepOutput> {
    (0..n)
        .map(|k| {
            *now = now.wrapping_add(PERIOD_US);
            c.step(inputs(0, pend(k)), *now)
        })
        .collect()
}

#[test]
fn after_the_jog_the_supervisor_swings_up_with_theta_from_upright() {
    let config = config();
    let mut s = Supervisor::new();
    let mut now = 0u32;
    let mut go = |s: &mut Supervisor, cart: i32, pend: i32, sw: bool| {
        now = now.wrapping_add(PERIOD_US);
        s.step(&BoardInputs { cart_counts: cart, pendulum_counts: pend, limit_switch_pressed: sw }, now, &config)
    };
    go(&mut s, 0, 40, true);
    go(&mut s, 0, 40, false);
    go(&mut s, -8000, 40, false);
    assert_eq!(s.mode(), Mode::WaitingStill);
    let mut last = None;
    while s.mode() == Mode::WaitingStill {
        last = Some(go(&mut s, -8000, 40, false));
    }
    let out = last.unwrap();
    assert_eq!(s.mode(), Mode::SwingingUp, "no WaitingLift with a swing-up configured");
    assert_eq!(out.event, Some(Event::Transition { from: Mode::WaitingStill, to: Mode::SwingingUp }));
    assert!(out.zeros_changed, "θ's zero moved to upright");
    // Hanging reads ±π from upright now.
    let theta = s.zeros().theta_rad(40, &config);
    assert!((theta.abs() - core::f32::consts::PI).abs() < 1e-6, "{theta}");
    // The law gets this very sample's angle on the step it starts.
    assert!((out.swing_theta_rad.abs() - core::f32::consts::PI).abs() < 1e-6, "{out:?}");
    // Without a swing-up the same sequence waits for a hand.
    let plain = controllers::fixtures::seed_config();
    let mut s = Supervisor::new();
    let mut now = 0u32;
    for (cart, sw) in [(0, true), (0, false), (-8000, false)] {
        now += PERIOD_US;
        s.step(&BoardInputs { cart_counts: cart, pendulum_counts: 40, limit_switch_pressed: sw }, now, &plain);
    }
    while s.mode() == Mode::WaitingStill {
        now += PERIOD_US;
        s.step(&inputs(-8000, 40), now, &plain);
    }
    assert_eq!(s.mode(), Mode::WaitingLift);
}

#[test]
fn hanging_at_rest_the_swing_up_drives_the_motor_within_its_duty() {
    let mut c = Controller::new_swinging(config(), 0, 0);
    let mut now = 0;
    let hanging = counts(core::f32::consts::PI);
    let outs = drive(&mut c, &mut now, 20, |_| hanging);
    for o in &outs {
        assert_eq!(o.mode, Mode::SwingingUp);
        assert!(o.duty.abs() <= 80, "{o:?}");
        assert!(o.swing_energy.abs() < 1e-3);
    }
    assert!(outs.iter().any(|o| o.duty != 0), "the swing must be started from rest");
}

#[test]
fn the_catch_hands_over_to_the_lqr_and_a_lost_catch_pumps_again() {
    let mut c = Controller::new_swinging(config(), 0, 0);
    let mut now = 0;
    // Creep up to upright slowly (≈ the upright energy): caught within the window.
    let start = counts(0.6);
    let outs = drive(&mut c, &mut now, 200, |k| (start - k as i32).max(0));
    let caught = outs.iter().position(|o| o.mode == Mode::Running).expect("caught");
    assert_eq!(outs[caught].event, Some(Event::Transition { from: Mode::SwingingUp, to: Mode::Running }));
    assert!(outs[caught].estimate.theta_rad.abs() <= 0.3 + 1e-6);
    // Within the grace, falling past the kill angle is a lost catch.
    let beyond = counts(0.9);
    let out = drive(&mut c, &mut now, 1, |_| beyond)[0];
    assert_eq!(out.mode, Mode::SwingingUp);
    assert_eq!(out.event, Some(Event::Transition { from: Mode::Running, to: Mode::SwingingUp }));
    assert_ne!(out.swing_energy, 0.0, "pumping resumes on the very step: {out:?}");
    // Caught again, then held past the grace: now the angle kills.
    let outs = drive(&mut c, &mut now, 200, |k| (beyond - 3 * k as i32).max(0));
    assert!(outs.iter().any(|o| o.mode == Mode::Running));
    drive(&mut c, &mut now, 600, |_| 0);
    let out = drive(&mut c, &mut now, 1, |_| beyond)[0];
    assert_eq!(out.mode, Mode::Killed(KillReason::Angle));
}

#[test]
fn swinging_the_track_end_and_the_switch_kill_but_the_angle_does_not() {
    let track = (config().track_kill_m() / (rad_per_count(&config().cart_encoder) * config().pulley_radius_m)) as i32 + 1;
    let mut c = Controller::new_swinging(config(), 0, 0);
    let mut now = PERIOD_US;
    assert_eq!(c.step(inputs(0, counts(2.0)), now).mode, Mode::SwingingUp, "any angle while swinging");
    now += PERIOD_US;
    let out = c.step(inputs(track, counts(2.0)), now);
    assert_eq!(out.event, Some(Event::Killed { from: Mode::SwingingUp, reason: KillReason::TrackEnd }));
    assert_eq!(out.duty, 0);
    let mut c = Controller::new_swinging(config(), 0, 0);
    let out = c.step(BoardInputs { cart_counts: 0, pendulum_counts: counts(3.0), limit_switch_pressed: true }, PERIOD_US);
    assert_eq!(out.mode, Mode::Killed(KillReason::LimitSwitch));
}

#[test]
fn a_catch_after_whole_turns_reads_theta_the_short_way_and_keeps_the_velocity() {
    let cpr = config().pendulum_encoder.counts_per_rev;
    let mut c = Controller::new_swinging(config(), 0, 0);
    let mut now = 0;
    // Two turns and a bit, arriving at upright at −1 count per step
    // (3.1 rad/s: about the upright energy).
    let start = 2 * cpr + counts(0.5);
    let outs = drive(&mut c, &mut now, 200, |k| start - k as i32);
    let caught = outs.iter().position(|o| o.mode == Mode::Running).expect("caught");
    let o = outs[caught];
    assert!(o.estimate.theta_rad.abs() <= 0.3 + 1e-6, "{o:?}");
    // −1 count per 2 ms is −3.1 rad/s: the estimator was shifted, not
    // refilled (a refill would read 0).
    let expected = -1.0 * rad_per_count(&config().pendulum_encoder) / 0.002;
    assert!((o.estimate.theta_dot_rad_s - expected).abs() < 0.05 * expected.abs(), "{o:?}");
}

#[test]
fn the_energy_is_what_the_law_reports() {
    let mut c = Controller::new_swinging(config(), 0, 0);
    let mut now = 0;
    let outs = drive(&mut c, &mut now, 30, |k| counts(2.5) - k as i32);
    let last = outs.last().unwrap();
    let expected = energy(&swing_up(), last.estimate.theta_rad, last.estimate.theta_dot_rad_s);
    assert_eq!(last.swing_energy, expected);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Whatever the encoders say, swinging never exceeds its duty, and a
    /// kill is absorbing with the motor off.
    #[test]
    fn swinging_keeps_its_duty_and_kills_absorb(steps in proptest::collection::vec((-9000i32..9000, any::<i32>(), proptest::bool::weighted(0.01)), 1..300)) {
        let mut c = Controller::new_swinging(config(), 0, 0);
        let mut now = 0u32;
        let mut killed = None;
        for (cart, pend, sw) in steps {
            now = now.wrapping_add(PERIOD_US);
            let out = c.step(BoardInputs { cart_counts: cart, pendulum_counts: pend, limit_switch_pressed: sw }, now);
            if out.mode == Mode::SwingingUp {
                prop_assert!(out.duty.abs() <= 80);
            }
            prop_assert!(out.duty.abs() <= controllers::fixtures::seed_config().duty_cap);
            if let Some(k) = killed {
                prop_assert_eq!(out.mode, k);
                prop_assert_eq!(out.duty, 0);
            } else if out.mode.is_killed() {
                killed = Some(out.mode);
                prop_assert_eq!(out.duty, 0);
            }
        }
    }
}
