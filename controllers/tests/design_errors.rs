//! Bad inputs are refused with the right error variant and a message that
//! says what was wrong.

use controllers::design::{
    DesignError, Method, continuous_lqr, dare_lqr, design, discrete_lqr, sampled_data_lqr, zoh,
};
use nalgebra::DMatrix;

fn cartpole() -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let (m1, m2, l, g) = (0.103, 0.066, 0.43, 9.8);
    #[rustfmt::skip]
    let a = DMatrix::from_row_slice(4, 4, &[
        0.0, 1.0, 0.0, 0.0,
        g * (m1 + m2) / (l * m1), 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 1.0,
        g * m2 / m1, 0.0, 0.0, 0.0,
    ]);
    let b = DMatrix::from_column_slice(4, 1, &[0.0, 1.0 / (l * m1), 0.0, 1.0 / m1]);
    (
        a,
        b,
        DMatrix::identity(4, 4),
        DMatrix::from_element(1, 1, 1.0),
    )
}

#[test]
fn non_symmetric_q_is_refused() {
    let (a, b, mut q, r) = cartpole();
    q[(0, 1)] = 0.5;
    for err in [
        continuous_lqr(&a, &b, &q, &r).unwrap_err(),
        sampled_data_lqr(&a, &b, &q, &r, 0.002).unwrap_err(),
        dare_lqr(&a, &b, &q, &r, 0.002).unwrap_err(),
    ] {
        assert!(
            matches!(err, DesignError::NotSymmetric { what: "Q", .. }),
            "{err:?}"
        );
        let msg = err.to_string();
        assert!(msg.contains("Q is not symmetric"), "{msg}");
    }
}

#[test]
fn tiny_asymmetry_is_tolerated() {
    let (a, b, mut q, r) = cartpole();
    q[(0, 1)] = 1e-14;
    assert!(continuous_lqr(&a, &b, &q, &r).is_ok());
}

#[test]
fn indefinite_q_is_refused() {
    let (a, b, mut q, r) = cartpole();
    q[(2, 2)] = -0.5;
    let err = continuous_lqr(&a, &b, &q, &r).unwrap_err();
    match &err {
        DesignError::NotPositiveSemidefinite {
            what: "Q",
            min_eigenvalue,
            ..
        } => assert!((min_eigenvalue + 0.5).abs() < 1e-12),
        other => panic!("wrong variant {other:?}"),
    }
    let msg = err.to_string();
    assert!(msg.contains("Q is not positive semi-definite"), "{msg}");
    assert!(msg.contains("-5e-1"), "{msg}");
    // Semi-definite (a zero weight on θ̇) is fine.
    q[(2, 2)] = 1.0;
    q[(1, 1)] = 0.0;
    assert!(continuous_lqr(&a, &b, &q, &r).is_ok());
    // But no weight on x leaves the cart-position mode (λ = 0) unobservable
    // from the cost, so there is no stabilising solution: an error, no panic.
    q[(1, 1)] = 1.0;
    q[(2, 2)] = 0.0;
    let err = continuous_lqr(&a, &b, &q, &r).unwrap_err();
    println!("q_x = 0: {err:?}: {err}");
    assert!(
        matches!(
            err,
            DesignError::Singular { .. }
                | DesignError::NoConvergence { .. }
                | DesignError::NoStabilizingSolution { .. }
                | DesignError::NotStabilizing { .. }
                | DesignError::ResidualTooLarge { .. }
        ),
        "{err:?}"
    );
}

