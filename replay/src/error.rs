//! What can go wrong in a replay, and the exit code each gives (the
//! twin's: 0 fine, 1 a threshold exceeded, 2 bad input, 3 the run itself
//! failed).

use std::path::PathBuf;

use twin::TwinError;

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// A log or a mapping is not what was expected (the message names the
    /// file, the line and what was expected).
    #[error("{0}")]
    Log(String),
    /// An option, or a combination the replay cannot do.
    #[error("{0}")]
    Input(String),
    /// The twin could not run: its own kinds (bad rig, diverged, ...).
    #[error(transparent)]
    Twin(#[from] TwinError),
    /// An output could not be written, or the serial port failed mid-capture.
    #[error("{}: {message}", path.display())]
    Io { path: PathBuf, message: String },
}

impl ReplayError {
    pub fn exit_code(&self) -> u8 {
        match self {
            ReplayError::Log(_) | ReplayError::Input(_) => 2,
            ReplayError::Twin(e) => e.exit_code(),
            ReplayError::Io { .. } => 3,
        }
    }

    pub fn io(path: &std::path::Path, e: impl std::fmt::Display) -> ReplayError {
        ReplayError::Io { path: path.to_path_buf(), message: e.to_string() }
    }
}

impl From<model::ModelError> for ReplayError {
    fn from(e: model::ModelError) -> ReplayError {
        ReplayError::Twin(e.into())
    }
}
