//! The gains file's `[balance.catch]`: the gains the law catches with, how
//! long they hold, and how long K then takes to go over to the file's own
//! (the law: `crate::catch`).

use serde::{Deserialize, Serialize};

use super::param::{ParamProblem, need};
use crate::catch::CatchGains;

/// The longest hold a file may ask for, s: a catch is the first moments of
/// balancing, and 60 s in µs stays far inside the u32 clock.
pub const MAX_CATCH_HOLD_S: f64 = 60.0;

/// `[balance.catch]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CatchParams {
    /// K while the catch holds: F = −K·(θ, θ̇, x − x_ref, ẋ).
    pub k: [f64; 4],
    /// How long after the catch they hold, s (0 < hold_s ≤ 60).
    pub hold_s: f64,
    /// Then how long K takes to go over to the file's, s (0 ≤ ramp_s ≤ 60).
    #[serde(default)]
    pub ramp_s: f64,
    /// Where `k` came from (a gains file), for the reader.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from: Option<String>,
}

impl CatchParams {
    pub fn check(&self) -> Result<(), ParamProblem> {
        if let Some(v) = self.k.iter().find(|v| !v.is_finite()) {
            return Err(ParamProblem { key: "k", message: format!("{v}: expected four finite gains") });
        }
        need("hold_s", self.hold_s, false)?;
        need("ramp_s", self.ramp_s, true)?;
        for (key, v) in [("hold_s", self.hold_s), ("ramp_s", self.ramp_s)] {
            if v > MAX_CATCH_HOLD_S {
                return Err(ParamProblem { key, message: format!("{v}: expected at most {MAX_CATCH_HOLD_S} s") });
            }
        }
        Ok(())
    }

    /// The controller's constants.
    pub fn gains(&self) -> CatchGains {
        CatchGains { k: self.k.map(|v| v as f32), hold_us: (self.hold_s * 1e6).round() as u32, ramp_us: (self.ramp_s * 1e6).round() as u32 }
    }
}
