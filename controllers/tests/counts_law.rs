//! The integer balancing law against the float law it folds: the same
//! duty within one count on trajectories through the whole balancing
//! range, the overflow proof checked at its bounds, and designs it cannot
//! hold refused.

use controllers::config::{ControllerConfig, Gains, VelocityEstimatorKind};
use controllers::counts_law::{CountsFoldError, CountsLaw, CountsWindow, DUTY_FRACTION_BITS};
use controllers::estimator::{BackwardDifference, StateEstimate, TrackingGains};
use controllers::actuator::force_to_duty_scaled;
use controllers::lqr::lqr_force_n;
use proptest::prelude::*;

/// model/rigs/seed/gains-quiet.toml's K (`twin tune`), rounded to f32 as
/// the gains file is.
const QUIET_K: [f32; 4] = [45.89559, 9.523149, -29.94752, -16.713711];

fn config(k: [f32; 4], x_ref_m: f32) -> ControllerConfig {
    let mut c = controllers::fixtures::seed_config();
    c.gains = Gains { k, x_ref_m };
    c
}

/// The float law as the controller runs it for a plain LQR design:
/// positions from counts, the backward difference on the sample instants,
/// K, the force limit, force → duty.
struct FloatLaw {
    config: ControllerConfig,
    theta: BackwardDifference,
    x: BackwardDifference,
    t_us: u32,
}

impl FloatLaw {
    fn new(config: ControllerConfig) -> Self {
        let samples = match config.velocity_estimator {
            VelocityEstimatorKind::BackwardDifference { samples } => samples,
            _ => unreachable!(),
        };
        Self { config, theta: BackwardDifference::with_samples(samples), x: BackwardDifference::with_samples(samples), t_us: 0 }
    }

    fn positions(&self, p: i32, c: i32, offset_m: f32) -> (f32, f32) {
        let d = self.config.derived();
        (p as f32 * d.theta_rad_per_count, offset_m + c as f32 * d.x_m_per_count)
    }

    fn refill(&mut self, p: i32, c: i32, offset_m: f32) -> i16 {
        let (theta, x) = self.positions(p, c, offset_m);
        self.theta.refill(theta, self.t_us);
        self.x.refill(x, self.t_us);
        self.duty(theta, 0.0, x, 0.0)
    }

    fn step(&mut self, p: i32, c: i32, offset_m: f32) -> i16 {
        self.t_us += (self.config.control_period_s * 1e6) as u32;
        let (theta, x) = self.positions(p, c, offset_m);
        let theta_dot = self.theta.update(theta, self.t_us);
        let x_dot = self.x.update(x, self.t_us);
        self.duty(theta, theta_dot, x, x_dot)
    }

    fn duty(&self, theta_rad: f32, theta_dot_rad_s: f32, x_m: f32, x_dot_m_s: f32) -> i16 {
        let estimate = StateEstimate { theta_rad, theta_dot_rad_s, x_m, x_dot_m_s };
        let force = lqr_force_n(&self.config.gains, &estimate, self.config.force_limit_n);
        force_to_duty_scaled(force, x_dot_m_s, &self.config.derived().actuator)
    }
}

struct IntegerLaw {
    config: ControllerConfig,
    law: CountsLaw,
    theta: CountsWindow,
    x: CountsWindow,
}

impl IntegerLaw {
    fn new(config: &ControllerConfig) -> Self {
        let law = CountsLaw::fold(config).expect("the design folds");
        Self { config: *config, law, theta: CountsWindow::new(law.window_intervals), x: CountsWindow::new(law.window_intervals) }
    }

    fn refill(&mut self, p: i32, c: i32, offset_m: f32) -> i16 {
        self.theta.refill(p);
        self.x.refill(c);
        self.law.duty(&self.law.cart_bias(&self.config, offset_m), p, 0, c, 0, 0, 0)
    }

    fn step(&mut self, p: i32, c: i32, offset_m: f32) -> i16 {
        let (dp, k) = self.theta.update(p);
        let (dc, _) = self.x.update(c);
        self.law.duty(&self.law.cart_bias(&self.config, offset_m), p, dp, c, dc, k, 0)
    }
}

/// A trajectory inside the balancing range: θ within ±`theta_counts` (the
/// kill is at 128), x within ±`x_m`, each moving by a random velocity
/// (at most `theta_speed`, `x_speed` counts per period) that changes a
/// little each period; a refill (a zero change) every `refill_every` steps.
#[derive(Debug, Clone)]
struct Trajectory {
    seed: u64,
    steps: usize,
    refill_every: usize,
    theta_counts: f64,
    theta_speed: f64,
    x_m: f64,
    x_speed: f64,
}

