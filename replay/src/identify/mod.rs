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

use crate::baseline::BuilderModel;
use crate::error::ReplayError;
use crate::piecewise::{Acc, Cut, PieceOptions, Score, Series, replay_pieces};
use crate::trace::Trace;

pub use lumped::{Lumped, lumped};
pub use problem::{LATENCY_KEY, latency_in, residuals_of, rig_with};

use folds::{accumulate, finish, split_folds};

/// Two fitted parameters correlated above this get a warning.
pub const CORRELATION_WARNING: f64 = 0.95;
/// A parameter whose Jacobian column is below this fraction of the largest
/// is not identifiable from the logs.
pub const SENSITIVITY_FLOOR: f64 = 1e-6;
/// A parameter whose change by a factor e moves the predictions by less
/// than this many residual scales (RMS) is not identifiable: 0.01 of the
/// default 1 mm is 10 µm, a hundredth of a seed encoder count.
pub const MIN_EFFECT_SIGMAS: f64 = 0.01;
/// A fitted value whose standard error (Jacobian) exceeds this fraction
/// of it is refused as not identifiable.
pub const MAX_RELATIVE_ERROR: f64 = 0.5;
/// Folds of the pieces when there is one file.
pub const FOLDS: usize = 5;

/// One log to identify from.
#[derive(Debug, Clone)]
pub struct Case {
    pub name: String,
    pub trace: Trace,
    pub cut: Cut,
    pub detached: bool,
    /// Scale of this log's residuals (1: every log weighs the same; see
    /// [`relative_weights`]).
    pub weight: f64,
}

/// Weights that score each log relative to a reference predictor's error
/// on it (`reference[i]`, any unit, > 0): the fit then minimises the sum of
/// (twin error / reference error)² over the logs, so a log the reference
/// already predicts well asks as much of the twin, relatively, as one it
/// predicts badly. Normalised to a mean squared weight of 1.
pub fn relative_weights(reference: &[f64]) -> Result<Vec<f64>, ReplayError> {
    if let Some(bad) = reference.iter().find(|r| !(r.is_finite() && **r > 0.0)) {
        return Err(ReplayError::Input(format!("a reference error of {bad}: expected > 0 on every log to weigh by it")));
    }
    let inv: Vec<f64> = reference.iter().map(|r| 1.0 / r).collect();
    let ms = inv.iter().map(|w| w * w).sum::<f64>() / inv.len().max(1) as f64;
    Ok(inv.iter().map(|w| w / ms.sqrt()).collect())
}

