//! Linear robustness of the sampled-data loop, broken at the plant input.
//!
//! The loop modelled is the firmware's, not an idealised state feedback: the
//! plant linearised about the upright and discretised with a zero-order hold
//! at the control period, the sampling-to-PWM latency as an input delay
//! (whole samples plus a fraction), and the controller as it runs — the LQR
//! law on the measured positions and on velocities from the seed's backward
//! difference over the last `window` samples. With G(z) the transfer from
//! the plant input u to the controller's command v, the loop is closed by
//! u = v; a gain k or a phase e^(−jφ) inserted there measures the margins.

use nalgebra::{Complex, DMatrix, DVector};

use model::linear::{self, Equilibrium};
use model::Rig;

/// What the margins are computed for.
#[derive(Debug, Clone, Copy)]
pub struct LoopSpec {
    pub k: [f64; 4],
    pub period_s: f64,
    pub latency_s: f64,
    /// Samples of the backward-difference velocity estimate (the seed's 10);
    /// 0 means the controller sees the true velocities.
    pub velocity_window: usize,
}

/// Gain, phase and delay margins at the plant input.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Margins {
    /// The nominal loop is stable.
    pub stable: bool,
    /// Largest closed-loop eigenvalue magnitude of the nominal loop.
    pub spectral_radius: f64,
    /// The loop stays stable for input gains in [lower, upper] (1 = nominal).
    pub gain_lower: Option<f64>,
    pub gain_upper: Option<f64>,
    /// The same in dB (negative: how much gain may be lost).
    pub gain_margin_lower_db: Option<f64>,
    pub gain_margin_upper_db: Option<f64>,
    /// Smallest phase rotation at the plant input that destabilises, degrees.
    pub phase_margin_deg: Option<f64>,
    /// Frequency where it happens, rad/s.
    pub phase_crossover_rad_s: Option<f64>,
    /// Smallest extra input delay that destabilises, s.
    pub delay_margin_s: Option<f64>,
}

/// The discrete loop: state-space of G(z) = C (zI − A)^-1 B from u to v.
struct Loop {
    a: DMatrix<f64>,
    b: DVector<f64>,
    c: DMatrix<f64>,
}

fn block_exp(a: &DMatrix<f64>, b: &DMatrix<f64>, tau: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = a.nrows();
    let mut m = DMatrix::zeros(n + 1, n + 1);
    m.view_mut((0, 0), (n, n)).copy_from(&(a * tau));
    m.view_mut((0, n), (n, 1)).copy_from(&(b * tau));
    let e = m.exp();
    (e.view((0, 0), (n, n)).into_owned(), e.view((0, n), (n, 1)).into_owned())
}

fn build_loop(rig: &Rig, spec: &LoopSpec) -> Loop {
    let lin = linear::linearise(&rig.plant(), Equilibrium::Upright);
    let a_c = DMatrix::from_fn(4, 4, |r, c| lin.a[(r, c)]);
    let b_c = DMatrix::from_fn(4, 1, |r, _| lin.b[r]);
    let t = spec.period_s;
    let whole = (spec.latency_s / t).floor() as usize;
    let frac = spec.latency_s - whole as f64 * t;
    // Over one period the input is the command of `whole + 1` samples ago
    // until `frac`, then the one of `whole` samples ago.
    let (phi, _) = block_exp(&a_c, &b_c, t);
    let (e_rest, g_rest) = block_exp(&a_c, &b_c, t - frac);
    let (_, g_frac) = block_exp(&a_c, &b_c, frac);
    let gamma_late = &e_rest * &g_frac; // acts with the older command
    let gamma_now = g_rest; // acts with the newer command
    // State: plant x (4), past inputs u_{k-1} .. u_{k-whole-1} (whole + 1),
    // past θ and x samples for the backward difference (2·(w − 1)).
    let nu = whole + 1;
    let w = spec.velocity_window;
    let nh = if w >= 2 { w - 1 } else { 0 };
    let n = 4 + nu + 2 * nh;
    let mut a = DMatrix::zeros(n, n);
    let mut b = DVector::zeros(n);
    a.view_mut((0, 0), (4, 4)).copy_from(&phi);
    // The command applied this period: u_{k-whole} (newer) and u_{k-whole-1} (older).
    let newer = |b: &mut DVector<f64>, a: &mut DMatrix<f64>| {
        if whole == 0 {
            for r in 0..4 {
                b[r] += gamma_now[(r, 0)];
            }
        } else {
            for r in 0..4 {
                a[(r, 4 + whole - 1)] += gamma_now[(r, 0)];
            }
        }
    };
    newer(&mut b, &mut a);
    for r in 0..4 {
        a[(r, 4 + whole)] += gamma_late[(r, 0)];
    }
    // Input shift register: slot 0 gets u_k, slot i gets slot i−1.
    b[4] += 1.0;
    for i in 1..nu {
        a[(4 + i, 4 + i - 1)] = 1.0;
    }
    // Position history: slot 0 of each gets the current position, then shifts.
    let th0 = 4 + nu;
    let x0 = th0 + nh;
    for i in 0..nh {
        if i == 0 {
            a[(th0, 0)] = 1.0;
            a[(x0, 2)] = 1.0;
        } else {
            a[(th0 + i, th0 + i - 1)] = 1.0;
            a[(x0 + i, x0 + i - 1)] = 1.0;
        }
    }
    // The controller's command v = −K·(θ, θ̇_est, x, ẋ_est).
    let mut c = DMatrix::zeros(1, n);
    let k = spec.k;
    c[(0, 0)] -= k[0];
    c[(0, 2)] -= k[2];
    if nh > 0 {
        // θ̇_est = (θ_k − θ_{k−(w−1)}) / ((w − 1)·T).
        let span = nh as f64 * t;
        c[(0, 0)] -= k[1] / span;
        c[(0, th0 + nh - 1)] += k[1] / span;
        c[(0, 2)] -= k[3] / span;
        c[(0, x0 + nh - 1)] += k[3] / span;
    } else {
        c[(0, 1)] -= k[1];
        c[(0, 3)] -= k[3];
    }
    Loop { a, b, c }
}

