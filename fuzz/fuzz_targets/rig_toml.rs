//! A rig.toml, any text: refused with a message that names the file, or it
//! assembles with the seed's URDF into a usable rig.
#![no_main]

use std::path::Path;

use cartpole_fuzz::exercise_message;
use libfuzzer_sys::fuzz_target;
use model::Rig;
use model::rig::{RigOrigin, SEED_URDF};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    match Rig::from_texts(RigOrigin::Embedded, Path::new("fuzz-rig.toml"), text, Path::new("cartpole.urdf"), SEED_URDF) {
        Ok(rig) => cartpole_fuzz::check_rig(&rig),
        Err(e) => {
            let message = e.to_string();
            assert!(message.contains("fuzz-rig.toml") || message.contains("cartpole.urdf"), "an error that names no file: {message}");
            exercise_message(&e);
        }
    }
});
