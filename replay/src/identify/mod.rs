//! Identification of a rig's parameters from its own logs, by output error
//! through the twin's own model: every piece of every log (segments of an
//! open-loop log, short windows of a closed-loop one: multiple shooting) is
//! predicted from its logged start and the fitted parameters minimise the
//! weighted prediction errors of the logged positions and angles.
//!
//! - Inside the optimiser the twin runs its analytic plant (the same
//!   actuator, driver and loop; docs/fidelity.md shows where it agrees with
//!   rapier); the final check runs the rapier plant, before and after.
//! - Levenberg–Marquardt (the `levenberg-marquardt` crate) on the logarithms
//!   of the parameters, so they stay positive; forward-difference Jacobian
//!   of the twin's true state (not its encoder readings, which are steps).
//! - Standard errors from the Jacobian at the optimum, cov = s²·(JᵀJ)⁻¹
//!   with s² the residual variance (samples are treated as independent,
//!   which they are not: the errors are lower bounds), by the delta method
//!   back from log space; correlations above [`CORRELATION_WARNING`] are
//!   reported, and a parameter the prediction does not depend on is refused
//!   as not identifiable from these logs.
//! - Cross-validation: leave one file out (several files) or one of five
//!   interleaved folds of the pieces (one file).

mod folds;
mod lumped;
mod problem;

use std::time::Instant;

use levenberg_marquardt::LevenbergMarquardt;
use model::Rig;
use model::params::{self, Rule};
use nalgebra_lm::DVector;
use serde::Serialize;
use twin::scenario::Engine;

use crate::error::ReplayError;
use crate::piecewise::{Acc, Cut, PieceOptions, Score, replay_pieces};
use crate::trace::Trace;

pub use lumped::{Lumped, lumped};
pub use problem::{residuals_of, rig_with};

use folds::{accumulate, finish, split_folds};

/// Two fitted parameters correlated above this get a warning.
pub const CORRELATION_WARNING: f64 = 0.95;
/// A parameter whose Jacobian column is below this fraction of the largest
/// is not identifiable from the logs.
pub const SENSITIVITY_FLOOR: f64 = 1e-6;
/// Folds of the pieces when there is one file.
pub const FOLDS: usize = 5;

/// One log to identify from.
#[derive(Debug, Clone)]
pub struct Case {
    pub name: String,
    pub trace: Trace,
    pub cut: Cut,
    pub detached: bool,
}

/// The parameter groups `--fit` accepts, besides single keys.
pub fn group(name: &str) -> Option<Vec<&'static str>> {
    let cart = ["motor.torque_constant_n_m_a", "motor.resistance_ohm", "cart_coulomb_n", "cart_viscous_n_s_m"];
    let pendulum = ["inertia_com_kg_m2", "pivot_damping_n_m_s_rad"];
    match name {
        "cart" => Some(cart.to_vec()),
        "pendulum" => Some(pendulum.to_vec()),
        "all" => Some(cart.iter().chain(&pendulum).copied().collect()),
        _ => None,
    }
}

/// `--fit`'s list (groups and keys, comma-separated) as parameter keys.
pub fn parse_fit(list: &str) -> Result<Vec<&'static str>, ReplayError> {
    let mut keys: Vec<&'static str> = Vec::new();
    for item in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let add: Vec<&'static str> = match group(item) {
            Some(g) => g,
            None => {
                let def = params::find(item).ok_or_else(|| {
                    ReplayError::Input(format!("--fit {item}: expected cart, pendulum, all or a parameter key ({})", params::known_keys()))
                })?;
                if matches!(def.rule, Rule::Count | Rule::WholeNonNegative) {
                    return Err(ReplayError::Input(format!("--fit {item}: a whole-number setting cannot be fitted")));
                }
                vec![def.key]
            }
        };
        for k in add {
            if !keys.contains(&k) {
                keys.push(k);
            }
        }
    }
    if keys.is_empty() {
        return Err(ReplayError::Input("--fit: expected at least one parameter or group".into()));
    }
    Ok(keys)
}