/// The parameter groups `--fit` accepts, besides single keys.
pub fn group(name: &str) -> Option<Vec<&'static str>> {
    let cart = ["motor.torque_constant_n_m_a", "motor.resistance_ohm", "cart_coulomb_n", "cart_viscous_n_s_m", "track.bias_force_n"];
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
            None if item == "latency" || item == LATENCY_KEY => vec![LATENCY_KEY],
            None => {
                let def = params::find(item).ok_or_else(|| {
                    ReplayError::Input(format!("--fit {item}: expected cart, pendulum, all, latency or a parameter key ({})", params::known_keys()))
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
    /// The rig builder's own model (`baseline.toml`), reported beside the
    /// twin on every file.
    pub builder: Option<BuilderModel>,
    /// Score each log relative to the builder's error on it
    /// ([`relative_weights`]) instead of weighing the logs equally.
    pub relative_to_builder: bool,
}

impl IdentifyOptions {
    pub fn new(keys: Vec<&'static str>) -> IdentifyOptions {
        IdentifyOptions { keys, sigma_x_m: 1e-3, sigma_theta_rad: 1e-2, max_evaluations: 200, cross_validate: true, builder: None, relative_to_builder: false }
    }
}

/// One fitted parameter.
#[derive(Debug, Clone, Serialize)]
pub struct Fitted {
    pub key: &'static str,
    pub start: f64,
    pub value: f64,
    /// From the Jacobian at the optimum (a lower bound: see the module doc).
    pub standard_error: f64,
    /// The jackknife's over the cross-validation fits (None without them):
    /// how far the value moves when one file (or fold) is left out.
    pub jackknife_error: Option<f64>,
}

impl Fitted {
    /// The uncertainty written into `[measured]` and sampled by campaigns:
    /// the larger of the two estimates.
    pub fn uncertainty(&self) -> f64 {
        self.standard_error.max(self.jackknife_error.unwrap_or(0.0))
    }
}

/// The delete-one (or delete-one-fold) jackknife covariance of the
/// parameters from the fits that each left one part out.
fn jackknife(fits: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let n = fits.len() as f64;
    let Some(first) = fits.first() else { return Vec::new() };
    let p = first.len();
    let mean: Vec<f64> = (0..p).map(|k| fits.iter().map(|f| f[k]).sum::<f64>() / n).collect();
    (0..p)
        .map(|a| (0..p).map(|b| (n - 1.0) / n * fits.iter().map(|f| (f[a] - mean[a]) * (f[b] - mean[b])).sum::<f64>()).collect())
        .collect()
}

/// A covariance matrix as correlations (0 where a variance is 0).
fn correlation_of(cov: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let n = cov.len();
    (0..n)
        .map(|a| {
            (0..n)
                .map(|b| {
                    let d = (cov[a][a] * cov[b][b]).sqrt();
                    if a == b { 1.0 } else if d > 0.0 { (cov[a][b] / d).clamp(-1.0, 1.0) } else { 0.0 }
                })
                .collect()
        })
        .collect()
}

/// Per-file figures, rapier plant, before and after.
#[derive(Debug, Clone, Serialize)]
pub struct FileFit {
    pub name: String,
    pub pieces: usize,
    pub before: Score,
    pub after: Score,
    /// The builder's model on the same pieces (when the rig has one).
    pub builder: Option<Score>,
    /// The weight the log had in the fit.
    pub weight: f64,
    /// The rapier plant's predictions before and after (the builder's
    /// model's in `before`), for recordings.
    #[serde(skip)]
    pub series_before: Series,
    #[serde(skip)]
    pub series_after: Series,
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
    /// The correlations of the parameters' uncertainty ([`Fitted::uncertainty`]):
    /// the jackknife's when cross-validation ran, else the Jacobian's.
    pub uncertainty_correlation: Vec<Vec<f64>>,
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

/// A score as one figure in residual units: the RMS over its channels of
/// RMSE / sigma.
fn in_sigmas(s: &Score, opts: &IdentifyOptions) -> f64 {
    let parts: Vec<f64> = [s.rmse_x.map(|v| v / opts.sigma_x_m), s.rmse_theta.map(|v| v / opts.sigma_theta_rad)].into_iter().flatten().collect();
    (parts.iter().map(|v| v * v).sum::<f64>() / parts.len().max(1) as f64).sqrt()
}

/// The analytic plant inside the optimiser.
pub(super) fn inner() -> PieceOptions {
    PieceOptions { engine: Engine::Analytic, ..PieceOptions::default() }
}

/// Fits `keys` on `cases` from `u0`; the optimum and the evaluations used.
fn fit(cases: Vec<&Case>, base: &Rig, opts: &IdentifyOptions, coords: &problem::Coords, u0: DVector<f64>) -> Result<(DVector<f64>, usize, String), ReplayError> {
    let problem = problem::Problem::new(cases, base, &opts.keys, (opts.sigma_x_m, opts.sigma_theta_rad), coords, u0);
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

/// The rig the fit varies: as measured, except that the fitted keys and
/// what moves with them (the back-EMF constant with the torque constant)
/// are as written, so a result does not depend on what an earlier
/// identification left in `[measured]`.
pub fn base_for(rig: &Rig, keys: &[&'static str]) -> Result<Rig, ReplayError> {
    let followers = params::followers_of(keys);
    let mut base = rig.clone();
    let kept: Vec<(String, f64)> =
        rig.measured_values().map_or(Vec::new(), |(_, v)| v.into_iter().filter(|(k, _)| !keys.contains(k) && !followers.contains(k)).map(|(k, v)| (k.to_string(), v)).collect());
    if let Some(h) = base.hardware.as_mut() {
        h.measured = None;
    }
    for (k, v) in kept {
        base = base.overridden(&k, v).map_err(twin::TwinError::from)?;
    }
    Ok(base)
}

/// Identifies `opts.keys` of `rig` (as measured) from `cases`.
pub fn identify(cases: &[Case], rig: &Rig, opts: &IdentifyOptions) -> Result<Identification, ReplayError> {
    let t0 = Instant::now();
    if cases.is_empty() {
        return Err(ReplayError::Input("identify: expected at least one log".into()));
    }
    let base = base_for(rig, &opts.keys)?;
    if rig.hardware.is_none() {
        return Err(ReplayError::Input(format!("rig '{}' has no hardware profile (rig.toml)", rig.id)));
    }
    // Start from the profile as written (not a previous identification).
    let mut start = Vec::new();
    for k in &opts.keys {
        if *k == LATENCY_KEY {
            // From the mappings' value (log space has no 0: 1 ms at least).
            let mean = cases.iter().map(|c| c.trace.latency_s).sum::<f64>() / cases.len() as f64;
            start.push(mean.max(1e-3));
            continue;
        }
        let (v, tol) = rig.nominal_and_tol(k).ok_or_else(|| ReplayError::Input(format!("rig '{}' has no value for {k}", rig.id)))?;
        // Zero friction or damping: start inside the tolerance instead (log
        // space has no 0); a signed value starts where it is.
        let signed = params::find(k).is_some_and(|d| d.rule.signed());
        let v = if v > 0.0 || signed { v } else if tol > 0.0 { tol / 2.0 } else { 1e-6 };
        start.push(v);
    }
    // The builder's error on every log, for the report and (if asked) the
    // weights.
    let mut builder_scores = Vec::new();
    for c in cases {
        let o = PieceOptions { detached: c.detached, ..PieceOptions::default() };
        builder_scores.push(match &opts.builder {
            Some(b) => replay_pieces(&c.trace, &base, c.cut, Some(b), o)?.builder,
            None => None,
        });
    }
    let weighted: Vec<Case>;
    let cases: &[Case] = if opts.relative_to_builder {
        let mut reference = Vec::new();
        for (c, s) in cases.iter().zip(&builder_scores) {
            let s = s.as_ref().ok_or_else(|| ReplayError::Input(format!("{}: weighing relative to the builder's model needs one (the rig's baseline.toml)", c.name)))?;
            reference.push(in_sigmas(s, opts));
        }
        let w = relative_weights(&reference)?;
        weighted = cases.iter().zip(w).map(|(c, w)| Case { weight: c.weight * w, ..c.clone() }).collect();
        &weighted
    } else {
        cases
    };
    let all: Vec<&Case> = cases.iter().collect();
    let scored: usize = {
        let rig0 = rig_with(&base, &opts.keys, &start).map_err(ReplayError::Input)?;
        let o = PieceOptions { latency_s: latency_in(&opts.keys, &start), ..inner() };
        residuals_of(&all, &rig0, o, (opts.sigma_x_m, opts.sigma_theta_rad)).map_err(ReplayError::Input)?.len()
    };
    if scored < 10 * opts.keys.len() {
        return Err(ReplayError::Input(format!(
            "the logs give {scored} scored samples for {} parameters: too short to identify them (expected at least {})",
            opts.keys.len(),
            10 * opts.keys.len()
        )));
    }
    let coords = problem::Coords::new(&base, &opts.keys, &start);
    let u0 = coords.coords(&start);
    let mut warnings = Vec::new();
    // Sensitivity at the start: a parameter the predictions do not depend on
    // cannot be identified from these logs (a cart that never moves, no
    // swing for the pendulum).
    let sigma = (opts.sigma_x_m, opts.sigma_theta_rad);
    let probe = problem::Problem::new(all.clone(), &base, &opts.keys, sigma, &coords, u0.clone());
    let j0 = probe.jacobian_at(&u0).ok_or_else(|| ReplayError::Input("the twin could not predict the logs at the profile's values".into()))?;
    let norms: Vec<f64> = (0..opts.keys.len()).map(|k| j0.column(k).norm()).collect();
    let top = norms.iter().cloned().fold(0.0, f64::max);
    // Also in absolute terms: a parameter whose change by a factor e moves
    // the predictions by less than MIN_EFFECT_SIGMAS (RMS, in residual
    // scales) is invisible in any real log, however clean this one is.
    let rms = |n: f64| n / (j0.nrows().max(1) as f64).sqrt();
    let dead: Vec<&str> =
        opts.keys.iter().zip(&norms).filter(|(_, n)| !(**n > SENSITIVITY_FLOOR * top) || top == 0.0 || rms(**n) < MIN_EFFECT_SIGMAS).map(|(k, _)| *k).collect();
    if !dead.is_empty() {
        return Err(ReplayError::Input(format!(
            "{} not identifiable from these logs: the predictions do not depend on {} (a command that never moves the cart, or no pendulum motion?)",
            dead.join(", "),
            if dead.len() == 1 { "it" } else { "them" }
        )));
    }
    let (u, mut evaluations, how) = fit(all.clone(), &base, opts, &coords, u0)?;
    if how.starts_with("LostPatience") {
        warnings.push(format!("the optimiser stopped at its evaluation limit ({how}): the values may not be the optimum"));
    }
    let values: Vec<f64> = coords.values(&u);

    // Uncertainty at the optimum.
    let at = problem::Problem::new(all.clone(), &base, &opts.keys, sigma, &coords, u.clone());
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
        params.push(Fitted { key: opts.keys[k], start: start[k], value: values[k], standard_error: coords.standard_error(k, values[k], cov[(k, k)]), jackknife_error: None });
    }
    // A parameter the logs barely depend on comes out with any value: say
    // so instead of writing a number.
    let vague: Vec<String> = params
        .iter()
        .enumerate()
        .filter(|(k, p)| !(p.standard_error <= MAX_RELATIVE_ERROR * coords.magnitude(*k, p.value)))
        .map(|(k, p)| format!("{} (± {:.0} %)", p.key, 100.0 * p.standard_error / coords.magnitude(k, p.value)))
        .collect();
    if !vague.is_empty() {
        return Err(ReplayError::Input(format!(
            "{} not identifiable from these logs: the predictions hardly depend on {} (a standard error above {:.0} % of the value; logs that excite it are needed)",
            vague.join(", "),
            if vague.len() == 1 { "it" } else { "them" },
            100.0 * MAX_RELATIVE_ERROR
        )));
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
    let latency = latency_in(&opts.keys, &values);
    let mut acc = Acc::default();
    accumulate(&mut acc, &all, &fitted, latency)?;
    let held_in = finish(acc);

    // Cross-validation.
    let mut left_out_fits: Vec<Vec<f64>> = Vec::new();
    let (cross_validated, cross_validation) = if !opts.cross_validate {
        (None, "not run".to_string())
    } else if cases.len() >= 2 {
        let mut acc = Acc::default();
        for k in 0..cases.len() {
            let others: Vec<&Case> = cases.iter().enumerate().filter(|(i, _)| *i != k).map(|(_, c)| c).collect();
            let (uk, e, _) = fit(others, &base, opts, &coords, u.clone())?;
            evaluations += e;
            let vk: Vec<f64> = coords.values(&uk);
            let rig_k = rig_with(&base, &opts.keys, &vk).map_err(ReplayError::Input)?;
            accumulate(&mut acc, &[&cases[k]], &rig_k, latency_in(&opts.keys, &vk))?;
            left_out_fits.push(vk);
        }
        (Some(finish(acc)), format!("leave one file out ({} fits)", cases.len()))
    } else {
        // One file: five interleaved folds of its pieces.
        let c = &cases[0];
        let folds = split_folds(c);
        let mut acc = Acc::default();
        for k in 0..folds.len() {
            let train: Vec<Case> = folds.iter().enumerate().filter(|(i, _)| *i != k).map(|(_, f)| f.clone()).collect();
            let (uk, e, _) = fit(train.iter().collect(), &base, opts, &coords, u.clone())?;
            evaluations += e;
            let vk: Vec<f64> = coords.values(&uk);
            let rig_k = rig_with(&base, &opts.keys, &vk).map_err(ReplayError::Input)?;
            accumulate(&mut acc, &[&folds[k]], &rig_k, latency_in(&opts.keys, &vk))?;
            left_out_fits.push(vk);
        }
        (Some(finish(acc)), format!("{} interleaved folds of the pieces", folds.len()))
    };

    let jacobian_cov: Vec<Vec<f64>> = (0..n).map(|a| (0..n).map(|b| cov[(a, b)]).collect()).collect();
    let uncertainty_correlation = if left_out_fits.len() >= 2 {
        let jk = jackknife(&left_out_fits);
        for (k, p) in params.iter_mut().enumerate() {
            p.jackknife_error = Some(jk[k][k].max(0.0).sqrt());
        }
        correlation_of(&jk)
    } else {
        correlation_of(&jacobian_cov)
    };

    // The final check on the twin's own (rapier) plant.
    let mut files = Vec::new();
    for c in cases {
        let o = PieceOptions { detached: c.detached, ..PieceOptions::default() };
        // "Before" with the logs' own latency, "after" with the fitted one.
        // The builder's model rides with "before": its figures are at the
        // logs' latency.
        let before = replay_pieces(&c.trace, &rig_with(&base, &opts.keys, &start).map_err(ReplayError::Input)?, c.cut, opts.builder.as_ref(), o)?;
        let after = replay_pieces(&c.trace, &fitted, c.cut, None, PieceOptions { latency_s: latency, ..o })?;
        files.push(FileFit {
            name: c.name.clone(),
            pieces: after.pieces.len(),
            before: before.twin,
            after: after.twin,
            builder: None,
            weight: c.weight,
            series_before: before.series,
            series_after: after.series,
        });
    }
    for (f, b) in files.iter_mut().zip(builder_scores) {
        f.builder = b;
    }
    Ok(Identification {
        params,
        correlations,
        uncertainty_correlation,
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

