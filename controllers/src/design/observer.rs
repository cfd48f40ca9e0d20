//! The balancing filter's design: a steady-state Kalman filter on the rig's
//! linear model about the upright, sampled at the control period with the
//! loop's latency (see `crate::observer` for the model and the update).
//!
//! The noise it is designed for comes from the rig:
//! - measurement: the encoders' quantisation, uniform over one count, so
//!   σ = count/√12 for θ and for x;
//! - process: a force on the cart the model does not know, white and held
//!   over each period, with σ_F² = F_c² + σ(F_c)² + (one duty count)²/12 —
//!   the identified Coulomb friction, its standard error, and the duty's
//!   truncation. It enters through Γ(T), as the motor's force does.
//!
//! - disturbance (optional): a fifth state d, a random walk whose increment
//!   over one period has σ = q_d·√T, q_d in N/√s; it enters through Γ(T).
//!
//! The filter's gain M = P⁻Cᵀ(CP⁻Cᵀ + R)⁻¹ with P⁻ the stabilising solution
//! of the filter's Riccati equation, which is the control DARE of (Φᵀ, Cᵀ).

use model::Rig;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use super::discretize::zoh;
use super::lqr::upright_ab;
use super::error::DesignError;
use super::riccati::solve_dare;
use crate::ControllerConfig;
use crate::observer::ObserverGains;

/// The noise a filter is designed for (the gains file's `[balance.observer]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObserverParams {
    /// σ of the unknown force on the cart, N.
    pub force_sd_n: f64,
    /// σ of the unknown torque on the pendulum, N·m.
    pub torque_sd_n_m: f64,
    /// σ of the θ measurement, rad.
    pub theta_sd_rad: f64,
    /// σ of the x measurement, m.
    pub x_sd_m: f64,
    /// The control period the filter was designed for, s (the loop's
    /// nominal period: the clock's spread about it is not redesigned for).
    pub period_s: f64,
    /// The sample-to-PWM latency the model assumes, s (< the period).
    pub latency_s: f64,
    /// The disturbance state's random-walk intensity q_d, N/√s; absent: no
    /// disturbance state.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub disturbance_n_per_sqrt_s: Option<f64>,
    /// The gain M it gave, rows (θ, θ̇, x, ẋ[, d]) × columns (θ, x): a record
    /// of the design, checked against a new one when the file is used.
    pub correction: Vec<[f64; 2]>,
}

/// What a filter is designed for: the noise and the latency.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseSpec {
    pub force_sd_n: f64,
    pub torque_sd_n_m: f64,
    pub theta_sd_rad: f64,
    pub x_sd_m: f64,
    pub latency_s: f64,
    pub disturbance_n_per_sqrt_s: Option<f64>,
}

impl ObserverParams {
    /// The noise and latency the parameters were designed for.
    pub fn spec(&self) -> NoiseSpec {
        NoiseSpec {
            force_sd_n: self.force_sd_n,
            torque_sd_n_m: self.torque_sd_n_m,
            theta_sd_rad: self.theta_sd_rad,
            x_sd_m: self.x_sd_m,
            latency_s: self.latency_s,
            disturbance_n_per_sqrt_s: self.disturbance_n_per_sqrt_s,
        }
    }
}

/// A problem with `[balance.observer]` parameters: the key and what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct ObserverProblem {
    pub key: &'static str,
    pub message: String,
}

impl ObserverParams {
    pub fn check(&self) -> Result<(), ObserverProblem> {
        for (key, v) in [("force_sd_n", self.force_sd_n), ("theta_sd_rad", self.theta_sd_rad), ("x_sd_m", self.x_sd_m)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ObserverProblem { key, message: format!("{v}: expected a standard deviation > 0") });
            }
        }
        if !(self.torque_sd_n_m.is_finite() && self.torque_sd_n_m >= 0.0) {
            return Err(ObserverProblem { key: "torque_sd_n_m", message: format!("{}: expected a standard deviation ≥ 0", self.torque_sd_n_m) });
        }
        if !(self.period_s.is_finite() && self.period_s > 0.0) {
            return Err(ObserverProblem { key: "period_s", message: format!("{} s: expected a period > 0", self.period_s) });
        }
        if !(self.latency_s.is_finite() && self.latency_s >= 0.0) {
            return Err(ObserverProblem { key: "latency_s", message: format!("{} s: expected ≥ 0", self.latency_s) });
        }
        if let Some(q) = self.disturbance_n_per_sqrt_s
            && !(q.is_finite() && q > 0.0)
        {
            return Err(ObserverProblem { key: "disturbance_n_per_sqrt_s", message: format!("{q}: expected an intensity > 0") });
        }
        let rows = if self.disturbance_n_per_sqrt_s.is_some() { 5 } else { 4 };
        if self.correction.len() != rows || self.correction.iter().flatten().any(|v| !v.is_finite()) {
            return Err(ObserverProblem { key: "correction", message: format!("expected {rows} rows of 2 finite numbers (one per state)") });
        }
        Ok(())
    }
}

