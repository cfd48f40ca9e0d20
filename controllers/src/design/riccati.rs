//! Riccati solvers.
//!
//! * CARE `AᵀP + PA − PBR⁻¹BᵀP + Q = 0`: matrix sign function of the
//!   Hamiltonian with determinant scaling, then Newton–Kleinman refinement.
//! * DARE `AᵀPA − P − (AᵀPB + N)(R + BᵀPB)⁻¹(BᵀPA + Nᵀ) + Q = 0`: the cross
//!   term is removed (Ā = A − BR⁻¹Nᵀ, Q̄ = Q − NR⁻¹Nᵀ), the structured
//!   doubling algorithm solves the reduced equation, then Newton–Hewer steps
//!   refine it.
//!
//! Both refinements solve their Lyapunov/Stein equation through the
//! Kronecker form (n²×n² LU), so they are run only for n ≤
//! [`MAX_REFINE_STATES`]; larger systems keep the unrefined solution, which
//! is still checked against [`RESIDUAL_TOL`].
//!
//! These functions check shapes and finiteness, not definiteness or
//! stabilisability: the `lqr` module does that before calling them.
//!
//! Hand-written on purpose: no well-kept Rust crate solves the CARE and the
//! DARE with a cross term to this accuracy (nalgebra has the linear algebra,
//! not the Riccati solvers). They are pinned by independent references —
//! scalar closed forms, the Riccati difference recursion, quadrature of the
//! sampled cost (controllers/tests/design_reference.rs) — by the builder's
//! published gains to six figures (design_cartpole.rs) and by their
//! residuals.

use nalgebra::DMatrix;

use super::error::DesignError;
use super::validate::{check_finite, check_system};

/// A solution that leaves a relative residual above this is refused.
pub const RESIDUAL_TOL: f64 = 1e-8;

/// Iteration cap of the sign function and of the doubling algorithm.
pub const MAX_ITER: usize = 100;

/// Cap on refinement (Newton) steps.
pub const MAX_REFINE: usize = 10;

/// Refinement is done for up to this many states (its cost grows as n⁶).
pub const MAX_REFINE_STATES: usize = 30;

/// A stabilising solution of a Riccati equation.
#[derive(Debug, Clone, PartialEq)]
pub struct RiccatiSolution {
    /// The symmetric solution P.
    pub p: DMatrix<f64>,
    /// Relative Frobenius residual, see [`care_residual`] and [`dare_residual`].
    pub residual: f64,
    /// Iterations of the main solver (sign function or doubling).
    pub iterations: usize,
    /// Newton refinement steps accepted.
    pub refinements: usize,
}

fn symmetrize(m: &DMatrix<f64>) -> DMatrix<f64> {
    (m + m.transpose()) * 0.5
}

/// R⁻¹M through the Cholesky factor of R.
fn r_solve(
    r: &DMatrix<f64>,
    m: &DMatrix<f64>,
    what: &'static str,
) -> Result<DMatrix<f64>, DesignError> {
    let chol = r.clone().cholesky().ok_or(DesignError::Singular { what })?;
    Ok(chol.solve(m))
}

/// Solves M X = rhs with LU, mapping singularity to an error.
fn lu_solve(
    m: &DMatrix<f64>,
    rhs: &DMatrix<f64>,
    what: &'static str,
) -> Result<DMatrix<f64>, DesignError> {
    let x = m
        .clone()
        .lu()
        .solve(rhs)
        .ok_or(DesignError::Singular { what })?;
    check_finite(what, &x).map_err(|_| DesignError::Singular { what })?;
    Ok(x)
}

