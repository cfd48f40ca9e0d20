//! Helpers the twin's golden tests share.

use serde_json::{Value, json};
use test_support::golden;

const TWIN: &str = env!("CARGO_BIN_EXE_twin");

/// `twin run` on one scenario with CSV and JSON outputs: the exit code, the
/// CSV's digest and the summary.
pub fn run_digest(scenario: &str, extra: &[&str], dir: &std::path::Path) -> Value {
    let csv = dir.join("run.csv");
    let json = dir.join("run.json");
    let mut args = vec!["run", scenario, "--quiet", "--csv", csv.to_str().unwrap(), "--json", json.to_str().unwrap()];
    args.extend_from_slice(extra);
    let (code, _, stderr) = golden::run(TWIN, &args);
    assert!(code == 0 || code == 1, "twin run {scenario}: exit {code}: {stderr}");
    json!({ "exit": code, "csv": golden::file_digest(&csv), "summary": golden::read_json(&json) })
}

