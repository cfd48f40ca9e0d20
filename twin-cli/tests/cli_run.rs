//! `twin run` end to end through the built binary: the default scenario, the
//! CSV trace, the JSON summary, exit codes and the gains override.

use std::path::Path;

use serde_json::Value;
use test_support::scratch;

fn twin(args: &[&str]) -> std::process::Output {
    test_support::run(env!("CARGO_BIN_EXE_twin"), args)
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

#[test]
fn run_without_a_scenario_passes_the_default_and_says_so() {
    let out = twin(&["run"]);
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}\n{}", text(&out.stderr));
    assert!(stdout.contains("scenario: balance from 5 degrees (scenarios/balance-5deg.toml)"), "{stdout}");
    assert!(stdout.contains("not killed"), "{stdout}");
    assert!(stdout.contains("[pass] must_not_be_killed"), "{stdout}");
    assert!(stdout.lines().any(|l| l.trim() == "verdict: PASS"), "{stdout}");
    assert!(!stdout.contains("FAIL"), "{stdout}");
}

#[test]
fn csv_has_the_header_and_one_row_per_physics_step() {
    let dir = scratch("cli_run_csv");
    let csv = dir.join("run.csv");
    let json = dir.join("run.json");
    let out = twin(&["run", "--quiet", "--csv", s(&csv), "--json", s(&json)]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(out.stdout.is_empty(), "--quiet prints nothing: {}", text(&out.stdout));
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let steps = v["steps"].as_u64().unwrap();
    let dt = v["physics_dt_s"].as_f64().unwrap();
    let trace = std::fs::read_to_string(&csv).unwrap();
    let mut lines = trace.lines();
    assert_eq!(lines.next(), Some("t,x,xdot,theta,thetadot,force,pwm,mode"));
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len() as u64, steps);
    assert_eq!(steps, (10.0 / dt).round() as u64, "10 s of the default scenario");
    // Rows are on the physics grid, in order, with 8 fields each.
    for (i, row) in rows.iter().enumerate().step_by(997) {
        let f: Vec<&str> = row.split(',').collect();
        assert_eq!(f.len(), 8, "{row}");
        let t: f64 = f[0].parse().unwrap();
        assert!((t - (i + 1) as f64 * dt).abs() < 1e-6, "row {i}: {row}");
        for x in &f[1..6] {
            assert!(x.parse::<f64>().unwrap().is_finite(), "{row}");
        }
        f[6].parse::<i16>().unwrap();
        assert_eq!(f[7], "running");
    }
    // The first row is the state just after the start: θ ≈ 5°.
    let first: Vec<f64> = rows[0].split(',').take(5).map(|x| x.parse().unwrap()).collect();
    assert!((first[3] - 5f64.to_radians()).abs() < 1e-3, "{}", rows[0]);
}

#[test]
fn json_summary_has_the_documented_keys() {
    let dir = scratch("cli_run_json");
    let json = dir.join("run.json");
    let out = twin(&["run", "--quiet", "--json", s(&json)]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for key in ["criteria", "settle_time_s", "max_abs_x_m", "max_abs_theta_rad", "max_abs_force_n", "kill_reason", "steps", "wall_time_s", "real_time_factor"] {
        assert!(v.get(key).is_some(), "key {key} missing from {v}");
    }
    let criteria = v["criteria"].as_array().unwrap();
    assert_eq!(criteria.len(), 3, "the default scenario has three criteria: {v}");
    for c in criteria {
        assert!(c["name"].is_string() && c["pass"].as_bool() == Some(true) && c.get("value").is_some(), "{c}");
    }
    let names: Vec<&str> = criteria.iter().map(|c| c["name"].as_str().unwrap()).collect();
    assert!(names.contains(&"max_abs_theta_rad") && names.contains(&"max_abs_x_m") && names.contains(&"must_not_be_killed"), "{names:?}");
    // The criterion values are the metrics.
    let theta = criteria.iter().find(|c| c["name"] == "max_abs_theta_rad").unwrap();
    assert_eq!(theta["value"], v["max_abs_theta_rad"]);
    assert!(v["kill_reason"].is_null());
    assert!(v["settle_time_s"].is_number() || v["settle_time_s"].is_null());
    for key in ["max_abs_x_m", "max_abs_theta_rad", "max_abs_force_n", "wall_time_s", "real_time_factor"] {
        assert!(v[key].as_f64().is_some_and(|x| x.is_finite() && x > 0.0), "{key}: {}", v[key]);
    }
    assert!(v["steps"].as_u64().unwrap() > 0);
    assert_eq!(v["pass"], Value::Bool(true));
}

#[test]
fn a_failed_criterion_exits_1_and_a_killed_run_reports_its_reason() {
    let dir = scratch("cli_run_fail");
    let sc = dir.join("impossible.toml");
    std::fs::write(
        &sc,
        "name = \"impossible\"\nduration_s = 2.0\n[initial]\ntheta_rad = 0.05\n[criteria]\nmust_not_be_killed = true\nmax_abs_theta_rad = 0.001\n",
    )
    .unwrap();
    let json = dir.join("out.json");
    let out = twin(&["run", s(&sc), "--json", s(&json)]);
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}\n{}", text(&out.stderr));
    assert!(stdout.contains("[FAIL] max_abs_theta_rad") && stdout.contains("verdict: FAIL"), "{stdout}");
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["pass"], Value::Bool(false));
    let c = v["criteria"].as_array().unwrap().iter().find(|c| c["name"] == "max_abs_theta_rad").unwrap().clone();
    assert_eq!(c["pass"], Value::Bool(false));
    assert!(c["value"].as_f64().unwrap() > 0.001);

    // A kill scenario passes (exit 0) and names its reason.
    let json = dir.join("kill.json");
    let out = twin(&["run", "--quiet", "scenarios/kill-angle.toml", "--json", s(&json)]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["kill_reason"], "angle");
}

