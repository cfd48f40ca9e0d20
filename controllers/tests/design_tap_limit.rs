//! How quiet θ can be after the validation campaign's tap, for any
//! controller: the limit behind docs/quiet-balance.md's "θ with the tap".
//!
//! The campaign's tap (up to 0.01 N·s on the bob) lands inside the 15 s
//! steady window in about half the runs, and no shipped design holds both
//! RMS x ≤ 1 cm and RMS θ ≤ one count (6.14 mrad) through it. This asks
//! whether any controller could. The bound: for the linear plant about the
//! upright, full state known, no delay, no quantisation, no friction, any
//! force, the pairs (∫θ², ∫x²) a controller can reach after an impulse
//! form a convex set, and the cheap-control LQR with Q = diag(w, 0, 1, 0)
//! traces its lower-left edge as w sweeps. The least ∫θ² with ∫x² within
//! the x budget is then the least any controller, linear or not, can reach.
//! The real loop (2 ms samples, 0.9 ms latency, a 9 ms velocity window,
//! counts, a duty cap, friction) can only do worse.

use controllers::design::{EstimatorChoice, continuous_lqr, controller_config};
use controllers::design::lqr::upright_ab;
use model::Rig;
use nalgebra::{DMatrix, DVector};

/// The campaign's largest tap, N·s (`twin::campaign::CampaignLimits`).
const TAP_N_S: f64 = 0.01;
/// The steady window's length in a 20 s run, s (5 s after the catch on).
const WINDOW_S: f64 = 15.0;
/// Step 13's targets: one pendulum count, 1 cm.
const ONE_COUNT_RAD: f64 = std::f64::consts::TAU / 1024.0;
const X_TARGET_M: f64 = 0.01;

/// The velocities a horizontal impulse on the bob gives at the upright:
/// M(q)·Δq̇ = Jᵀ·impulse, with J the bob's horizontal position's Jacobian
/// (1 for x, l for θ; the signs do not change a quadratic cost).
fn tap_state(rig: &Rig) -> DVector<f64> {
    let p = rig.plant();
    let (mc, m, l, i) = (p.cart_mass_kg, p.pendulum_mass_kg, p.com_distance_m, p.inertia_com_kg_m2);
    let mass = DMatrix::from_row_slice(2, 2, &[mc + m, m * l, m * l, m * l * l + i]);
    let impulse = DVector::from_row_slice(&[TAP_N_S, TAP_N_S * l]);
    let dq = mass.lu().solve(&impulse).expect("the mass matrix is positive definite");
    // State order (θ, θ̇, x, ẋ).
    DVector::from_row_slice(&[0.0, dq[1], 0.0, dq[0]])
}

/// RMS θ, RMS x over the window and peak |F| of the closed loop's answer
/// to the tap, by the exact transition matrix over 0.5 ms steps.
struct Response {
    rms_theta_rad: f64,
    rms_x_m: f64,
    peak_force_n: f64,
}

fn response(a: &DMatrix<f64>, b: &DMatrix<f64>, k: &DMatrix<f64>, s0: &DVector<f64>) -> Response {
    let h = 0.0005;
    let acl = a - b * k;
    let step = (&acl * h).exp();
    let mut s = s0.clone();
    let (mut theta2, mut x2, mut peak) = (0.0, 0.0, 0.0_f64);
    let steps = (WINDOW_S / h) as usize;
    for _ in 0..steps {
        let next = &step * &s;
        // Trapezoids of θ² and x² over the step.
        theta2 += 0.5 * h * (s[0] * s[0] + next[0] * next[0]);
        x2 += 0.5 * h * (s[2] * s[2] + next[2] * next[2]);
        peak = peak.max((k * &s)[0].abs());
        s = next;
    }
    Response { rms_theta_rad: (theta2 / WINDOW_S).sqrt(), rms_x_m: (x2 / WINDOW_S).sqrt(), peak_force_n: peak }
}

