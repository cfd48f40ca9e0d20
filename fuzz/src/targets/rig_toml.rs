//! A rig.toml, any text: refused with a message that names the file, or it
//! assembles with the seed's URDF into a usable rig.

use std::path::Path;

use crate::exercise_message;
use model::Rig;
use model::rig::{RigOrigin, SEED_URDF};

/// The target's property on one input.
pub fn rig_toml(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    match Rig::from_texts(RigOrigin::Embedded, Path::new("fuzz-rig.toml"), text, Path::new("cartpole.urdf"), SEED_URDF) {
        Ok(rig) => crate::check_rig(&rig),
        Err(e) => {
            let message = e.to_string();
            assert!(message.contains("fuzz-rig.toml") || message.contains("cartpole.urdf"), "an error that names no file: {message}");
            exercise_message(&e);
        }
    }
}
