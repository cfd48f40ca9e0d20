//! A gains-file table's parameter that cannot be used: its key and why.

/// A problem with one of these tables: the key and what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamProblem {
    pub key: &'static str,
    pub message: String,
}

/// A finite value > 0 (≥ 0 with `zero_ok`), or the problem with `key`.
pub(super) fn need(key: &'static str, v: f64, zero_ok: bool) -> Result<(), ParamProblem> {
    if v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0)) {
        Ok(())
    } else {
        Err(ParamProblem { key, message: format!("{v}: expected a finite number {}", if zero_ok { "≥ 0" } else { "> 0" }) })
    }
}
