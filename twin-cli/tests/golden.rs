//! Golden tests of the `twin` binary (`test_support::golden` says how they
//! work): every scenario in scenarios/ in SIL — the full trajectory's hash
//! and the JSON summary — and a 50-run validation campaign. The runs on
//! the firmware are in golden_pil.rs.

use serde_json::{Value, json};
use test_support::golden;

mod common;
use common::run_digest;

const TWIN: &str = env!("CARGO_BIN_EXE_twin");

/// The `*.toml` files of `folder` (relative to the repository), sorted.
fn scenarios_in(folder: &str) -> Vec<String> {
    let mut files: Vec<String> = std::fs::read_dir(test_support::repo_root().join(folder))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    files.sort();
    files
}

/// Every shipped scenario, the seed's and each rig's, pinned whole and held
/// to its `[expect]` (`common::run_digest`): a scenario whose verdict or
/// kill changes fails here, whatever its criteria would accept.
#[test]
fn every_scenario_in_sil_is_as_pinned() {
    let dir = test_support::scratch("sil");
    let seed = scenarios_in("scenarios");
    assert!(seed.len() >= 27, "{seed:?}");
    let mut all = serde_json::Map::new();
    for f in &seed {
        all.insert(f.clone(), run_digest(&format!("scenarios/{f}"), &[], &dir));
    }
    golden::check("sil-scenarios", &Value::Object(all));
    for rig in ["pendule-pi", "lab-mpc"] {
        let folder = format!("model/rigs/{rig}/scenarios");
        let mut all = serde_json::Map::new();
        for f in scenarios_in(&folder) {
            all.insert(f.clone(), run_digest(&format!("{folder}/{f}"), &["--rig", &format!("model/rigs/{rig}")], &dir));
        }
        assert!(all.len() >= 3, "{folder}: {all:?}");
        golden::check(&format!("sil-scenarios-{rig}"), &Value::Object(all));
    }
}

#[test]
fn a_validation_campaign_of_50_runs_is_as_pinned() {
    let dir = test_support::scratch("validate");
    let json = dir.join("report.json");
    let out = dir.join("out");
    let (code, _, stderr) = golden::run(TWIN, &["validate", "--runs", "50", "--jobs", "2", "--json", json.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(code == 0 || code == 1, "twin validate: exit {code}: {stderr}");
    let mut failures = serde_json::Map::new();
    if out.is_dir() {
        let mut names: Vec<_> = std::fs::read_dir(&out).unwrap().map(|e| e.unwrap().path()).collect();
        names.sort();
        for p in names {
            // The file's header names the folder it was written to; the body is the scenario.
            let text = std::fs::read_to_string(&p).unwrap();
            let body: String = text.lines().filter(|l| !l.starts_with('#')).collect::<Vec<_>>().join("\n");
            failures.insert(p.file_name().unwrap().to_string_lossy().into_owned(), json!(golden::fnv64(body.as_bytes())));
        }
    }
    golden::check("validate-50", &json!({ "exit": code, "report": golden::read_json(&json), "failure_scenarios": failures }));
}