/// The least RMS θ over designs Q = diag(w, 0, 1, 0), R = r that keep RMS
/// x within the target and the peak force within `force_limit_n`; with its
/// RMS x and peak force.
fn least_theta(rig: &Rig, rs: &[f64], force_limit_n: f64) -> Option<Response> {
    let (a, b) = upright_ab(rig);
    let s0 = tap_state(rig);
    let mut best: Option<Response> = None;
    for &r in rs {
        for e in 0..=48 {
            let w = 10f64.powf(-2.0 + 6.0 * e as f64 / 48.0);
            let q = DMatrix::from_diagonal(&DVector::from_row_slice(&[w, 0.0, 1.0, 0.0]));
            let Ok(design) = continuous_lqr(&a, &b, &q, &DMatrix::from_element(1, 1, r)) else { continue };
            let out = response(&a, &b, &design.k, &s0);
            if out.rms_x_m <= X_TARGET_M && out.peak_force_n <= force_limit_n && best.as_ref().is_none_or(|b| out.rms_theta_rad < b.rms_theta_rad) {
                best = Some(out);
            }
        }
    }
    best
}

#[test]
fn no_force_however_large_keeps_theta_well_under_one_count_through_the_largest_tap_with_x_within_1_cm() {
    let rig = Rig::seed();
    // Cheap control: the edge of what any controller reaches. Two small r
    // agree, so the sweep has reached the limit r → 0 (below 1e-8 the
    // Riccati solution loses its digits).
    let cheap = least_theta(&rig, &[1e-7], f64::INFINITY).expect("some design keeps x within 1 cm");
    let cheaper = least_theta(&rig, &[1e-8], f64::INFINITY).expect("some design keeps x within 1 cm");
    println!(
        "any force: RMS theta {:.3} mrad ({:.3} counts), RMS x {:.2} mm, peak force {:.0} N (r = 1e-7); {:.3} mrad at r = 1e-8",
        cheap.rms_theta_rad * 1e3,
        cheap.rms_theta_rad / ONE_COUNT_RAD,
        cheap.rms_x_m * 1e3,
        cheap.peak_force_n,
        cheaper.rms_theta_rad * 1e3
    );
    assert!((cheap.rms_theta_rad - cheaper.rms_theta_rad).abs() < 0.01 * cheaper.rms_theta_rad, "the sweep has not reached the cheap-control limit");
    // The tap alone takes over 90 % of the θ budget even for a controller
    // with no delay, no noise and unlimited force: whatever the steady
    // state adds (≈ 3 mrad RMS across the campaign without taps) is over it.
    assert!(cheaper.rms_theta_rad > 0.9 * ONE_COUNT_RAD, "{} rad", cheaper.rms_theta_rad);
}

#[test]
fn within_the_force_the_duty_cap_gives_no_linear_design_meets_both_targets_through_the_largest_tap() {
    let rig = Rig::seed();
    // The force the capped duty gives the cart at rest: m₁·c·V·cap/255
    // (the identified actuator; back-EMF only lowers it when moving).
    let config = controller_config(&rig, [0.0; 4], 0.002, EstimatorChoice::BackwardDifference).expect("the seed's configuration");
    let force_n = (config.cart_mass_kg * config.actuator_c_m_s2_per_v * config.supply_v) as f64 * config.duty_cap as f64 / config.pwm_max as f64;
    let rs: Vec<f64> = (0..=12).map(|e| 10f64.powf(-6.0 + 0.5 * e as f64)).collect();
    let best = least_theta(&rig, &rs, force_n);
    match &best {
        Some(b) => println!(
            "peak force <= {force_n:.2} N: RMS theta {:.3} mrad ({:.3} counts), RMS x {:.2} mm, peak {:.2} N",
            b.rms_theta_rad * 1e3,
            b.rms_theta_rad / ONE_COUNT_RAD,
            b.rms_x_m * 1e3,
            b.peak_force_n
        ),
        None => println!("peak force <= {force_n:.2} N: no design keeps x within 1 cm"),
    }
    assert!(best.is_none_or(|b| b.rms_theta_rad > ONE_COUNT_RAD), "a linear design within the cap meets both targets");
}
