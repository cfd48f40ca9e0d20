//! What the crates' end-to-end tests share (each crate's tests run its own
//! binary through `CARGO_BIN_EXE_*`, so no test builds anything itself):
//!
//! - the repository's places ([`repo_root`], [`scratch`]);
//! - the one rule for test data that may be missing ([`required`]): a
//!   user's clone has no `../shared` and may not have built the PIL ELFs,
//!   so such a test skips with a visible `SKIPPED` line; under CI (`CI` set)
//!   a missing file fails the test instead;
//! - running a binary from the repository root ([`run`]);
//! - the golden files that pin behaviour ([`golden`]).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub mod golden;

/// The repository root.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ sits in the repository root").to_path_buf()
}

/// `path` when it exists; else `None` after a visible `SKIPPED` line — or,
/// under CI, a panic: CI must run every test (`what` says how to get it).
pub fn required(test: &str, path: PathBuf, what: &str) -> Option<PathBuf> {
    if path.exists() {
        return Some(path);
    }
    if std::env::var_os("CI").is_some() {
        panic!("{test}: {} is required under CI but is missing ({what})", path.display());
    }
    eprintln!("SKIPPED {test}: {} is missing ({what})", path.display());
    None
}

/// `../shared` beside the repository (the rig's shared data).
pub fn shared_or_skip(test: &str) -> Option<PathBuf> {
    let dir = repo_root().parent().map(|p| p.join("shared")).unwrap_or_else(|| PathBuf::from("../shared"));
    required(test, dir, "../shared, the rig's shared data, sits beside the clone in CI")
}

/// A firmware ELF from firmware-avr/build-pil.sh, as a path relative to the
/// repository root (as a user would type it).
pub fn pil_elf_or_skip(test: &str, name: &str) -> Option<PathBuf> {
    let rel = PathBuf::from(format!("firmware-avr/target/pil/{name}.elf"));
    required(test, repo_root().join(&rel), "run firmware-avr/build-pil.sh").map(|_| rel)
}

/// A fresh scratch folder under target/.
pub fn scratch(name: &str) -> PathBuf {
    let d = repo_root().join("target").join("test-scratch").join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch folder");
    d
}

/// Runs `exe` with `args` from the repository root.
pub fn run(exe: &str, args: &[&str]) -> Output {
    Command::new(exe).current_dir(repo_root()).args(args).output().unwrap_or_else(|e| panic!("{exe}: {e}"))
}
