//! A URDF, any text: urdf-rs and the project's own checks refuse it with a
//! message that names the file, or it assembles with the seed's rig.toml
//! into a rig whose model is usable (finite masses and lengths).

use std::path::Path;

use crate::exercise_message;
use model::rig::{RigOrigin, SEED_PROFILE};
use model::Rig;
use model::urdf::parse_urdf;

/// The target's property on one input.
pub fn urdf(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let file = Path::new("fuzz.urdf");
    if let Err(e) = parse_urdf(file, text) {
        let message = e.to_string();
        assert!(message.contains("fuzz.urdf"), "an error that does not name the file: {message}");
        return;
    }
    match Rig::from_texts(RigOrigin::Embedded, Path::new("rig.toml"), SEED_PROFILE, file, text) {
        Ok(rig) => crate::check_rig(&rig),
        Err(e) => exercise_message(&e),
    }
}
