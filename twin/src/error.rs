//! What can go wrong, in four kinds, and the exit code each gives.
//!
//! | exit | meaning |
//! |---|---|
//! | 0 | ran, every criterion passed (safe to flash, for `validate`) |
//! | 1 | ran, a criterion failed (not safe to flash) |
//! | 2 | bad input: a file, an option, a combination the run cannot do |
//! | 3 | the run itself failed: the simulation diverged, the firmware crashed, simavr failed, an output could not be written |

use std::path::PathBuf;

use controllers::design::{ConfigError, DesignError, GainsError};
use model::ModelError;

use crate::scenario::ScenarioError;

#[derive(Debug, thiserror::Error)]
pub enum TwinError {
    /// The rig (URDF, rig.toml) could not be loaded or changed.
    #[error(transparent)]
    Rig(#[from] ModelError),
    /// A scenario file is malformed or out of range.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A gains file is unreadable, malformed or not for this rig.
    #[error(transparent)]
    Gains(#[from] GainsError),
    /// The rig cannot be mapped to the controller's constants.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// An LQR design was refused (bad Q, R, period, an unstabilisable pair).
    #[error("LQR design failed: {0}")]
    Design(#[from] DesignError),
    /// Any other bad input: a value, a combination of options.
    #[error("{0}")]
    Input(String),
    /// The plant's state left what the mechanism can do (non-finite, or the
    /// cart far beyond its end stops).
    #[error("the simulation diverged at t = {t_s:.4} s ({what})")]
    Diverged { t_s: f64, what: String },
    /// The firmware crashed, or simavr could not run it.
    #[error("{0}")]
    Firmware(String),
    /// An output could not be written.
    #[error("{}: {message}", path.display())]
    Io { path: PathBuf, message: String },
}

impl TwinError {
    /// 2 for bad input, 3 when the run itself failed.
    pub fn exit_code(&self) -> u8 {
        match self {
            TwinError::Rig(_) | TwinError::Scenario(_) | TwinError::Gains(_) | TwinError::Config(_) | TwinError::Design(_) | TwinError::Input(_) => 2,
            TwinError::Diverged { .. } | TwinError::Firmware(_) | TwinError::Io { .. } => 3,
        }
    }

    /// An error writing `path`.
    pub fn io(path: &std::path::Path, e: impl std::fmt::Display) -> TwinError {
        TwinError::Io { path: path.to_path_buf(), message: e.to_string() }
    }

    /// The same error with `context` (a file, a scenario) in front of its
    /// message; typed errors that already name their file stay as they are.
    pub fn context(self, context: impl std::fmt::Display) -> TwinError {
        match self {
            TwinError::Input(m) => TwinError::Input(format!("{context}: {m}")),
            TwinError::Firmware(m) => TwinError::Firmware(format!("{context}: {m}")),
            e => e,
        }
    }
}
