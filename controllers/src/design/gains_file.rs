//! The gains file: a designed gain, how it was designed and for which rig.
//!
//! A gains file is TOML. Every key below is required except `period_s`,
//! which must be present (finite, > 0) for the `discrete` and `sampled`
//! methods and may be absent for `continuous`. Unknown keys are refused, so a
//! misspelt key is an error and not a silently ignored setting. Errors name
//! the file, the line and the column.
//!
//! * `k`: the four gains for u = −Kx, state order (θ, θ̇, x, ẋ), SI units
//!   (N/rad, N·s/rad, N/m, N·s/m); all finite.
//! * `method`: `"continuous"`, `"discrete"` (DARE on the ZOH plant) or
//!   `"sampled"` (sampled-data LQR).
//! * `period_s`: the sample period the gain was designed for, in seconds.
//! * `q`: the 4×4 state weight, as rows; `r`: the input weight (> 0).
//! * `designed_with`: the tool and its version.
//! * `[rig]`: the stamp of the rig model the gain was designed on: `id`, a
//!   hex `fingerprint` of the model's parameters, and the parameters the
//!   linearisation used (`cart_mass_kg`, `pendulum_mass_kg`,
//!   `com_distance_m`, `inertia_com_kg_m2`, `gravity_m_s2`).
//! * `[swing_up]` (optional): the swing-up's parameters (`twin swingup`).
//! * `[balance.observer]`, `[balance.integral]`, `[balance.dead_band]`
//!   (optional): the Kalman filter, integral action and dead-band
//!   feed-forward the balancing law adds to K (`twin lqr --observer
//!   --integral Q_I --dead-band`; keys in `design::observer` and
//!   `design::compensation`).
//! * No `[balance] arithmetic`: the law's arithmetic is a realisation,
//!   chosen when building (`FIRMWARE_ARITHMETIC=integer`) or running
//!   (`[controller] arithmetic`, `twin validate --arithmetic`), and a file
//!   that still names it is refused with where it went (`realisation.rs`).
//!
//! ```toml
//! k = [9.35777, 2.05238, -0.968795, -1.56884]
//! method = "sampled"
//! period_s = 0.002
//! q = [[1.0, 0.0, 0.0, 0.0],
//!      [0.0, 1.0, 0.0, 0.0],
//!      [0.0, 0.0, 1.0, 0.0],
//!      [0.0, 0.0, 0.0, 1.0]]
//! r = 1.0
//! designed_with = "controllers::design 0.1.0"
//!
//! [rig]
//! id = "seed"
//! fingerprint = "3f2a9c0d"
//! cart_mass_kg = 0.103
//! pendulum_mass_kg = 0.066
//! com_distance_m = 0.43
//! inertia_com_kg_m2 = 0.0
//! gravity_m_s2 = 9.8
//! ```

use core::fmt;

use serde::{Deserialize, Serialize};

use super::method::Method;
use super::compensation::BalanceParams;
use super::swing_up::SwingUpParams;

/// The rig model a gain was designed on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigStamp {
    /// The rig's identifier.
    pub id: String,
    /// Hex fingerprint of the rig model's parameters.
    pub fingerprint: String,
    /// Cart mass m1, kg.
    pub cart_mass_kg: f64,
    /// Pendulum mass m2, kg.
    pub pendulum_mass_kg: f64,
    /// Pivot to pendulum centre of mass, m.
    pub com_distance_m: f64,
    /// Pendulum inertia about its centre of mass, kg·m² (0 for a point mass).
    pub inertia_com_kg_m2: f64,
    /// Gravity, m/s².
    pub gravity_m_s2: f64,
}