#[test]
fn a_malformed_scenario_exits_2_naming_file_line_and_column() {
    let dir = scratch("cli_run_malformed");
    let sc = dir.join("broken.toml");
    std::fs::write(&sc, "name = \"broken\"\nduration_s = 2.0\n\n[plant]\nactuator = \"motorr\"\n").unwrap();
    let out = twin(&["run", s(&sc)]);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains(&format!("{}:5:12:", sc.display())), "{err}");
    assert!(err.contains("motorr"), "{err}");
    assert!(out.stdout.is_empty());

    // A validation error points at its key's line too.
    std::fs::write(&sc, "name = \"broken\"\nduration_s = 2.0\n[criteria]\nmax_abs_x_m = -1.0\n").unwrap();
    let out = twin(&["run", s(&sc)]);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains(&format!("{}:4:1:", sc.display())) && err.contains("criteria.max_abs_x_m"), "{err}");

    // A missing file is bad input as well.
    let out = twin(&["run", s(&dir.join("no-such.toml"))]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("no-such.toml"));
}

#[test]
fn a_motor_scenario_on_a_bare_urdf_exits_2_naming_the_hardware_profile() {
    let out = twin(&["run", "--urdf", "model/rigs/seed/cartpole.urdf"]);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("actuator = \"motor\"") && err.contains("hardware profile") && err.contains("rig.toml"), "{err}");
}

#[test]
fn gains_replaces_the_gains() {
    let dir = scratch("cli_run_gains");
    let gains = dir.join("gains.toml");
    // A fresh continuous design for the same rig: K differs from the rig's sampled-data default.
    let out = twin(&["lqr", "--method", "continuous", "--out", s(&gains)]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let file = controllers::design::GainsFile::from_toml_str(&std::fs::read_to_string(&gains).unwrap(), "gains.toml").unwrap();
    let json = dir.join("run.json");
    let out = twin(&["run", "--quiet", "--gains", s(&gains), "--json", s(&json)]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let k: Vec<f64> = v["gains"]["k"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert_eq!(k, file.k.to_vec(), "K in the JSON is the file's, bit for bit");
    assert_eq!(v["gains"]["source"].as_str(), Some(s(&gains)));
    assert!((k[0] - 9.58986).abs() < 5e-5, "{k:?}");
    // A continuous design has no period: the loop runs at the rig's 2 ms.
    assert_eq!(v["control_period_s"].as_f64(), Some(0.002));
    // Without --gains the rig's own (sampled-data) gains are used.
    let json2 = dir.join("default.json");
    let out = twin(&["run", "--quiet", "--json", s(&json2)]);
    assert_eq!(out.status.code(), Some(0));
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&json2).unwrap()).unwrap();
    assert!((v["gains"]["k"][0].as_f64().unwrap() - 9.35777).abs() < 5e-5);
}

#[test]
fn a_run_that_diverges_exits_3_and_bad_input_exits_2() {
    let dir = scratch("cli_run_diverges");
    // Gains of 10^12 on an ideal force with no effort limit (a bare URDF:
    // no controller constants to cap the force): the state overflows within
    // a few steps (the cart far past its end stops), a failure of the run,
    // not of its input.
    let sc = dir.join("diverges.toml");
    std::fs::write(
        &sc,
        "name = \"diverges\"\nduration_s = 5.0\n[initial]\ntheta_rad = 0.1\n[plant]\nactuator = \"ideal-force\"\n\
         [controller]\nk = [1e12, 1e12, 1e12, 1e12]\n[sensors]\nkind = \"ideal\"\n[overrides]\neffort_limit_n = 1e300\n",
    )
    .unwrap();
    let urdf = "model/rigs/seed/cartpole.urdf";
    let out = twin(&["run", s(&sc), "--urdf", urdf]);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{}\n{err}", text(&out.stdout));
    assert!(err.contains("the simulation diverged at t =") && err.contains("beyond its end stops"), "{err}");
    // The same file with a value out of range is bad input.
    std::fs::write(&sc, std::fs::read_to_string(&sc).unwrap().replace("duration_s = 5.0", "duration_s = -1.0")).unwrap();
    let out = twin(&["run", s(&sc), "--urdf", urdf]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert!(text(&out.stderr).contains("diverges.toml:2:1: `duration_s`"), "{}", text(&out.stderr));
}
