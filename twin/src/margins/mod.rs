//! Linear robustness of the sampled-data loop, broken at the plant input.
//!
//! The loop modelled is the firmware's, not an idealised state feedback: the
//! plant linearised about the upright and discretised with a zero-order hold
//! at the control period, the sampling-to-PWM latency as an input delay
//! (whole samples plus a fraction), and the controller as it runs
//! ([`LoopSpec::of_controller`] reads it off the very configuration that is
//! flashed): the law on the estimator it has (the backward difference, the
//! tracking filter or the balancing Kalman filter with its disturbance
//! state), the integral action, the dead-band feed-forward inside its band,
//! and the actuator's inverse on the estimated cart velocity against a DC
//! motor whose back-EMF and rotor inertia the plant has. With G(z) the
//! transfer from the plant input u to the controller's command v, the loop
//! is closed by u = v; a gain k or a phase e^(−jφ) inserted there measures
//! the margins (`loop_model` builds G).
//!
//! Left out, because they are not linear: the duty's truncation and cap, the
//! force limit, Coulomb friction, the integral's clamp and conditional
//! integration. The feed-forward counts at its small-signal slope
//! (1 + offset/band): the quiet balance lives inside the band; a request
//! beyond it sees the loop without that extra gain, a factor
//! 1/(1 + offset/band) lower, which [`Margins::gain_lower`] must admit.
//! The motor's inductance is left out too (its L/R is far below the
//! period on the rigs here).

use nalgebra::{Complex, DMatrix, DVector};

use controllers::ControllerConfig;
use model::Rig;

mod loop_model;

use loop_model::Loop;

/// How the controller estimates the state it feeds back.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Estimation {
    /// The true velocities (an ideal estimator, for reference).
    TrueState,
    /// The seed's backward difference over the last `samples` samples.
    BackwardDifference { samples: usize },
    /// The α-β-γ tracking filter on each encoder.
    Tracking { alpha: f64, beta: f64, gamma: f64 },
    /// The balancing Kalman filter (`controllers::observer`).
    Observer(ObserverModel),
}

/// The balancing filter's matrices (`controllers::ObserverGains`, in f64).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverModel {
    pub phi: [[f64; 3]; 4],
    pub gamma_new: [f64; 4],
    pub gamma_old: [f64; 4],
    pub correction: [[f64; 2]; 5],
    /// The filter's forward model of the force a duty gave:
    /// F = duty·force_per_duty_n + ẋ̂·force_per_m_s.
    pub force_per_duty_n: f64,
    pub force_per_m_s: f64,
}

/// Integral action: F += −k_i·z, z += T·x each sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntegralModel {
    pub k_i: f64,
    pub period_s: f64,
}

/// The dead-band feed-forward (`controllers::compensation`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadBandModel {
    pub offset_n: f64,
    pub coulomb_n: f64,
    pub per_band_n: f64,
}

/// What is between the controller's force and the cart.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Drive {
    /// The force is applied as decided (a bare URDF, no motor).
    Force,
    /// The firmware's inverse to a duty, a DC motor on the cart. u is in
    /// newtons: the force the duty gives at standstill.
    Motor {
        /// The firmware's inverse: duty = F·duty_per_n − ẋ̂·duty_per_m_s.
        duty_per_n: f64,
        duty_per_m_s: f64,
        /// The plant: N at standstill per duty count (the rig's motor and
        /// supply), the back-EMF's drag and the rotor's reflected inertia.
        u_per_duty_n: f64,
        back_emf_n_s_m: f64,
        reflected_kg: f64,
    },
}

/// What the margins are computed for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopSpec {
    /// F = −K·(θ, θ̇, x, ẋ).
    pub k: [f64; 4],
    pub period_s: f64,
    pub latency_s: f64,
    pub estimation: Estimation,
    pub integral: Option<IntegralModel>,
    pub dead_band: Option<DeadBandModel>,
    pub drive: Drive,
}

impl LoopSpec {
    /// State feedback through a force actuator with the seed's backward
    /// difference over `samples` (0: the true velocities).
    pub fn state_feedback(k: [f64; 4], period_s: f64, latency_s: f64, samples: usize) -> Self {
        let estimation = if samples >= 2 { Estimation::BackwardDifference { samples } } else { Estimation::TrueState };
        Self { k, period_s, latency_s, estimation, integral: None, dead_band: None, drive: Drive::Force }
    }

