//! A gains file, any text: refused with a message, or read into a file that
//! writes back out and reads again to the same value (what `twin tune` and
//! `twin lqr` write is what the twin and the firmware build read).

use crate::exercise_message;
use controllers::design::gains_file::GainsFile;

/// The target's property on one input.
pub fn gains_toml(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    match GainsFile::from_toml_str(text, "fuzz-gains.toml") {
        Err(e) => exercise_message(&e),
        Ok(g) => {
            let written = g.to_toml_string().expect("a file that was read writes out");
            let again = GainsFile::from_toml_str(&written, "written.toml").expect("what was written reads back");
            assert_eq!(again, g, "the gains file changed through a write and a read");
        }
    }
}