/// The noise the rig's own figures give (see the module doc), its latency,
/// and no disturbance state. `config` is the controller's (for the counts
/// and the duty).
pub fn rig_noise(rig: &Rig, config: &ControllerConfig) -> Result<NoiseSpec, DesignError> {
    let derived = config.derived();
    let count_sd = |count: f64| count / 12f64.sqrt();
    let measured = rig.as_measured().map_err(|e| DesignError::Observer { message: e.to_string() })?;
    let coulomb_n = measured.plant().cart_coulomb_n;
    let coulomb_sd_n = rig.hardware.as_ref()
        .and_then(|h| h.measured.as_ref())
        .and_then(|m| m.standard_errors.get("cart_coulomb_n").map(|v| *v.get_ref()))
        .or_else(|| rig.nominal_and_tol("cart_coulomb_n").map(|(_, tol)| tol))
        .unwrap_or(0.0);
    let duty_count_n = 1.0 / f64::from(derived.actuator.duty_per_n);
    let force_sd_n = (coulomb_n * coulomb_n + coulomb_sd_n * coulomb_sd_n + duty_count_n * duty_count_n / 12.0).sqrt();
    // The firmware's step with the filter needs a longer lead than the
    // seed's (crate::firmware::OBSERVER_LEAD_US): design for the loop it runs.
    let lead_s = f64::from(crate::firmware::OBSERVER_LEAD_US) * 1e-6;
    let latency_s = rig.hardware.as_ref().map_or(0.0, |h| h.control.latency_s.value).max(lead_s);
    Ok(NoiseSpec {
        force_sd_n,
        torque_sd_n_m: 0.0,
        theta_sd_rad: count_sd(f64::from(derived.theta_rad_per_count)),
        x_sd_m: count_sd(f64::from(derived.x_m_per_count)),
        latency_s,
        disturbance_n_per_sqrt_s: None,
    })
}

/// A designed filter: its f32 gains for the controller and what it says.
#[derive(Debug, Clone, PartialEq)]
pub struct ObserverDesign {
    pub params: ObserverParams,
    pub gains: ObserverGains,
    /// The estimation error's spectral radius, |eig((I − MC)Φ)|.
    pub error_spectral_radius: f64,
}

/// Φ(T), Γ_new = Γ(T − τ), Γ_old = Φ(T − τ)·Γ(τ), Γ(T) of the rig's
/// upright model, and Γ(T) of a torque on the pendulum.
fn sampled_model(rig: &Rig, period_s: f64, latency_s: f64) -> Result<[DMatrix<f64>; 5], DesignError> {
    if !(latency_s >= 0.0 && latency_s < period_s) {
        return Err(DesignError::Observer { message: format!("latency {latency_s} s: the filter needs 0 ≤ latency < the period {period_s} s") });
    }
    let (a, b) = upright_ab(rig);
    if (0..4).any(|r| a[(r, 2)] != 0.0) {
        return Err(DesignError::Observer { message: "the linear model depends on the cart's position; the filter assumes it does not".into() });
    }
    let (phi, gamma_full) = zoh(&a, &b, period_s)?;
    let after = period_s - latency_s;
    let (phi_after, gamma_after) = zoh(&a, &b, after)?;
    let gamma_old = if latency_s > 0.0 { &phi_after * zoh(&a, &b, latency_s)?.1 } else { DMatrix::zeros(4, 1) };
    // A torque τ on the pendulum about the upright (model::linear's
    // equations, where the pivot's damping torque enters):
    // θ̈ += (M + m)·τ/det, ẍ += m·l·τ/det.
    let p = rig.plant();
    let ml = p.pendulum_mass_kg * p.com_distance_m;
    let j = ml * p.com_distance_m + p.inertia_com_kg_m2;
    let det = (p.cart_mass_kg + p.pendulum_mass_kg) * j - ml * ml;
    let b_torque = DMatrix::from_row_slice(4, 1, &[0.0, (p.cart_mass_kg + p.pendulum_mass_kg) / det, 0.0, ml / det]);
    let gamma_torque = zoh(&a, &b_torque, period_s)?.1;
    Ok([phi, gamma_after, gamma_old, gamma_full, gamma_torque])
}

