//! Golden tests of the `twin` binary (tests/golden/golden.rs says how they
//! work): every scenario in scenarios/ in SIL — the full trajectory's hash
//! and the JSON summary — a 200-run validation campaign, and (feature `pil`)
//! two runs on the firmware in simavr.

use test_support::golden;

use serde_json::{Value, json};

const TWIN: &str = env!("CARGO_BIN_EXE_twin");

/// `twin run` on one scenario with CSV and JSON outputs: the exit code, the
/// CSV's digest and the summary.
fn run_digest(scenario: &str, extra: &[&str], dir: &std::path::Path) -> Value {
    let csv = dir.join("run.csv");
    let json = dir.join("run.json");
    let mut args = vec!["run", scenario, "--quiet", "--csv", csv.to_str().unwrap(), "--json", json.to_str().unwrap()];
    args.extend_from_slice(extra);
    let (code, _, stderr) = golden::run(TWIN, &args);
    assert!(code == 0 || code == 1, "twin run {scenario}: exit {code}: {stderr}");
    json!({ "exit": code, "csv": golden::file_digest(&csv), "summary": golden::read_json(&json) })
}

#[test]
fn every_scenario_in_sil_is_as_pinned() {
    let dir = test_support::scratch("sil");
    let mut files: Vec<String> = std::fs::read_dir(test_support::repo_root().join("scenarios"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 14, "{files:?}");
    let mut all = serde_json::Map::new();
    for f in &files {
        let scenario = format!("scenarios/{f}");
        all.insert(f.clone(), run_digest(&scenario, &[], &dir));
    }
    golden::check("sil-scenarios", &Value::Object(all));
}

#[test]
fn a_validation_campaign_of_200_runs_is_as_pinned() {
    let dir = test_support::scratch("validate");
    let json = dir.join("report.json");
    let out = dir.join("out");
    let (code, _, stderr) = golden::run(TWIN, &["validate", "--runs", "200", "--jobs", "2", "--json", json.to_str().unwrap(), "--out", out.to_str().unwrap()]);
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
    golden::check("validate-200", &json!({ "exit": code, "report": golden::read_json(&json), "failure_scenarios": failures }));
}

#[cfg(feature = "pil")]
#[test]
fn two_runs_on_the_firmware_in_simavr_are_as_pinned() {
    let test = "two_runs_on_the_firmware_in_simavr_are_as_pinned";
    let (Some(balance), Some(startup)) = (test_support::pil_elf_or_skip(test, "balance"), test_support::pil_elf_or_skip(test, "startup")) else { return };
    let (balance, startup) = (balance.to_str().unwrap().to_string(), startup.to_str().unwrap().to_string());
    let dir = test_support::scratch("pil");
    let a = run_digest("scenarios/balance-5deg.toml", &["--firmware", &balance], &dir);
    let b = run_digest("scenarios/startup-sequence.toml", &["--firmware", &startup], &dir);
    golden::check("pil-runs", &json!({ "balance-5deg": a, "startup-sequence": b }));
}
