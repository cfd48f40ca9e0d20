//! The controller configured for the integer law (realised with
//! `apply_arithmetic(Arithmetic::Integer, ..)`, as `FIRMWARE_ARITHMETIC` and
//! `[controller] arithmetic` do): it runs exactly `counts_law` on its own count windows,
//! stays within one duty count of the same design in f32, reports the
//! backward difference's velocities, and the design tools refuse what the
//! law cannot hold, naming the key.

use controllers::counts_law::{CountsLaw, CountsWindow};
use controllers::design::{BalanceParams, apply_arithmetic, CatchParams, DeadBandParams, EstimatorChoice, IntegralParams, controller_config, design_observer, rig_noise};
use controllers::estimator::TrackingGains;
use controllers::{Arithmetic, BoardInputs, Controller, ControllerConfig, Mode};
use model::Rig;

/// model/rigs/seed/gains.toml's K (the builder's).
const BUILDER_K: [f64; 4] = [9.357766274195555, 2.0523758438969937, -0.968794973879031, -1.5688420814093345];
/// model/rigs/seed/gains-quiet.toml's K.
const QUIET_K: [f64; 4] = [45.89559130397889, 9.523148541539245, -29.947519056504014, -16.71371094926551];

/// The design applied to `config`, then realised on the integer law.
fn apply_integer(params: &BalanceParams, rig: &Rig, config: &mut ControllerConfig) -> Result<(), String> {
    params.apply(rig, 0.002, config)?;
    apply_arithmetic(Arithmetic::Integer, config)
}

fn configs() -> (ControllerConfig, ControllerConfig) {
    let rig = Rig::seed();
    let float = controller_config(&rig, QUIET_K, 0.002, EstimatorChoice::BackwardDifference).unwrap();
    let mut integer = float;
    apply_integer(&BalanceParams::default(), &rig, &mut integer).unwrap();
    (float, integer)
}

/// A deterministic wander about upright: θ within ±12 counts (74 mrad),
/// x within ±1 500 counts (89 mm), moving up to a few counts per period,
/// with an occasional jump; the duty mostly inside the cap.
struct Wander {
    state: u64,
    p: i32,
    c: i32,
    vp: i32,
    vc: i32,
}

impl Wander {
    fn next_u32(&mut self) -> u32 {
        self.state = self.state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.state >> 33) as u32
    }

    fn next(&mut self) -> BoardInputs {
        let r = self.next_u32();
        self.vp = (self.vp + (r % 3) as i32 - 1).clamp(-2, 2);
        self.vc = (self.vc + ((r >> 4) % 3) as i32 - 1).clamp(-6, 6);
        if r % 997 == 0 {
            self.p += ((r >> 8) % 21) as i32 - 10;
        }
        self.p = (self.p + self.vp).clamp(-12, 12);
        self.c = (self.c + self.vc).clamp(-1500, 1500);
        BoardInputs { pendulum_counts: self.p, cart_counts: self.c, limit_switch_pressed: false }
    }
}

