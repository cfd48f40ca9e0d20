//! Helpers shared by the workspace-level tests: running the built binaries
//! and finding the shared data beside the project.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

/// The repository root.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ sits in the repository root").to_path_buf()
}

/// Path to a workspace binary, built once per test process with the same
/// cargo that runs the tests (so `cargo test --workspace` needs nothing else).
/// All binaries are built in one invocation over the whole workspace: cargo
/// unifies features per invocation, and building one package alone would
/// rebuild the heavy dependencies with another feature set.
pub fn bin(name: &str) -> PathBuf {
    static BUILT: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    let dir = BUILT
        .get_or_init(|| {
            let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
            let status = Command::new(cargo)
                .current_dir(repo_root())
                .args(["build", "--quiet", "--release", "--workspace", "--bins"])
                .status()
                .map_err(|e| format!("cannot run cargo: {e}"))?;
            if !status.success() {
                return Err(format!("building the binaries failed: {status}"));
            }
            let target = std::env::var("CARGO_TARGET_DIR").map(PathBuf::from).unwrap_or_else(|_| repo_root().join("target"));
            Ok(target.join("release"))
        })
        .as_ref()
        .unwrap_or_else(|e| panic!("{e}"));
    dir.join(name)
}

/// Run `twin` with `args` from the repository root.
pub fn twin(args: &[&str]) -> Output {
    Command::new(bin("twin")).current_dir(repo_root()).args(args).output().expect("twin runs")
}

/// `../shared` beside the repository, when it is there (CI has it; a user's
/// clone may not). Tests that need it call [`shared_or_skip`].
pub fn shared_dir() -> Option<PathBuf> {
    let d = repo_root().parent()?.join("shared");
    d.is_dir().then_some(d)
}

/// The shared folder, or `None` after printing why the test is skipped. Under
/// CI (`CI` set) a missing folder is an error, not a skip.
pub fn shared_or_skip(test: &str) -> Option<PathBuf> {
    match shared_dir() {
        Some(d) => Some(d),
        None if std::env::var_os("CI").is_some() => panic!("{test}: ../shared is required under CI but is missing"),
        None => {
            eprintln!("SKIPPED {test}: ../shared (the rig's shared data) is not beside this clone");
            None
        }
    }
}

/// A fresh scratch directory under the target folder.
pub fn scratch(name: &str) -> PathBuf {
    let d = repo_root().join("target").join("test-scratch").join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}
