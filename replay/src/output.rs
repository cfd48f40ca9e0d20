//! The replay's outputs: JSON summary and CSV traces (its Rerun recordings
//! are the `replay` command's, crate `replay-cli`).

use std::path::Path;

use serde_json::{Value, json};

use crate::error::ReplayError;
use crate::rows::{Columns, CsvRows};
use crate::run::Replay;
use crate::stream::SegmentInfo;
use crate::trace::LogFacts;

/// The JSON summary.
pub fn json_summary(log: LogFacts<'_>, replay: &Replay, rig: &model::Rig, segments: &[SegmentInfo], thresholds: &Value, pass: bool, failures: &[String]) -> Value {
    json!({
        "source": log.source,
        "format": log.format,
        "mode": replay.mode,
        "rig": { "id": rig.id, "fingerprint": rig.fingerprint() },
        "samples": replay.samples,
        "first_sample": replay.first,
        "duration_s": replay.duration_s,
        "lines": log.lines,
        "step_start_s": log.step_start_s,
        "latency_s": replay.latency_s,
        "initial_state": {
            "theta_rad": replay.initial.theta_rad, "theta_dot_rad_s": replay.initial.theta_dot_rad_s,
            "x_m": replay.initial.x_m, "x_dot_m_s": replay.initial.x_dot_m_s,
        },
        "twin": replay.twin,
        "fit": replay.fit,
        "twin_beats_fit": replay.twin_beats_fit(),
        "controller_mismatches": replay.controller_mismatches,
        "damage": log.damage,
        "damage_total": log.damage.total_damage(),
        "segments": segments,
        "thresholds": thresholds,
        "pass": pass,
        "failures": failures,
        "notes": replay.notes,
    })
}

pub fn kept(r: &Replay) -> Result<&Columns, ReplayError> {
    r.traces.as_ref().ok_or_else(|| ReplayError::Input("the replay streamed its rows: its CSV and recording were written as it ran".into()))
}

/// The compared traces as CSV ([`CsvRows`]).
pub fn write_csv(path: &Path, r: &Replay) -> Result<(), ReplayError> {
    let c = kept(r)?;
    let mut rows = CsvRows::create(path, c.theta_recorded.is_some() && c.theta_twin.is_some())?;
    c.feed(&mut rows, &r.notes)
}
