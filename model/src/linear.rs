//! Linearisation about the upright and hanging equilibria, and what it says:
//! eigenvalues, a stability verdict, controllability.

use nalgebra::{Complex, DMatrix, Matrix4, Vector4};

use crate::dynamics::{PlantParams, State, derivative};

/// Which equilibrium to linearise about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Equilibrium {
    /// θ = 0.
    Upright,
    /// θ = π.
    Hanging,
}

impl Equilibrium {
    pub fn theta_rad(&self) -> f64 {
        match self {
            Equilibrium::Upright => 0.0,
            Equilibrium::Hanging => std::f64::consts::PI,
        }
    }
}

/// ẋ = A·x + B·F about an equilibrium, state order (θ, θ̇, x, ẋ).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearModel {
    pub a: Matrix4<f64>,
    pub b: Vector4<f64>,
}

/// The analytic A, B. Dry friction is not differentiable at rest and is left
/// out; viscous friction and pivot damping are kept.
pub fn linearise(p: &PlantParams, eq: Equilibrium) -> LinearModel {
    let (m_c, m, l, i, g) = (p.cart_mass_kg, p.pendulum_mass_kg, p.com_distance_m, p.inertia_com_kg_m2, p.gravity_m_s2);
    let (bx, bt) = (p.cart_viscous_n_s_m, p.pivot_damping_n_m_s_rad);
    // cos θ* = ±1 and sin(θ* + δ) ≈ c0·δ at either equilibrium.
    let c0 = eq.theta_rad().cos().round();
    let ml = m * l;
    let j = ml * l + i;
    let det = (m_c + m) * j - ml * ml;
    // θ̈ = [c0·ml·(F − bx·ẋ) + (M+m)·(c0·m·g·l·δ − bt·θ̇)] / det
    // ẍ = [ j·(F − bx·ẋ) + c0·ml·(c0·m·g·l·δ − bt·θ̇)] / det
    let a = Matrix4::new(
        0.0, 1.0, 0.0, 0.0,
        (m_c + m) * c0 * ml * g / det, -(m_c + m) * bt / det, 0.0, -c0 * ml * bx / det,
        0.0, 0.0, 0.0, 1.0,
        ml * ml * g / det, -c0 * ml * bt / det, 0.0, -j * bx / det,
    );
    let b = Vector4::new(0.0, c0 * ml / det, 0.0, j / det);
    // Adding +0.0 turns the −0.0 of absent damping terms into 0.0 for printing.
    LinearModel { a: a.map(|v| v + 0.0), b: b.map(|v| v + 0.0) }
}

/// A, B by central differences of the nonlinear model (dry friction off),
/// as an independent check of [`linearise`].
pub fn numerical_jacobian(p: &PlantParams, eq: Equilibrium, step: f64) -> LinearModel {
    let p = PlantParams { cart_coulomb_n: 0.0, pivot_coulomb_n_m: 0.0, ..*p };
    let x0 = [eq.theta_rad(), 0.0, 0.0, 0.0];
    let f = |x: [f64; 4], u: f64| derivative(&p, &State::from_array(x), u).to_array();
    let mut a = Matrix4::zeros();
    for col in 0..4 {
        let (mut xp, mut xm) = (x0, x0);
        xp[col] += step;
        xm[col] -= step;
        let (fp, fm) = (f(xp, 0.0), f(xm, 0.0));
        for row in 0..4 {
            a[(row, col)] = (fp[row] - fm[row]) / (2.0 * step);
        }
    }
    let (fp, fm) = (f(x0, step), f(x0, -step));
    let b = Vector4::from_fn(|row, _| (fp[row] - fm[row]) / (2.0 * step));
    LinearModel { a, b }
}

/// The stability of ẋ = A·x.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stability {
    /// Every eigenvalue has Re < 0.
    AsymptoticallyStable,
    /// No eigenvalue with Re > 0, those on the imaginary axis are
    /// semisimple: bounded but not decaying.
    MarginallyStable,
    /// An eigenvalue with Re > 0, or a repeated one on the imaginary axis
    /// with too few eigenvectors (polynomial growth, e.g. the cart drifting).
    Unstable,
}