#[test]
fn non_positive_r_is_refused() {
    let (a, b, q, _) = cartpole();
    for rv in [0.0, -1.0] {
        let r = DMatrix::from_element(1, 1, rv);
        for err in [
            continuous_lqr(&a, &b, &q, &r).unwrap_err(),
            sampled_data_lqr(&a, &b, &q, &r, 0.002).unwrap_err(),
            dare_lqr(&a, &b, &q, &r, 0.002).unwrap_err(),
        ] {
            assert!(
                matches!(err, DesignError::NotPositiveDefinite { what: "R", .. }),
                "{err:?}"
            );
            assert!(
                err.to_string().contains("R is not positive definite"),
                "{err}"
            );
        }
    }
    let r2 = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.3, 1.0]);
    let b2 = DMatrix::from_row_slice(4, 2, &[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    let err = continuous_lqr(&a, &b2, &q, &r2).unwrap_err();
    assert!(
        matches!(err, DesignError::NotSymmetric { what: "R", .. }),
        "{err:?}"
    );
}

#[test]
fn unstabilisable_pair_is_refused() {
    let (a, _, q, r) = cartpole();
    let b0 = DMatrix::zeros(4, 1);
    let err = continuous_lqr(&a, &b0, &q, &r).unwrap_err();
    assert!(
        matches!(
            err,
            DesignError::NotStabilizable {
                discrete: false,
                ..
            }
        ),
        "{err:?}"
    );
    assert!(err.to_string().contains("not stabilisable"), "{err}");

    for err in [
        sampled_data_lqr(&a, &b0, &q, &r, 0.002).unwrap_err(),
        dare_lqr(&a, &b0, &q, &r, 0.002).unwrap_err(),
    ] {
        assert!(
            matches!(err, DesignError::NotStabilizable { discrete: true, .. }),
            "{err:?}"
        );
    }

    // Only the unstable mode uncontrollable: refused, and the eigenvalue is named.
    let a2 = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
    let b2 = DMatrix::from_column_slice(2, 1, &[0.0, 1.0]);
    let q2 = DMatrix::identity(2, 2);
    let err = continuous_lqr(&a2, &b2, &q2, &r).unwrap_err();
    match err {
        DesignError::NotStabilizable { eigenvalue, .. } => {
            assert!((eigenvalue.0 - 1.0).abs() < 1e-12 && eigenvalue.1.abs() < 1e-12)
        }
        other => panic!("wrong variant {other:?}"),
    }
    // Only the stable mode uncontrollable: stabilisable, accepted.
    let a3 = DMatrix::from_row_slice(2, 2, &[-1.0, 0.0, 0.0, 1.0]);
    assert!(continuous_lqr(&a3, &b2, &q2, &r).is_ok());

    // Discrete time: |λ| = 1.5 uncontrollable.
    let ad = DMatrix::from_row_slice(2, 2, &[1.5, 0.0, 0.0, 0.5]);
    let err = discrete_lqr(&ad, &b2, &q2, &r, None).unwrap_err();
    assert!(
        matches!(err, DesignError::NotStabilizable { discrete: true, .. }),
        "{err:?}"
    );
    assert!(err.to_string().contains("|lambda| = 1.5"), "{err}");
}

#[test]
fn bad_period_is_refused() {
    let (a, b, q, r) = cartpole();
    for t in [0.0, -0.002, f64::NAN, f64::INFINITY] {
        for err in [
            sampled_data_lqr(&a, &b, &q, &r, t).unwrap_err(),
            dare_lqr(&a, &b, &q, &r, t).unwrap_err(),
            zoh(&a, &b, t).unwrap_err(),
            design(Method::Sampled, &a, &b, &q, &r, Some(t)).unwrap_err(),
        ] {
            assert!(matches!(err, DesignError::InvalidPeriod { .. }), "{err:?}");
            assert!(err.to_string().contains("invalid sample period"), "{err}");
        }
    }
    for method in [Method::Discrete, Method::Sampled] {
        let err = design(method, &a, &b, &q, &r, None).unwrap_err();
        assert_eq!(err, DesignError::MissingPeriod { method });
        assert!(err.to_string().contains("needs a sample period"), "{err}");
    }
}

#[test]
fn dimension_mismatch_is_refused() {
    let (a, b, q, r) = cartpole();
    let b3 = DMatrix::zeros(3, 1);
    let err = continuous_lqr(&a, &b3, &q, &r).unwrap_err();
    assert_eq!(
        err,
        DesignError::DimensionMismatch {
            what: "B",
            expected: (4, 1),
            found: (3, 1)
        }
    );
    assert!(
        err.to_string().contains("B is 3x1 but must be 4x1"),
        "{err}"
    );
    let q3 = DMatrix::identity(3, 3);
    assert!(matches!(
        sampled_data_lqr(&a, &b, &q3, &r, 0.01).unwrap_err(),
        DesignError::DimensionMismatch { what: "Q", .. }
    ));
    let a_rect = DMatrix::zeros(4, 3);
    assert!(matches!(
        continuous_lqr(&a_rect, &b, &q, &r).unwrap_err(),
        DesignError::DimensionMismatch { what: "A", .. }
    ));
    let n_bad = DMatrix::zeros(4, 2);
    assert!(matches!(
        discrete_lqr(&a, &b, &q, &r, Some(&n_bad)).unwrap_err(),
        DesignError::DimensionMismatch { what: "N", .. }
    ));
    let empty = DMatrix::<f64>::zeros(0, 0);
    assert!(matches!(
        continuous_lqr(&empty, &DMatrix::zeros(0, 1), &empty, &r).unwrap_err(),
        DesignError::Empty { .. }
    ));
}

#[test]
fn non_finite_inputs_are_refused() {
    let (mut a, b, q, r) = cartpole();
    a[(1, 0)] = f64::NAN;
    let err = continuous_lqr(&a, &b, &q, &r).unwrap_err();
    assert_eq!(err, DesignError::NonFinite { what: "A" });
    assert!(err.to_string().contains("A contains a NaN"), "{err}");
    let (a, b, mut q, r) = cartpole();
    q[(3, 3)] = f64::INFINITY;
    assert_eq!(
        dare_lqr(&a, &b, &q, &r, 0.002).unwrap_err(),
        DesignError::NonFinite { what: "Q" }
    );
}

#[test]
fn cross_term_making_the_joint_weight_indefinite_is_refused() {
    let a = DMatrix::from_element(1, 1, 1.1);
    let b = DMatrix::from_element(1, 1, 1.0);
    let q = DMatrix::from_element(1, 1, 1.0);
    let r = DMatrix::from_element(1, 1, 1.0);
    let n = DMatrix::from_element(1, 1, 2.0); // q − n²/r = −3
    let err = discrete_lqr(&a, &b, &q, &r, Some(&n)).unwrap_err();
    assert!(
        matches!(
            err,
            DesignError::NotPositiveSemidefinite {
                what: "Q - N R^-1 N^T",
                ..
            }
        ),
        "{err:?}"
    );
}

#[test]
fn no_stabilising_solution_is_an_error_not_a_panic() {
    // ẋ = u with q = 0: the integrator's mode is on the imaginary axis and
    // unobservable from the cost, so no stabilising solution exists.
    let a = DMatrix::from_element(1, 1, 0.0);
    let b = DMatrix::from_element(1, 1, 1.0);
    let q = DMatrix::from_element(1, 1, 0.0);
    let r = DMatrix::from_element(1, 1, 1.0);
    let err = continuous_lqr(&a, &b, &q, &r).unwrap_err();
    println!("{err:?}: {err}");
    assert!(
        matches!(
            err,
            DesignError::Singular { .. }
                | DesignError::NoConvergence { .. }
                | DesignError::NoStabilizingSolution { .. }
                | DesignError::NotStabilizing { .. }
        ),
        "{err:?}"
    );
    // Same in discrete time: x⁺ = x + u, q = 0.
    let ad = DMatrix::from_element(1, 1, 1.0);
    let err = discrete_lqr(&ad, &b, &q, &r, None).unwrap_err();
    assert!(
        matches!(
            err,
            DesignError::Singular { .. }
                | DesignError::NoConvergence { .. }
                | DesignError::NoStabilizingSolution { .. }
                | DesignError::NotStabilizing { .. }
                | DesignError::ResidualTooLarge { .. }
        ),
        "{err:?}"
    );
    println!("{err:?}: {err}");
    assert!(!err.to_string().is_empty());
}
