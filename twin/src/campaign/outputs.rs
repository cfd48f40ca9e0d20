//! What a campaign leaves behind besides its report: every failure as a
//! scenario file that `twin run` reproduces bit for bit, and (given a
//! recording sink) a recording of each of the worst runs. The
//! distributions' chart is the sink's crate's (`recording`).

use std::path::{Path, PathBuf};

use super::{Campaign, Report, RunRecord};
use crate::error::TwinError;
use crate::record::{RecordingSink, run_recorded};
use crate::sim::SimSetup;

/// Writes the failures of `report` into `out` as scenarios, and with a
/// sink a recording of each of the three runs of largest |θ|; the files
/// written.
pub fn write_outputs(campaign: &Campaign, report: &Report, out: &Path, recordings: Option<&dyn RecordingSink>) -> Result<Vec<PathBuf>, TwinError> {
    let failures: Vec<&RunRecord> = report.records.iter().filter(|x| !x.pass).collect();
    if failures.is_empty() && recordings.is_none() {
        return Ok(Vec::new());
    }
    std::fs::create_dir_all(out).map_err(|e| TwinError::io(out, format!("cannot create: {e}")))?;
    let mut written = Vec::new();
    for f in &failures {
        let sc = campaign.scenario(f.index)?;
        let path = out.join(format!("failure-{:06}.toml", f.index));
        let header = format!(
            "# Failure {} of `twin validate --seed {}`: {}.\n# Reproduce: twin run {}\n",
            f.index,
            report.seed,
            f.failed.join(", "),
            path.display()
        );
        let body = toml::to_string(&sc).map_err(|e| TwinError::io(&path, e))?;
        std::fs::write(&path, header + &body).map_err(|e| TwinError::io(&path, format!("cannot write: {e}")))?;
        written.push(path);
    }
    if let Some(sink) = recordings {
        let mut by_theta: Vec<&RunRecord> = report.records.iter().collect();
        by_theta.sort_by(|a, b| b.max_abs_theta_rad.total_cmp(&a.max_abs_theta_rad).then(a.index.cmp(&b.index)));
        for w in by_theta.iter().take(3) {
            let sc = campaign.scenario(w.index)?;
            let setup = SimSetup::prepare(&sc, Path::new("worst"), &campaign.rig, None)?;
            let file = out.join(format!("worst-{:06}.{}", w.index, sink.extension()));
            run_recorded(&setup, &mut [], Some((sink, &file, &sc.name)))?;
            written.push(file);
        }
    }
    Ok(written)
}
