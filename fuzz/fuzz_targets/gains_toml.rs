//! `gains_toml`: the property is `cartpole_fuzz::targets::gains_toml` (its doc says
//! what it checks); the workspace's tests run it over the committed corpus.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| cartpole_fuzz::targets::gains_toml(data));
