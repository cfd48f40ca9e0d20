//! Input checks shared by every design: shapes, finiteness, symmetry,
//! definiteness and stabilisability (PBH test).

use nalgebra::{Complex, DMatrix, SymmetricEigen};

use super::error::DesignError;

/// Iteration cap handed to nalgebra's eigen and singular value solvers, so a
/// pathological input ends in an error instead of a hang.
pub(crate) const EIGEN_MAX_ITER: usize = 10_000;

/// Relative tolerance for the symmetry of a weight: max |M − Mᵀ| must not
/// exceed this times max(1, max |M_ij|).
pub const SYMMETRY_TOL: f64 = 1e-10;

/// Relative tolerance for semi-definiteness: the smallest eigenvalue must be
/// ≥ −this times max(1, largest |eigenvalue|).
pub const PSD_TOL: f64 = 1e-10;

pub(crate) fn check_finite(what: &'static str, m: &DMatrix<f64>) -> Result<(), DesignError> {
    if m.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(DesignError::NonFinite { what })
    }
}

pub(crate) fn check_shape(
    what: &'static str,
    m: &DMatrix<f64>,
    rows: usize,
    cols: usize,
) -> Result<(), DesignError> {
    if m.shape() == (rows, cols) {
        Ok(())
    } else {
        Err(DesignError::DimensionMismatch {
            what,
            expected: (rows, cols),
            found: m.shape(),
        })
    }
}

pub(crate) fn check_period(period_s: f64) -> Result<(), DesignError> {
    if period_s.is_finite() && period_s > 0.0 {
        Ok(())
    } else {
        Err(DesignError::InvalidPeriod { period_s })
    }
}

/// Checks A (n×n), B (n×m), Q (n×n), R (m×m) for shape and finiteness and
/// returns (n, m).
pub(crate) fn check_system(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<(usize, usize), DesignError> {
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
    check_shape("Q", q, n, n)?;
    check_shape("R", r, m, m)?;
    check_finite("A", a)?;
    check_finite("B", b)?;
    check_finite("Q", q)?;
    check_finite("R", r)?;
    Ok((n, m))
}

fn max_abs(m: &DMatrix<f64>) -> f64 {
    m.iter().fold(0.0_f64, |acc, v| acc.max(v.abs()))
}

pub(crate) fn check_symmetric(what: &'static str, m: &DMatrix<f64>) -> Result<(), DesignError> {
    let asymmetry = max_abs(&(m - m.transpose()));
    let tolerance = SYMMETRY_TOL * max_abs(m).max(1.0);
    if asymmetry <= tolerance {
        Ok(())
    } else {
        Err(DesignError::NotSymmetric {
            what,
            asymmetry,
            tolerance,
        })
    }
}

/// Eigenvalues of the symmetric part of `m`, ascending.
pub(crate) fn symmetric_eigenvalues(
    what: &'static str,
    m: &DMatrix<f64>,
) -> Result<Vec<f64>, DesignError> {
    let sym = (m + m.transpose()) * 0.5;
    let eig = SymmetricEigen::try_new(sym, f64::EPSILON, EIGEN_MAX_ITER)
        .ok_or(DesignError::EigenDecomposition { what })?;
    let mut vals: Vec<f64> = eig.eigenvalues.iter().copied().collect();
    vals.sort_by(f64::total_cmp);
    Ok(vals)
}

/// Symmetric and all eigenvalues ≥ −tol.
pub(crate) fn check_psd(what: &'static str, m: &DMatrix<f64>) -> Result<(), DesignError> {
    check_symmetric(what, m)?;
    let vals = symmetric_eigenvalues(what, m)?;
    let scale = vals.iter().fold(1.0_f64, |acc, v| acc.max(v.abs()));
    let tolerance = PSD_TOL * scale;
    let min_eigenvalue = vals.first().copied().unwrap_or(0.0);
    if min_eigenvalue >= -tolerance {
        Ok(())
    } else {
        Err(DesignError::NotPositiveSemidefinite {
            what,
            min_eigenvalue,
            tolerance,
        })
    }
}

/// Symmetric and all eigenvalues > 0 (relative to the largest).
pub(crate) fn check_pd(what: &'static str, m: &DMatrix<f64>) -> Result<(), DesignError> {
    check_symmetric(what, m)?;
    let vals = symmetric_eigenvalues(what, m)?;
    let largest = vals.last().copied().unwrap_or(0.0);
    let min_eigenvalue = vals.first().copied().unwrap_or(0.0);
    // Strictly positive, and not so small against the largest that R⁻¹ is
    // numerically meaningless.
    if min_eigenvalue > 0.0 && min_eigenvalue > 1e-14 * largest {
        Ok(())
    } else {
        Err(DesignError::NotPositiveDefinite {
            what,
            min_eigenvalue,
        })
    }
}

/// Eigenvalues of a general real square matrix, as (re, im).
pub(crate) fn eigenvalues(
    what: &'static str,
    m: &DMatrix<f64>,
) -> Result<Vec<(f64, f64)>, DesignError> {
    if m.nrows() == 1 {
        return Ok(vec![(m[(0, 0)], 0.0)]);
    }
    let schur = nalgebra::Schur::try_new(m.clone(), f64::EPSILON, EIGEN_MAX_ITER)
        .ok_or(DesignError::EigenDecomposition { what })?;
    Ok(schur
        .complex_eigenvalues()
        .iter()
        .map(|c| (c.re, c.im))
        .collect())
}

/// PBH stabilisability test. For every eigenvalue λ of A that is not
/// asymptotically stable (Re λ ≥ −margin in continuous time, |λ| ≥ 1 − margin
/// in discrete time) the complex matrix [A − λI, B] must have full row rank.
pub(crate) fn check_stabilizable(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    discrete: bool,
) -> Result<(), DesignError> {
    let n = a.nrows();
    let m = b.ncols();
    let scale = max_abs(a).max(max_abs(b)).max(1.0);
    // Eigenvalues this close to the stability boundary are treated as on it.
    let margin = 1e-9;
    // A rank deficiency shows as a singular value this small (relative): loose
    // enough for the perturbation of a (possibly repeated) computed
    // eigenvalue, tight enough that any real actuator coupling passes.
    let rank_tol = 1e-8 * scale * (n as f64);
    for (re, im) in eigenvalues("A", a)? {
        let unstable = if discrete {
            re.hypot(im) >= 1.0 - margin
        } else {
            re >= -margin
        };
        if !unstable {
            continue;
        }
        let lambda = Complex::new(re, im);
        let pbh = DMatrix::<Complex<f64>>::from_fn(n, n + m, |i, j| {
            if j < n {
                let v = Complex::new(a[(i, j)], 0.0);
                if i == j { v - lambda } else { v }
            } else {
                Complex::new(b[(i, j - n)], 0.0)
            }
        });
        // Row rank of the n×(n+m) matrix = rank of its n×n Gram matrix's
        // square root; the SVD of the adjoint (tall) keeps nalgebra happy.
        let svd = nalgebra::SVD::try_new(pbh.adjoint(), false, false, f64::EPSILON, EIGEN_MAX_ITER)
            .ok_or(DesignError::EigenDecomposition {
                what: "[A - lambda I, B]",
            })?;
        let smallest = svd
            .singular_values
            .iter()
            .fold(f64::INFINITY, |acc, v| acc.min(*v));
        if svd.singular_values.len() < n || smallest <= rank_tol {
            return Err(DesignError::NotStabilizable {
                eigenvalue: (re, im),
                discrete,
            });
        }
    }
    Ok(())
}
