//! Acceptance: the seed rig's LQR gains (continuous, sampled-data, plain DARE).

use controllers::design::{
    Method, continuous_lqr, dare_lqr, design, discrete_lqr, sampled_data_lqr, zoh,
};
use nalgebra::DMatrix;

const M1: f64 = 0.103; // cart, kg
const M2: f64 = 0.066; // pendulum (point mass), kg
const L: f64 = 0.43; // m
const G: f64 = 9.8; // m/s²
const T: f64 = 0.002; // s

/// Linearisation at the upright, state (θ, θ̇, x, ẋ), input F on the cart.
fn plant() -> (DMatrix<f64>, DMatrix<f64>) {
    #[rustfmt::skip]
    let a = DMatrix::from_row_slice(4, 4, &[
        0.0, 1.0, 0.0, 0.0,
        G * (M1 + M2) / (L * M1), 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 1.0,
        G * M2 / M1, 0.0, 0.0, 0.0,
    ]);
    let b = DMatrix::from_column_slice(4, 1, &[0.0, 1.0 / (L * M1), 0.0, 1.0 / M1]);
    (a, b)
}

fn weights() -> (DMatrix<f64>, DMatrix<f64>) {
    (DMatrix::identity(4, 4), DMatrix::from_element(1, 1, 1.0))
}

/// Each gain within 5e-6 relative of the published 6-significant-digit value.
fn assert_six_digits(name: &str, k: &[f64], reference: &[f64]) {
    assert_eq!(k.len(), reference.len());
    for (i, (got, want)) in k.iter().zip(reference).enumerate() {
        let rel = (got - want).abs() / want.abs();
        assert!(
            rel <= 5e-6,
            "{name}: K[{i}] = {got:.9} but the reference is {want} (relative error {rel:e}); K = {k:?}"
        );
    }
}

#[test]
fn continuous_gain_matches_reference() {
    let (a, b) = plant();
    let (q, r) = weights();
    let d = continuous_lqr(&a, &b, &q, &r).unwrap();
    println!("continuous K = {:?}", d.k_row());
    println!("continuous residual = {:e}", d.riccati_residual);
    println!("continuous eigenvalues = {:?}", d.closed_loop_eigenvalues);
    assert_eq!(d.k.shape(), (1, 4));
    assert_six_digits(
        "continuous",
        &d.k_row(),
        &[9.58986, 2.10880, -1.0, -1.61837],
    );
    assert!(
        d.riccati_residual < 1e-9,
        "residual {:e}",
        d.riccati_residual
    );
    assert_eq!(d.closed_loop_eigenvalues.len(), 4);
    assert!(d.closed_loop_eigenvalues.iter().all(|(re, _)| *re < 0.0));
    assert!(d.is_stable());
    assert_eq!(d.method, Method::Continuous);
    assert_eq!(d.period_s, None);
    // P is symmetric positive definite here (Q = I).
    let asym = (&d.p - d.p.transpose()).abs().max();
    assert!(asym <= 1e-12 * d.p.abs().max());
    assert!(d.p.clone().cholesky().is_some());
}

#[test]
fn sampled_data_gain_matches_reference() {
    let (a, b) = plant();
    let (q, r) = weights();
    let d = sampled_data_lqr(&a, &b, &q, &r, T).unwrap();
    println!("sampled K = {:?}", d.k_row());
    println!("sampled residual = {:e}", d.riccati_residual);
    println!("sampled |eig| = {:?}", d.closed_loop_magnitudes());
    assert_six_digits(
        "sampled-data",
        &d.k_row(),
        &[9.35777, 2.05238, -0.968795, -1.56884],
    );
    assert!(
        d.riccati_residual < 1e-9,
        "residual {:e}",
        d.riccati_residual
    );
    assert_eq!(d.closed_loop_magnitudes().len(), 4);
    assert!(d.closed_loop_magnitudes().iter().all(|m| *m < 1.0));
    assert_eq!(d.method, Method::Sampled);
    assert_eq!(d.period_s, Some(T));
}

#[test]
fn plain_dare_differs_slightly_from_sampled_data() {
    let (a, b) = plant();
    let (q, r) = weights();
    let sd = sampled_data_lqr(&a, &b, &q, &r, T).unwrap();
    let dare = dare_lqr(&a, &b, &q, &r, T).unwrap();
    let ksd = sd.k_row();
    let kdare = dare.k_row();
    println!("sampled-data K = {ksd:?}");
    println!("plain DARE   K = {kdare:?}");
    println!("DARE residual = {:e}", dare.riccati_residual);
    let max_rel = ksd
        .iter()
        .zip(&kdare)
        .map(|(s, d)| (d - s).abs() / s.abs())
        .fold(0.0, f64::max);
    println!("max relative difference = {max_rel:e}");
    assert!(
        (5e-5..=5e-4).contains(&max_rel),
        "plain DARE and sampled-data gains differ by {max_rel:e} (expected ~1.5e-4)"
    );
    assert!(
        dare.riccati_residual < 1e-9,
        "residual {:e}",
        dare.riccati_residual
    );
    assert!(dare.closed_loop_magnitudes().iter().all(|m| *m < 1.0));
    assert_eq!(dare.method, Method::Discrete);
    assert_eq!(dare.period_s, Some(T));

    // dare_lqr is exactly discrete_lqr on the ZOH plant.
    let (ad, bd) = zoh(&a, &b, T).unwrap();
    let direct = discrete_lqr(&ad, &bd, &q, &r, None).unwrap();
    assert!((&direct.k - &dare.k).abs().max() <= 1e-12 * dare.k.abs().max());
}

#[test]
fn design_entry_point_dispatches() {
    let (a, b) = plant();
    let (q, r) = weights();
    let c = design(Method::Continuous, &a, &b, &q, &r, None).unwrap();
    assert_eq!(c.k, continuous_lqr(&a, &b, &q, &r).unwrap().k);
    let s = design(Method::Sampled, &a, &b, &q, &r, Some(T)).unwrap();
    assert_eq!(s.k, sampled_data_lqr(&a, &b, &q, &r, T).unwrap().k);
    let d = design(Method::Discrete, &a, &b, &q, &r, Some(T)).unwrap();
    assert_eq!(d.k, dare_lqr(&a, &b, &q, &r, T).unwrap().k);
}

#[test]
fn sampled_data_tends_to_continuous_as_period_shrinks() {
    let (a, b) = plant();
    let (q, r) = weights();
    let kc = continuous_lqr(&a, &b, &q, &r).unwrap().k;
    let mut prev = f64::INFINITY;
    for t in [0.02, 0.002, 0.0002] {
        let ks = sampled_data_lqr(&a, &b, &q, &r, t).unwrap().k;
        let err = (&ks - &kc).abs().max() / kc.abs().max();
        assert!(
            err < prev,
            "T = {t}: error {err:e} did not shrink from {prev:e}"
        );
        prev = err;
    }
    assert!(prev < 1e-2);
}

#[test]
fn zoh_matches_series_for_a_double_integrator() {
    // ẍ = u: Ad = [[1, T], [0, 1]], Bd = [T²/2, T].
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = DMatrix::from_column_slice(2, 1, &[0.0, 1.0]);
    let t = 0.1;
    let (ad, bd) = zoh(&a, &b, t).unwrap();
    let want_ad = DMatrix::from_row_slice(2, 2, &[1.0, t, 0.0, 1.0]);
    let want_bd = DMatrix::from_column_slice(2, 1, &[t * t / 2.0, t]);
    assert!((ad - want_ad).abs().max() < 1e-14);
    assert!((bd - want_bd).abs().max() < 1e-14);
}
