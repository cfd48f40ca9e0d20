//! The controller configuration built from the rig, and the SIL board's
//! first decisions on counts from the twin's sensors.

use controllers::estimator::TrackingGains;
use controllers::{Mode, VelocityEstimatorKind};
use model::{Rig, State};
use controllers::design::{EstimatorChoice, controller_config};
use twin::board::{Board, BoardOutput, SilBoard, TickSchedule, World};
use twin::driver::DriveCommand;
use twin::motion::StepMotion;
use twin::sensors::{SensorMode, Sensors};

const SEED_K: [f64; 4] = [9.35777, 2.05238, -0.968795, -1.56884];

fn rel(a: f32, b: f32) -> f32 {
    ((a - b) / b).abs()
}

#[test]
fn the_seed_rig_gives_the_seed_controller_config() {
    let rig = Rig::seed();
    let got = controller_config(&rig, SEED_K, 0.002, EstimatorChoice::BackwardDifference).unwrap();
    let want = controllers::fixtures::seed_config();

    // Identical, field by field.
    assert_eq!(got.cart_encoder, want.cart_encoder);
    assert_eq!(got.pendulum_encoder, want.pendulum_encoder);
    assert_eq!(got.pulley_radius_m, want.pulley_radius_m);
    assert_eq!(got.cart_mass_kg, want.cart_mass_kg);
    assert_eq!(got.supply_v, want.supply_v);
    assert_eq!(got.pwm_max, want.pwm_max);
    assert_eq!(got.duty_cap, want.duty_cap);
    assert_eq!(got.control_period_s, want.control_period_s);
    assert_eq!(got.half_travel_m, want.half_travel_m);
    assert_eq!(got.kill_margin_m, want.kill_margin_m);
    assert_eq!(got.kill_angle_rad, want.kill_angle_rad);
    assert_eq!(got.still_band_rad, want.still_band_rad);
    assert_eq!(got.still_samples, want.still_samples);
    assert_eq!(got.still_sample_period_us, want.still_sample_period_us);
    assert_eq!(got.homing_duty, want.homing_duty);
    assert_eq!(got.centring_duty, want.centring_duty);
    assert_eq!(got.jog_duty, want.jog_duty);
    assert_eq!(got.jog_duration_us, want.jog_duration_us);
    assert_eq!(got.velocity_estimator, want.velocity_estimator);
    assert_eq!(got.gains, want.gains);

    // Equal up to rounding, with the reason:
    // c, d are recomputed from the motor constants, which rig.toml carries
    // to 6 significant digits (c = 6.5045372 vs 6.50454).
    assert!(rel(got.actuator_c_m_s2_per_v, want.actuator_c_m_s2_per_v) < 1e-6, "{}", got.actuator_c_m_s2_per_v);
    assert!(rel(got.actuator_d_per_s, want.actuator_d_per_s) < 1e-6, "{}", got.actuator_d_per_s);
    // 5° is 0.0872664626 rad in rig.toml (rounded once to f32), the seed
    // computes 5·π/180 in f32: at most an ulp apart.
    assert!((got.lift_window_rad - want.lift_window_rad).abs() <= f32::EPSILON * want.lift_window_rad, "{} vs {}", got.lift_window_rad, want.lift_window_rad);

    // Different by choice: the seed config hard-codes a 20 N guard; from the
    // rig it is the URDF effort limit m1·c·24 V = 16.079 N. Neither binds
    // before the duty cap (6.3 N at rest).
    assert_eq!(got.force_limit_n, 16.079);
    assert_eq!(want.force_limit_n, 20.0);
    let cap_force_at_rest = 0.103 * 6.50454 * (100.0 / 255.0 * 24.0);
    assert!(got.force_limit_n > 2.0 * cap_force_at_rest);

    // With the force limit aligned, the configs are the same controller.
    let mut aligned = got;
    aligned.force_limit_n = want.force_limit_n;
    aligned.actuator_c_m_s2_per_v = want.actuator_c_m_s2_per_v;
    aligned.actuator_d_per_s = want.actuator_d_per_s;
    aligned.lift_window_rad = want.lift_window_rad;
    assert_eq!(aligned, want);
}