/// Designs the filter for `rig` at `period_s` for `spec`; `config` gives
/// the actuator's inverse the filter uses.
pub fn design_observer(rig: &Rig, config: &ControllerConfig, period_s: f64, spec: &NoiseSpec) -> Result<ObserverDesign, DesignError> {
    let NoiseSpec { force_sd_n, torque_sd_n_m, theta_sd_rad, x_sd_m, latency_s, disturbance_n_per_sqrt_s } = *spec;
    if !(torque_sd_n_m.is_finite() && torque_sd_n_m >= 0.0) {
        return Err(DesignError::Observer { message: format!("observer torque_sd_n_m = {torque_sd_n_m}: expected ≥ 0") });
    }
    for (what, v) in [("force_sd_n", force_sd_n), ("theta_sd_rad", theta_sd_rad), ("x_sd_m", x_sd_m), ("disturbance_n_per_sqrt_s", disturbance_n_per_sqrt_s.unwrap_or(1.0))] {
        if !(v.is_finite() && v > 0.0) {
            return Err(DesignError::Observer { message: format!("observer {what} = {v}: expected > 0") });
        }
    }
    let [phi, gamma_new, gamma_old, gamma_full, gamma_torque] = sampled_model(rig, period_s, latency_s)?;
    // The filter's states: (θ, θ̇, x, ẋ) and, with a disturbance, d.
    let n = if disturbance_n_per_sqrt_s.is_some() { 5 } else { 4 };
    let mut phi_n = DMatrix::<f64>::identity(n, n);
    phi_n.view_mut((0, 0), (4, 4)).copy_from(&phi);
    let mut g = DMatrix::<f64>::zeros(n, 1);
    g.view_mut((0, 0), (4, 1)).copy_from(&gamma_full);
    let mut g_torque = DMatrix::<f64>::zeros(n, 1);
    g_torque.view_mut((0, 0), (4, 1)).copy_from(&gamma_torque);
    let mut qw = &g * g.transpose() * (force_sd_n * force_sd_n) + &g_torque * g_torque.transpose() * (torque_sd_n_m * torque_sd_n_m);
    if let Some(q_d) = disturbance_n_per_sqrt_s {
        phi_n.view_mut((0, 4), (4, 1)).copy_from(&gamma_full);
        qw[(4, 4)] += q_d * q_d * period_s;
    }
    let mut c = DMatrix::zeros(2, n);
    c[(0, 0)] = 1.0;
    c[(1, 2)] = 1.0;
    let r = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&[theta_sd_rad * theta_sd_rad, x_sd_m * x_sd_m]));
    let p = solve_dare(&phi_n.transpose(), &c.transpose(), &qw, &r, None)?.p;
    let innovation_cov = &c * &p * c.transpose() + &r;
    let inv = innovation_cov.try_inverse().ok_or(DesignError::Observer { message: "the innovation covariance is singular".into() })?;
    let m = &p * c.transpose() * inv;
    let error = (DMatrix::<f64>::identity(n, n) - &m * &c) * &phi_n;
    let error_spectral_radius = error.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max);
    if !(error_spectral_radius < 1.0) {
        return Err(DesignError::Observer { message: format!("the filter's error dynamics are not stable (spectral radius {error_spectral_radius})") });
    }
    let correction: Vec<[f64; 2]> = (0..n).map(|i| [m[(i, 0)], m[(i, 1)]]).collect();
    let params = ObserverParams { force_sd_n, torque_sd_n_m, theta_sd_rad, x_sd_m, period_s, latency_s, disturbance_n_per_sqrt_s, correction };
    let gains = gains_for(&phi, &gamma_new, &gamma_old, &params, config);
    Ok(ObserverDesign { params, gains, error_spectral_radius })
}

fn gains_for(phi: &DMatrix<f64>, gamma_new: &DMatrix<f64>, gamma_old: &DMatrix<f64>, params: &ObserverParams, config: &ControllerConfig) -> ObserverGains {
    let a = config.derived().actuator;
    // The inverse of force → duty: duty = F·duty_per_n − ẋ·duty_per_m_s.
    let force_per_duty_n = 1.0 / a.duty_per_n;
    ObserverGains {
        phi: core::array::from_fn(|r| [phi[(r, 0)] as f32, phi[(r, 1)] as f32, phi[(r, 3)] as f32]),
        gamma_new: core::array::from_fn(|r| gamma_new[(r, 0)] as f32),
        gamma_old: core::array::from_fn(|r| gamma_old[(r, 0)] as f32),
        correction: core::array::from_fn(|r| params.correction.get(r).map_or([0.0; 2], |row| row.map(|v| v as f32))),
        force_per_duty_n,
        force_per_m_s: a.duty_per_m_s * force_per_duty_n,
    }
}

/// The controller's filter for a gains file's `[balance.observer]` on `rig` at its
/// period: the model from the rig, M from the file, after checking the
/// file's M is what this rig gives (else the design is stale).
pub fn observer_gains(rig: &Rig, config: &ControllerConfig, params: &ObserverParams) -> Result<ObserverGains, String> {
    params.check().map_err(|p| format!("balance.observer.{}: {}", p.key, p.message))?;
    let period_s = params.period_s;
    let fresh = design_observer(rig, config, period_s, &params.spec()).map_err(|e| format!("observer: {e}"))?;
    let worst = fresh.params.correction.iter().flatten().zip(params.correction.iter().flatten())
        .map(|(a, b)| (a - b).abs() / a.abs().max(1e-9))
        .fold(0.0, f64::max);
    if worst > 1e-6 {
        return Err(format!(
            "balance.observer.correction differs from the design for rig '{}' at {period_s} s (relative {worst:.2e}): the file was designed for another rig or period; design it again (`twin lqr --observer`)",
            rig.id));
    }
    let [phi, gamma_new, gamma_old, _, _] = sampled_model(rig, period_s, params.latency_s).map_err(|e| format!("observer: {e}"))?;
    Ok(gains_for(&phi, &gamma_new, &gamma_old, params, config))
}
