//! LQR gain design: continuous, plain discrete (DARE on the ZOH plant) and
//! sampled-data (the continuous cost discretised exactly, after Van Loan).
//!
//! Every design returns K for the law u = −Kx.

use nalgebra::DMatrix;


use super::discretize::{sampled_cost, zoh};
pub use super::method::Method;
use super::error::DesignError;
use super::riccati::{solve_care, solve_dare};
use super::validate::{
    check_finite, check_pd, check_period, check_psd, check_shape, check_stabilizable, check_system,
    eigenvalues,
};

/// The result of a gain design.
#[derive(Debug, Clone, PartialEq)]
pub struct LqrDesign {
    /// The gain K (m×n), for u = −Kx.
    pub k: DMatrix<f64>,
    /// The stabilising Riccati solution P (n×n, symmetric).
    pub p: DMatrix<f64>,
    /// The relative Frobenius norm of the Riccati residual at P (see
    /// [`super::riccati::care_residual`] and [`super::riccati::dare_residual`]).
    pub riccati_residual: f64,
    /// Closed-loop eigenvalues (re, im): of A − BK for a continuous design,
    /// of Ad − BdK for a discrete or sampled one.
    pub closed_loop_eigenvalues: Vec<(f64, f64)>,
    /// The method used.
    pub method: Method,
    /// The sample period, for the sampled methods when known.
    pub period_s: Option<f64>,
}

impl LqrDesign {
    /// |λ| of each closed-loop eigenvalue (the discrete-time stability measure).
    pub fn closed_loop_magnitudes(&self) -> Vec<f64> {
        self.closed_loop_eigenvalues
            .iter()
            .map(|(re, im)| re.hypot(*im))
            .collect()
    }

    /// The largest closed-loop real part (the continuous-time stability measure).
    pub fn max_real_part(&self) -> f64 {
        self.closed_loop_eigenvalues
            .iter()
            .fold(f64::NEG_INFINITY, |acc, (re, _)| acc.max(*re))
    }

    /// The largest closed-loop |λ| (the discrete-time stability measure).
    pub fn spectral_radius(&self) -> f64 {
        self.closed_loop_magnitudes()
            .into_iter()
            .fold(0.0, f64::max)
    }

    /// Whether the closed loop is asymptotically stable in its own time domain.
    pub fn is_stable(&self) -> bool {
        match self.method {
            Method::Continuous => self.max_real_part() < 0.0,
            Method::Discrete | Method::Sampled => self.spectral_radius() < 1.0,
        }
    }

    /// The gain as a row vector (first row of K) — the single-input case.
    pub fn k_row(&self) -> Vec<f64> {
        self.k.row(0).iter().copied().collect()
    }
}

fn closed_loop(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    k: &DMatrix<f64>,
    discrete: bool,
) -> Result<Vec<(f64, f64)>, DesignError> {
    let eig = eigenvalues("the closed loop", &(a - b * k))?;
    let worst = if discrete {
        eig.iter()
            .fold(0.0_f64, |acc, (re, im)| acc.max(re.hypot(*im)))
    } else {
        eig.iter()
            .fold(f64::NEG_INFINITY, |acc, (re, _)| acc.max(*re))
    };
    let stable = if discrete { worst < 1.0 } else { worst < 0.0 };
    if stable {
        Ok(eig)
    } else {
        Err(DesignError::NotStabilizing { worst, discrete })
    }
}

/// Continuous-time LQR: minimises ∫(xᵀQx + uᵀRu)dt for ẋ = Ax + Bu by the
/// CARE AᵀP + PA − PBR⁻¹BᵀP + Q = 0; K = R⁻¹BᵀP.
pub fn continuous_lqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<LqrDesign, DesignError> {
    check_system(a, b, q, r)?;
    check_psd("Q", q)?;
    check_pd("R", r)?;
    check_stabilizable(a, b, false)?;
    let sol = solve_care(a, b, q, r)?;
    let chol = r
        .clone()
        .cholesky()
        .ok_or(DesignError::Singular { what: "R" })?;
    let k = chol.solve(&(b.transpose() * &sol.p));
    check_finite("K", &k)?;
    let closed_loop_eigenvalues = closed_loop(a, b, &k, false)?;
    Ok(LqrDesign {
        k,
        p: sol.p,
        riccati_residual: sol.residual,
        closed_loop_eigenvalues,
        method: Method::Continuous,
        period_s: None,
    })
}

