//! Reading and checking `rig.toml`: serde does the shape (unknown, missing
//! and mistyped keys), the parameter table ([`crate::params`]) the values,
//! and a few cross-field rules the rest. Every error names the file, the
//! line and column and the dotted key, found through the toml crate's spans.

use std::ops::Range;
use std::path::Path;

use serde_spanned::Spanned;

use super::{HardwareProfile, Param, Tolerance};
use crate::error::{ModelError, TextPos};
use crate::params::{PARAMS, Rule};
use crate::toml_place;

/// A TOML or serde error: its place, the dotted key it concerns (from the
/// span, through the document's own key spans) and the message (a missing
/// key also says what was expected).
fn toml_error(file: &Path, text: &str, e: &toml::de::Error) -> ModelError {
    let span = e.span();
    let pos = span.as_ref().map(|s| TextPos::of_offset(text, s.start));
    let mut key = span.map_or_else(String::new, |s| toml_place::key_at(text, s.start));
    let mut message = e.message().trim().to_string();
    // An unknown key concerns the table that does not have it.
    if let Some(field) = message.strip_prefix("unknown field `").and_then(|r| r.split('`').next())
        && let Some(parent) = key.strip_suffix(field).map(|p| p.trim_end_matches('.').to_string())
    {
        key = parent;
    }
    if let Some(field) = message.strip_prefix("missing field `").and_then(|r| r.strip_suffix('`')) {
        let full = if key.is_empty() { field.to_string() } else { format!("{key}.{field}") };
        message = format!("{message}: expected `{full}` here");
    }
    ModelError::Profile { file: file.to_path_buf(), pos, key, message }
}

struct Checker<'a> {
    file: &'a Path,
    text: &'a str,
}

impl Checker<'_> {
    fn fail(&self, span: &Range<usize>, key: &str, message: String) -> ModelError {
        let pos = (span.end > 0).then(|| TextPos::of_offset(self.text, span.start));
        ModelError::Profile { file: self.file.to_path_buf(), pos, key: key.to_string(), message }
    }

    fn param(&self, key: &str, p: &Param, rule: Rule) -> Result<(), ModelError> {
        let v = p.value;
        if !v.is_finite() {
            return Err(self.fail(&p.value_span, key, format!("value = {v}: expected a finite number")));
        }
        if !(p.tol.is_finite() && p.tol >= 0.0) {
            return Err(self.fail(&p.tol_span, key, format!("tol = {}: expected a tolerance ≥ 0", p.tol)));
        }
        if let Some(expected) = rule.expected(v) {
            return Err(self.fail(&p.value_span, key, format!("value = {v}: expected {expected}")));
        }
        if rule == Rule::Positive && p.tol >= v {
            return Err(self.fail(&p.tol_span, key, format!(
                "tol = {} would let the value reach {}: expected tol < value for a quantity that must stay > 0", p.tol, v - p.tol)));
        }
        if matches!(rule, Rule::Count | Rule::WholeNonNegative) && p.tol != 0.0 {
            return Err(self.fail(&p.tol_span, key, format!("tol = {}: expected 0 for a whole-number setting", p.tol)));
        }
        Ok(())
    }

    fn tolerance(&self, key: &str, t: &Tolerance) -> Result<(), ModelError> {
        if !(t.tol.is_finite() && t.tol >= 0.0) {
            return Err(self.fail(&t.tol_span, key, format!("tol = {}: expected a tolerance ≥ 0", t.tol)));
        }
        Ok(())
    }
}

impl HardwareProfile {
    /// Parse and validate `rig.toml` text; `file` names it in errors.
    pub fn parse(file: &Path, text: &str) -> Result<HardwareProfile, ModelError> {
        let profile: HardwareProfile = toml::from_str(text).map_err(|e| toml_error(file, text, &e))?;
        profile.validate(&Checker { file, text })?;
        Ok(profile)
    }

    fn validate(&self, c: &Checker) -> Result<(), ModelError> {
        if self.schema != 1 {
            // `schema` is a plain number in the public struct; read its span
            // from the text so the error can point at it.
            #[derive(serde::Deserialize)]
            struct SchemaSpan {
                schema: Spanned<u32>,
            }
            let span = toml::from_str::<SchemaSpan>(c.text).map(|s| s.schema.span()).unwrap_or(0..0);
            return Err(c.fail(&span, "schema", format!("schema = {}: expected 1", self.schema)));
        }
        for def in PARAMS.iter().filter(|d| d.is_urdf()) {
            if let crate::params::Place::Urdf { tol, .. } = def.place {
                c.tolerance(&def.profile_key(), tol(&self.urdf_tolerances))?;
            }
        }
        for def in PARAMS {
            if let Some(p) = def.profile_param(self) {
                c.param(def.key, p, def.rule)?;
            }
        }

        // Cross-field rules, each reported at the value that breaks it.
        let pwm = &self.pwm;
        if pwm.duty_cap_counts.value > pwm.resolution_counts.value {
            return Err(c.fail(&pwm.duty_cap_counts.value_span, "pwm.duty_cap_counts", format!(
                "value = {}: expected at most pwm.resolution_counts = {}", pwm.duty_cap_counts.value, pwm.resolution_counts.value)));
        }
        for (k, e, d) in [
            ("cart_encoder.counts_per_rev", &self.cart_encoder.counts_per_rev, self.cart_encoder.pulses_per_rev.value * self.cart_encoder.decoding.counts_per_pulse() as f64),
            ("pendulum_encoder.counts_per_rev", &self.pendulum_encoder.counts_per_rev, self.pendulum_encoder.pulses_per_rev.value * self.pendulum_encoder.decoding.counts_per_pulse() as f64),
        ] {
            if e.value != d {
                return Err(c.fail(&e.value_span, k, format!(
                    "value = {}: expected pulses_per_rev × counts per pulse of the decoding = {d}", e.value)));
            }
        }
        if self.control.latency_s.value > self.control.period_s.value {
            return Err(c.fail(&self.control.latency_s.value_span, "control.latency_s", format!(
                "value = {}: expected at most control.period_s = {}", self.control.latency_s.value, self.control.period_s.value)));
        }
        let s = &self.safety;
        if s.kill_angle_rad.value >= std::f64::consts::PI {
            return Err(c.fail(&s.kill_angle_rad.value_span, "safety.kill_angle_rad", format!("value = {}: expected less than π", s.kill_angle_rad.value)));
        }
        if self.track.cart_width_m.value >= self.track.length_m.value {
            return Err(c.fail(&self.track.cart_width_m.value_span, "track.cart_width_m", format!(
                "value = {}: expected less than track.length_m = {}", self.track.cart_width_m.value, self.track.length_m.value)));
        }
        Ok(())
    }

    /// Half of the usable travel the track and cart widths give.
    pub fn travel_half_m(&self) -> f64 {
        0.5 * (self.track.length_m.value - self.track.cart_width_m.value)
    }

    /// Every rig.toml parameter with its dotted key (`motor.resistance_ohm`),
    /// in the table's order.
    pub fn params(&self) -> Vec<(&'static str, &Param)> {
        PARAMS.iter().filter_map(|d| d.profile_param(self).map(|p| (d.key, p))).collect()
    }

    /// The rig.toml parameter named by `key`, to change it.
    pub fn param_mut(&mut self, key: &str) -> Option<&mut Param> {
        let def = crate::params::find(key)?;
        def.profile_param_mut(self)
    }
}
