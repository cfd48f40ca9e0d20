//! The least-squares problem of identification: the residuals of the
//! twin's predictions of every log (its true state at every logged sample
//! of every piece, each piece from its logged start) against the logs,
//! weighted by one scale per channel, as a function of the fitted
//! parameters in log space (so they stay positive), or, for a signed one
//! (a bias force), in units of its scale.

use levenberg_marquardt::LeastSquaresProblem;
use model::Rig;
use nalgebra_lm::{DMatrix, DVector, Dyn, Owned};

use crate::piecewise::{PieceOptions, replay_pieces};

use super::Case;

/// Step of the forward differences (in the coordinates: relative in log
/// space).
pub const FD_STEP: f64 = 1e-3;
/// Fitted values stay within a factor e^LOG_BOUND (≈ 3e4) of the start.
pub const LOG_BOUND: f64 = 10.0;
/// A signed value stays within this many of its scales of the start.
pub const LINEAR_BOUND: f64 = 1e3;

/// How the optimiser's coordinates map to parameter values: u = ln v for
/// a parameter that must stay positive, u = v / scale for a signed one.
#[derive(Debug, Clone)]
pub struct Coords {
    /// None: log space; Some(scale): linear.
    pub linear_scale: Vec<Option<f64>>,
}

impl Coords {
    /// For `keys` of `rig` starting at `start`: linear for keys whose rule
    /// allows any sign, scaled by the larger of |start| and the tolerance.
    pub fn new(rig: &Rig, keys: &[&'static str], start: &[f64]) -> Coords {
        let linear_scale = keys
            .iter()
            .zip(start)
            .map(|(k, v)| {
                let signed = model::params::find(k).is_some_and(|d| d.rule.signed());
                let tol = rig.nominal_and_tol(k).map_or(0.0, |(_, t)| t);
                signed.then(|| v.abs().max(tol).max(1e-3))
            })
            .collect();
        Coords { linear_scale }
    }

    pub fn values(&self, u: &DVector<f64>) -> Vec<f64> {
        u.iter().zip(&self.linear_scale).map(|(u, s)| s.map_or(u.exp(), |s| u * s)).collect()
    }

    pub fn coords(&self, values: &[f64]) -> DVector<f64> {
        DVector::from_iterator(values.len(), values.iter().zip(&self.linear_scale).map(|(v, s)| s.map_or(v.ln(), |s| v / s)))
    }

    /// The standard error of value `v` from the variance of its coordinate.
    pub fn standard_error(&self, k: usize, v: f64, var_u: f64) -> f64 {
        let sd = var_u.max(0.0).sqrt();
        self.linear_scale[k].map_or(v * sd, |s| s * sd)
    }

    /// The size a standard error is judged against: the value, or the
    /// scale of a signed one (which may well be near 0).
    pub fn magnitude(&self, k: usize, v: f64) -> f64 {
        self.linear_scale[k].map_or(v, |s| s.max(v.abs()))
    }
}

/// The fitted name of the logs' command latency: not a rig parameter but
/// how the logger stamped its commands (it belongs in the mappings'
/// `latency_s`), fitted because it trades against the motor's constants.
pub const LATENCY_KEY: &str = "latency_s";

/// The rig with `keys` at `values`; a parameter that is drawn with one of
/// them in campaigns (the back-EMF constant with the torque constant) moves
/// by the same ratio unless it is fitted itself. [`LATENCY_KEY`] is not the
/// rig's: [`latency_in`] takes it.
pub fn rig_with(base: &Rig, keys: &[&'static str], values: &[f64]) -> Result<Rig, String> {
    let mut rig = base.clone();
    for (k, v) in keys.iter().zip(values).filter(|(k, _)| **k != LATENCY_KEY) {
        let (nominal, _) = base.nominal_and_tol(k).ok_or_else(|| format!("rig '{}' has no value for {k}", base.id))?;
        rig = rig.overridden(k, *v).map_err(|e| e.to_string())?;
        for follower in model::params::followers_of(&[k]).into_iter().filter(|f| !keys.contains(f)) {
            if let Some((f, _)) = base.nominal_and_tol(follower)
                && nominal != 0.0
            {
                rig = rig.overridden(follower, f * (v / nominal)).map_err(|e| e.to_string())?;
            }
        }
    }
    Ok(rig)
}

/// The fitted command latency, if it is among `keys`.
pub fn latency_in(keys: &[&'static str], values: &[f64]) -> Option<f64> {
    keys.iter().position(|k| *k == LATENCY_KEY).map(|i| values[i])
}

/// Residuals of `cases` on `rig`, in the order every call gives them.
/// Each log weighs the same whatever its length: its residuals are scaled
/// by √(mean samples per log / its samples), so a long slow run does not
/// outvote a short fast one, times the log's own `weight`.
pub fn residuals_of(cases: &[&Case], rig: &Rig, opts: PieceOptions, sigma: (f64, f64)) -> Result<Vec<f64>, String> {
    let mut per_case = Vec::with_capacity(cases.len());
    for c in cases {
        let r = replay_pieces(&c.trace, rig, c.cut, None, PieceOptions { detached: c.detached, ..opts }).map_err(|e| e.to_string())?;
        let s = &r.series;
        let mut out = Vec::new();
        for i in 0..c.trace.len() {
            if !s.x_true[i].is_finite() {
                continue;
            }
            if c.trace.x_recorded {
                out.push((s.x_true[i] - s.x_logged[i]) / sigma.0);
            }
            if let Some(th) = &c.trace.theta_rad {
                out.push((s.theta_true[i] - th[i]) / sigma.1);
            }
        }
        per_case.push((out, c.weight));
    }
    let total: usize = per_case.iter().map(|(r, _)| r.len()).sum();
    let mean = total as f64 / per_case.len().max(1) as f64;
    Ok(per_case
        .into_iter()
        .flat_map(|(r, weight)| {
            let w = weight * if r.is_empty() { 1.0 } else { (mean / r.len() as f64).sqrt() };
            r.into_iter().map(move |e| e * w)
        })
        .collect())
}

/// The problem the optimiser sees.
pub struct Problem<'a> {
    pub cases: Vec<&'a Case>,
    pub base: &'a Rig,
    pub keys: Vec<&'static str>,
    pub opts: PieceOptions,
    pub sigma: (f64, f64),
    pub coords: Coords,
    /// The parameters' coordinates.
    pub u: DVector<f64>,
    /// The start's.
    pub u0: DVector<f64>,
    /// Residual evaluations so far (each a full prediction of every case).
    pub evaluations: std::cell::Cell<usize>,
    /// Why the last failed evaluation failed.
    pub last_error: std::cell::RefCell<Option<String>>,
}

impl<'a> Problem<'a> {
    pub fn new(cases: Vec<&'a Case>, base: &'a Rig, keys: &[&'static str], sigma: (f64, f64), coords: &Coords, u: DVector<f64>) -> Problem<'a> {
        Problem {
            cases,
            base,
            keys: keys.to_vec(),
            opts: super::inner(),
            sigma,
            coords: coords.clone(),
            u0: u.clone(),
            u,
            evaluations: std::cell::Cell::new(0),
            last_error: Default::default(),
        }
    }

    pub fn values(&self, u: &DVector<f64>) -> Vec<f64> {
        self.coords.values(u)
    }

    pub fn eval(&self, u: &DVector<f64>) -> Option<DVector<f64>> {
        self.evaluations.set(self.evaluations.get() + 1);
        let rig = match rig_with(self.base, &self.keys, &self.values(u)) {
            Ok(r) => r,
            Err(e) => {
                *self.last_error.borrow_mut() = Some(e);
                return None;
            }
        };
        let opts = PieceOptions { latency_s: latency_in(&self.keys, &self.values(u)).or(self.opts.latency_s), ..self.opts };
        let r = match residuals_of(&self.cases, &rig, opts, self.sigma) {
            Ok(r) => r,
            Err(e) => {
                *self.last_error.borrow_mut() = Some(e);
                return None;
            }
        };
        r.iter().all(|v| v.is_finite()).then(|| DVector::from_vec(r))
    }

    /// Forward differences in log space.
    pub fn jacobian_at(&self, u: &DVector<f64>) -> Option<DMatrix<f64>> {
        let r0 = self.eval(u)?;
        let mut j = DMatrix::zeros(r0.len(), u.len());
        for k in 0..u.len() {
            let mut up = u.clone();
            up[k] += FD_STEP;
            let r = self.eval(&up)?;
            if r.len() != r0.len() {
                return None;
            }
            j.set_column(k, &((r - &r0) / FD_STEP));
        }
        Some(j)
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, u: &DVector<f64>) {
        // Bounds: within e^±LOG_BOUND of the start (a trust-region step in
        // log space must not overflow a parameter).
        for k in 0..u.len() {
            let b = if self.coords.linear_scale[k].is_some() { LINEAR_BOUND } else { LOG_BOUND };
            self.u[k] = u[k].clamp(self.u0[k] - b, self.u0[k] + b);
        }
    }

    fn params(&self) -> DVector<f64> {
        self.u.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        self.eval(&self.u)
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        self.jacobian_at(&self.u)
    }
}