    /// The same loop with the controller's force applied as decided: the
    /// loop the gains were designed for, without the motor's back-EMF
    /// compensation and rotor inertia.
    pub fn at_force(self) -> Self {
        Self { drive: Drive::Force, ..self }
    }

    /// The loop of `config` as flashed, sampled every `period_s` with
    /// `latency_s` from the sample to the PWM, on `plant` (the rig as it
    /// is believed to be: its motor, its masses). The balancing filter, when
    /// there is one, replaces the per-axis estimator while balancing, as on
    /// the firmware.
    pub fn of_controller(plant: &Rig, config: &ControllerConfig, period_s: f64, latency_s: f64) -> Self {
        let f = |v: f32| f64::from(v);
        let estimation = match (&config.balance.observer, config.velocity_estimator) {
            (Some(o), _) => Estimation::Observer(ObserverModel {
                phi: o.phi.map(|r| r.map(f)),
                gamma_new: o.gamma_new.map(f),
                gamma_old: o.gamma_old.map(f),
                correction: o.correction.map(|r| r.map(f)),
                force_per_duty_n: f(o.force_per_duty_n),
                force_per_m_s: f(o.force_per_m_s),
            }),
            (None, controllers::VelocityEstimatorKind::BackwardDifference { samples }) => Estimation::BackwardDifference { samples: usize::from(samples) },
            (None, controllers::VelocityEstimatorKind::Tracking(g)) => Estimation::Tracking { alpha: f(g.alpha), beta: f(g.beta), gamma: f(g.gamma) },
        };
        let integral = config.balance.integral.map(|i| IntegralModel { k_i: f(i.k_i), period_s: f(i.period_s) });
        let dead_band = config.balance.dead_band.map(|d| DeadBandModel { offset_n: f(d.offset_n), coulomb_n: f(d.coulomb_n), per_band_n: f(d.per_band_n) });
        let drive = match plant.hardware.as_ref() {
            Some(h) => {
                let scales = controllers::actuator::ActuatorScales::new(config);
                let (g, kt, ke, r_ohm, r_m) = (
                    h.transmission.gear_ratio.value,
                    h.motor.torque_constant_n_m_a.value,
                    h.motor.back_emf_v_s_rad.value,
                    h.motor.resistance_ohm.value,
                    h.transmission.pulley_radius_m.value,
                );
                let volts_per_duty = if config.pwm_max > 0 { h.supply.voltage_v.value / f64::from(config.pwm_max) } else { 0.0 };
                Drive::Motor {
                    duty_per_n: f(scales.duty_per_n),
                    duty_per_m_s: f(scales.duty_per_m_s),
                    u_per_duty_n: g * kt / (r_ohm * r_m) * volts_per_duty,
                    back_emf_n_s_m: g * g * kt * ke / (r_ohm * r_m * r_m),
                    reflected_kg: h.motor.rotor_inertia_kg_m2.value * g * g / (r_m * r_m),
                }
            }
            None => Drive::Force,
        };
        Self { k: config.gains.k.map(f), period_s, latency_s, estimation, integral, dead_band, drive }
    }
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

impl Margins {
    /// An unstable loop's: its spectral radius and no margins.
    fn unstable(spectral_radius: f64) -> Self {
        Margins {
            stable: false,
            spectral_radius,
            gain_lower: None,
            gain_upper: None,
            gain_margin_lower_db: None,
            gain_margin_upper_db: None,
            phase_margin_deg: None,
            phase_crossover_rad_s: None,
            delay_margin_s: None,
        }
    }
}

/// The largest closed-loop eigenvalue magnitude of `spec`'s loop on `rig`
/// with the plant input scaled by `gain` (< 1: stable).
pub fn spectral_radius_at_gain(rig: &Rig, spec: &LoopSpec, gain: f64) -> f64 {
    closed(&loop_model::build(rig, spec), gain)
}

/// The margins of `spec`'s loop on `rig`'s plant.
pub fn margins(rig: &Rig, spec: &LoopSpec) -> Margins {
    let l = loop_model::build(rig, spec);
    let rho = closed(&l, 1.0);
    let stable = rho < 1.0;
    if !stable {
        return Margins::unstable(rho);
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

