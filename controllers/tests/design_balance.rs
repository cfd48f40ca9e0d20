//! The balancing additions' design: the Kalman filter against an
//! independent Riccati recursion, LQI's closed loop, and the gains file's
//! `[observer]`, `[integral]` and `[dead_band]` tables.

use controllers::design::{
    BalanceParams, DeadBandParams, EstimatorChoice, GainsFile, IntegralParams, NoiseSpec, controller_config, design_lqi, design_observer,
    observer_gains, rig_noise, zoh,
};
use model::Rig;
use model::linear::{Equilibrium, linearise};
use nalgebra::DMatrix;

const K: [f64; 4] = [45.89559130397889, 9.523148541539245, -29.947519056504014, -16.71371094926551];

fn seed() -> (Rig, controllers::ControllerConfig) {
    let rig = Rig::seed();
    let config = controller_config(&rig, K, 0.002, EstimatorChoice::BackwardDifference).unwrap();
    (rig, config)
}

fn plant(rig: &Rig) -> (DMatrix<f64>, DMatrix<f64>) {
    let lin = linearise(&rig.plant(), Equilibrium::Upright);
    (DMatrix::from_fn(4, 4, |r, c| lin.a[(r, c)]), DMatrix::from_fn(4, 1, |r, _| lin.b[r]))
}

/// The filter's Riccati recursion run forward until it stops changing, a
/// route to the steady-state gain that shares nothing with the DARE solver.
fn kalman_by_recursion(phi: &DMatrix<f64>, qw: &DMatrix<f64>, c: &DMatrix<f64>, r: &DMatrix<f64>) -> DMatrix<f64> {
    let n = phi.nrows();
    let mut p = DMatrix::<f64>::identity(n, n) * 1e-6;
    let mut gain = DMatrix::zeros(n, 2);
    for _ in 0..200_000 {
        let s = c * &p * c.transpose() + r;
        let m = &p * c.transpose() * s.try_inverse().unwrap();
        let posterior = &p - &m * c * &p;
        let next = phi * posterior * phi.transpose() + qw;
        let change = (&next - &p).norm() / next.norm();
        p = next;
        gain = m;
        if change < 1e-13 {
            break;
        }
    }
    gain
}

#[test]
fn the_filter_gain_is_the_steady_state_of_the_kalman_recursion() {
    let (rig, config) = seed();
    let spec = rig_noise(&rig, &config).unwrap();
    // The rig's figures: one count of each encoder over √12; the friction
    // and its standard error, with the duty's step, make σ_F.
    assert!((spec.theta_sd_rad - 2.0 * std::f64::consts::PI / 1024.0 / 12f64.sqrt()).abs() < 1e-9);
    assert!(spec.force_sd_n > 0.07 && spec.force_sd_n < 0.2, "{spec:?}");
    // The rig says 0.5 ms; the firmware with the filter samples 0.9 ms early.
    assert_eq!(spec.latency_s, f64::from(controllers::firmware::OBSERVER_LEAD_US) * 1e-6);
    for spec in [spec, NoiseSpec { torque_sd_n_m: 0.01, disturbance_n_per_sqrt_s: Some(1.0), ..spec }] {
        let d = design_observer(&rig, &config, 0.002, &spec).unwrap();
        assert!(d.error_spectral_radius < 1.0);
        // The same model, built here from the plant: Φ, Γ(T) and the torque's Γ.
        let (a, b) = plant(&rig);
        let (phi4, gamma) = zoh(&a, &b, 0.002).unwrap();
        let p = rig.plant();
        let ml = p.pendulum_mass_kg * p.com_distance_m;
        let j = ml * p.com_distance_m + p.inertia_com_kg_m2;
        let det = (p.cart_mass_kg + p.pendulum_mass_kg) * j - ml * ml;
        let b_t = DMatrix::from_row_slice(4, 1, &[0.0, (p.cart_mass_kg + p.pendulum_mass_kg) / det, 0.0, ml / det]);
        let (_, gamma_t) = zoh(&a, &b_t, 0.002).unwrap();
        let n = if spec.disturbance_n_per_sqrt_s.is_some() { 5 } else { 4 };
        let mut phi = DMatrix::identity(n, n);
        phi.view_mut((0, 0), (4, 4)).copy_from(&phi4);
        let mut g = DMatrix::zeros(n, 1);
        g.view_mut((0, 0), (4, 1)).copy_from(&gamma);
        let mut gt = DMatrix::zeros(n, 1);
        gt.view_mut((0, 0), (4, 1)).copy_from(&gamma_t);
        let mut qw = &g * g.transpose() * spec.force_sd_n.powi(2) + &gt * gt.transpose() * spec.torque_sd_n_m.powi(2);
        if let Some(q) = spec.disturbance_n_per_sqrt_s {
            phi.view_mut((0, 4), (4, 1)).copy_from(&gamma);
            qw[(4, 4)] += q * q * 0.002;
        }
        let mut c = DMatrix::zeros(2, n);
        c[(0, 0)] = 1.0;
        c[(1, 2)] = 1.0;
        let r = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&[spec.theta_sd_rad.powi(2), spec.x_sd_m.powi(2)]));
        let m = kalman_by_recursion(&phi, &qw, &c, &r);
        assert_eq!(d.params.correction.len(), n);
        for (i, row) in d.params.correction.iter().enumerate() {
            for k in 0..2 {
                let want = m[(i, k)];
                assert!((row[k] - want).abs() <= 1e-6 * want.abs().max(1e-3), "M[{i}][{k}] = {} vs the recursion's {want}", row[k]);
            }
        }
        // The controller's f32 model is the same Φ (x column dropped) and Γ.
        assert_eq!(d.gains.phi[1][1], phi4[(1, 1)] as f32);
        assert_eq!(d.gains.phi[3][2], phi4[(3, 3)] as f32);
    }
}

