//! The sampled-data loop as one discrete state space, from the plant input
//! u to the controller's command v: ξₖ₊₁ = A·ξₖ + b·uₖ, vₖ = c·ξₖ.
//!
//! ξ holds the plant at the sample, the commands still in flight (the
//! latency), and every state the controller keeps between steps: the
//! backward difference's past positions, the tracking filters, the
//! balancing filter's prior and last force, the integral's sum. Each of
//! the controller's signals is a row over ξ (a linear functional), built
//! in the order the step computes it (`controllers::Controller::step`),
//! so the model follows the flashed arithmetic step for step, only without
//! the roundings, the clamps and the duty's truncation.
//!
//! The controller never sees u: its filter is told the force it decided
//! itself, and the actuator's inverse uses its own velocity estimate. So
//! a gain or a phase inserted at u perturbs exactly what the real motor
//! would (a supply sag, a motor constant off, an extra delay).

use nalgebra::{DMatrix, DVector};

use model::Rig;
use model::linear::{self, Equilibrium};

use super::{Drive, Estimation, LoopSpec};

pub(super) struct Loop {
    pub a: DMatrix<f64>,
    pub b: DVector<f64>,
    /// 1 × n.
    pub c: DMatrix<f64>,
}

/// e^{[A B; 0 0]·τ}: the state transition and the input integral over τ.
fn block_exp(a: &DMatrix<f64>, b: &DMatrix<f64>, tau: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = a.nrows();
    let mut m = DMatrix::zeros(n + 1, n + 1);
    m.view_mut((0, 0), (n, n)).copy_from(&(a * tau));
    m.view_mut((0, n), (n, 1)).copy_from(&(b * tau));
    let e = m.exp();
    (e.view((0, 0), (n, n)).into_owned(), e.view((0, n), (n, 1)).into_owned())
}

/// The plant about the upright with u as its input, continuous time. With
/// a DC motor, u is the force the motor gives at standstill and the
/// back-EMF takes its share at speed; the rotor adds its reflected inertia
/// to the cart.
fn plant_continuous(rig: &Rig, drive: &Drive) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut p = rig.plant();
    let mut back_emf_n_s_m = 0.0;
    if let Drive::Motor { reflected_kg, back_emf_n_s_m: b, .. } = drive {
        p.cart_mass_kg += reflected_kg;
        back_emf_n_s_m = *b;
    }
    let lin = linear::linearise(&p, Equilibrium::Upright);
    let mut a = DMatrix::from_fn(4, 4, |r, c| lin.a[(r, c)]);
    let b = DMatrix::from_fn(4, 1, |r, _| lin.b[r]);
    for r in 0..4 {
        a[(r, 3)] -= b[(r, 0)] * back_emf_n_s_m;
    }
    (a, b)
}

fn unit(n: usize, i: usize) -> DVector<f64> {
    let mut v = DVector::zeros(n);
    v[i] = 1.0;
    v
}