/// The contents of a gains file. Field order is the order written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainsFile {
    /// K for u = −Kx, state order (θ, θ̇, x, ẋ).
    pub k: [f64; 4],
    /// The design method.
    pub method: Method,
    /// The sample period, s; required for `discrete` and `sampled`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub period_s: Option<f64>,
    /// The 4×4 state weight Q, as rows.
    pub q: Vec<Vec<f64>>,
    /// The input weight R.
    pub r: f64,
    /// Tool and version that designed the gain.
    pub designed_with: String,
    /// The rig stamp.
    pub rig: RigStamp,
    /// The swing-up's parameters (`twin swingup` writes them); absent: the
    /// gains balance only, after a lift by hand.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub swing_up: Option<SwingUpParams>,
    /// What the balancing law adds to K: `[balance.observer]` (the Kalman
    /// filter, `twin lqr --observer`), `[balance.integral]` (LQI, `k` then
    /// designed with it) and `[balance.dead_band]`; absent: the seed's law.
    #[serde(default, skip_serializing_if = "BalanceParams::is_empty")]
    pub balance: BalanceParams,
}

/// Why a gains file could not be read or written.
#[derive(Debug, Clone, PartialEq)]
pub enum GainsFileError {
    /// The text is not valid TOML, or does not have the gains file's shape
    /// (unknown key, missing key, wrong type).
    Parse {
        /// The file name given for messages.
        file: String,
        /// 1-based line of the problem, when known.
        line: Option<usize>,
        /// 1-based column (in characters), when known.
        column: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// The file parsed but a value is not acceptable.
    Invalid {
        /// The file name given for messages.
        file: String,
        /// The key at fault, e.g. `"k"` or `"rig.fingerprint"`.
        key: String,
        /// 1-based line of the key, when known.
        line: Option<usize>,
        /// 1-based column of the key, when known.
        column: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// The gains could not be written as TOML.
    Serialize {
        /// What went wrong.
        message: String,
    },
}

fn write_location(
    f: &mut fmt::Formatter<'_>,
    file: &str,
    line: Option<usize>,
    column: Option<usize>,
) -> fmt::Result {
    match (line, column) {
        (Some(l), Some(c)) => write!(f, "{file}:{l}:{c}"),
        (Some(l), None) => write!(f, "{file}:{l}"),
        _ => write!(f, "{file}"),
    }
}

impl fmt::Display for GainsFileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Parse {
                file,
                line,
                column,
                message,
            } => {
                write_location(f, file, *line, *column)?;
                write!(f, ": {message}")
            }
            Self::Invalid {
                file,
                key,
                line,
                column,
                message,
            } => {
                write_location(f, file, *line, *column)?;
                write!(f, ": invalid `{key}`: {message}")
            }
            Self::Serialize { message } => write!(f, "cannot write the gains file: {message}"),
        }
    }
}

impl std::error::Error for GainsFileError {}

/// 1-based (line, column) of a byte offset.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let p = model::error::TextPos::of_offset(text, offset);
    (p.line, p.column)
}

use model::toml_place::key_span;

struct Problem {
    key: String,
    message: String,
}

fn problem(key: impl Into<String>, message: impl Into<String>) -> Problem {
    Problem {
        key: key.into(),
        message: message.into(),
    }
}