/// Discrete-time LQR: minimises Σ xₖᵀQxₖ + 2xₖᵀNuₖ + uₖᵀRuₖ for
/// xₖ₊₁ = Ad xₖ + Bd uₖ by the DARE;
/// K = (R + BdᵀPBd)⁻¹(BdᵀPAd + Nᵀ). `n_cross` = None means N = 0.
///
/// The result has method [`Method::Discrete`] and no period (the function
/// does not know it); [`dare_lqr`] and [`design`] fill it in.
pub fn discrete_lqr(
    ad: &DMatrix<f64>,
    bd: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n_cross: Option<&DMatrix<f64>>,
) -> Result<LqrDesign, DesignError> {
    let (n, m) = check_system(ad, bd, q, r)?;
    if let Some(nc) = n_cross {
        check_shape("N", nc, n, m)?;
        check_finite("N", nc)?;
    }
    check_psd("Q", q)?;
    check_pd("R", r)?;
    if let Some(nc) = n_cross {
        // The joint weight [[Q, N], [Nᵀ, R]] must be PSD: with R > 0 that is
        // Q − NR⁻¹Nᵀ ⪰ 0.
        let chol = r
            .clone()
            .cholesky()
            .ok_or(DesignError::Singular { what: "R" })?;
        let q_bar = q - nc * chol.solve(&nc.transpose());
        check_psd_joint(&q_bar)?;
    }
    check_stabilizable(ad, bd, true)?;
    let sol = solve_dare(ad, bd, q, r, n_cross)?;
    let big_r = r + bd.transpose() * &sol.p * bd;
    let big_r = (&big_r + big_r.transpose()) * 0.5;
    let mut s = bd.transpose() * &sol.p * ad;
    if let Some(nc) = n_cross {
        s += nc.transpose();
    }
    let k = big_r
        .cholesky()
        .ok_or(DesignError::Singular {
            what: "R + Bd^T P Bd",
        })?
        .solve(&s);
    check_finite("K", &k)?;
    let closed_loop_eigenvalues = closed_loop(ad, bd, &k, true)?;
    Ok(LqrDesign {
        k,
        p: sol.p,
        riccati_residual: sol.residual,
        closed_loop_eigenvalues,
        method: Method::Discrete,
        period_s: None,
    })
}

fn check_psd_joint(q_bar: &DMatrix<f64>) -> Result<(), DesignError> {
    let sym = (q_bar + q_bar.transpose()) * 0.5;
    check_psd("Q - N R^-1 N^T", &sym)
}

/// The plain discrete design: `discrete_lqr(zoh(A, B, T), Q, R, None)`, i.e.
/// the per-sample weights are Q and R themselves, with no cross term.
pub fn dare_lqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    period_s: f64,
) -> Result<LqrDesign, DesignError> {
    check_period(period_s)?;
    check_system(a, b, q, r)?;
    let (ad, bd) = zoh(a, b, period_s)?;
    let mut d = discrete_lqr(&ad, &bd, q, r, None)?;
    d.method = Method::Discrete;
    d.period_s = Some(period_s);
    Ok(d)
}

/// The rig's model about the upright as the design's matrices: A (4×4) and
/// B (4×1, the force on the cart), state (θ, θ̇, x, ẋ).
pub fn upright_ab(rig: &model::Rig) -> (DMatrix<f64>, DMatrix<f64>) {
    let lin = model::linear::linearise(&rig.plant(), model::linear::Equilibrium::Upright);
    (DMatrix::from_fn(4, 4, |r, c| lin.a[(r, c)]), DMatrix::from_fn(4, 1, |r, _| lin.b[r]))
}

/// Sampled-data LQR: minimises the continuous cost ∫(xᵀQx + uᵀRu)dt of the
/// continuous plant driven by a ZOH input updated every `period_s`. The cost
/// over one sample is Σ xₖᵀQd xₖ + 2xₖᵀNd uₖ + uₖᵀRd uₖ (Van Loan, see
/// [`super::discretize::sampled_cost`]), minimised on the ZOH plant. The
/// closed-loop eigenvalues are those of Ad − BdK.
pub fn sampled_data_lqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    period_s: f64,
) -> Result<LqrDesign, DesignError> {
    check_period(period_s)?;
    check_system(a, b, q, r)?;
    check_psd("Q", q)?;
    check_pd("R", r)?;
    let (ad, bd, cost) = sampled_cost(a, b, q, r, period_s)?;
    let mut d = discrete_lqr(&ad, &bd, &cost.qd, &cost.rd, Some(&cost.nd))?;
    d.method = Method::Sampled;
    d.period_s = Some(period_s);
    Ok(d)
}

/// One entry point for the three methods. `period_s` is required (and
/// checked) for [`Method::Discrete`] and [`Method::Sampled`]; it is ignored
/// by [`Method::Continuous`], whose result carries no period.
pub fn design(
    method: Method,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    period_s: Option<f64>,
) -> Result<LqrDesign, DesignError> {
    match method {
        Method::Continuous => continuous_lqr(a, b, q, r),
        Method::Discrete | Method::Sampled => {
            let t = period_s.ok_or(DesignError::MissingPeriod { method })?;
            if method == Method::Discrete {
                dare_lqr(a, b, q, r, t)
            } else {
                sampled_data_lqr(a, b, q, r, t)
            }
        }
    }
}