#[test]
fn the_controller_runs_the_integer_law_within_a_duty_count_of_the_float_law() {
    let (float_config, integer_config) = configs();
    assert_eq!(integer_config.balance.arithmetic, Arithmetic::Integer);
    let mut float = Controller::new_running(float_config, 0, 0);
    let mut integer = Controller::new_running(integer_config, 0, 0);
    // The law by hand on its own windows: what the controller must do.
    let law = CountsLaw::fold(&integer_config).unwrap();
    let bias = law.cart_bias(&integer_config, 0.0);
    let (mut theta_window, mut x_window) = (CountsWindow::new(law.window_intervals), CountsWindow::new(law.window_intervals));
    let mut wander = Wander { state: 17, p: 0, c: 0, vp: 0, vc: 0 };
    let derived = integer_config.derived();
    let (mut differing, mut steps, mut unlimited, mut force_bits_equal) = (0, 0, 0, 0);
    for i in 0..20_000u32 {
        let inputs = wander.next();
        let now_us = i * 2000;
        let (f, n) = (float.step(inputs, now_us), integer.step(inputs, now_us));
        assert_eq!((f.mode, n.mode), (Mode::Running, Mode::Running), "step {i}");
        let (p, c) = (inputs.pendulum_counts, inputs.cart_counts);
        let by_hand = if i == 0 {
            theta_window.refill(p);
            x_window.refill(c);
            law.duty(&bias, p, 0, c, 0, 0, 0)
        } else {
            let (dp, k) = theta_window.update(p);
            let (dc, _) = x_window.update(c);
            law.duty(&bias, p, dp, c, dc, k, 0)
        };
        assert_eq!(n.duty, by_hand, "step {i}: the controller's duty is the integer law's");
        assert!((n.duty - f.duty).abs() <= 1, "step {i}: integer {} vs float {}", n.duty, f.duty);
        differing += usize::from(n.duty != f.duty);
        steps += 1;
        // The same positions, and the backward difference's velocities
        // within rounding (the float one divides f32 positions).
        assert_eq!((n.estimate.theta_rad, n.estimate.x_m), (f.estimate.theta_rad, f.estimate.x_m));
        let theta_tol = 1e-3 * derived.theta_rad_per_count / 0.018;
        let x_tol = 1e-3 * derived.x_m_per_count / 0.018 + 1e-6 * f.estimate.x_dot_m_s.abs();
        assert!((n.estimate.theta_dot_rad_s - f.estimate.theta_dot_rad_s).abs() <= theta_tol, "step {i}: {:?} vs {:?}", n.estimate, f.estimate);
        assert!((n.estimate.x_dot_m_s - f.estimate.x_dot_m_s).abs() <= x_tol, "step {i}: {:?} vs {:?}", n.estimate, f.estimate);
        // The force it reports is the integer one (fixed-point, not f32's
        // bits), within 1e-3 N of the float law's.
        assert!((n.force_n - f.force_n).abs() <= 1e-3, "step {i}: force {} vs {}", n.force_n, f.force_n);
        if f.force_n.abs() < integer_config.force_limit_n {
            unlimited += 1;
            force_bits_equal += usize::from(n.force_n == f.force_n);
        }
    }
    println!("integer vs float duty: {differing} of {steps} steps differ by one count; force inside its limit in {unlimited}");
    assert!(differing * 100 < steps, "{differing} of {steps}");
    assert!(unlimited * 2 > steps, "the wander stays mostly inside the force limit: {unlimited} of {steps}");
    assert!(force_bits_equal * 2 < unlimited, "the reported force is the integer law's: {force_bits_equal} of {unlimited} bit-equal to f32's");
}

#[test]
fn after_a_zero_change_the_integer_law_refills_and_recentres_like_the_float_law() {
    let (float_config, integer_config) = configs();
    let running_steps = start_up_alike(float_config, integer_config);
    assert!(running_steps > 1000, "the crude rig reached Running for {running_steps} steps");
}

#[test]
fn the_integer_catch_starts_its_clock_at_the_catch_as_the_float_catch_does() {
    // The builder's K catches, 1 s hold, 2 s ramp (gains-quiet-catch.toml).
    let (mut float_config, mut integer_config) = configs();
    let rig = Rig::seed();
    let catch = BalanceParams { catch: Some(CatchParams { k: BUILDER_K, hold_s: 1.0, ramp_s: 2.0, from: None }), ..Default::default() };
    catch.apply(&rig, 0.002, &mut float_config).unwrap();
    apply_integer(&catch, &rig, &mut integer_config).unwrap();
    let running_steps = start_up_alike(float_config, integer_config);
    // Past the hold and the ramp (1 500 periods).
    assert!(running_steps > 2000, "the crude rig reached Running for {running_steps} steps");
}

