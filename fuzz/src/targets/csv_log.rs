//! A CSV log with its mapping file, both from the fuzzer: the mapping is
//! refused with a message, or the log is refused with a message, or it
//! reads into a trace that keeps the trace's promises.
//!
//! Input: the mapping's TOML, a NUL, then the CSV bytes (the corpus builder
//! pairs each rig's shipped mapping with the head of its real log).

use std::path::Path;

use crate::{check_trace, exercise_message, seed_rig, split_at_nul};
use replay::csvlog::{CsvMapping, MappingFile, read_csv};

/// The target's property on one input.
pub fn csv_log(data: &[u8]) {
    let (mapping_bytes, csv) = split_at_nul(data);
    let Ok(mapping_text) = std::str::from_utf8(mapping_bytes) else { return };
    let file = match MappingFile::parse(mapping_text, Path::new("fuzz-mapping.toml")) {
        Ok(f) => f,
        Err(e) => return exercise_message(&e),
    };
    let mut mapping = CsvMapping::for_rig(seed_rig());
    if let Err(e) = mapping.apply_file(&file).and_then(|()| mapping.validate()) {
        return exercise_message(&e);
    }
    if mapping.columns.is_empty() {
        return;
    }
    match read_csv(csv, &mapping, "fuzz.csv", 4) {
        Ok(trace) => check_trace(&trace),
        Err(e) => exercise_message(&e),
    }
}
