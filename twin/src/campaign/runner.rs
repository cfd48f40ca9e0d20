//! A campaign's runs in parallel. Run `i` depends on (seed, i) only, so the
//! records are the same whatever the number of threads or the order.

use std::sync::atomic::{AtomicU64, Ordering};

use rayon::prelude::*;

use super::{Campaign, RunRecord};
use crate::error::TwinError;

/// Told of every finished run (from any thread).
pub trait Progress: Sync {
    fn done(&self, finished: u64, total: u64);
}

/// No progress shown.
impl Progress for () {
    fn done(&self, _finished: u64, _total: u64) {}
}

/// Runs `indices` of `campaign` on `jobs` threads (0: one per core).
pub fn run_indices(campaign: &Campaign, indices: &[u64], jobs: usize, progress: &dyn Progress) -> Result<Vec<RunRecord>, TwinError> {
    // The runs on a firmware leave its law to this one check.
    campaign.check_firmware()?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(jobs).build().map_err(|e| TwinError::Input(format!("cannot start {jobs} threads: {e}")))?;
    let total = indices.len() as u64;
    let finished = AtomicU64::new(0);
    let results: Vec<Result<RunRecord, TwinError>> = pool.install(|| {
        indices
            .par_iter()
            .map(|&i| {
                let r = campaign.run_one(i);
                progress.done(finished.fetch_add(1, Ordering::Relaxed) + 1, total);
                r
            })
            .collect()
    });
    results.into_iter().collect()
}
