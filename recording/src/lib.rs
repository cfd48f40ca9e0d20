//! Rerun recordings of the twin: the edge that carries the Rerun SDK, so
//! the simulation, the suite and the campaign (crate `twin`) build without
//! it.
//!
//! - [`recorder`]: one run as a recording ([`Recorder`], an observer of the
//!   run), to a file or streamed to a viewer;
//! - [`Rrd`]: the [`twin::record::RecordingSink`] the suite (`--rrd-dir`)
//!   and the campaign (`--rrd`, its worst runs) open recordings through;
//! - [`distributions`]: a campaign's distributions as bar charts.

use std::path::Path;

use twin::TwinError;
use twin::campaign::Report;
use twin::record::{Recording, RecordingSink};
use twin::sim::SimSetup;

pub mod recorder;
pub mod rr;

pub use recorder::{MODE_CODES, Recorder, TIMELINE, blueprint};

impl Recording for Recorder {
    fn finish(self: Box<Self>) -> Result<(), TwinError> {
        Recorder::finish(*self)
    }
}

/// Opens a [`Recorder`] per run, at the rate and with the energy target the
/// run's setup gives.
pub struct Rrd;

impl RecordingSink for Rrd {
    fn extension(&self) -> &'static str {
        "rrd"
    }

    fn open(&self, path: &Path, setup: &SimSetup, title: &str) -> Result<Box<dyn Recording>, TwinError> {
        Ok(Box::new(Recorder::for_run(path, setup, title)?))
    }
}

impl Recorder {
    /// A recording of the run `setup` describes: one row per recorded step
    /// of its output settings, the swing-up's energy target beside the energy.
    pub fn for_run(path: &Path, setup: &SimSetup, title: &str) -> Result<Recorder, TwinError> {
        Ok(Recorder::create(path, &setup.rig, title, setup.record_every())?.with_energy_target(setup.energy_target()))
    }
}

/// A campaign's distributions (each metric's histogram) as static bar
/// charts under `distributions/NAME`, written to `path`.
pub fn distributions(path: &Path, report: &Report) -> Result<(), TwinError> {
    let io = |e: &dyn std::fmt::Display| TwinError::io(path, e);
    let rec = crate::rr::RecordingStreamBuilder::new("cartpole-twin-validate").save(path).map_err(|e| io(&e))?;
    for (name, d) in &report.distributions {
        let counts: Vec<i64> = d.histogram.iter().map(|&c| c as i64).collect();
        let bins = counts.len().max(1);
        let (lo, hi) = (d.min.unwrap_or(0.0), d.max.unwrap_or(0.0));
        let centres: Vec<f64> = (0..bins).map(|b| lo + (hi - lo) * (b as f64 + 0.5) / bins as f64).collect();
        rec.log_static(format!("distributions/{name}"), &crate::rr::BarChart::new(counts.as_slice()).with_abscissa(centres.as_slice())).map_err(|e| io(&e))?;
    }
    rec.flush_blocking().map_err(|e| io(&e))
}