#[test]
fn estimator_choices_and_errors() {
    let rig = Rig::seed();
    let tracking = controller_config(&rig, SEED_K, 0.002, EstimatorChoice::TrackingBandwidth { bandwidth_rad_s: 60.0 }).unwrap();
    match tracking.velocity_estimator {
        VelocityEstimatorKind::Tracking(g) => {
            let seed = TrackingGains::SEED_2MS;
            assert!((g.alpha - seed.alpha).abs() < 1e-6 && (g.beta - seed.beta).abs() < 1e-6 && (g.gamma - seed.gamma).abs() < 1e-6);
        }
        other => panic!("{other:?}"),
    }
    let explicit = controller_config(&rig, SEED_K, 0.002, EstimatorChoice::Tracking(TrackingGains::SEED_2MS)).unwrap();
    assert_eq!(explicit.velocity_estimator, controllers::fixtures::seed_config_with_tracking().velocity_estimator);
    assert_eq!(controller_config(&rig, SEED_K, 0.004, EstimatorChoice::BackwardDifference).unwrap().control_period_s, 0.004);

    let e = controller_config(&rig, [f64::NAN, 0.0, 0.0, 0.0], 0.002, EstimatorChoice::BackwardDifference).unwrap_err().to_string();
    assert!(e.contains("K[0]"), "{e}");
    let e = controller_config(&rig, SEED_K, 0.0, EstimatorChoice::BackwardDifference).unwrap_err().to_string();
    assert!(e.contains("period"), "{e}");

    // A bare URDF: the error names the missing profile.
    let mut bare = Rig::seed();
    bare.hardware = None;
    let e = controller_config(&bare, SEED_K, 0.002, EstimatorChoice::BackwardDifference).unwrap_err().to_string();
    assert!(e.contains("no hardware profile") && e.contains("rig.toml") && e.contains("seed"), "{e}");

    // A profile whose velocity window the controller cannot run (its ring
    // holds 10 samples; a window spans at least 2)...
    let mut short = Rig::seed();
    short.hardware.as_mut().unwrap().control.velocity_window_samples.value = 1.0;
    let e = controller_config(&short, SEED_K, 0.002, EstimatorChoice::BackwardDifference).unwrap_err().to_string();
    assert!(e.contains("velocity_window_samples = 1"), "{e}");
    // ...while any window from 2 to 10 samples runs.
    let mut eight = Rig::seed();
    eight.hardware.as_mut().unwrap().control.velocity_window_samples.value = 8.0;
    let c = controller_config(&eight, SEED_K, 0.002, EstimatorChoice::BackwardDifference).unwrap();
    assert_eq!(c.velocity_estimator, VelocityEstimatorKind::BackwardDifference { samples: 8 });
    let mut odd = Rig::seed();
    odd.hardware.as_mut().unwrap().control.velocity_window_samples.value = 11.0;
    let e = controller_config(&odd, SEED_K, 0.002, EstimatorChoice::BackwardDifference).unwrap_err().to_string();
    assert!(e.contains("velocity_window_samples"), "{e}");
    assert!(controller_config(&odd, SEED_K, 0.002, EstimatorChoice::TrackingBandwidth { bandwidth_rad_s: 60.0 }).is_ok());

    // Reversed encoders become negative signs.
    let mut flipped = Rig::seed();
    flipped.hardware.as_mut().unwrap().cart_encoder.counts_increase_toward_positive_x = false;
    flipped.hardware.as_mut().unwrap().pendulum_encoder.counts_increase_with_theta = false;
    let c = controller_config(&flipped, SEED_K, 0.002, EstimatorChoice::BackwardDifference).unwrap();
    assert_eq!((c.cart_encoder.sign, c.pendulum_encoder.sign), (-1, -1));
}

fn state(theta_rad: f64, x_m: f64) -> State {
    State { theta_rad, theta_dot_rad_s: 0.0, x_m, x_dot_m_s: 0.0 }
}

/// One physics step of 1 ms from `t_ns` with the mechanism held at `s`.
fn advance(board: &mut dyn Board, sensors: &mut Sensors, s: State, t_ns: u64) -> BoardOutput {
    let motion = StepMotion { t0_ns: t_ns, t1_ns: t_ns + 1_000_000, start: s, theta_dd: 0.0, x_dd: 0.0 };
    let mut out = BoardOutput::default();
    board.advance(World { motion, sensors: Some(sensors) }, &mut out).expect("the board runs");
    out
}