/// From Homing: the switch, the back-off, the centring, the lift and the
/// catch move the zeros; both controllers must then balance alike. Returns
/// the steps they balanced.
fn start_up_alike(float_config: ControllerConfig, integer_config: ControllerConfig) -> usize {
    let mut float = Controller::new(float_config);
    let mut integer = Controller::new(integer_config);
    let mut now_us = 0u32;
    let mut cart = 0i32;
    let half_travel_counts = (float_config.half_travel_m / float_config.derived().x_m_per_count) as i32;
    let mut running_steps = 0;
    let mut wander = Wander { state: 5, p: 0, c: 0, vp: 0, vc: 0 };
    let mut pendulum = 0i32;
    for i in 0..40_000u32 {
        now_us = now_us.wrapping_add(2000);
        let mode = float.mode();
        // A crude rig: the cart moves a count per period the way the duty
        // pushes; the switch closes at the motor end; the pendulum hangs
        // still, is lifted to upright (512 counts) when asked, and then
        // wanders about it.
        let duty = float.step(BoardInputs { cart_counts: cart, pendulum_counts: pendulum, limit_switch_pressed: cart >= half_travel_counts }, now_us);
        let other = integer.step(BoardInputs { cart_counts: cart, pendulum_counts: pendulum, limit_switch_pressed: cart >= half_travel_counts }, now_us);
        assert_eq!(duty.mode, other.mode, "step {i}");
        if mode == Mode::Running {
            assert!((duty.duty - other.duty).abs() <= 1, "step {i}: float {} vs integer {}", duty.duty, other.duty);
            running_steps += 1;
        } else {
            assert_eq!(duty.duty, other.duty, "step {i} in {mode:?}");
        }
        cart += duty.duty.signum() as i32;
        pendulum = match duty.mode {
            Mode::WaitingLift => 512,
            Mode::Running => {
                let w = wander.next();
                512 + w.pendulum_counts / 4
            }
            _ => pendulum,
        };
        if duty.mode.is_killed() {
            break;
        }
    }
    running_steps
}

#[test]
fn designs_the_integer_law_cannot_hold_are_refused_naming_the_key() {
    let rig = Rig::seed();
    let integer = BalanceParams::default();
    // On the tracking filter.
    let mut c = controller_config(&rig, QUIET_K, 0.002, EstimatorChoice::Tracking(TrackingGains::SEED_2MS)).unwrap();
    let e = apply_integer(&integer, &rig, &mut c).unwrap_err();
    assert!(e.contains("arithmetic = \"integer\"") && e.contains("backward_difference"), "{e}");
    // With the Kalman filter.
    let mut c = controller_config(&rig, QUIET_K, 0.002, EstimatorChoice::BackwardDifference).unwrap();
    let filter = design_observer(&rig, &c, 0.002, &rig_noise(&rig, &c).unwrap()).unwrap();
    let with_filter = BalanceParams { observer: Some(filter.params), ..integer.clone() };
    let e = apply_integer(&with_filter, &rig, &mut c).unwrap_err();
    assert!(e.contains("arithmetic = \"integer\"") && e.contains("no Kalman filter"), "{e}");
    // The dead-band feed-forward folds.
    let mut c = controller_config(&rig, QUIET_K, 0.002, EstimatorChoice::BackwardDifference).unwrap();
    let with_ff = BalanceParams { dead_band: Some(DeadBandParams::from_rig(&rig, &c, 0.1).unwrap()), ..integer.clone() };
    apply_integer(&with_ff, &rig, &mut c).unwrap();
    assert_eq!(c.balance.arithmetic, Arithmetic::Integer);
    // Gains too large for i32 on this rig.
    let mut c = controller_config(&rig, [1.0e4, 1.0, -1.0, -1.0], 0.002, EstimatorChoice::BackwardDifference).unwrap();
    let e = apply_integer(&integer, &rig, &mut c).unwrap_err();
    assert!(e.contains("too large for the integer law"), "{e}");
    // A refused realisation leaves the configuration's arithmetic as it was.
    assert_eq!(c.balance.arithmetic, Arithmetic::Float);
    // The float arithmetic is the default and leaves the law as it was.
    let mut c = controller_config(&rig, QUIET_K, 0.002, EstimatorChoice::BackwardDifference).unwrap();
    BalanceParams::default().apply(&rig, 0.002, &mut c).unwrap();
    assert_eq!(c.balance.arithmetic, Arithmetic::Float);
    assert!(c.balance.is_none());
}