#[test]
fn the_latency_splits_the_force_between_this_sample_and_the_last() {
    let (rig, config) = seed();
    let spec = rig_noise(&rig, &config).unwrap();
    let d = design_observer(&rig, &config, 0.002, &spec).unwrap();
    let (a, b) = plant(&rig);
    let (_, gamma) = zoh(&a, &b, 0.002).unwrap();
    // Over the period the two parts add up to the whole held force (the
    // old force acts first, for τ, then the new one).
    for i in 0..4 {
        let sum = f64::from(d.gains.gamma_new[i]) + f64::from(d.gains.gamma_old[i]);
        assert!((sum - gamma[(i, 0)]).abs() < 1e-6 * gamma[(i, 0)].abs().max(1e-9), "row {i}: {sum} vs {}", gamma[(i, 0)]);
    }
    // Without latency, all of it is the new force's.
    let now = design_observer(&rig, &config, 0.002, &NoiseSpec { latency_s: 0.0, ..spec }).unwrap();
    assert_eq!(now.gains.gamma_old, [0.0; 4]);
    assert!(design_observer(&rig, &config, 0.002, &NoiseSpec { latency_s: 0.002, ..spec }).is_err());
    assert!(design_observer(&rig, &config, 0.002, &NoiseSpec { x_sd_m: 0.0, ..spec }).is_err());
}

#[test]
fn a_stale_filter_is_refused_and_a_fresh_one_is_the_design() {
    let (rig, config) = seed();
    let d = design_observer(&rig, &config, 0.002, &rig_noise(&rig, &config).unwrap()).unwrap();
    assert_eq!(observer_gains(&rig, &config, &d.params).unwrap(), d.gains);
    let mut stale = d.params.clone();
    stale.correction[1][0] *= 1.01;
    let e = observer_gains(&rig, &config, &stale).unwrap_err();
    assert!(e.contains("differs from the design") && e.contains("twin lqr --observer"), "{e}");
    let other = rig.overridden("com_distance_m", 0.40).unwrap();
    assert!(observer_gains(&other, &config, &d.params).is_err());
    let mut short = d.params.clone();
    short.correction.pop();
    assert!(observer_gains(&rig, &config, &short).unwrap_err().contains("correction"));
}

