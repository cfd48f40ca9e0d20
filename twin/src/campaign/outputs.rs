//! What a campaign leaves behind besides its report: every failure as a
//! scenario file that `twin run` reproduces bit for bit, and (asked for)
//! a recording of the distributions and one of each of the worst runs.

use std::path::{Path, PathBuf};

use super::{Campaign, Report, RunRecord};
use crate::error::TwinError;
use crate::record::Recorder;
use crate::sim::{self, SimSetup};

/// Writes the failures of `report` into `out` as scenarios, and with
/// `recordings` the distributions and the three runs of largest |θ|;
/// the files written.
pub fn write_outputs(campaign: &Campaign, report: &Report, out: &Path, recordings: bool) -> Result<Vec<PathBuf>, TwinError> {
    let failures: Vec<&RunRecord> = report.records.iter().filter(|x| !x.pass).collect();
    if failures.is_empty() && !recordings {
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
    if recordings {
        let path = out.join("campaign.rrd");
        let io = |e: &dyn std::fmt::Display| TwinError::io(&path, e);
        let rec = rerun::RecordingStreamBuilder::new("cartpole-twin-validate").save(&path).map_err(|e| io(&e))?;
        for (name, d) in &report.distributions {
            let counts: Vec<i64> = d.histogram.iter().map(|&c| c as i64).collect();
            let bins = counts.len().max(1);
            let (lo, hi) = (d.min.unwrap_or(0.0), d.max.unwrap_or(0.0));
            let centres: Vec<f64> = (0..bins).map(|b| lo + (hi - lo) * (b as f64 + 0.5) / bins as f64).collect();
            rec.log_static(format!("distributions/{name}"), &rerun::BarChart::new(counts.as_slice()).with_abscissa(centres.as_slice())).map_err(|e| io(&e))?;
        }
        rec.flush_blocking().map_err(|e| io(&e))?;
        let mut by_theta: Vec<&RunRecord> = report.records.iter().collect();
        by_theta.sort_by(|a, b| b.max_abs_theta_rad.total_cmp(&a.max_abs_theta_rad).then(a.index.cmp(&b.index)));
        for w in by_theta.iter().take(3) {
            let sc = campaign.scenario(w.index)?;
            let setup = SimSetup::prepare(&sc, Path::new("worst"), &campaign.rig, None)?;
            let file = out.join(format!("worst-{:06}.rrd", w.index));
            let mut recorder = Recorder::create(&file, &setup.rig, &sc.name, setup.record_every())?.with_energy_target(setup.energy_target());
            sim::run(&setup, &mut [&mut recorder])?;
            recorder.finish()?;
            written.push(file);
        }
        written.push(path);
    }
    Ok(written)
}
