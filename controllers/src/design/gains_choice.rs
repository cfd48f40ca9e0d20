//! Which gains a run uses, and whether they were designed for its rig: the
//! one resolution and stamp policy that the twin (run, suite, validate),
//! replay and the firmware's build script all apply.
//!
//! Gains come from the first of the [`GainsChoice`]s a caller gives that is
//! present (e.g. `--gains FILE`, a scenario's inline `k`, a scenario's gains
//! file, the rig's own gains file). A gains file carries the stamp of the
//! rig it was designed for ([`RigStamp`]); the policy:
//!
//! - the gains are for this rig when the stamp's fingerprint is the rig's
//!   (the fingerprint hashes every parameter the dynamics depend on, so a
//!   renamed copy of a rig is the same rig and a changed mass is not);
//! - otherwise [`ResolvedGains::mismatch`] names what differs. The twin runs
//!   them with that warning — testing gains on a changed rig is what it is
//!   for — and the firmware build refuses them unless told to accept them
//!   ([`ResolvedGains::require_match`]).
//!
//! Inline gains carry no stamp and are taken as they are.

use std::path::{Path, PathBuf};

use model::Rig;

use super::{BalanceParams, GainsFile, GainsFileError, RigStamp, SwingUpParams};

/// One place gains may come from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GainsChoice<'a> {
    /// A gains file (absent: skipped).
    File(Option<&'a Path>),
    /// Gains written inline, with where they were written.
    Inline(Option<[f64; 4]>, &'a str),
    /// The gains file the rig's rig.toml names.
    RigDefault,
}

/// The gains a run uses.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedGains {
    pub k: [f64; 4],
    /// The period they were designed for (`None`: continuous, or inline).
    pub period_s: Option<f64>,
    /// Where they came from, for messages and reports.
    pub source: String,
    /// What differs between the rig they were designed for and this one
    /// (`None`: designed for it, or inline).
    pub mismatch: Option<String>,
    /// The gains file's `[swing_up]` (never for inline gains).
    pub swing_up: Option<SwingUpParams>,
    /// The gains file's observer, integral and dead band (none inline).
    pub balance: BalanceParams,
}

/// Why no usable gains were found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GainsError {
    #[error("{}: cannot read: {message}", path.display())]
    Read { path: PathBuf, message: String },
    #[error(transparent)]
    File(#[from] GainsFileError),
    /// None of the choices was present.
    #[error("{0}")]
    NoGains(String),
    /// Gains for another rig where the caller requires this rig's.
    #[error("{0}")]
    Mismatch(String),
}

/// The stamp a gains file designed for `rig` carries.
pub fn rig_stamp(rig: &Rig) -> RigStamp {
    let p = rig.plant();
    RigStamp {
        id: rig.id.clone(),
        fingerprint: rig.fingerprint(),
        cart_mass_kg: p.cart_mass_kg,
        pendulum_mass_kg: p.pendulum_mass_kg,
        com_distance_m: p.com_distance_m,
        inertia_com_kg_m2: p.inertia_com_kg_m2,
        gravity_m_s2: p.gravity_m_s2,
    }
}

/// Reads a gains file.
pub fn load(path: &Path) -> Result<GainsFile, GainsError> {
    let text = model::text_file::read_bounded(path, model::text_file::MAX_TEXT_FILE_BYTES).map_err(|message| GainsError::Read { path: path.to_path_buf(), message })?;
    Ok(GainsFile::from_toml_str(&text, &path.display().to_string())?)
}

/// What differs between the rig `gains` were designed for and `rig`, or
/// `None` when the fingerprints agree.
pub fn stamp_mismatch(gains: &GainsFile, path: &str, rig: &Rig) -> Option<String> {
    let here = rig_stamp(rig);
    if gains.rig.fingerprint == here.fingerprint {
        return None;
    }
    let there = &gains.rig;
    let mut diffs = Vec::new();
    if there.id != here.id {
        diffs.push(format!("rig id '{}' vs '{}'", there.id, here.id));
    }
    for (name, a, b) in [
        ("cart_mass_kg", there.cart_mass_kg, here.cart_mass_kg),
        ("pendulum_mass_kg", there.pendulum_mass_kg, here.pendulum_mass_kg),
        ("com_distance_m", there.com_distance_m, here.com_distance_m),
        ("inertia_com_kg_m2", there.inertia_com_kg_m2, here.inertia_com_kg_m2),
        ("gravity_m_s2", there.gravity_m_s2, here.gravity_m_s2),
    ] {
        if a != b {
            diffs.push(format!("{name} {a} vs {b}"));
        }
    }
    if diffs.is_empty() {
        diffs.push(format!("fingerprint {} vs {} (friction or motor parameters differ)", there.fingerprint, here.fingerprint));
    }
    Some(format!("{path} was designed for another rig than the one simulated ({}): {}", rig.id, diffs.join(", ")))
}

/// The gains of the first present choice, checked against `rig`'s stamp
/// (the rig as designed for: the profile as written, not as measured).
pub fn resolve(rig: &Rig, choices: &[GainsChoice]) -> Result<ResolvedGains, GainsError> {
    let from_file = |g: GainsFile, shown: String| {
        let mismatch = stamp_mismatch(&g, &shown, rig);
        ResolvedGains { k: g.k, period_s: g.period_s, source: shown, mismatch, swing_up: g.swing_up, balance: g.balance }
    };
    for c in choices {
        match *c {
            GainsChoice::File(Some(path)) => return Ok(from_file(load(path)?, path.display().to_string())),
            GainsChoice::Inline(Some(k), where_) => return Ok(ResolvedGains { k, period_s: None, source: where_.to_string(), mismatch: None, swing_up: None, balance: BalanceParams::default() }),
            GainsChoice::RigDefault => {
                if let Some((path, text)) = &rig.default_gains {
                    let shown = path.display().to_string();
                    return Ok(from_file(GainsFile::from_toml_str(text, &shown)?, shown));
                }
            }
            GainsChoice::File(None) | GainsChoice::Inline(None, _) => {}
        }
    }
    Err(GainsError::NoGains(format!("rig '{}' names no gains file (rig.toml `gains`) and none was given", rig.id)))
}

impl ResolvedGains {
    /// The mismatch as the warning the twin prints.
    pub fn warning(&self) -> Option<String> {
        self.mismatch.as_ref().map(|m| format!("warning: {m}"))
    }

    /// An error unless the gains were designed for the rig (the firmware
    /// build's policy).
    pub fn require_match(&self) -> Result<(), GainsError> {
        match &self.mismatch {
            Some(m) => Err(GainsError::Mismatch(m.clone())),
            None => Ok(()),
        }
    }
}
