//! A gains file, any text: refused with a message, or read into a file that
//! writes back out and reads again to the same value (what `twin tune` and
//! `twin lqr` write is what the twin and the firmware build read).
#![no_main]

use cartpole_fuzz::exercise_message;
use controllers::design::gains_file::GainsFile;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    match GainsFile::from_toml_str(text, "fuzz-gains.toml") {
        Err(e) => exercise_message(&e),
        Ok(g) => {
            let written = g.to_toml_string().expect("a file that was read writes out");
            let again = GainsFile::from_toml_str(&written, "written.toml").expect("what was written reads back");
            assert_eq!(again, g, "the gains file changed through a write and a read");
        }
    }
});