/// How to identify.
#[derive(Debug, Clone)]
pub struct IdentifyOptions {
    pub keys: Vec<&'static str>,
    /// Residual scales: position (m) and angle (rad).
    pub sigma_x_m: f64,
    pub sigma_theta_rad: f64,
    pub max_evaluations: usize,
    pub cross_validate: bool,
}

impl IdentifyOptions {
    pub fn new(keys: Vec<&'static str>) -> IdentifyOptions {
        IdentifyOptions { keys, sigma_x_m: 1e-3, sigma_theta_rad: 1e-2, max_evaluations: 200, cross_validate: true }
    }
}

/// One fitted parameter.
#[derive(Debug, Clone, Serialize)]
pub struct Fitted {
    pub key: &'static str,
    pub start: f64,
    pub value: f64,
    pub standard_error: f64,
}

/// Per-file figures, rapier plant, before and after.
#[derive(Debug, Clone, Serialize)]
pub struct FileFit {
    pub name: String,
    pub pieces: usize,
    pub before: Score,
    pub after: Score,
}

/// Pooled RMSE per channel, m and rad.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct ChannelRmse {
    pub x: Option<f64>,
    pub theta: Option<f64>,
}

/// What identification found.
#[derive(Debug, Clone, Serialize)]
pub struct Identification {
    pub params: Vec<Fitted>,
    /// Pairs correlated above [`CORRELATION_WARNING`].
    pub correlations: Vec<(String, String, f64)>,
    pub warnings: Vec<String>,
    pub files: Vec<FileFit>,
    /// Held-in (all logs) and cross-validated RMSE of the analytic plant.
    pub held_in: ChannelRmse,
    pub cross_validated: Option<ChannelRmse>,
    pub cross_validation: String,
    pub evaluations: usize,
    pub optimiser: String,
    pub wall_s: f64,
}

/// The analytic plant inside the optimiser.
pub(super) fn inner() -> PieceOptions {
    PieceOptions { engine: Engine::Analytic, ..PieceOptions::default() }
}

/// Fits `keys` on `cases` from `u0`; the optimum and the evaluations used.
fn fit(cases: Vec<&Case>, base: &Rig, opts: &IdentifyOptions, u0: DVector<f64>) -> Result<(DVector<f64>, usize, String), ReplayError> {
    let problem = problem::Problem {
        cases,
        base,
        keys: opts.keys.clone(),
        opts: inner(),
        sigma: (opts.sigma_x_m, opts.sigma_theta_rad),
        u: u0.clone(),
        u0,
        evaluations: std::cell::Cell::new(0),
        last_error: Default::default(),
    };
    let patience = (opts.max_evaluations / (opts.keys.len() + 1)).max(1);
    let (problem, report) = LevenbergMarquardt::new().with_ftol(1e-9).with_xtol(1e-9).with_stepbound(1.0).with_patience(patience).minimize(problem);
    let t = &report.termination;
    let how = format!("{t:?} after {} residual evaluations, objective {:.6e}", report.number_of_evaluations, report.objective_function);
    use levenberg_marquardt::TerminationReason as R;
    match t {
        R::User(_) | R::Numerical(_) | R::WrongDimensions(_) | R::NoResiduals | R::NoParameters => {
            let why = problem.last_error.borrow().clone().map_or(String::new(), |e| format!(": {e}"));
            Err(ReplayError::Input(format!("the fit failed ({how}): the twin could not predict the logs near these values{why}")))
        }
        _ => Ok((problem.u.clone(), problem.evaluations.get(), how)),
    }
}

