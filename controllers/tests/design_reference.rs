//! Cross-checks of the Riccati solvers and the Van Loan discretisation against
//! independent references: scalar closed forms, the Riccati difference
//! recursion, and numerical quadrature of the sampled cost.

use controllers::design::{
    care_residual, continuous_lqr, dare_residual, discrete_lqr, sampled_cost, sampled_data_lqr, zoh,
};
use nalgebra::DMatrix;

fn s(v: f64) -> DMatrix<f64> {
    DMatrix::from_element(1, 1, v)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// ẋ = a x + b u, cost ∫ q x² + r u²: p = (a + √(a² + b²q/r))·r/b².
#[test]
fn scalar_care_matches_closed_form() {
    let cases: &[(f64, f64, f64, f64)] = &[
        (1.0, 1.0, 1.0, 1.0),
        (6.1, 22.6, 1.0, 1.0),
        (-2.0, 0.5, 3.0, 0.1),
        (0.0, -4.0, 2.0, 5.0),
        (37.0, 1e-2, 1e3, 1e-3),
    ];
    for &(a, b, q, r) in cases {
        let p_ref = (a + (a * a + b * b * q / r).sqrt()) * r / (b * b);
        let d = continuous_lqr(&s(a), &s(b), &s(q), &s(r)).unwrap();
        let p = d.p[(0, 0)];
        assert!(
            rel(p, p_ref) < 1e-12,
            "a={a} b={b} q={q} r={r}: p={p} ref={p_ref}"
        );
        assert!(rel(d.k[(0, 0)], b * p_ref / r) < 1e-12);
        // Closed loop a − bk = −√(a² + b²q/r).
        let pole = d.closed_loop_eigenvalues[0].0;
        assert!(rel(pole, -(a * a + b * b * q / r).sqrt()) < 1e-12);
        assert!(d.riccati_residual < 1e-12);
    }
}

/// The scalar DARE p = a²p − (abp)²/(r + b²p) + q is the quadratic
/// b²p² + (r − a²r − qb²)p − qr = 0; its positive root.
fn scalar_dare_ref(a: f64, b: f64, q: f64, r: f64) -> f64 {
    let c1 = r - a * a * r - q * b * b;
    (-c1 + (c1 * c1 + 4.0 * b * b * q * r).sqrt()) / (2.0 * b * b)
}

#[test]
fn scalar_dare_matches_closed_form() {
    let cases: &[(f64, f64, f64, f64)] = &[
        (1.0, 1.0, 1.0, 1.0),
        (1.2, 0.3, 2.0, 0.5),
        (0.5, -1.0, 1.0, 10.0),
        (-3.0, 2.0, 0.1, 1.0),
        (1.0001, 0.01, 1.0, 1.0),
    ];
    for &(a, b, q, r) in cases {
        let p_ref = scalar_dare_ref(a, b, q, r);
        let d = discrete_lqr(&s(a), &s(b), &s(q), &s(r), None).unwrap();
        let p = d.p[(0, 0)];
        assert!(
            rel(p, p_ref) < 1e-11,
            "a={a} b={b} q={q} r={r}: p={p} ref={p_ref}"
        );
        let k_ref = a * b * p_ref / (r + b * b * p_ref);
        assert!(rel(d.k[(0, 0)], k_ref) < 1e-11);
        assert!(d.closed_loop_magnitudes()[0] < 1.0);
        assert!(d.riccati_residual < 1e-12);
    }
}

/// With a cross term the scalar DARE reduces to the plain one on
/// ā = a − bn/r, q̄ = q − n²/r, and k = (abp + n)/(r + b²p).
#[test]
fn scalar_dare_with_cross_term_matches_closed_form() {
    let (a, b, q, r, n) = (1.1, 0.4, 2.0, 0.7, 0.3);
    let a_bar = a - b * n / r;
    let q_bar = q - n * n / r;
    let p_ref = scalar_dare_ref(a_bar, b, q_bar, r);
    let d = discrete_lqr(&s(a), &s(b), &s(q), &s(r), Some(&s(n))).unwrap();
    assert!(rel(d.p[(0, 0)], p_ref) < 1e-11);
    let k_ref = (a * b * p_ref + n) / (r + b * b * p_ref);
    assert!(
        rel(d.k[(0, 0)], k_ref) < 1e-11,
        "k={} ref={k_ref}",
        d.k[(0, 0)]
    );
}

fn cartpole() -> (DMatrix<f64>, DMatrix<f64>) {
    let (m1, m2, l, g) = (0.103, 0.066, 0.43, 9.8);
    #[rustfmt::skip]
    let a = DMatrix::from_row_slice(4, 4, &[
        0.0, 1.0, 0.0, 0.0,
        g * (m1 + m2) / (l * m1), 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 1.0,
        g * m2 / m1, 0.0, 0.0, 0.0,
    ]);
    let b = DMatrix::from_column_slice(4, 1, &[0.0, 1.0 / (l * m1), 0.0, 1.0 / m1]);
    (a, b)
}

/// The Riccati difference recursion, run to its fixed point, is an
/// independent (slow, but simple) DARE solver.
fn riccati_recursion(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: &DMatrix<f64>,
) -> DMatrix<f64> {
    let mut p = q.clone();
    for _ in 0..200_000 {
        let s = b.transpose() * &p * a + n.transpose();
        let big_r = r + b.transpose() * &p * b;
        let next = a.transpose() * &p * a - s.transpose() * big_r.try_inverse().unwrap() * &s + q;
        let next = (&next + next.transpose()) * 0.5;
        let change = (&next - &p).norm();
        p = next;
        if change <= 1e-15 * p.norm() {
            break;
        }
    }
    p
}

#[test]
fn dare_agrees_with_riccati_recursion_on_the_cartpole() {
    let (a, b) = cartpole();
    let t = 0.01;
    let (ad, bd) = zoh(&a, &b, t).unwrap();
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![10.0, 1.0, 5.0, 1.0]));
    let r = s(0.5);
    let zero = DMatrix::zeros(4, 1);
    let p_ref = riccati_recursion(&ad, &bd, &q, &r, &zero);
    let d = discrete_lqr(&ad, &bd, &q, &r, None).unwrap();
    let err = (&d.p - &p_ref).norm() / p_ref.norm();
    assert!(err < 1e-9, "relative difference {err:e}");
    let res = dare_residual(&ad, &bd, &q, &r, None, &d.p).unwrap();
    assert!((res - d.riccati_residual).abs() < 1e-15);
    // A recursion fixed point is a solution too: its residual is small.
    assert!(dare_residual(&ad, &bd, &q, &r, None, &p_ref).unwrap() < 1e-9);
}

