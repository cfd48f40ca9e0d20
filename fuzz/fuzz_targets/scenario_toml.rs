//! A scenario file, any text: refused with a message that names the file,
//! or accepted and then prepared against the seed rig (the step that turns
//! it into a run) without a panic.
#![no_main]

use std::path::Path;

use cartpole_fuzz::{exercise_message, seed_rig};
use libfuzzer_sys::fuzz_target;
use twin::scenario::Scenario;
use twin::sim::SimSetup;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let path = Path::new("fuzz-scenario.toml");
    match Scenario::parse(path, text) {
        Ok(s) => {
            if let Err(e) = SimSetup::prepare(&s, path, seed_rig(), None) {
                exercise_message(&e);
            }
        }
        Err(e) => {
            let message = e.to_string();
            assert!(message.starts_with("fuzz-scenario.toml"), "an error that does not name the file: {message}");
        }
    }
});