impl Stability {
    pub fn describe(&self) -> &'static str {
        match self {
            Stability::AsymptoticallyStable => "asymptotically stable",
            Stability::MarginallyStable => "marginally stable (bounded, not decaying)",
            Stability::Unstable => "unstable",
        }
    }
}

/// What the linear model says.
#[derive(Debug, Clone, PartialEq)]
pub struct Analysis {
    /// Sorted by real part, then imaginary part.
    pub eigenvalues: Vec<Complex<f64>>,
    pub stability: Stability,
    /// Number of eigenvalues with Re > 0 (beyond the tolerance).
    pub unstable_count: usize,
    pub controllability_rank: usize,
    /// Singular values of the controllability matrix [B AB A²B A³B], largest first.
    pub controllability_singular_values: Vec<f64>,
    /// Why the verdict is what it is, in words.
    pub reason: String,
}

/// Real parts within this of zero count as on the imaginary axis.
const AXIS_TOL: f64 = 1e-9;

pub fn analyse(lin: &LinearModel) -> Analysis {
    let mut eig: Vec<Complex<f64>> = lin.a.complex_eigenvalues().iter().copied().collect();
    // The Schur form leaves eigenvalues that should be 0 at ~1e-16: clean them
    // so printed and compared values read as what they are.
    for e in &mut eig {
        let scale = lin.a.norm().max(1.0);
        if e.re.abs() < 1e-12 * scale {
            e.re = 0.0;
        }
        if e.im.abs() < 1e-12 * scale {
            e.im = 0.0;
        }
    }
    eig.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
    let unstable_count = eig.iter().filter(|e| e.re > AXIS_TOL).count();
    let on_axis: Vec<Complex<f64>> = eig.iter().copied().filter(|e| e.re.abs() <= AXIS_TOL).collect();
    let defective: Vec<Complex<f64>> = on_axis.iter().copied().filter(|&l| !semisimple(&lin.a, l, &on_axis)).collect();
    let (stability, reason) = if unstable_count > 0 {
        (Stability::Unstable, format!("{unstable_count} eigenvalue(s) with a positive real part"))
    } else if on_axis.is_empty() {
        (Stability::AsymptoticallyStable, "every eigenvalue has a negative real part".to_string())
    } else if defective.is_empty() {
        (Stability::MarginallyStable, format!("{} eigenvalue(s) on the imaginary axis, each with its own eigenvector", on_axis.len()))
    } else {
        (Stability::Unstable, format!(
            "a repeated eigenvalue at {:.5}{:+.5}i with too few eigenvectors: the state grows linearly (e.g. the cart drifts at constant speed)",
            defective[0].re, defective[0].im))
    };
    let ctrb = controllability_matrix(lin);
    let sv = ctrb.clone().svd(false, false).singular_values;
    let mut svs: Vec<f64> = sv.iter().copied().collect();
    svs.sort_by(|a, b| b.total_cmp(a));
    let tol = svs.first().copied().unwrap_or(0.0) * 4.0 * f64::EPSILON * 1e3;
    let rank = svs.iter().filter(|&&s| s > tol).count();
    Analysis { eigenvalues: eig, stability, unstable_count, controllability_rank: rank, controllability_singular_values: svs, reason }
}

/// Whether eigenvalue `l` has as many eigenvectors as its multiplicity.
fn semisimple(a: &Matrix4<f64>, l: Complex<f64>, all: &[Complex<f64>]) -> bool {
    let algebraic = all.iter().filter(|e| (**e - l).norm() < 1e-6).count();
    let n = 4;
    let shifted = DMatrix::<Complex<f64>>::from_fn(n, n, |r, c| {
        Complex::new(a[(r, c)], 0.0) - if r == c { l } else { Complex::new(0.0, 0.0) }
    });
    let sv = shifted.svd(false, false).singular_values;
    let scale = a.norm().max(1.0);
    let geometric = sv.iter().filter(|&&s| s < 1e-8 * scale).count();
    geometric >= algebraic
}

/// [B, AB, A²B, A³B].
pub fn controllability_matrix(lin: &LinearModel) -> Matrix4<f64> {
    let mut c = Matrix4::zeros();
    let mut col = lin.b;
    for k in 0..4 {
        c.set_column(k, &col);
        col = lin.a * col;
    }
    c
}
