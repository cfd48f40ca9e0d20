//! The seam between a run and whatever records it to a file.
//!
//! The core writes no recording format itself: a [`RecordingSink`] (the
//! `recording` crate's Rerun writer, or a test's) opens one [`Recording`]
//! per run, the run feeds it as an [`Observer`], and the suite and the
//! campaign call [`Recording::finish`] when the run is over. So the suite
//! and the campaign can record without the core depending on the format's
//! SDK.

use std::path::Path;

use crate::error::TwinError;
use crate::sample::Observer;
use crate::sim::SimSetup;

/// A recording being written as a run goes.
pub trait Recording: Observer {
    /// Writes what is buffered and closes the file.
    fn finish(self: Box<Self>) -> Result<(), TwinError>;
}

/// Opens a recording per run. `Sync`: a suite opens them from its threads.
pub trait RecordingSink: Sync {
    /// The file name extension of what it writes, without the dot.
    fn extension(&self) -> &'static str;
    /// A recording of the run `setup` describes, titled `title`, at `path`.
    fn open(&self, path: &Path, setup: &SimSetup, title: &str) -> Result<Box<dyn Recording>, TwinError>;
}

/// Runs `setup` with `observers`, and with a recording from `sink` at `path`
/// when there is one; the recording is finished before the outcome returns.
pub fn run_recorded(setup: &SimSetup, observers: &mut [&mut dyn Observer], record: Option<(&dyn RecordingSink, &Path, &str)>) -> Result<crate::sim::RunOutcome, TwinError> {
    let Some((sink, path, title)) = record else {
        return crate::sim::run(setup, observers);
    };
    let mut recording = sink.open(path, setup, title)?;
    let outcome = {
        let mut all: Vec<&mut dyn Observer> = observers.iter_mut().map(|o| &mut **o as &mut dyn Observer).collect();
        all.push(&mut *recording);
        crate::sim::run(setup, &mut all)?
    };
    recording.finish()?;
    Ok(outcome)
}
