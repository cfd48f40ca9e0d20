//! Zero-order-hold discretisation of the plant and, after Van Loan, of the
//! continuous quadratic cost.

use nalgebra::DMatrix;

use super::error::DesignError;
use super::validate::{check_finite, check_period, check_shape};

/// The discrete-time cost that the continuous cost ∫(xᵀQx + uᵀRu)dt over one
/// sample period takes on a ZOH input: Σ xₖᵀQd xₖ + 2xₖᵀNd uₖ + uₖᵀRd uₖ.
#[derive(Debug, Clone, PartialEq)]
pub struct SampledCost {
    /// State weight Qd (n×n).
    pub qd: DMatrix<f64>,
    /// Input weight Rd (m×m).
    pub rd: DMatrix<f64>,
    /// Cross weight Nd (n×m).
    pub nd: DMatrix<f64>,
}

fn check_ab(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<(usize, usize), DesignError> {
    let n = a.nrows();
    let m = b.ncols();
    if n == 0 {
        return Err(DesignError::Empty { what: "states" });
    }
    if m == 0 {
        return Err(DesignError::Empty { what: "inputs" });
    }
    check_shape("A", a, n, n)?;
    check_shape("B", b, n, m)?;
    check_finite("A", a)?;
    check_finite("B", b)?;
    Ok((n, m))
}

/// Ā = [[A, B], [0, 0]], the generator of the plant with a held input.
fn augmented(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let n = a.nrows();
    let m = b.ncols();
    let mut abar = DMatrix::zeros(n + m, n + m);
    abar.view_mut((0, 0), (n, n)).copy_from(a);
    abar.view_mut((0, n), (n, m)).copy_from(b);
    abar
}

fn finite_or(what: &'static str, m: DMatrix<f64>) -> Result<DMatrix<f64>, DesignError> {
    check_finite(what, &m)?;
    Ok(m)
}

/// Zero-order-hold discretisation: returns (Ad, Bd) with
/// exp([[A, B], [0, 0]]·T) = [[Ad, Bd], [0, I]].
pub fn zoh(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    period_s: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), DesignError> {
    check_period(period_s)?;
    let (n, m) = check_ab(a, b)?;
    let phi = finite_or(
        "exp([[A, B], [0, 0]] T)",
        (augmented(a, b) * period_s).exp(),
    )?;
    Ok((
        phi.view((0, 0), (n, n)).into_owned(),
        phi.view((0, n), (n, m)).into_owned(),
    ))
}

/// Van Loan's method for the sampled cost: with Ā = [[A, B], [0, 0]] and
/// Qz = blkdiag(Q, R), F = exp([[−Āᵀ, Qz], [0, Ā]]·T); then Φ = F₂₂ and
/// W = F₂₂ᵀF₁₂ = ∫₀ᵀ exp(Āᵀs) Qz exp(Ās) ds = [[Qd, Nd], [Ndᵀ, Rd]].
///
/// Returns (Ad, Bd) from Φ and the sampled cost from W. Q and R are only
/// checked for shape and finiteness here.
pub fn sampled_cost(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    period_s: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>, SampledCost), DesignError> {
    check_period(period_s)?;
    let (n, m) = check_ab(a, b)?;
    check_shape("Q", q, n, n)?;
    check_shape("R", r, m, m)?;
    check_finite("Q", q)?;
    check_finite("R", r)?;
    let s = n + m;
    let abar = augmented(a, b);
    let mut qz = DMatrix::zeros(s, s);
    qz.view_mut((0, 0), (n, n)).copy_from(q);
    qz.view_mut((n, n), (m, m)).copy_from(r);

    let mut big = DMatrix::zeros(2 * s, 2 * s);
    big.view_mut((0, 0), (s, s)).copy_from(&(-abar.transpose()));
    big.view_mut((0, s), (s, s)).copy_from(&qz);
    big.view_mut((s, s), (s, s)).copy_from(&abar);
    let f = finite_or("the Van Loan exponential", (big * period_s).exp())?;

    let f12 = f.view((0, s), (s, s)).into_owned();
    let f22 = f.view((s, s), (s, s)).into_owned();
    let w = f22.transpose() * f12;
    let w = (&w + w.transpose()) * 0.5;

    let ad = f22.view((0, 0), (n, n)).into_owned();
    let bd = f22.view((0, n), (n, m)).into_owned();
    let cost = SampledCost {
        qd: w.view((0, 0), (n, n)).into_owned(),
        nd: w.view((0, n), (n, m)).into_owned(),
        rd: w.view((n, n), (m, m)).into_owned(),
    };
    Ok((ad, bd, cost))
}