/// model/rigs/seed/gains-quiet-lqi.toml: K, the integral and the dead band.
const LQI_K: [f64; 4] = [39.13936797460018, 8.115899054473177, -26.83533247152506, -13.677123551285439];
const LQI_K_I: f64 = -16.442617109854215;

#[test]
fn the_integral_and_the_feed_forward_run_in_integers_as_the_float_law_runs_them() {
    let rig = Rig::seed();
    let mut float_config = controller_config(&rig, LQI_K, 0.002, EstimatorChoice::BackwardDifference).unwrap();
    let additions = BalanceParams {
        integral: Some(IntegralParams { q_i: 300.0, k_i: LQI_K_I, limit_n: 0.5 }),
        dead_band: Some(DeadBandParams::from_rig(&rig, &float_config, 0.1).unwrap()),
        ..Default::default()
    };
    let mut integer_config = float_config;
    additions.apply(&rig, 0.002, &mut float_config).unwrap();
    apply_integer(&additions, &rig, &mut integer_config).unwrap();
    assert!(float_config.balance.integral.is_some() && float_config.balance.dead_band.is_some());
    let mut float = Controller::new_running(float_config, 0, 0);
    let mut integer = Controller::new_running(integer_config, 0, 0);
    // The wander's cart roams ±1 500 counts (89 mm), a little off centre:
    // the integral winds to its limit and the duty sits at the cap in about
    // half the steps, so the conditional integration runs both ways.
    let mut wander = Wander { state: 29, p: 0, c: 0, vp: 0, vc: 0 };
    let (mut differing, mut capped, mut z_max) = (0usize, 0usize, 0.0f32);
    let (mut allowance, mut cap_differs) = (0.0f32, 0usize);
    let steps = 20_000u32;
    for i in 0..steps {
        let mut inputs = wander.next();
        inputs.cart_counts += 60;
        let now_us = i * 2000;
        let (f, n) = (float.step(inputs, now_us), integer.step(inputs, now_us));
        assert_eq!((f.mode, n.mode), (Mode::Running, Mode::Running), "step {i}");
        assert!((n.duty - f.duty).abs() <= 1, "step {i}: integer {} vs float {}", n.duty, f.duty);
        differing += usize::from(n.duty != f.duty);
        capped += usize::from(f.duty.abs() >= float_config.duty_cap);
        // The same sum (m·s), within f32's rounding, except where one law's
        // duty sat at the cap and the other's did not: the conditional
        // integration then skipped the sample in one sum only, which can
        // part them by that sample's T·|x − x_ref| (the clamp at the
        // limit never parts them more).
        let at_cap = |d: i16| if d >= float_config.duty_cap { 1 } else if d <= -float_config.duty_cap { -1 } else { 0 };
        if at_cap(f.duty) != at_cap(n.duty) {
            allowance += 0.002 * (f.estimate.x_m - float_config.gains.x_ref_m).abs();
            cap_differs += 1;
        }
        // (The integer law's sum advances after its duty is out.)
        integer.finish_integer_step();
        let (zf, zn) = (float.integral_m_s(), integer.integral_m_s());
        assert!((zf - zn).abs() <= allowance + 1e-4 * zf.abs().max(1e-3), "step {i}: z float {zf} vs integer {zn}, allowance {allowance}");
        z_max = z_max.max(zf.abs());
    }
    println!("LQI + feed-forward, integer vs float: {differing} of {steps} duties differ by one count, {capped} at the cap, the cap differs in {cap_differs}, |z| up to {z_max:.3e} m s");
    assert!(cap_differs * 200 < steps as usize, "{cap_differs} steps part the sums");
    assert!(differing * 100 < steps as usize, "{differing} of {steps}");
    assert!(capped > 0 && capped * 4 < steps as usize * 3, "the wander meets the cap in some steps, not all: {capped}");
    let z_limit = 0.5 / LQI_K_I.abs() as f32;
    assert!(z_max > 0.5 * z_limit, "the integral winds up: |z| {z_max} of {z_limit}");
}