/// Trapezoid/Simpson quadrature of W = ∫₀ᵀ exp(Āᵀs) Qz exp(Ās) ds, with
/// Ā = [[A, B], [0, 0]], checks the Van Loan block layout independently.
#[test]
fn van_loan_blocks_match_quadrature() {
    let (a, b) = cartpole();
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![3.0, 1.0, 2.0, 0.5]));
    let r = s(0.7);
    let t = 0.05;
    let (ad, bd, cost) = sampled_cost(&a, &b, &q, &r, t).unwrap();
    let (ad_ref, bd_ref) = zoh(&a, &b, t).unwrap();
    assert!((&ad - &ad_ref).abs().max() < 1e-12);
    assert!((&bd - &bd_ref).abs().max() < 1e-12);

    let mut abar = DMatrix::zeros(5, 5);
    abar.view_mut((0, 0), (4, 4)).copy_from(&a);
    abar.view_mut((0, 4), (4, 1)).copy_from(&b);
    let mut qz = DMatrix::zeros(5, 5);
    qz.view_mut((0, 0), (4, 4)).copy_from(&q);
    qz[(4, 4)] = r[(0, 0)];
    let steps = 2000; // even, Simpson
    let h = t / steps as f64;
    let mut w = DMatrix::<f64>::zeros(5, 5);
    for i in 0..=steps {
        let e = (&abar * (i as f64 * h)).exp();
        let f = e.transpose() * &qz * e;
        let c = if i == 0 || i == steps {
            1.0
        } else if i % 2 == 1 {
            4.0
        } else {
            2.0
        };
        w += f * (c * h / 3.0);
    }
    let scale = w.abs().max();
    let qd_err = (&cost.qd - w.view((0, 0), (4, 4))).abs().max() / scale;
    let nd_err = (&cost.nd - w.view((0, 4), (4, 1))).abs().max() / scale;
    let rd_err = (cost.rd[(0, 0)] - w[(4, 4)]).abs() / scale;
    assert!(qd_err < 1e-10, "Qd {qd_err:e}");
    assert!(nd_err < 1e-10, "Nd {nd_err:e}");
    assert!(rd_err < 1e-10, "Rd {rd_err:e}");
    // The cross term is not negligible: it is O(T²).
    assert!(cost.nd.abs().max() > 1e-4 * scale);
}

#[test]
fn sampled_data_agrees_with_recursion_including_cross_term() {
    let (a, b) = cartpole();
    let q = DMatrix::identity(4, 4);
    let r = s(1.0);
    let t = 0.02;
    let (ad, bd, cost) = sampled_cost(&a, &b, &q, &r, t).unwrap();
    let p_ref = riccati_recursion(&ad, &bd, &cost.qd, &cost.rd, &cost.nd);
    let d = sampled_data_lqr(&a, &b, &q, &r, t).unwrap();
    let err = (&d.p - &p_ref).norm() / p_ref.norm();
    assert!(err < 1e-9, "relative difference {err:e}");
}

#[test]
fn multi_input_care_residual_is_small() {
    // 3 states, 2 inputs, non-diagonal weights.
    #[rustfmt::skip]
    let a = DMatrix::from_row_slice(3, 3, &[
        0.5, 1.0, 0.0,
        -1.0, 0.2, 2.0,
        0.0, 0.3, -0.4,
    ]);
    let b = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 0.0, 0.5, 2.0]);
    let q = DMatrix::from_row_slice(3, 3, &[2.0, 0.5, 0.0, 0.5, 1.0, 0.1, 0.0, 0.1, 3.0]);
    let r = DMatrix::from_row_slice(2, 2, &[1.0, 0.2, 0.2, 0.5]);
    let d = continuous_lqr(&a, &b, &q, &r).unwrap();
    assert_eq!(d.k.shape(), (2, 3));
    let res = care_residual(&a, &b, &q, &r, &d.p).unwrap();
    assert!(res < 1e-13, "residual {res:e}");
    assert!(d.max_real_part() < 0.0);
    // A perturbed P is visibly not a solution, so the residual can fail.
    let bad = &d.p * 1.001;
    assert!(care_residual(&a, &b, &q, &r, &bad).unwrap() > 1e-5);
}