fn spectral_radius(m: &DMatrix<f64>) -> f64 {
    m.complex_eigenvalues().iter().map(|e| e.norm()).fold(0.0, f64::max)
}

fn closed(l: &Loop, gain: f64) -> f64 {
    spectral_radius(&(&l.a + &l.b * &l.c * gain))
}

/// G(e^{jωT}).
fn response(l: &Loop, omega: f64, t: f64) -> Complex<f64> {
    let n = l.a.nrows();
    let z = Complex::new(0.0, omega * t).exp();
    let m = DMatrix::<Complex<f64>>::from_fn(n, n, |r, c| {
        let v = Complex::new(-l.a[(r, c)], 0.0);
        if r == c { v + z } else { v }
    });
    let rhs = DVector::<Complex<f64>>::from_fn(n, |r, _| Complex::new(l.b[r], 0.0));
    match m.lu().solve(&rhs) {
        Some(x) => (0..n).map(|i| Complex::new(l.c[(0, i)], 0.0) * x[i]).sum(),
        None => Complex::new(f64::INFINITY, 0.0),
    }
}

/// Bisection on a stability boundary of the input gain between `inside` (stable) and `outside`.
fn gain_edge(l: &Loop, mut inside: f64, mut outside: f64) -> f64 {
    for _ in 0..60 {
        let mid = (inside * outside).sqrt();
        if closed(l, mid) < 1.0 {
            inside = mid;
        } else {
            outside = mid;
        }
    }
    inside
}

pub fn margins(rig: &Rig, spec: &LoopSpec) -> Margins {
    let l = build_loop(rig, spec);
    let rho = closed(&l, 1.0);
    let stable = rho < 1.0;
    if !stable {
        return Margins {
            stable,
            spectral_radius: rho,
            gain_lower: None,
            gain_upper: None,
            gain_margin_lower_db: None,
            gain_margin_upper_db: None,
            phase_margin_deg: None,
            phase_crossover_rad_s: None,
            delay_margin_s: None,
        };
    }
    // Gain range: step outward by factors of 1.05 until unstable, then bisect.
    let mut lower = None;
    let mut g = 1.0;
    while g > 1e-4 {
        let next = g / 1.05;
        if closed(&l, next) >= 1.0 {
            lower = Some(gain_edge(&l, g, next));
            break;
        }
        g = next;
    }
    let mut upper = None;
    let mut g = 1.0;
    while g < 1e4 {
        let next = g * 1.05;
        if closed(&l, next) >= 1.0 {
            upper = Some(gain_edge(&l, g, next));
            break;
        }
        g = next;
    }
    // Crossovers |G| = 1 on a log grid up to Nyquist, refined by bisection.
    let t = spec.period_s;
    let nyquist = std::f64::consts::PI / t;
    let n = 4000;
    let grid: Vec<f64> = (0..=n).map(|i| 1e-2 * (nyquist / 1e-2).powf(i as f64 / n as f64)).collect();
    let mags: Vec<f64> = grid.iter().map(|&w| response(&l, w, t).norm() - 1.0).collect();
    let mut pm: Option<(f64, f64)> = None;
    let mut dm: Option<f64> = None;
    for i in 0..n {
        if mags[i].signum() == mags[i + 1].signum() || !mags[i].is_finite() || !mags[i + 1].is_finite() {
            continue;
        }
        let (mut lo, mut hi) = (grid[i], grid[i + 1]);
        let f_lo = mags[i];
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            let f = response(&l, mid, t).norm() - 1.0;
            if f.signum() == f_lo.signum() {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let wc = 0.5 * (lo + hi);
        // G·e^(−jφ) = 1 at φ = arg G: the rotation that closes the loop at −1.
        let phase = response(&l, wc, t).arg();
        let rotation = phase.abs();
        if pm.is_none_or(|(p, _)| rotation < p) {
            pm = Some((rotation, wc));
        }
        // A delay τ rotates by −ωτ: it reaches arg G after τ = (arg G mod 2π)/ω.
        let lag = phase.rem_euclid(std::f64::consts::TAU);
        let tau = lag / wc;
        if dm.is_none_or(|d| tau < d) {
            dm = Some(tau);
        }
    }
    Margins {
        stable,
        spectral_radius: rho,
        gain_lower: lower,
        gain_upper: upper,
        gain_margin_lower_db: lower.map(|g| 20.0 * g.log10()),
        gain_margin_upper_db: upper.map(|g| 20.0 * g.log10()),
        phase_margin_deg: pm.map(|(p, _)| p.to_degrees()),
        phase_crossover_rad_s: pm.map(|(_, w)| w),
        delay_margin_s: dm,
    }
}