pub(super) fn build(rig: &Rig, spec: &LoopSpec) -> Loop {
    let t = spec.period_s;
    let (a_c, b_c) = plant_continuous(rig, &spec.drive);
    let whole = (spec.latency_s / t).floor() as usize;
    let frac = spec.latency_s - whole as f64 * t;
    // Over one period the input is the command of `whole + 1` samples ago
    // until `frac`, then the one of `whole` samples ago.
    let (phi, _) = block_exp(&a_c, &b_c, t);
    let (e_rest, g_rest) = block_exp(&a_c, &b_c, t - frac);
    let (_, g_frac) = block_exp(&a_c, &b_c, frac);
    let gamma_late = &e_rest * &g_frac;
    let gamma_now = g_rest;

    let span = match spec.estimation {
        Estimation::BackwardDifference { samples } => samples.max(2) - 1,
        _ => 0,
    };
    let tracking = matches!(spec.estimation, Estimation::Tracking { .. });
    let observer = matches!(spec.estimation, Estimation::Observer(_));
    let nu = whole + 1;
    let mut at = 4;
    let mut take = |k: usize| {
        let i = at;
        at += k;
        i
    };
    // Where each group of states sits in ξ: u_{k−1} … u_{k−whole−1};
    // θ_{k−1} … θ_{k−span} then x's (backward difference); (position,
    // velocity, acceleration) of θ's tracking filter then x's; the balancing
    // filter's prior (θ, θ̇, x, ẋ, d) and its last force; the integral.
    let inputs = take(nu);
    let history = take(2 * span);
    let tracking_at = take(if tracking { 6 } else { 0 });
    let prior = take(if observer { 6 } else { 0 });
    let integral = take(usize::from(spec.integral.is_some()));
    let n = at;
    let e = |i: usize| unit(n, i);

    let mut a = DMatrix::zeros(n, n);
    let mut b = DVector::zeros(n);
    let set_row = |a: &mut DMatrix<f64>, row: usize, v: &DVector<f64>| {
        for j in 0..n {
            a[(row, j)] += v[j];
        }
    };

    // The plant over the period, and the commands moving through the delay.
    a.view_mut((0, 0), (4, 4)).copy_from(&phi);
    for r in 0..4 {
        if whole == 0 {
            b[r] += gamma_now[(r, 0)];
        } else {
            a[(r, inputs + whole - 1)] += gamma_now[(r, 0)];
        }
        a[(r, inputs + whole)] += gamma_late[(r, 0)];
    }
    b[inputs] = 1.0;
    for i in 1..nu {
        a[(inputs + i, inputs + i - 1)] = 1.0;
    }

    // What the encoders give this sample.
    let (theta, x) = (e(0), e(2));

    // The per-axis velocities (the fallback and the inverse's ẋ when there
    // is no balancing filter).
    let (theta_dot, x_dot) = match spec.estimation {
        // An ideal estimator; the balancing filter replaces these below.
        Estimation::TrueState | Estimation::Observer(_) => (e(1), e(3)),
        Estimation::BackwardDifference { .. } => {
            let per_s = 1.0 / (span as f64 * t);
            let oldest = |axis: usize| e(history + axis * span + span - 1);
            for axis in 0..2 {
                let here = if axis == 0 { &theta } else { &x };
                let h = history + axis * span;
                set_row(&mut a, h, here);
                for i in 1..span {
                    a[(h + i, h + i - 1)] = 1.0;
                }
            }
            ((&theta - oldest(0)) * per_s, (&x - oldest(1)) * per_s)
        }
        Estimation::Tracking { alpha, beta, gamma } => {
            let mut velocity = Vec::new();
            for axis in 0..2 {
                let measured = if axis == 0 { &theta } else { &x };
                let s = tracking_at + 3 * axis;
                let (p, v, acc) = (e(s), e(s + 1), e(s + 2));
                let predicted_p = &p + &v * t + &acc * (0.5 * t * t);
                let predicted_v = &v + &acc * t;
                let innovation = measured - &predicted_p;
                let new_v = &predicted_v + &innovation * (beta / t);
                set_row(&mut a, s, &(&predicted_p + &innovation * alpha));
                set_row(&mut a, s + 1, &new_v);
                set_row(&mut a, s + 2, &(&acc + &innovation * (2.0 * gamma / (t * t))));
                velocity.push(new_v);
            }
            (velocity[0].clone(), velocity[1].clone())
        }
    };

    // The estimate the law uses, and the disturbance it cancels.
    let (estimate, disturbance) = match &spec.estimation {
        Estimation::Observer(o) => {
            // Without a disturbance state its row of M is zero and d̂ stays
            // 0: leave it out (in ξ it would be a dead integrator at z = 1).
            let has_disturbance = o.correction[4] != [0.0, 0.0];
            let p = |i: usize| e(prior + i);
            let innovation_theta = &theta - p(0);
            let innovation_x = &x - p(2);
            let corrected: Vec<DVector<f64>> =
                (0..5).map(|i| p(i) + &innovation_theta * o.correction[i][0] + &innovation_x * o.correction[i][1]).collect();
            (
                [corrected[0].clone(), corrected[1].clone(), corrected[2].clone(), corrected[3].clone()],
                has_disturbance.then(|| corrected[4].clone()),
            )
        }
        _ => ([theta.clone(), theta_dot, x.clone(), x_dot], None),
    };
    let mut request = DVector::zeros(n);
    for (j, row) in estimate.iter().enumerate() {
        request -= row * spec.k[j];
    }
    if let Some(d) = &disturbance {
        request -= d;
    }
    if let Some(i) = &spec.integral {
        request -= e(integral) * i.k_i;
        // z += T·(x − x_ref), on the measured x.
        let mut next = e(integral);
        next += &x * i.period_s;
        set_row(&mut a, integral, &next);
    }
    // Inside its band the feed-forward is a ramp: more gain on small
    // requests (`controllers::compensation`).
    let (force, friction) = match &spec.dead_band {
        Some(f) => (&request * (1.0 + f.offset_n * f.per_band_n), &request * (f.coulomb_n * f.per_band_n)),
        None => (request.clone(), DVector::zeros(n)),
    };
    let x_dot_used = &estimate[3];
    let (command, duty) = match &spec.drive {
        Drive::Force => (force.clone(), None),
        Drive::Motor { duty_per_n, duty_per_m_s, u_per_duty_n, .. } => {
            let duty = &force * *duty_per_n - x_dot_used * *duty_per_m_s;
            (&duty * *u_per_duty_n, Some(duty))
        }
    };
    if let Estimation::Observer(o) = &spec.estimation {
        // What the filter is told: the force its forward model gives the
        // duty (the force itself without a motor), less the friction the
        // feed-forward pays.
        let applied = match &duty {
            Some(duty) => duty * o.force_per_duty_n + x_dot_used * o.force_per_m_s,
            None => force.clone(),
        };
        let told = applied - &friction;
        // The prior for the next sample (`Observer::predict`).
        let last = e(prior + 5);
        let d = disturbance.clone().unwrap_or_else(|| DVector::zeros(n));
        for i in 0..4 {
            let mut next = &estimate[0] * o.phi[i][0] + &estimate[1] * o.phi[i][1] + &estimate[3] * o.phi[i][2];
            if i == 2 {
                next += &estimate[2];
            }
            next += &last * o.gamma_old[i] + &told * o.gamma_new[i] + &d * (o.gamma_old[i] + o.gamma_new[i]);
            set_row(&mut a, prior + i, &next);
        }
        set_row(&mut a, prior + 4, &d);
        set_row(&mut a, prior + 5, &told);
    }
    Loop { a, b, c: DMatrix::from_row_slice(1, n, command.as_slice()) }
}
