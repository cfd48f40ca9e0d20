//! What a run writes and prints: the CSV trace, the JSON summary, the
//! human summary.

use crate::sample::Sample;

mod csv;
mod summary;

pub use csv::CsvWriter;
pub use summary::{print_agreement, print_pil, print_summary, summary_json};

/// The controller's mode as the CSV and recordings name it ("off" without
/// a supervisor's report).
pub fn mode_name(s: &Sample) -> &'static str {
    s.mode.map_or("off", |m| m.as_str())
}

