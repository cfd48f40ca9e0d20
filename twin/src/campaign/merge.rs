//! The shards of one campaign, run anywhere, joined into the report the
//! whole campaign gives on one machine.

use std::path::PathBuf;

use model::Rig;

use super::{Campaign, Report, RunRecord};
use crate::error::TwinError;

/// Joins the shards' reports (read from `files`) into the campaign's.
pub fn merge(rig: &Rig, files: &[PathBuf]) -> Result<Report, TwinError> {
    let mut parts: Vec<Report> = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(f).map_err(|e| TwinError::Input(format!("{}: cannot read: {e}", f.display())))?;
        let r: Report = serde_json::from_str(&text).map_err(|e| TwinError::Input(format!("{}: not a `twin validate --json` report: {e}", f.display())))?;
        parts.push(r);
    }
    let Some(first) = parts.first() else {
        return Err(TwinError::Input("no shard reports to merge".into()));
    };
    if first.runs > super::report::MAX_RUNS_PER_PROCESS {
        return Err(TwinError::Input(format!(
            "{}: a campaign of {} runs: a merge holds every run's record, at most {}",
            files[0].display(),
            first.runs,
            super::report::MAX_RUNS_PER_PROCESS
        )));
    }
    for (f, p) in files.iter().zip(&parts) {
        if p.seed != first.seed || p.runs != first.runs || p.k != first.k || p.limits != first.limits || p.rig_fingerprint != first.rig_fingerprint || p.firmware != first.firmware || p.swing_up != first.swing_up || p.balance != first.balance {
            return Err(TwinError::Input(format!(
                "{}: a shard of another campaign (seed, runs, gains and their balancing additions, limits, rig or firmware differ from {})",
                f.display(),
                files[0].display()
            )));
        }
    }
    if first.rig_fingerprint != rig.fingerprint() {
        return Err(TwinError::Input(format!("the shards were run on rig fingerprint {}, but this rig is {}: give the same --rig", first.rig_fingerprint, rig.fingerprint())));
    }
    let mut records: Vec<RunRecord> = parts.iter().flat_map(|p| p.records.iter().cloned()).collect();
    records.sort_by_key(|r| r.index);
    let before = records.len();
    records.dedup_by_key(|r| r.index);
    if records.len() != before {
        return Err(TwinError::Input("the shards overlap: the same run appears twice".into()));
    }
    if records.len() as u64 != first.runs {
        return Err(TwinError::Input(format!("the shards hold {} of the campaign's {} runs: a shard is missing", records.len(), first.runs)));
    }
    let wall: f64 = parts.iter().filter_map(|p| p.wall_time_s).sum();
    let campaign = Campaign {
        rig: rig.clone(),
        k: first.k,
        gains_source: first.gains_source.clone(),
        seed: first.seed,
        runs: first.runs,
        limits: first.limits,
        rules: first.rules,
        firmware: first.firmware.as_ref().map(PathBuf::from),
        swing_up: first.swing_up,
        balance: first.balance.clone(),
    };
    let cross: Vec<_> = parts.iter().filter_map(|p| p.cross_check.as_ref()).flat_map(|c| c.runs.iter().cloned()).collect();
    Ok(campaign.report(None, records, wall).with_cross_check(cross))
}