impl GainsFile {
    fn check(&self) -> Result<(), Problem> {
        if let Some(i) = self.k.iter().position(|v| !v.is_finite()) {
            return Err(problem(
                "k",
                format!("K[{i}] = {} is not finite", self.k[i]),
            ));
        }
        match self.period_s {
            None if self.method.is_sampled() => {
                return Err(problem(
                    "period_s",
                    format!("missing: the {} method needs a sample period", self.method),
                ));
            }
            Some(t) if !(t.is_finite() && t > 0.0) => {
                return Err(problem(
                    "period_s",
                    format!("{t} s: the period must be finite and > 0"),
                ));
            }
            _ => {}
        }
        if self.q.len() != 4 || self.q.iter().any(|row| row.len() != 4) {
            return Err(problem("q", "must be 4 rows of 4 numbers"));
        }
        if self.q.iter().flatten().any(|v| !v.is_finite()) {
            return Err(problem("q", "contains a non-finite value"));
        }
        if !(self.r.is_finite() && self.r > 0.0) {
            return Err(problem("r", format!("{} must be finite and > 0", self.r)));
        }
        let fp = &self.rig.fingerprint;
        if fp.is_empty() || !fp.chars().all(|c| c.is_ascii_hexdigit()) {
            return Err(problem(
                "rig.fingerprint",
                format!("{fp:?} is not a non-empty hex string"),
            ));
        }
        let rig = &self.rig;
        let params = [
            ("rig.cart_mass_kg", rig.cart_mass_kg, false),
            ("rig.pendulum_mass_kg", rig.pendulum_mass_kg, false),
            ("rig.com_distance_m", rig.com_distance_m, false),
            ("rig.inertia_com_kg_m2", rig.inertia_com_kg_m2, true),
            ("rig.gravity_m_s2", rig.gravity_m_s2, false),
        ];
        for (key, v, zero_ok) in params {
            let ok = v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0));
            if !ok {
                let need = if zero_ok { ">= 0" } else { "> 0" };
                return Err(problem(key, format!("{v} must be finite and {need}")));
            }
        }
        if let Some(su) = &self.swing_up {
            su.check().map_err(|p| problem(format!("swing_up.{}", p.key), p.message))?;
        }
        if let Some(o) = &self.balance.observer {
            o.check().map_err(|p| problem(format!("balance.observer.{}", p.key), p.message))?;
        }
        if let Some(i) = &self.balance.integral {
            i.check().map_err(|p| problem(format!("balance.integral.{}", p.key), p.message))?;
        }
        if let Some(d) = &self.balance.dead_band {
            d.check().map_err(|p| problem(format!("balance.dead_band.{}", p.key), p.message))?;
        }
        Ok(())
    }

    /// Writes the gains file as TOML, after the same checks as reading.
    pub fn to_toml_string(&self) -> Result<String, GainsFileError> {
        self.check().map_err(|p| GainsFileError::Invalid {
            file: "<to_toml_string>".to_string(),
            key: p.key,
            line: None,
            column: None,
            message: p.message,
        })?;
        toml::to_string(self).map_err(|e| GainsFileError::Serialize {
            message: e.to_string(),
        })
    }

    /// Reads a gains file. `file_name` is only used in error messages, which
    /// give it with the line and column of the problem.
    pub fn from_toml_str(text: &str, file_name: &str) -> Result<GainsFile, GainsFileError> {
        // Before the parse's own "unknown field": where the key went.
        if let Some(span) = key_span(text, &["balance", "arithmetic"]) {
            let (l, c) = line_column(text, span.start);
            return Err(GainsFileError::Invalid {
                file: file_name.to_string(),
                key: "balance.arithmetic".to_string(),
                line: Some(l),
                column: Some(c),
                message: "the arithmetic is chosen when the firmware is built or a run starts, not in the design: FIRMWARE_ARITHMETIC=integer firmware-avr/build.sh, `arithmetic = \"integer\"` in a scenario's [controller], `twin validate --arithmetic integer`; delete this key".to_string(),
            });
        }
        let parsed: GainsFile = toml::from_str(text).map_err(|e| {
            let (line, column) = match e.span() {
                Some(span) => {
                    let (l, c) = line_column(text, span.start);
                    (Some(l), Some(c))
                }
                None => (None, None),
            };
            GainsFileError::Parse {
                file: file_name.to_string(),
                line,
                column,
                message: e.message().trim().to_string(),
            }
        })?;
        parsed.check().map_err(|p| {
            let path: Vec<&str> = p.key.split('.').collect();
            // A missing period has no place of its own: point at the method
            // that needs it.
            let span = key_span(text, &path).or_else(|| {
                if p.key == "period_s" {
                    key_span(text, &["method"])
                } else {
                    None
                }
            });
            let (line, column) = match span {
                Some(s) => {
                    let (l, c) = line_column(text, s.start);
                    (Some(l), Some(c))
                }
                None => (None, None),
            };
            GainsFileError::Invalid {
                file: file_name.to_string(),
                key: p.key.to_string(),
                line,
                column,
                message: p.message,
            }
        })?;
        Ok(parsed)
    }
}