#[test]
fn lqi_closes_a_stable_five_state_loop_and_tends_to_lqr_as_its_weight_vanishes() {
    let rig = Rig::seed();
    let q = [1.0, 1.0, 1000.0, 10.0];
    let (k, k_i) = design_lqi(&rig, q, 300.0, 0.002).unwrap();
    let (a, b) = plant(&rig);
    let mut a5 = DMatrix::zeros(5, 5);
    a5.view_mut((0, 0), (4, 4)).copy_from(&a);
    a5[(4, 2)] = 1.0;
    let mut b5 = DMatrix::zeros(5, 1);
    b5.view_mut((0, 0), (4, 1)).copy_from(&b);
    let (phi, gamma) = zoh(&a5, &b5, 0.002).unwrap();
    let k5 = DMatrix::from_row_slice(1, 5, &[k[0], k[1], k[2], k[3], k_i]);
    let closed = &phi - &gamma * &k5;
    let radius = closed.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max);
    assert!(radius < 1.0, "closed-loop spectral radius {radius}");
    // The integral acts like the position gain (the same sign): both move
    // the cart through the pendulum.
    assert!(k_i < 0.0 && k[2] < 0.0, "{k:?} {k_i}");
    let (k_tiny, _) = design_lqi(&rig, q, 1e-9, 0.002).unwrap();
    for (a, b) in k_tiny.iter().zip(K) {
        assert!((a - b).abs() < 1e-4 * b.abs(), "{k_tiny:?} vs {K:?}");
    }
    assert!(design_lqi(&rig, q, 0.0, 0.002).is_err());
}

#[test]
fn the_tables_round_trip_and_bad_values_are_placed() {
    let (rig, config) = seed();
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../model/rigs/seed/gains-quiet.toml")).unwrap();
    let base = GainsFile::from_toml_str(&text, "gains-quiet.toml").unwrap();
    let observer = design_observer(&rig, &config, 0.002, &rig_noise(&rig, &config).unwrap()).unwrap().params;
    let integral = IntegralParams { q_i: 300.0, k_i: -12.5, limit_n: 0.5 };
    let dead_band = DeadBandParams::from_rig(&rig, &config, 0.1).unwrap();
    // The dead band's offset: the identified Coulomb friction (rig.toml's
    // [measured]) and half of one duty count.
    assert_eq!(dead_band.coulomb_n, rig.as_measured().unwrap().plant().cart_coulomb_n);
    assert!((dead_band.truncation_n - 0.5 / f64::from(config.derived().actuator.duty_per_n)).abs() < 1e-12);
    let g = GainsFile { balance: BalanceParams { observer: Some(observer), integral: Some(integral), dead_band: Some(dead_band), ..Default::default() }, ..base };
    let text = g.to_toml_string().unwrap();
    for table in ["[balance.observer]", "[balance.integral]", "[balance.dead_band]"] {
        assert!(text.contains(table), "{text}");
    }
    let back = GainsFile::from_toml_str(&text, "g.toml").unwrap();
    assert_eq!(back, g);
    let mut config2 = config;
    back.balance.apply(&rig, 0.002, &mut config2).unwrap();
    assert!(config2.balance.observer.is_some() && config2.balance.integral.is_some() && config2.balance.dead_band.is_some());
    assert_eq!(config2.balance.integral.unwrap().z_limit_m_s, (0.5f64 / 12.5) as f32);
    assert!(BalanceParams::default().is_empty());
    for (key, bad) in [("force_sd_n", "0.0"), ("latency_s", "-1.0"), ("k_i", "0.0"), ("limit_n", "-0.5"), ("band_n", "0.0"), ("coulomb_n", "-0.1")] {
        let edited: String = text.lines().map(|l| if l.starts_with(&format!("{key} = ")) { format!("{key} = {bad}\n") } else { format!("{l}\n") }).collect();
        let e = GainsFile::from_toml_str(&edited, "g.toml").unwrap_err().to_string();
        let line = edited.lines().position(|l| l.starts_with(&format!("{key} = "))).unwrap() + 1;
        assert!(e.starts_with(&format!("g.toml:{line}:1: invalid `")) && e.contains(&format!(".{key}`")), "{key}: {e}");
    }
    let unknown = text.replace("[balance.integral]\n", "[balance.integral]\nki = 1.0\n");
    assert!(GainsFile::from_toml_str(&unknown, "g.toml").unwrap_err().to_string().contains("ki"));
}