/// Relative CARE residual ‖AᵀP + PA − PGP + Q‖_F / (‖Q‖_F + 2‖AᵀP‖_F + ‖PGP‖_F)
/// with G = BR⁻¹Bᵀ; also returns the residual matrix.
fn care_residual_g(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> (f64, DMatrix<f64>) {
    let atp = a.transpose() * p;
    let pgp = p * g * p;
    let res = &atp + atp.transpose() - &pgp + q;
    let scale = q.norm() + 2.0 * atp.norm() + pgp.norm();
    let rel = if scale > 0.0 {
        res.norm() / scale
    } else {
        res.norm()
    };
    (rel, symmetrize(&res))
}

/// The relative Frobenius residual of P in the CARE,
/// ‖AᵀP + PA − PBR⁻¹BᵀP + Q‖_F / (‖Q‖_F + 2‖AᵀP‖_F + ‖PBR⁻¹BᵀP‖_F).
pub fn care_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> Result<f64, DesignError> {
    let (n, _) = check_system(a, b, q, r)?;
    super::validate::check_shape("P", p, n, n)?;
    let g = b * r_solve(r, &b.transpose(), "R")?;
    Ok(care_residual_g(a, &g, q, p).0)
}

/// Solves the Lyapunov equation FᵀX + XF + C = 0 through its Kronecker form.
fn lyapunov(f: &DMatrix<f64>, c: &DMatrix<f64>) -> Result<DMatrix<f64>, DesignError> {
    let n = f.nrows();
    let eye = DMatrix::<f64>::identity(n, n);
    let ft = f.transpose();
    let op = eye.kronecker(&ft) + ft.kronecker(&eye);
    let rhs = DMatrix::from_column_slice(n * n, 1, (-c).as_slice());
    let x = lu_solve(&op, &rhs, "the Lyapunov operator of the closed loop")?;
    Ok(symmetrize(&DMatrix::from_column_slice(n, n, x.as_slice())))
}

/// Solves the Stein equation FᵀXF − X + C = 0 through its Kronecker form.
fn stein(f: &DMatrix<f64>, c: &DMatrix<f64>) -> Result<DMatrix<f64>, DesignError> {
    let n = f.nrows();
    let ft = f.transpose();
    let op = ft.kronecker(&ft) - DMatrix::<f64>::identity(n * n, n * n);
    let rhs = DMatrix::from_column_slice(n * n, 1, (-c).as_slice());
    let x = lu_solve(&op, &rhs, "the Stein operator of the closed loop")?;
    Ok(symmetrize(&DMatrix::from_column_slice(n, n, x.as_slice())))
}

/// ln|det M| and whether M is numerically invertible, from its LU factors.
fn inverse_and_log_det(m: &DMatrix<f64>) -> Option<(DMatrix<f64>, f64)> {
    let lu = m.clone().lu();
    let u = lu.u();
    let mut log_det = 0.0;
    for i in 0..u.nrows() {
        let d = u[(i, i)].abs();
        if d == 0.0 || !d.is_finite() {
            return None;
        }
        log_det += d.ln();
    }
    let inv = lu.try_inverse()?;
    if inv.iter().all(|v| v.is_finite()) {
        Some((inv, log_det))
    } else {
        None
    }
}

/// Solves the CARE AᵀP + PA − PBR⁻¹BᵀP + Q = 0 for its stabilising solution.
pub fn solve_care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<RiccatiSolution, DesignError> {
    let (n, _) = check_system(a, b, q, r)?;
    let g = symmetrize(&(b * r_solve(r, &b.transpose(), "R")?));

    // Hamiltonian H = [[A, −G], [−Q, −Aᵀ]]; its stable invariant subspace is
    // span [I; P], so (sign(H) + I)[I; P] = 0.
    let mut z = DMatrix::<f64>::zeros(2 * n, 2 * n);
    z.view_mut((0, 0), (n, n)).copy_from(a);
    z.view_mut((0, n), (n, n)).copy_from(&(-&g));
    z.view_mut((n, 0), (n, n)).copy_from(&(-q));
    z.view_mut((n, n), (n, n)).copy_from(&(-a.transpose()));

    let mut iterations = 0;
    let mut converged = false;
    let mut prev_change = f64::INFINITY;
    while iterations < MAX_ITER {
        iterations += 1;
        let (zinv, log_det) =
            inverse_and_log_det(&z).ok_or(DesignError::NoStabilizingSolution {
                detail: "the Hamiltonian has an eigenvalue on the imaginary axis",
            })?;
        // Determinant scaling c = |det Z|^(1/2n) brings the eigenvalues
        // towards the unit circle where the Newton iteration converges fast.
        let c = (log_det / (2 * n) as f64).exp();
        let c = if c.is_finite() && c > 0.0 { c } else { 1.0 };
        let next = (&z / c + zinv * c) * 0.5;
        let change = (&next - &z).norm();
        let size = next.norm();
        z = next;
        if !size.is_finite() {
            break;
        }
        // Converged, or stalled on the rounding floor once close.
        if change <= 1e-13 * size || (change <= 1e-8 * size && change >= prev_change) {
            converged = true;
            break;
        }
        prev_change = change;
    }
    if !converged {
        return Err(DesignError::NoConvergence {
            solver: "matrix sign function of the Hamiltonian",
            iterations,
        });
    }

    // [W12; W22 + I] P = −[W11 + I; W21], a 2n×n least-squares problem.
    let mut lhs = DMatrix::<f64>::zeros(2 * n, n);
    let mut rhs = DMatrix::<f64>::zeros(2 * n, n);
    lhs.view_mut((0, 0), (n, n))
        .copy_from(&z.view((0, n), (n, n)));
    lhs.view_mut((n, 0), (n, n))
        .copy_from(&(z.view((n, n), (n, n)) + DMatrix::<f64>::identity(n, n)));
    rhs.view_mut((0, 0), (n, n))
        .copy_from(&(-(z.view((0, 0), (n, n)) + DMatrix::<f64>::identity(n, n))));
    rhs.view_mut((n, 0), (n, n))
        .copy_from(&(-z.view((n, 0), (n, n))));
    let svd = nalgebra::SVD::try_new(lhs, true, true, f64::EPSILON, 10_000).ok_or(
        DesignError::EigenDecomposition {
            what: "the stable subspace basis",
        },
    )?;
    let smax = svd.singular_values.max();
    let smin = svd.singular_values.min();
    if smin.is_nan() || smin <= 1e-12 * smax {
        return Err(DesignError::NoStabilizingSolution {
            detail: "the Hamiltonian's stable subspace is not a graph [I; P]",
        });
    }
    let p = svd.solve(&rhs, 0.0).map_err(|_| DesignError::Singular {
        what: "the stable invariant subspace basis",
    })?;
    let mut p = symmetrize(&p);
    check_finite("P", &p).map_err(|_| DesignError::Singular {
        what: "the stable invariant subspace basis",
    })?;

    // Newton–Kleinman refinement on the residual:
    // (A − GP)ᵀΔ + Δ(A − GP) = −Res(P), P ← P + Δ, while it helps.
    let (mut residual, mut res) = care_residual_g(a, &g, q, &p);
    let mut refinements = 0;
    if n <= MAX_REFINE_STATES {
        for _ in 0..MAX_REFINE {
            if residual <= 1e-15 {
                break;
            }
            let acl = a - &g * &p;
            let Ok(delta) = lyapunov(&acl, &res) else {
                break;
            };
            let candidate = symmetrize(&(&p + delta));
            let (cand_residual, cand_res) = care_residual_g(a, &g, q, &candidate);
            if cand_residual.is_nan() || cand_residual >= residual {
                break;
            }
            p = candidate;
            residual = cand_residual;
            res = cand_res;
            refinements += 1;
        }
    }
    if residual.is_nan() || residual > RESIDUAL_TOL {
        return Err(DesignError::ResidualTooLarge {
            residual,
            tolerance: RESIDUAL_TOL,
        });
    }
    Ok(RiccatiSolution {
        p,
        residual,
        iterations,
        refinements,
    })
}

/// The DARE residual matrix and its relative Frobenius norm
/// ‖Res‖_F / (‖Q‖_F + ‖P‖_F + ‖AᵀPA‖_F + ‖(AᵀPB + N)(R + BᵀPB)⁻¹(BᵀPA + Nᵀ)‖_F).
fn dare_residual_full(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n_cross: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> Result<(f64, DMatrix<f64>), DesignError> {
    let atpa = a.transpose() * p * a;
    let s = b.transpose() * p * a + n_cross.transpose();
    let big_r = symmetrize(&(r + b.transpose() * p * b));
    let gain_term = s.transpose() * r_solve(&big_r, &s, "R + B^T P B")?;
    let res = &atpa - p - &gain_term + q;
    let scale = q.norm() + p.norm() + atpa.norm() + gain_term.norm();
    let rel = if scale > 0.0 {
        res.norm() / scale
    } else {
        res.norm()
    };
    Ok((rel, symmetrize(&res)))
}

/// The relative Frobenius residual of P in the DARE (see [`dare_residual_full`]
/// for the normalisation); `n_cross` = None means N = 0.
pub fn dare_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n_cross: Option<&DMatrix<f64>>,
    p: &DMatrix<f64>,
) -> Result<f64, DesignError> {
    let (n, m) = check_system(a, b, q, r)?;
    super::validate::check_shape("P", p, n, n)?;
    let zero = DMatrix::zeros(n, m);
    let nc = n_cross.unwrap_or(&zero);
    super::validate::check_shape("N", nc, n, m)?;
    Ok(dare_residual_full(a, b, q, r, nc, p)?.0)
}

/// Solves the DARE AᵀPA − P − (AᵀPB + N)(R + BᵀPB)⁻¹(BᵀPA + Nᵀ) + Q = 0 for
/// its stabilising solution; `n_cross` = None means N = 0.
pub fn solve_dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n_cross: Option<&DMatrix<f64>>,
) -> Result<RiccatiSolution, DesignError> {
    let (n, m) = check_system(a, b, q, r)?;
    let zero = DMatrix::zeros(n, m);
    let nc = n_cross.unwrap_or(&zero);
    super::validate::check_shape("N", nc, n, m)?;
    check_finite("N", nc)?;

    // Remove the cross term: Ā = A − BR⁻¹Nᵀ, Q̄ = Q − NR⁻¹Nᵀ.
    let rinv_nt = r_solve(r, &nc.transpose(), "R")?;
    let a_bar = a - b * &rinv_nt;
    let q_bar = symmetrize(&(q - nc * &rinv_nt));
    let g0 = symmetrize(&(b * r_solve(r, &b.transpose(), "R")?));

    // Structured doubling: A₀ = Ā, G₀ = BR⁻¹Bᵀ, H₀ = Q̄;
    // W = I + GₖHₖ, Aₖ₊₁ = AₖW⁻¹Aₖ, Gₖ₊₁ = Gₖ + AₖW⁻¹GₖAₖᵀ,
    // Hₖ₊₁ = Hₖ + AₖᵀHₖW⁻¹Aₖ; Hₖ → P.
    let eye = DMatrix::<f64>::identity(n, n);
    let (mut ak, mut gk, mut hk) = (a_bar.clone(), g0.clone(), q_bar.clone());
    let mut iterations = 0;
    let mut converged = false;
    let mut prev_change = f64::INFINITY;
    while iterations < MAX_ITER {
        iterations += 1;
        let w = &eye + &gk * &hk;
        let mut rhs = DMatrix::<f64>::zeros(n, 2 * n);
        rhs.view_mut((0, 0), (n, n)).copy_from(&ak);
        rhs.view_mut((0, n), (n, n)).copy_from(&gk);
        let sol = lu_solve(&w, &rhs, "I + G H in the doubling algorithm")?;
        let w_a = sol.view((0, 0), (n, n)).into_owned();
        let w_g = sol.view((0, n), (n, n)).into_owned();
        let h_next = symmetrize(&(&hk + ak.transpose() * &hk * &w_a));
        let g_next = symmetrize(&(&gk + &ak * &w_g * ak.transpose()));
        let a_next = &ak * &w_a;
        let change = (&h_next - &hk).norm();
        let size = h_next.norm();
        hk = h_next;
        gk = g_next;
        ak = a_next;
        if !size.is_finite() {
            break;
        }
        if change <= 1e-14 * size || (change <= 1e-8 * size && change >= prev_change) {
            converged = true;
            break;
        }
        prev_change = change;
    }
    if !converged {
        return Err(DesignError::NoConvergence {
            solver: "structured doubling algorithm (DARE)",
            iterations,
        });
    }
    let mut p = hk;

    // Newton–Hewer refinement on the reduced equation (N = 0 there):
    // with K̄ = (R + BᵀPB)⁻¹BᵀPĀ and F = Ā − BK̄, solve FᵀΔF − Δ = −Res(P).
    let zero_n = DMatrix::zeros(n, m);
    let (mut residual, mut res) = dare_residual_full(&a_bar, b, &q_bar, r, &zero_n, &p)?;
    let mut refinements = 0;
    if n <= MAX_REFINE_STATES {
        for _ in 0..MAX_REFINE {
            if residual <= 1e-15 {
                break;
            }
            let big_r = symmetrize(&(r + b.transpose() * &p * b));
            let Ok(k_bar) = r_solve(&big_r, &(b.transpose() * &p * &a_bar), "R + B^T P B") else {
                break;
            };
            let f = &a_bar - b * k_bar;
            let Ok(delta) = stein(&f, &res) else { break };
            let candidate = symmetrize(&(&p + delta));
            let Ok((cand_residual, cand_res)) =
                dare_residual_full(&a_bar, b, &q_bar, r, &zero_n, &candidate)
            else {
                break;
            };
            if cand_residual.is_nan() || cand_residual >= residual {
                break;
            }
            p = candidate;
            residual = cand_residual;
            res = cand_res;
            refinements += 1;
        }
    }
    // Report the residual of the equation as posed, with its cross term.
    let (residual, _) = dare_residual_full(a, b, q, r, nc, &p)?;
    if residual.is_nan() || residual > RESIDUAL_TOL {
        return Err(DesignError::ResidualTooLarge {
            residual,
            tolerance: RESIDUAL_TOL,
        });
    }
    Ok(RiccatiSolution {
        p,
        residual,
        iterations,
        refinements,
    })
}
