//! The design of the balancing law's additions: integral action on the cart
//! position (LQI) and the dead-band feed-forward (see `crate::compensation`
//! for the laws).
//!
//! LQI: the plant with z = ∫(x − x_ref)dt as a fifth state,
//! ż = x, designed by the same sampled-data LQR as K with
//! Q₅ = diag(Q, q_i); the gain row splits into K (the first four, the gains
//! file's `k`) and k_i.
//!
//! Dead band: the offset is the identified Coulomb friction plus half the
//! force of one duty count (truncation toward zero loses half a count on
//! average); the band is where the whole offset applies.

use model::Rig;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::catch::CatchParams;
pub use super::param::ParamProblem;
use super::param::need;
use super::error::DesignError;
use super::lqr::{Method, design, upright_ab};
use super::observer::{ObserverParams, observer_gains};
use crate::ControllerConfig;
use crate::compensation::{DeadBandFeedForward, IntegralAction};

/// The gains file's `[balance.integral]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntegralParams {
    /// The weight on z in Q₅, 1/(m²·s²).
    pub q_i: f64,
    /// The gain on z, N per (m·s), designed with `k`.
    pub k_i: f64,
    /// The most force the integral may add, N (> 0).
    pub limit_n: f64,
}

/// The gains file's `[balance.dead_band]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeadBandParams {
    /// The cart's Coulomb friction to overcome, N (≥ 0).
    pub coulomb_n: f64,
    /// What the duty's truncation loses, N (≥ 0; half a count).
    pub truncation_n: f64,
    /// The request at which the whole offset applies, N (> 0).
    pub band_n: f64,
}

/// The gains file's balancing additions, each absent on the seed. The
/// law's arithmetic is not among them: it is a realisation, chosen when
/// building or running (`realisation.rs`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BalanceParams {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub observer: Option<ObserverParams>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub integral: Option<IntegralParams>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dead_band: Option<DeadBandParams>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub catch: Option<CatchParams>,
}

impl BalanceParams {
    pub fn is_empty(&self) -> bool {
        self.observer.is_none() && self.integral.is_none() && self.dead_band.is_none() && self.catch.is_none()
    }

    /// The controller's constants for `rig`, into `config`: the filter at
    /// its own design period, the integral summing over `period_s`.
    pub fn apply(&self, rig: &Rig, period_s: f64, config: &mut ControllerConfig) -> Result<(), String> {
        config.balance.observer = match &self.observer {
            Some(p) => Some(observer_gains(rig, config, p)?),
            None => None,
        };
        config.balance.integral = match &self.integral {
            Some(p) => {
                p.check().map_err(|e| format!("balance.integral.{}: {}", e.key, e.message))?;
                Some(p.action(period_s))
            }
            None => None,
        };
        config.balance.dead_band = match &self.dead_band {
            Some(p) => {
                p.check().map_err(|e| format!("balance.dead_band.{}: {}", e.key, e.message))?;
                Some(p.feed_forward())
            }
            None => None,
        };
        config.balance.catch = match &self.catch {
            Some(p) => {
                p.check().map_err(|e| format!("balance.catch.{}: {}", e.key, e.message))?;
                Some(p.gains())
            }
            None => None,
        };
        Ok(())
    }
}

impl IntegralParams {
    pub fn check(&self) -> Result<(), ParamProblem> {
        need("q_i", self.q_i, false)?;
        need("limit_n", self.limit_n, false)?;
        if !(self.k_i.is_finite() && self.k_i != 0.0) {
            return Err(ParamProblem { key: "k_i", message: format!("{}: expected a finite, non-zero gain", self.k_i) });
        }
        Ok(())
    }

    /// The controller's constants at `period_s`.
    pub fn action(&self, period_s: f64) -> IntegralAction {
        IntegralAction { k_i: self.k_i as f32, period_s: period_s as f32, z_limit_m_s: (self.limit_n / self.k_i.abs()) as f32 }
    }
}

impl DeadBandParams {
    pub fn check(&self) -> Result<(), ParamProblem> {
        need("coulomb_n", self.coulomb_n, true)?;
        need("truncation_n", self.truncation_n, true)?;
        need("band_n", self.band_n, false)
    }

    /// The controller's constants.
    pub fn feed_forward(&self) -> DeadBandFeedForward {
        DeadBandFeedForward { offset_n: (self.coulomb_n + self.truncation_n) as f32, coulomb_n: self.coulomb_n as f32, per_band_n: (1.0 / self.band_n) as f32 }
    }

    /// The rig's own: the identified (else written) Coulomb friction and
    /// half the force of one duty count, over a band of `band_n`.
    pub fn from_rig(rig: &Rig, config: &ControllerConfig, band_n: f64) -> Result<Self, DesignError> {
        let measured = rig.as_measured().map_err(|e| DesignError::Observer { message: e.to_string() })?;
        let duty_count_n = 1.0 / f64::from(config.derived().actuator.duty_per_n);
        let p = Self { coulomb_n: measured.plant().cart_coulomb_n, truncation_n: 0.5 * duty_count_n, band_n };
        p.check().map_err(|e| DesignError::Observer { message: format!("balance.dead_band.{}: {}", e.key, e.message) })?;
        Ok(p)
    }
}

/// The LQI design: (K, k_i) for `rig` with Q = diag(`q`), R = 1 and the
/// integral's weight `q_i`, sampled at `period_s`.
pub fn design_lqi(rig: &Rig, q: [f64; 4], q_i: f64, period_s: f64) -> Result<([f64; 4], f64), DesignError> {
    if !(q_i.is_finite() && q_i > 0.0) {
        return Err(DesignError::Observer { message: format!("integral weight q_i = {q_i}: expected > 0") });
    }
    let (a4, b4) = upright_ab(rig);
    let mut a = DMatrix::zeros(5, 5);
    a.view_mut((0, 0), (4, 4)).copy_from(&a4);
    // ż = x − x_ref.
    a[(4, 2)] = 1.0;
    let mut b = DMatrix::zeros(5, 1);
    b.view_mut((0, 0), (4, 1)).copy_from(&b4);
    let qm = DMatrix::from_diagonal(&DVector::from_row_slice(&[q[0], q[1], q[2], q[3], q_i]));
    let r = DMatrix::from_element(1, 1, 1.0);
    let d = design(Method::Sampled, &a, &b, &qm, &r, Some(period_s))?;
    let k = d.k_row();
    Ok(([k[0], k[1], k[2], k[3]], k[4]))
}
