//! `telemetry_line`: the property is `cartpole_fuzz::targets::telemetry_line` (its doc says
//! what it checks); the workspace's tests run it over the committed corpus.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| cartpole_fuzz::targets::telemetry_line(data));
