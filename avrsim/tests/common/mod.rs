//! Compiles a fixture under tests/fixtures/ with avr-gcc into a temp dir.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::Command;

pub const F_CPU: u32 = 16_000_000;

/// The ELF of `tests/fixtures/<name>.c`, or `None` (with a visible SKIPPED
/// line) when avr-gcc is missing; under CI (`CI` set) a missing avr-gcc
/// fails (`test_support::skip`).
pub fn fixture(name: &str) -> Option<PathBuf> {
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(format!("{name}.c"));
    let dir = std::env::temp_dir().join(format!("avrsim-fixtures-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    // Tests run in parallel threads of one process: each compiles to a name
    // of its own and renames it into place, so no test reads an ELF another
    // one is still writing.
    static SEQ: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = SEQ.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let out = dir.join(format!("{name}.elf"));
    let tmp = dir.join(format!("{name}.{n}.elf.part"));
    match Command::new("avr-gcc").args(["-mmcu=atmega328p", "-Os", "-o"]).arg(&tmp).arg(&src).output() {
        Ok(o) if o.status.success() => {
            std::fs::rename(&tmp, &out).expect("rename the fixture into place");
            Some(out)
        }
        Ok(o) => panic!("avr-gcc failed on {}:\n{}", src.display(), String::from_utf8_lossy(&o.stderr)),
        Err(e) => {
            test_support::skip(name, &format!("avr-gcc cannot run ({e}): install gcc-avr and avr-libc"));
            None
        }
    }
}