/// A SIL board started in Running on the sensors' counts at upright, centre.
fn running_board(rig: &Rig, sensors: &mut Sensors, upright_centre: &State) -> SilBoard {
    let config = controller_config(rig, SEED_K, 0.002, EstimatorChoice::BackwardDifference).unwrap();
    let zero = sensors.clone().read(upright_centre);
    SilBoard::running(config, (zero.cart_counts, zero.pendulum_counts), TickSchedule::Every { period_ns: 2_000_000 }, 500_000)
}

#[test]
fn the_sil_board_pushes_the_cart_under_the_pendulum() {
    let rig = Rig::seed();
    for power_on in [state(0.0, 0.0), state(std::f64::consts::PI, -0.3)] {
        for sign in [1.0, -1.0] {
            let mut sensors = Sensors::from_rig(&rig, &power_on, SensorMode::Encoders).unwrap();
            let mut board = running_board(&rig, &mut sensors, &state(0.0, 0.0));
            let theta = 0.05 * sign;
            let out = advance(&mut board, &mut sensors, state(theta, 0.0), 0);
            let [r] = out.reports.as_slice() else { panic!("one tick at t = 0: {:?}", out.reports) };
            assert_eq!(r.mode, Some(Mode::Running));
            assert!(out.events.is_empty());
            // Sampled at the tick, on the driver the latency later.
            assert_eq!((r.sampled_ns, r.effective_ns), (0, 500_000));
            assert_eq!(out.drive, vec![(500_000, DriveCommand::Duty { duty: r.duty, force_n: r.force_n })]);
            // θ > 0: bob toward −x, so the cart must accelerate toward −x.
            assert!(r.duty as f64 * sign < 0.0, "θ = {theta}: duty {}", r.duty);
            assert!(r.force_n * sign < 0.0);
            // The estimate is the count-quantised angle: 8 counts from power-on
            // at upright (the edge grid's phase differs after a hanging start).
            assert!((r.estimate.unwrap().theta_rad as f64 - theta).abs() < 2.0 * std::f64::consts::TAU / 1024.0);
            // F = −K0·θ̂ (velocities 0 on the first step, x̂ within a count of 0),
            // then V = F/(m1·c), duty = V/24·255 truncated: about −7 at θ = 0.05.
            assert!((5..=8).contains(&r.duty.abs()), "duty {}", r.duty);
        }
    }
}

#[test]
fn the_board_reports_what_the_controller_decided() {
    let rig = Rig::seed();
    let config = controller_config(&rig, SEED_K, 0.002, EstimatorChoice::BackwardDifference).unwrap();
    // Ticks at the recorded instants of a log: every 2 ms, micros() 2000·k.
    let schedule = TickSchedule::at((0..51u64).map(|k| (k * 2_000_000, (k * 2000) as u32)));
    let mut sil = SilBoard::powered_up(config, schedule, 0);
    let mut direct = controllers::Controller::new(config);
    let mut sensors = Sensors::from_rig(&rig, &state(std::f64::consts::PI, 0.0), SensorMode::Encoders).unwrap();
    let mut reference = sensors.clone();
    for k in 0..50u64 {
        let s = state(std::f64::consts::PI, 0.0001 * k as f64);
        // A step with the tick and one without.
        let out = advance(&mut sil, &mut sensors, s, k * 2_000_000);
        assert!(advance(&mut sil, &mut sensors, s, k * 2_000_000 + 1_000_000).reports.is_empty());
        let b = direct.step(reference.read(&s).into(), (k * 2000) as u32);
        let [a] = out.reports.as_slice() else { panic!("{:?}", out.reports) };
        assert_eq!((a.duty, a.mode, a.estimate, a.force_n), (b.duty, Some(b.mode), Some(b.estimate), b.force_n as f64));
        assert_eq!(out.events.first().map(|e| e.1), b.event);
        assert_eq!(a.mode, Some(Mode::Homing));
        assert_eq!(a.duty, 10, "homing drives toward the switch");
    }
    // The switch closes: the supervisor backs off, and says so.
    let out = advance(&mut sil, &mut sensors, state(std::f64::consts::PI, 0.461), 100_000_000);
    let r = out.reports[0];
    assert!(r.readings.unwrap().limit_switch_pressed);
    assert_eq!((r.mode, r.duty), (Some(Mode::BackingOff), -10));
    assert_eq!(out.events, vec![(100_000_000, controllers::Event::Transition { from: Mode::Homing, to: Mode::BackingOff })]);
}
