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

/// Whether this is a CI run: `CI` set to anything (CI systems set it to
/// `true`, some to `1`). The one rule of every test that can skip.
pub fn under_ci() -> bool {
    std::env::var_os("CI").is_some()
}

/// A test that cannot run here: a visible `SKIPPED` line on a user's
/// machine; under CI ([`under_ci`]) a panic, because CI must run every test.
/// `why` says what is missing and how to get it.
pub fn skip(test: &str, why: &str) {
    if under_ci() {
        panic!("{test}: cannot run, and CI must run every test: {why}");
    }
    eprintln!("SKIPPED {test}: {why}");
}

/// `path` when it exists; else [`skip`] (`what` says how to get it) and `None`.
pub fn required(test: &str, path: PathBuf, what: &str) -> Option<PathBuf> {
    if path.exists() {
        return Some(path);
    }
    skip(test, &format!("{} is missing ({what})", path.display()));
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
/// A copy of `scenario` in `dir` realised on the integer law (its
/// `[controller]` gains `arithmetic = "integer"`), its relative gains path
/// made absolute so the copy reads the same file.
pub fn on_the_integer_law(scenario: &Path, dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(scenario).unwrap_or_else(|e| panic!("{}: {e}", scenario.display()));
    assert!(text.contains("[controller]\n") && !text.contains("arithmetic ="), "{}: expected a [controller] table without an arithmetic", scenario.display());
    let folder = scenario.parent().expect("a scenario in a folder");
    let text = text
        .replace("[controller]\n", "[controller]\narithmetic = \"integer\"\n")
        .replace("gains = \"../", &format!("gains = \"{}/../", folder.display()));
    let path = dir.join(format!("integer-{}", scenario.file_name().expect("a file name").to_string_lossy()));
    std::fs::write(&path, text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    path
}

pub fn run(exe: &str, args: &[&str]) -> Output {
    Command::new(exe).current_dir(repo_root()).args(args).output().unwrap_or_else(|e| panic!("{exe}: {e}"))
}

/// A Python with the Rerun SDK (PyPI rerun-sdk 0.36.3) to read recordings
/// back: $RERUN_PYTHON or the venv `.ci/run` makes. The one rule: skip
/// visibly (None) on a user's clone, fail under CI.
pub fn rerun_python() -> Option<PathBuf> {
    let candidates = [std::env::var_os("RERUN_PYTHON").map(PathBuf::from), Some(repo_root().join("target/ci/venv/bin/python"))];
    for c in candidates.into_iter().flatten() {
        let ok = std::process::Command::new(&c).args(["-c", "import rerun.experimental"]).output().is_ok_and(|o| o.status.success());
        if ok {
            return Some(c);
        }
    }
    required("recording", repo_root().join("target/ci/venv/bin/python"), "the Rerun SDK: pip install rerun-sdk==0.36.3, or set RERUN_PYTHON")
}

/// What a recording holds, per entity path (tests/py/rrd_summary.py: rows,
/// static, timelines, components), read with the Rerun SDK.
pub fn rrd_summary(python: &Path, rrd: &Path) -> serde_json::Value {
    let out = std::process::Command::new(python).arg(repo_root().join("tests/py/rrd_summary.py")).arg(rrd).output().expect("python runs");
    assert!(out.status.success(), "rrd_summary.py failed: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("JSON summary")
}