/// Near upright, as while balancing: the duty mostly below the cap.
const BALANCING: Trajectory = Trajectory { seed: 0, steps: 5_000, refill_every: 1_237, theta_counts: 8.0, theta_speed: 1.0, x_m: 0.05, x_speed: 15.0 };
/// The whole range the kill rules allow, fast: mostly at the cap.
const WIDE: Trajectory = Trajectory { seed: 0, steps: 5_000, refill_every: 1_237, theta_counts: 100.0, theta_speed: 12.0, x_m: 0.3, x_speed: 150.0 };

fn xorshift(state: &mut u64) -> f64 {
    *state ^= *state << 13;
    *state ^= *state >> 7;
    *state ^= *state << 17;
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

struct Comparison {
    steps: usize,
    differ: usize,
    worst: i32,
    unsaturated: usize,
}

fn compare(config: &ControllerConfig, offset_m: f32, t: &Trajectory) -> Comparison {
    let mut float = FloatLaw::new(*config);
    let mut int = IntegerLaw::new(config);
    let d = config.derived();
    // x = offset + c·rx: c's range for |x| ≤ 0.3 m.
    let c_centre = -(offset_m / d.x_m_per_count) as f64;
    let c_half = t.x_m / d.x_m_per_count as f64;
    let mut rng = t.seed | 1;
    let (mut p, mut c) = (0.0f64, c_centre);
    let (mut vp, mut vc) = (0.0f64, 0.0f64);
    let mut out = Comparison { steps: 0, differ: 0, worst: 0, unsaturated: 0 };
    for step in 0..t.steps {
        vp = (vp + (xorshift(&mut rng) - 0.5) * t.theta_speed / 4.0).clamp(-t.theta_speed, t.theta_speed);
        vc = (vc + (xorshift(&mut rng) - 0.5) * t.x_speed / 4.0).clamp(-t.x_speed, t.x_speed);
        p = (p + vp).clamp(-t.theta_counts, t.theta_counts);
        c = (c + vc).clamp(c_centre - c_half, c_centre + c_half);
        let (pi, ci) = (p.round() as i32, c.round() as i32);
        let (a, b) = if step % t.refill_every == 0 {
            (float.refill(pi, ci, offset_m), int.refill(pi, ci, offset_m))
        } else {
            (float.step(pi, ci, offset_m), int.step(pi, ci, offset_m))
        };
        let diff = (a as i32 - b as i32).abs();
        out.steps += 1;
        out.worst = out.worst.max(diff);
        if diff != 0 {
            out.differ += 1;
        }
        if a.abs() < config.duty_cap {
            out.unsaturated += 1;
        }
    }
    out
}

#[test]
fn the_integer_law_gives_the_float_laws_duty_within_one_count() {
    // The tuned design and the builder's own, homed (offset +half-travel)
    // and as `Controller::new_running` starts (offset 0), a set-point off
    // the centre too.
    for (k, x_ref, offset) in [(QUIET_K, 0.0, 0.4625), (QUIET_K, 0.0, 0.0), (QUIET_K, 0.05, 0.4625), (controllers::fixtures::seed_config().gains.k, 0.0, 0.4625)] {
        let config = config(k, x_ref);
        for (name, kind) in [("balancing", BALANCING), ("wide", WIDE)] {
            let (mut steps, mut differ, mut worst, mut unsaturated) = (0, 0, 0, 0);
            for seed in 1..=20u64 {
                let c = compare(&config, offset, &Trajectory { seed: seed * 0x9E37_79B9, ..kind.clone() });
                steps += c.steps;
                differ += c.differ;
                worst = worst.max(c.worst);
                unsaturated += c.unsaturated;
            }
            eprintln!("K {k:?}, x_ref {x_ref}, offset {offset}, {name}: {differ} of {steps} steps differ by one count, {unsaturated} below the cap");
            assert!(worst <= 1, "K {k:?}, {name}: worst difference {worst} counts");
            if name == "balancing" {
                // The comparison must exercise the law, not only the cap...
                assert!(unsaturated > steps / 2, "{unsaturated} of {steps} below the cap");
            }
            // ...and a one-count difference is a truncation at a whole
            // duty: rare (a wrong fold would differ on most steps).
            assert!(differ * 100 < steps, "{name}: {differ} of {steps} steps differ");
        }
    }
}

/// The law's sum in i128 from the same folded gains, the differences over
/// k intervals scaled by exactly n/k (rationals; k = n is the full window),
/// held to the bounds as the step holds them: what the i32 step must give
/// if nothing overflows.
fn reference_duty(law: &CountsLaw, bias: i32, p: i32, dp: i32, c: i32, dc: i32, k: u8) -> i16 {
    let (n, k) = (law.window_intervals as i128, k as i128);
    let one = 1i128 << DUTY_FRACTION_BITS;
    let dp_k = (dp as i128 * n).clamp(-(law.theta_window_counts_max as i128) * k, law.theta_window_counts_max as i128 * k);
    let dc_k = (dc as i128 * n).clamp(-(law.x_window_counts_max as i128) * k, law.x_window_counts_max as i128 * k);
    let position = law.gains.per_theta_count as i128 * p as i128 + law.gains.per_x_count as i128 * c as i128 + bias as i128;
    let velocity = (law.gains.per_theta_window_count as i128 * dp_k + law.gains.per_x_window_count as i128 * dc_k) / k;
    let limit = law.force_limit as i128;
    let force = (position + velocity).clamp(-limit, limit);
    let cap = law.duty_cap as i128 * one;
    let d = (force - law.back_emf_per_x_window_count as i128 * dc_k / k).clamp(-cap, cap);
    (if d < 0 { -((-d) / one) } else { d / one }) as i16
}

#[test]
fn the_sums_fit_at_every_corner_of_the_proven_bounds() {
    // In a release build an overflow wraps instead of panicking: the wide
    // reference is what catches it. With the full window the step is
    // exact; after a refill (k < n) n/k is rounded to 2⁻¹², within a count.
    for k in [QUIET_K, controllers::fixtures::seed_config().gains.k] {
        let law = CountsLaw::fold(&config(k, 0.0)).unwrap();
        let bias = law.cart_bias(&config(k, 0.0), 0.4625);
        for intervals in 1..=law.window_intervals {
            for corner in 0..16u32 {
                for scale in [1, 2, 3] {
                    let sign = |bit: u32| if corner & (1 << bit) != 0 { 1 } else { -1 };
                    let p = sign(0) * law.theta_counts_max;
                    let dp = sign(1) * law.theta_window_counts_max / scale;
                    let c = sign(2) * law.x_counts_max;
                    let dc = sign(3) * law.x_window_counts_max / scale;
                    let got = law.duty(&bias, p, dp, c.wrapping_add(bias.centre_counts), dc, intervals, 0);
                    let want = reference_duty(&law, bias.bias, p, dp, c, dc, intervals);
                    if intervals == law.window_intervals {
                        assert_eq!(got, want, "corner {corner:04b}/{scale}");
                    } else {
                        assert!((got as i32 - want as i32).abs() <= 1, "k {intervals}, corner {corner:04b}/{scale}: {got} vs {want}");
                    }
                }
            }
        }
    }
}

proptest! {
    #[test]
    fn after_a_refill_the_step_follows_the_exact_ratio(
        fp in -1.0f64..1.0, fdp in -0.2f64..0.2, fc in -1.0f64..1.0, fdc in -0.05f64..0.05, intervals in 1u8..9,
    ) {
        let law = CountsLaw::fold(&config(QUIET_K, 0.0)).unwrap();
        let bias = law.cart_bias(&config(QUIET_K, 0.0), 0.4625);
        let p = (fp * law.theta_counts_max as f64 / 8.0) as i32;
        let dp = (fdp * law.theta_window_counts_max as f64) as i32;
        let c = (fc * law.x_counts_max as f64 / 8.0) as i32;
        let dc = (fdc * law.x_window_counts_max as f64) as i32;
        let got = law.duty(&bias, p, dp, c.wrapping_add(bias.centre_counts), dc, intervals, 0);
        let want = reference_duty(&law, bias.bias, p, dp, c, dc, intervals);
        prop_assert!((got as i32 - want as i32).abs() <= 1, "{} vs {}", got, want);
    }

    #[test]
    fn the_step_equals_its_wide_reference_inside_the_bounds(
        fp in -1.0f64..1.0, fdp in -1.0f64..1.0, fc in -1.0f64..1.0, fdc in -1.0f64..1.0,
    ) {
        let law = CountsLaw::fold(&config(QUIET_K, 0.0)).unwrap();
        let bias = law.cart_bias(&config(QUIET_K, 0.0), 0.4625);
        let p = (fp * law.theta_counts_max as f64) as i32;
        let dp = (fdp * law.theta_window_counts_max as f64) as i32;
        let c = (fc * law.x_counts_max as f64) as i32;
        let dc = (fdc * law.x_window_counts_max as f64) as i32;
        let got = law.duty(&bias, p, dp, c.wrapping_add(bias.centre_counts), dc, law.window_intervals, 0);
        prop_assert_eq!(got, reference_duty(&law, bias.bias, p, dp, c, dc, law.window_intervals));
    }

    #[test]
    fn any_input_gives_a_duty_within_the_cap(
        p in any::<i32>(), dp in any::<i32>(), c in any::<i32>(), dc in any::<i32>(), k in 0u8..=12, offset in -1.0f32..1.0,
    ) {
        // Counters far outside the bounds (a wrong zero, a glitch) are
        // clamped: never an overflow, never more than the cap.
        let law = CountsLaw::fold(&config(QUIET_K, 0.0)).unwrap();
        let duty = law.duty(&law.cart_bias(&config(QUIET_K, 0.0), offset), p, dp, c, dc, k, 0);
        prop_assert!(duty.abs() <= law.duty_cap);
    }
}

#[test]
fn designs_the_integers_cannot_hold_are_refused_with_the_reason() {
    let huge = CountsLaw::fold(&config([900.0, 190.0, -600.0, -330.0], 0.0));
    match huge {
        Err(CountsFoldError::Overflow { worst, with_catch: false }) => {
            assert!(worst > i32::MAX as f64);
            let message = CountsFoldError::Overflow { worst, with_catch: false }.to_string();
            assert!(message.contains("too large for the integer law"), "{message}");
        }
        other => panic!("{other:?}"),
    }
    let mut tracking = config(QUIET_K, 0.0);
    tracking.velocity_estimator = VelocityEstimatorKind::Tracking(TrackingGains::SEED_2MS);
    assert_eq!(CountsLaw::fold(&tracking), Err(CountsFoldError::NotBackwardDifference));
    let mut with_integral = config(QUIET_K, 0.0);
    with_integral.balance.integral = Some(controllers::compensation::IntegralAction { k_i: 10.0, period_s: 0.002, z_limit_m_s: 0.1 });
    assert!(CountsLaw::fold(&with_integral).is_ok_and(|l| l.integral.is_some() && l.dead_band.is_none()));
    let mut huge_sum = with_integral;
    huge_sum.balance.integral = Some(controllers::compensation::IntegralAction { k_i: 1e-9, period_s: 0.002, z_limit_m_s: 1e9 });
    assert_eq!(CountsLaw::fold(&huge_sum), Err(CountsFoldError::Addition(controllers::counts_additions::AdditionFoldError::TooLarge)));
    let mut no_mass = config(QUIET_K, 0.0);
    no_mass.cart_mass_kg = 0.0;
    assert_eq!(CountsLaw::fold(&no_mass), Err(CountsFoldError::BadScales));
}

#[test]
fn the_integer_law_takes_no_more_room_than_the_float_estimators_but_for_the_catch() {
    // The controller holds one or the other in an enum (controller.rs), so
    // whatever the integer law holds beyond the float side (two per-axis
    // estimators and their shared timing) every build pays in RAM. Only
    // the catch may cost that: its constants (K, timing, cart biases), the
    // gains it blends into and its phase, and the two cart biases the
    // fold keeps so that no zero change works them out in the step
    // (measured on the AVR: static RAM 889 -> 971 B in every build).
    use controllers::counts_catch::{CatchPhase, CountsCatch};
    use controllers::counts_law::{CartBias, CountsEstimator, CountsGains};
    use controllers::estimator::{SharedTiming, VelocityEstimator};
    use core::mem::size_of;
    let counts = size_of::<CountsEstimator>();
    let float = 2 * size_of::<VelocityEstimator>() + size_of::<SharedTiming>();
    let catch = size_of::<Option<CountsCatch>>() + size_of::<CountsGains>() + size_of::<CatchPhase>() + 2 * size_of::<i32>() + 2 * size_of::<CartBias>();
    println!("CountsEstimator {counts} B, the float estimators {float} B, the catch's share {catch} B (host)");
    assert!(counts <= float + catch, "{counts} B > {float} + {catch} B");
}

#[test]
fn a_window_after_a_refill_spans_the_intervals_it_has() {
    let mut w = CountsWindow::new(9);
    w.refill(100);
    for k in 1..=9u8 {
        assert_eq!(w.update(100 + k as i32), (k as i32, k));
    }
    // Full: the change over the last nine periods.
    assert_eq!(w.update(110), (9, 9));
    assert_eq!(w.update(111), (9, 9));
    w.shift(-1024);
    assert_eq!(w.update(111 - 1024 + 1), (9, 9));
}
