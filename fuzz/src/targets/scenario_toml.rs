//! A scenario file, any text: refused with a message that names the file,
//! or accepted and then prepared against the seed rig (the step that turns
//! it into a run) without a panic.

use std::path::Path;

use crate::{exercise_message, seed_rig};
use twin::scenario::Scenario;
use twin::sim::SimSetup;

/// The target's property on one input.
pub fn scenario_toml(data: &[u8]) {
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
}
