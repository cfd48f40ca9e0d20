//! `telemetry_stream`: the property is `cartpole_fuzz::targets::telemetry_stream` (its doc says
//! what it checks); the workspace's tests run it over the committed corpus.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| cartpole_fuzz::targets::telemetry_stream(data));
