//! Errors for everything the model reads: each names the file, the place in it
//! and what was expected, so a user can fix the input without reading code.

use std::fmt;
use std::path::PathBuf;

/// A position inside a text file, 1-based as editors show it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TextPos {
    pub line: usize,
    pub column: usize,
}

impl TextPos {
    /// The line and column of byte `offset` in `text`.
    pub fn of_offset(text: &str, offset: usize) -> TextPos {
        let offset = offset.min(text.len());
        let before = &text.as_bytes()[..offset];
        let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
        let line_start = before.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        let column = String::from_utf8_lossy(&before[line_start..]).chars().count() + 1;
        TextPos { line, column }
    }
}

impl fmt::Display for TextPos {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.line, self.column)
    }
}

/// Why a rig could not be loaded.
#[derive(Debug, Clone, PartialEq)]
pub enum ModelError {
    /// A file could not be read at all.
    Io { file: PathBuf, message: String },
    /// The URDF is not well-formed XML (or urdf-rs rejects its structure).
    UrdfSyntax { file: PathBuf, pos: Option<TextPos>, message: String },
    /// The URDF is valid XML but does not describe a cart-pole we can model.
    Urdf { file: PathBuf, pos: Option<TextPos>, element: String, message: String },
    /// The hardware profile (rig.toml) is malformed or out of range.
    Profile { file: PathBuf, pos: Option<TextPos>, key: String, message: String },
    /// The URDF and the hardware profile disagree.
    Inconsistent { file: PathBuf, message: String },
    /// A parameter set in code (an override, a sample, a measured value)
    /// is unknown or breaks its rule.
    Param { key: String, message: String },
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let place = |f: &mut fmt::Formatter<'_>, file: &PathBuf, pos: &Option<TextPos>| match pos {
            Some(p) => write!(f, "{}:{}", file.display(), p),
            None => write!(f, "{}", file.display()),
        };
        match self {
            ModelError::Io { file, message } => write!(f, "{}: cannot read: {message}", file.display()),
            ModelError::UrdfSyntax { file, pos, message } => {
                place(f, file, pos)?;
                write!(f, ": malformed URDF: {message}")
            }
            ModelError::Urdf { file, pos, element, message } => {
                place(f, file, pos)?;
                write!(f, ": {element}: {message}")
            }
            ModelError::Profile { file, pos, key, message } => {
                place(f, file, pos)?;
                if key.is_empty() {
                    write!(f, ": {message}")
                } else {
                    write!(f, ": `{key}`: {message}")
                }
            }
            ModelError::Inconsistent { file, message } => write!(f, "{}: {message}", file.display()),
            ModelError::Param { message, .. } => write!(f, "{message}"),
        }
    }
}

impl std::error::Error for ModelError {}
