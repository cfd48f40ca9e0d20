//! Every fuzz target's property over its committed corpus (fuzz/seeds/) and
//! regression inputs (fuzz/regressions/), without libFuzzer: an input that
//! once broke a target, or that covered a path the fuzzer found, keeps being
//! checked by the ordinary tests in seconds. Fuzzing itself (new inputs) is
//! the long tier's (`.ci/long`, docs/fuzzing.md).

use std::path::{Path, PathBuf};

use cartpole_fuzz::targets::ALL;

/// The files of `dir`, sorted; none when it does not exist.
fn inputs(dir: &Path) -> Vec<PathBuf> {
    let Ok(rd) = std::fs::read_dir(dir) else { return Vec::new() };
    let mut files: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_file()).collect();
    files.sort();
    files
}

/// Every fuzz binary (fuzz/fuzz_targets/NAME.rs) has its property in
/// `targets::ALL`, so none is left out of the corpus run below.
#[test]
fn every_fuzz_target_is_in_the_corpus_run() {
    let dir = test_support::repo_root().join("fuzz/fuzz_targets");
    let mut binaries: Vec<String> = inputs(&dir).iter().filter_map(|p| p.file_stem()?.to_str().map(str::to_string)).collect();
    binaries.sort();
    let mut listed: Vec<String> = ALL.iter().map(|(n, _)| n.to_string()).collect();
    listed.sort();
    assert_eq!(binaries, listed, "fuzz/fuzz_targets/ against cartpole_fuzz::targets::ALL");
}

#[test]
fn every_committed_input_keeps_its_targets_property() {
    let fuzz = test_support::repo_root().join("fuzz");
    let mut failed = Vec::new();
    for (name, property) in ALL {
        let seeds = inputs(&fuzz.join("seeds").join(name));
        let regressions = inputs(&fuzz.join("regressions").join(name));
        // A target whose corpus went missing would pass on nothing.
        assert!(seeds.len() >= 3, "{name}: {} committed seeds in fuzz/seeds/{name}/: expected at least 3", seeds.len());
        for file in seeds.iter().chain(&regressions) {
            let data = std::fs::read(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
            if let Err(panic) = std::panic::catch_unwind(|| property(&data)) {
                let why = panic.downcast_ref::<String>().cloned().or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string())).unwrap_or_default();
                failed.push(format!("{name}: {}: {why}", file.display()));
            }
        }
        eprintln!("{name}: {} seeds, {} regression inputs", seeds.len(), regressions.len());
    }
    assert!(failed.is_empty(), "inputs that break their target's property:\n{}", failed.join("\n"));
}
