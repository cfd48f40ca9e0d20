//! `twin validate` end to end: determinism whatever the threads, shards that
//! merge to the single-machine report, reproducible failures, a verdict;
//! and the fast path (`--plant analytic`) with its rapier cross-check.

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
fn without_wall_time_the_merged_shards_are_the_single_machine_report_byte_for_byte() {
    let dir = scratch("cli_validate_no_wall_time");
    validate(&dir, "whole", &["--no-wall-time", "--jobs", "2"]);
    let whole = std::fs::read(dir.join("whole.json")).unwrap();
    assert!(!String::from_utf8_lossy(&whole).contains("wall_time_s"));
    let mut names = Vec::new();
    for i in 0..4 {
        let name = format!("shard{i}");
        validate(&dir, &name, &["--shard", &format!("{i}/4"), "--no-wall-time", "--jobs", "1"]);
        names.push(dir.join(format!("{name}.json")).display().to_string());
    }
    let merged = dir.join("merged.json");
    let mut args = vec!["validate", "merge"];
    args.extend(names.iter().map(String::as_str));
    args.extend(["--no-wall-time", "--json", merged.to_str().unwrap()]);
    let out = twin(&args);
    assert!(matches!(out.status.code(), Some(0 | 1)), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(std::fs::read(&merged).unwrap() == whole, "the merged report's bytes differ from the single machine's");
    // With the wall time kept (the default) the key is there.
    let timed = dir.join("timed.json");
    let mut args = vec!["validate", "merge"];
    args.extend(names.iter().map(String::as_str));
    args.extend(["--json", timed.to_str().unwrap()]);
    twin(&args);
    assert!(String::from_utf8_lossy(&std::fs::read(&timed).unwrap()).contains("\"wall_time_s\""));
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

#[test]
fn the_mutation_and_the_arithmetic_are_chosen_on_the_command_line() {
    let dir = scratch("cli_validate_realisation");
    // `--mutation negate-k` is the file with K negated, as the must-fail build has it.
    let json = dir.join("negated.json");
    let out = twin(&["validate", "--mutation", "negate-k", "--runs", "4", "--json", json.to_str().unwrap(), "--out", dir.join("o").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    let v = report(&json);
    assert!(v["gains_source"].as_str().unwrap().ends_with("(negate-k)"), "{}", v["gains_source"]);
    assert_eq!(v["kill_reasons"]["angle"].as_u64(), Some(4));
    // The integer law: said in the output and the report, the same design.
    let (out, integer) = validate(&dir, "integer", &["--gains", "model/rigs/seed/gains-quiet.toml", "--arithmetic", "integer", "--plant", "analytic"]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("runs in integers per encoder count"));
    assert_eq!(integer["limits"]["arithmetic"], Value::String("integer".into()));
    let (_, float) = validate(&dir, "float", &["--gains", "model/rigs/seed/gains-quiet.toml", "--plant", "analytic"]);
    assert!(float["limits"].get("arithmetic").is_none(), "float is the default and left out: {}", float["limits"]);
    assert_eq!(integer["k"], float["k"]);
    // What cannot be realised is refused, with the reason.
    for (args, expect) in [
        (vec!["--arithmetic", "fixed"], "expected \"float\" or \"integer\""),
        (vec!["--mutation", "half-k"], "negate-k, flip-energy-gain, low-energy-target"),
        (vec!["--gains", "model/rigs/seed/gains-quiet-observer.toml", "--arithmetic", "integer"], "no Kalman filter"),
    ] {
        let refused = dir.join("refused");
        let mut a = vec!["validate", "--runs", "2", "--out", refused.to_str().unwrap()];
        a.extend_from_slice(&args);
        let out = twin(&a);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(expect), "{args:?}: {stderr}");
    }
}

// The fast path.

fn validate_seed5(dir: &std::path::Path, name: &str, extra: &[&str]) -> (std::process::Output, Value) {
    let json = dir.join(format!("{name}.json"));
    let out_dir = dir.join(format!("{name}-out"));
    let mut args = vec!["validate", "--seed", "5", "--json", json.to_str().unwrap(), "--out", out_dir.to_str().unwrap()];
    args.extend_from_slice(extra);
    let out = twin(&args);
    assert!(out.status.code().is_some_and(|c| c <= 1), "{}", String::from_utf8_lossy(&out.stderr));
    (out, report(&json))
}

fn p50(v: &Value, metric: &str) -> f64 {
    v["distributions"][metric]["p50"].as_f64().unwrap()
}

#[test]
fn the_fast_path_gives_the_rapier_campaigns_verdict_and_distributions() {
    let dir = scratch("cli_validate_fast_agree");
    // A tight |x| rule, so that a fair share of runs fail on both plants.
    let (_, rapier) = validate_seed5(&dir, "rapier", &["--runs", "120", "--max-abs-x", "0.2"]);
    let (out, fast) = validate_seed5(&dir, "fast", &["--runs", "120", "--max-abs-x", "0.2", "--plant", "analytic"]);
    assert_eq!(fast["limits"]["plant"]["engine"], "analytic");
    assert_eq!(fast["limits"]["plant"]["rk4_step_s"].as_f64(), Some(0.001));
    assert!(rapier["limits"].get("plant").is_none(), "a rapier campaign's report is as before");
    assert_eq!(fast["safe_to_flash"], rapier["safe_to_flash"]);
    // The pass rates: the same campaign of 120 draws, within 8 runs.
    let (pf, pr) = (fast["passed"].as_i64().unwrap(), rapier["passed"].as_i64().unwrap());
    assert!(pr < 120 && pf < 120, "the rule makes runs fail: {pr}, {pf}");
    assert!((pf - pr).abs() <= 8, "passed: analytic {pf}, rapier {pr}");
    for metric in ["max_abs_x_m", "max_abs_theta_rad"] {
        let (a, r) = (p50(&fast, metric), p50(&rapier, metric));
        assert!((a - r).abs() <= 0.1 * r, "{metric} p50: analytic {a}, rapier {r}");
    }
    let x = &fast["cross_check"];
    let failed = fast["failed"].as_u64().unwrap();
    assert_eq!(x["failures_rerun"].as_u64(), Some(failed), "every failure is re-run");
    // 2 % of 120 runs is below the 20-run floor.
    assert!((x["sample_fraction"].as_f64().unwrap() - 20.0 / 120.0).abs() < 1e-12);
    let borderline = x["borderline_rerun"].as_u64().unwrap();
    assert_eq!(x["runs"].as_array().unwrap().len() as u64, failed + borderline + x["sampled_rerun"].as_u64().unwrap());
    // Every pass within 80 % of the 0.2 m limit is re-run.
    let near = fast["records"].as_array().unwrap().iter().filter(|r| r["pass"] == Value::Bool(true) && r["max_abs_x_m"].as_f64().unwrap() >= 0.16).count() as u64;
    assert!(near > 0 && borderline >= near, "{borderline} borderline re-runs, {near} passes beyond 0.16 m");
    // A re-run on rapier is the rapier campaign's run, bit for bit.
    let records = rapier["records"].as_array().unwrap();
    for r in x["runs"].as_array().unwrap() {
        let i = r["index"].as_u64().unwrap() as usize;
        assert_eq!(r["rapier_max_abs_x_m"], records[i]["max_abs_x_m"], "run {i}");
        assert_eq!(r["rapier_pass"], records[i]["pass"], "run {i}");
    }
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("rapier cross-check") && stdout.contains("on the analytic plant"), "{stdout}");
}

#[test]
fn fast_shards_merge_into_the_single_machine_report_with_its_cross_check() {
    let dir = scratch("cli_validate_fast_shards");
    let (_, whole) = validate_seed5(&dir, "whole", &["--runs", "40", "--plant", "analytic", "--max-abs-x", "0.2"]);
    assert!(!whole["cross_check"]["runs"].as_array().unwrap().is_empty());
    let mut names = Vec::new();
    for i in 0..2 {
        let name = format!("shard{i}");
        validate_seed5(&dir, &name, &["--runs", "40", "--plant", "analytic", "--max-abs-x", "0.2", "--shard", &format!("{i}/2")]);
        names.push(dir.join(format!("{name}.json")).display().to_string());
    }
    let merged = dir.join("merged.json");
    let mut args = vec!["validate", "merge"];
    args.extend(names.iter().map(String::as_str));
    args.extend(["--json", merged.to_str().unwrap()]);
    let out = twin(&args);
    assert!(out.status.code().is_some_and(|c| c <= 1), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(report(&merged), whole);
}

#[test]
fn a_fast_failure_is_a_scenario_on_the_analytic_plant_that_twin_run_reproduces() {
    let dir = scratch("cli_validate_fast_failure");
    let (_, v) = validate_seed5(&dir, "v", &["--runs", "12", "--plant", "analytic", "--max-abs-x", "0.15"]);
    let f = v["records"].as_array().unwrap().iter().find(|r| r["pass"] == Value::Bool(false)).expect("a run beyond 0.15 m");
    let file = dir.join("v-out").join(format!("failure-{:06}.toml", f["index"].as_u64().unwrap()));
    let text = std::fs::read_to_string(&file).unwrap();
    assert!(text.contains("engine = \"analytic\"") && text.contains("rk4_step_s"), "{text}");
    let run_json = dir.join("rerun.json");
    let out = twin(&["run", file.to_str().unwrap(), "--json", run_json.to_str().unwrap(), "-q"]);
    assert_eq!(out.status.code(), Some(1));
    let r: Value = serde_json::from_str(&std::fs::read_to_string(&run_json).unwrap()).unwrap();
    assert_eq!(r["max_abs_x_m"], f["max_abs_x_m"]);
}

#[test]
fn bad_fast_path_flags_are_refused_with_a_reason() {
    for (args, expect) in [
        (vec!["--rk4-step", "0.0005"], "--rk4-step applies to --plant analytic"),
        (vec!["--plant", "analytic", "--rk4-step", "0.002"], "at most the physics step"),
        (vec!["--plant", "analytic", "--rk4-step=-1"], "expected a step"),
        (vec!["--plant", "analytic", "--cross-check", "1.5"], "--cross-check 1.5"),
        (vec!["--plant", "analytic", "--firmware", "x.elf"], "SIL campaigns"),
    ] {
        let mut a = vec!["validate", "--runs", "2"];
        a.extend(args.iter().copied());
        let out = twin(&a);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(expect), "{args:?}: {err}");
    }
}

#[test]
fn a_campaign_too_big_for_one_process_is_refused_and_told_to_shard() {
    let out = twin(&["validate", "--runs", "1000000000"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--runs 1000000000") && err.contains("--shard i/N"), "{err}");
    // A merge of a report claiming such a campaign is refused before any
    // record is gathered.
    let dir = scratch("cli_validate_too_big");
    validate(&dir, "small", &[]);
    let text = std::fs::read_to_string(dir.join("small.json")).unwrap().replacen("\"runs\": 24", "\"runs\": 1000000000", 1);
    let big = dir.join("big.json");
    std::fs::write(&big, text).unwrap();
    let out = twin(&["validate", "merge", big.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("a merge holds every run's record"), "{}", String::from_utf8_lossy(&out.stderr));
}
