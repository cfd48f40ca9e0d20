//! Helpers the twin's golden tests share.

use serde_json::{Value, json};
use test_support::golden;

const TWIN: &str = env!("CARGO_BIN_EXE_twin");

/// What a scenario file states it gives (`[expect]`): the verdict and the
/// kill reason (`None`: not killed). Every shipped scenario states it.
pub fn expected(scenario: &str) -> (bool, Option<String>) {
    let text = std::fs::read_to_string(test_support::repo_root().join(scenario)).unwrap_or_else(|e| panic!("{scenario}: {e}"));
    let v: toml::Table = toml::from_str(&text).unwrap_or_else(|e| panic!("{scenario}: {e}"));
    let e = v.get("expect").and_then(|e| e.as_table()).unwrap_or_else(|| panic!("{scenario}: states no [expect]"));
    let pass = match e.get("verdict").and_then(|v| v.as_str()) {
        Some("pass") => true,
        Some("fail") => false,
        other => panic!("{scenario}: expect.verdict = {other:?}"),
    };
    let killed = e.get("killed").and_then(|k| k.as_str()).unwrap_or_else(|| panic!("{scenario}: expect.killed missing"));
    (pass, (killed != "none").then(|| killed.to_string()))
}

/// `twin run` on one scenario with CSV and JSON outputs, held to what the
/// scenario states (`[expect]`: exit 0 for pass, 1 for fail, and its kill):
/// the exit code, the CSV's digest and the summary.
pub fn run_digest(scenario: &str, extra: &[&str], dir: &std::path::Path) -> Value {
    let csv = dir.join("run.csv");
    let json = dir.join("run.json");
    let mut args = vec!["run", scenario, "--quiet", "--csv", csv.to_str().unwrap(), "--json", json.to_str().unwrap()];
    args.extend_from_slice(extra);
    let (code, _, stderr) = golden::run(TWIN, &args);
    let (pass, killed) = expected(scenario);
    assert_eq!(code, if pass { 0 } else { 1 }, "twin run {scenario}: exit {code}, expected {}: {stderr}", if pass { "pass" } else { "fail" });
    let summary = golden::read_json(&json);
    assert_eq!(summary["kill_reason"].as_str(), killed.as_deref(), "twin run {scenario}: the kill is not the one the scenario states");
    assert_eq!(summary["as_expected"], json!(true), "twin run {scenario}: not as its [expect] states");
    json!({ "exit": code, "csv": golden::file_digest(&csv), "summary": summary })
}

