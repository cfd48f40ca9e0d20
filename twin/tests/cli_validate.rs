//! `twin validate` end to end: determinism whatever the threads, shards that
//! merge to the single-machine report, reproducible failures, a verdict.

use serde_json::Value;
use test_support::scratch;

fn twin(args: &[&str]) -> std::process::Output {
    test_support::run(env!("CARGO_BIN_EXE_twin"), args)
}

fn report(path: &std::path::Path) -> Value {
    let mut v: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    // The one field allowed to differ between identical campaigns.
    v.as_object_mut().unwrap().remove("wall_time_s");
    v
}

fn validate(dir: &std::path::Path, name: &str, extra: &[&str]) -> (std::process::Output, Value) {
    let json = dir.join(format!("{name}.json"));
    let out_dir = dir.join(format!("{name}-out"));
    let mut args = vec!["validate", "--runs", "24", "--seed", "7", "--json", json.to_str().unwrap(), "--out", out_dir.to_str().unwrap()];
    args.extend_from_slice(extra);
    let out = twin(&args);
    let v = report(&json);
    assert_eq!(out.status.code(), Some(exit_for(&v)), "{}", String::from_utf8_lossy(&out.stderr));
    (out, v)
}

/// The exit code a report's verdict gives: 0 exactly when safe to flash, 1 when not.
fn exit_for(report: &Value) -> i32 {
    if report["safe_to_flash"].as_bool().expect("a verdict") { 0 } else { 1 }
}

#[test]
fn same_seed_same_report_whatever_the_number_of_threads() {
    let dir = scratch("cli_validate_jobs");
    let (_, one) = validate(&dir, "j1", &["--jobs", "1"]);
    let (_, two) = validate(&dir, "j2", &["--jobs", "2"]);
    assert_eq!(one, two);
    assert_eq!(one["records"].as_array().unwrap().len(), 24);
    // And the seed matters.
    let json = dir.join("s8.json");
    let out = twin(&["validate", "--runs", "24", "--seed", "8", "--json", json.to_str().unwrap(), "--out", dir.join("s8").to_str().unwrap()]);
    let s8 = report(&json);
    assert_eq!(out.status.code(), Some(exit_for(&s8)));
    assert_ne!(s8["records"], one["records"]);
}

#[test]
fn shards_merge_into_the_single_machine_report() {
    let dir = scratch("cli_validate_shards");
    let (_, whole) = validate(&dir, "whole", &[]);
    let mut files = Vec::new();
    for i in 0..3 {
        let name = format!("shard{i}");
        let (_, part) = validate(&dir, &name, &["--shard", &format!("{i}/3")]);
        assert_eq!(part["shard"], Value::String(format!("{i}/3")));
        files.push(dir.join(format!("{name}.json")));
    }
    let merged = dir.join("merged.json");
    let mut args = vec!["validate", "merge"];
    let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
    args.extend(names.iter().map(String::as_str));
    args.extend(["--json", merged.to_str().unwrap()]);
    let out = twin(&args);
    assert_eq!(out.status.code(), Some(exit_for(&whole)), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(report(&merged), whole);
    // A missing shard is refused.
    let out = twin(&["validate", "merge", &names[0], &names[1]]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing"));
}

#[test]
fn a_failure_is_written_as_a_scenario_that_twin_run_reproduces() {
    let dir = scratch("cli_validate_failure");
    // A tight pass rule so runs fail: with the seed gains the cart wanders
    // 0.10-0.28 m from the centre (the median near 0.18 m).
    let json = dir.join("v.json");
    let out_dir = dir.join("out");
    let out = twin(&["validate", "--runs", "12", "--seed", "3", "--max-abs-x", "0.15", "--json", json.to_str().unwrap(), "--out", out_dir.to_str().unwrap()]);
    let v = report(&json);
    // Failures below the 99 % rule: not safe to flash.
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stdout));
    let failed: Vec<&Value> = v["records"].as_array().unwrap().iter().filter(|r| r["pass"] == Value::Bool(false)).collect();
    assert!(!failed.is_empty(), "expected runs beyond 0.15 m with the seed gains; the report: {v}");
    assert_eq!(v["limits"]["max_abs_x_m"].as_f64(), Some(0.15));
    let f = failed[0];
    let idx = f["index"].as_u64().unwrap();
    let file = out_dir.join(format!("failure-{idx:06}.toml"));
    assert!(file.exists(), "{}", file.display());
    let run_json = dir.join("rerun.json");
    let out = twin(&["run", file.to_str().unwrap(), "--json", run_json.to_str().unwrap(), "-q"]);
    assert_eq!(out.status.code(), Some(1), "the failure reproduces as a failing run");
    let r: Value = serde_json::from_str(&std::fs::read_to_string(&run_json).unwrap()).unwrap();
    for key in ["max_abs_x_m", "max_abs_theta_rad", "max_abs_force_n", "kill_reason"] {
        assert_eq!(r[key], f[key], "{key}: twin run gives the campaign's value bit for bit");
    }
}

#[test]
fn gains_with_the_wrong_sign_are_not_safe_to_flash() {
    let dir = scratch("cli_validate_wrong_sign");
    let good = dir.join("good.toml");
    assert!(twin(&["lqr", "--method", "sampled", "--out", good.to_str().unwrap()]).status.success());
    let g = controllers::design::GainsFile::from_toml_str(&std::fs::read_to_string(&good).unwrap(), "good").unwrap();
    let bad = controllers::design::GainsFile { k: g.k.map(|v| -v), ..g };
    let bad_path = dir.join("bad.toml");
    std::fs::write(&bad_path, bad.to_toml_string().unwrap()).unwrap();
    let json = dir.join("v.json");
    let out = twin(&["validate", "--gains", bad_path.to_str().unwrap(), "--runs", "6", "--json", json.to_str().unwrap(), "--out", dir.join("o").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("NOT SAFE TO FLASH") && stdout.contains("unstable"), "{stdout}");
    let v = report(&json);
    assert_eq!(v["safe_to_flash"], Value::Bool(false));
    assert_eq!(v["passed"].as_u64(), Some(0));
    assert_eq!(v["kill_reasons"]["angle"].as_u64(), Some(6));
}
