//! Compiles a fixture under tests/fixtures/ with avr-gcc into a temp dir.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::Command;

pub const F_CPU: u32 = 16_000_000;

/// The ELF of `tests/fixtures/<name>.c`, or `None` (with a visible SKIPPED
/// line) when avr-gcc is missing. With CI=true a missing avr-gcc fails.
pub fn fixture(name: &str) -> Option<PathBuf> {
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(format!("{name}.c"));
    let dir = std::env::temp_dir().join(format!("avrsim-fixtures-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let out = dir.join(format!("{name}.elf"));
    match Command::new("avr-gcc").args(["-mmcu=atmega328p", "-Os", "-o"]).arg(&out).arg(&src).output() {
        Ok(o) if o.status.success() => Some(out),
        Ok(o) => panic!("avr-gcc failed on {}:\n{}", src.display(), String::from_utf8_lossy(&o.stderr)),
        Err(e) => {
            if std::env::var("CI").as_deref() == Ok("true") {
                panic!("CI=true but avr-gcc cannot run ({e}): install gcc-avr and avr-libc");
            }
            eprintln!("SKIPPED: avr-gcc not found ({e}); install gcc-avr and avr-libc to run this test");
            None
        }
    }
}