/// Identifies `opts.keys` of `rig` (as measured) from `cases`.
pub fn identify(cases: &[Case], rig: &Rig, opts: &IdentifyOptions) -> Result<Identification, ReplayError> {
    let t0 = Instant::now();
    if cases.is_empty() {
        return Err(ReplayError::Input("identify: expected at least one log".into()));
    }
    let base = rig.as_measured().map_err(twin::TwinError::from)?;
    if rig.hardware.is_none() {
        return Err(ReplayError::Input(format!("rig '{}' has no hardware profile (rig.toml)", rig.id)));
    }
    // Start from the profile as written (not a previous identification).
    let mut start = Vec::new();
    for k in &opts.keys {
        let (v, tol) = rig.nominal_and_tol(k).ok_or_else(|| ReplayError::Input(format!("rig '{}' has no value for {k}", rig.id)))?;
        // Zero friction or damping: start inside the tolerance instead.
        let v = if v > 0.0 { v } else if tol > 0.0 { tol / 2.0 } else { 1e-6 };
        start.push(v);
    }
    let all: Vec<&Case> = cases.iter().collect();
    let scored: usize = {
        let rig0 = rig_with(&base, &opts.keys, &start).map_err(ReplayError::Input)?;
        residuals_of(&all, &rig0, inner(), (opts.sigma_x_m, opts.sigma_theta_rad)).map_err(ReplayError::Input)?.len()
    };
    if scored < 10 * opts.keys.len() {
        return Err(ReplayError::Input(format!(
            "the logs give {scored} scored samples for {} parameters: too short to identify them (expected at least {})",
            opts.keys.len(),
            10 * opts.keys.len()
        )));
    }
    let u0 = DVector::from_iterator(start.len(), start.iter().map(|v| v.ln()));
    let mut warnings = Vec::new();
    // Sensitivity at the start: a parameter the predictions do not depend on
    // cannot be identified from these logs (a cart that never moves, no
    // swing for the pendulum).
    let probe = problem::Problem { cases: all.clone(), base: &base, keys: opts.keys.clone(), opts: inner(), sigma: (opts.sigma_x_m, opts.sigma_theta_rad), u: u0.clone(), u0: u0.clone(), evaluations: std::cell::Cell::new(0), last_error: Default::default() };
    let j0 = probe.jacobian_at(&u0).ok_or_else(|| ReplayError::Input("the twin could not predict the logs at the profile's values".into()))?;
    let norms: Vec<f64> = (0..opts.keys.len()).map(|k| j0.column(k).norm()).collect();
    let top = norms.iter().cloned().fold(0.0, f64::max);
    let dead: Vec<&str> = opts.keys.iter().zip(&norms).filter(|(_, n)| !(**n > SENSITIVITY_FLOOR * top) || top == 0.0).map(|(k, _)| *k).collect();
    if !dead.is_empty() {
        return Err(ReplayError::Input(format!(
            "{} not identifiable from these logs: the predictions do not depend on {} (a command that never moves the cart, or no pendulum motion?)",
            dead.join(", "),
            if dead.len() == 1 { "it" } else { "them" }
        )));
    }
    let (u, mut evaluations, how) = fit(all.clone(), &base, opts, u0)?;
    if how.starts_with("LostPatience") {
        warnings.push(format!("the optimiser stopped at its evaluation limit ({how}): the values may not be the optimum"));
    }
    let values: Vec<f64> = u.iter().map(|v| v.exp()).collect();

    // Uncertainty at the optimum.
    let at = problem::Problem { cases: all.clone(), base: &base, keys: opts.keys.clone(), opts: inner(), sigma: (opts.sigma_x_m, opts.sigma_theta_rad), u: u.clone(), u0: u.clone(), evaluations: std::cell::Cell::new(0), last_error: Default::default() };
    let j = at.jacobian_at(&u).ok_or_else(|| ReplayError::Input("the twin could not predict the logs at the optimum".into()))?;
    let r = at.eval(&u).ok_or_else(|| ReplayError::Input("the twin could not predict the logs at the optimum".into()))?;
    evaluations += at.evaluations.get() + probe.evaluations.get();
    let (m, n) = (r.len(), values.len());
    let s2 = r.norm_squared() / (m.saturating_sub(n).max(1)) as f64;
    let jt = j.transpose();
    let info = &jt * &j;
    let cov = info.clone().try_inverse().ok_or_else(|| {
        ReplayError::Input(format!("the fitted parameters ({}) are not separately identifiable from these logs (JᵀJ is singular)", opts.keys.join(", ")))
    })?;
    let cov = cov * s2;
    let mut params = Vec::new();
    for k in 0..n {
        params.push(Fitted { key: opts.keys[k], start: start[k], value: values[k], standard_error: values[k] * cov[(k, k)].max(0.0).sqrt() });
    }
    let mut correlations = Vec::new();
    for a in 0..n {
        for b in a + 1..n {
            let rho = cov[(a, b)] / (cov[(a, a)] * cov[(b, b)]).sqrt();
            if rho.abs() > CORRELATION_WARNING {
                warnings.push(format!(
                    "{} and {} are correlated {rho:+.3}: these logs determine a combination of them better than each (fix one, or add logs that separate them)",
                    opts.keys[a], opts.keys[b]
                ));
                correlations.push((opts.keys[a].to_string(), opts.keys[b].to_string(), rho));
            }
        }
    }
    let fitted = rig_with(&base, &opts.keys, &values).map_err(ReplayError::Input)?;
    let mut acc = Acc::default();
    accumulate(&mut acc, &all, &fitted)?;
    let held_in = finish(acc);

    // Cross-validation.
    let (cross_validated, cross_validation) = if !opts.cross_validate {
        (None, "not run".to_string())
    } else if cases.len() >= 2 {
        let mut acc = Acc::default();
        for k in 0..cases.len() {
            let others: Vec<&Case> = cases.iter().enumerate().filter(|(i, _)| *i != k).map(|(_, c)| c).collect();
            let (uk, e, _) = fit(others, &base, opts, u.clone())?;
            evaluations += e;
            let rig_k = rig_with(&base, &opts.keys, &uk.iter().map(|v| v.exp()).collect::<Vec<_>>()).map_err(ReplayError::Input)?;
            accumulate(&mut acc, &[&cases[k]], &rig_k)?;
        }
        (Some(finish(acc)), format!("leave one file out ({} fits)", cases.len()))
    } else {
        // One file: five interleaved folds of its pieces.
        let c = &cases[0];
        let folds = split_folds(c);
        let mut acc = Acc::default();
        for k in 0..folds.len() {
            let train: Vec<Case> = folds.iter().enumerate().filter(|(i, _)| *i != k).map(|(_, f)| f.clone()).collect();
            let (uk, e, _) = fit(train.iter().collect(), &base, opts, u.clone())?;
            evaluations += e;
            let rig_k = rig_with(&base, &opts.keys, &uk.iter().map(|v| v.exp()).collect::<Vec<_>>()).map_err(ReplayError::Input)?;
            accumulate(&mut acc, &[&folds[k]], &rig_k)?;
        }
        (Some(finish(acc)), format!("{} interleaved folds of the pieces", folds.len()))
    };

    // The final check on the twin's own (rapier) plant.
    let mut files = Vec::new();
    for c in cases {
        let o = PieceOptions { detached: c.detached, ..PieceOptions::default() };
        let before = replay_pieces(&c.trace, &rig_with(&base, &opts.keys, &start).map_err(ReplayError::Input)?, c.cut, None, o)?;
        let after = replay_pieces(&c.trace, &fitted, c.cut, None, o)?;
        files.push(FileFit { name: c.name.clone(), pieces: after.pieces.len(), before: before.twin, after: after.twin });
    }
    Ok(Identification {
        params,
        correlations,
        warnings,
        files,
        held_in,
        cross_validated,
        cross_validation,
        evaluations,
        optimiser: how,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

