//! The catch (`[balance.catch]`, docs/quiet-balance.md): the tuned designs
//! lose a pendulum lifted by hand; caught with the builder's gains and
//! handed over, they keep it and are as quiet as before, across lifts and
//! across a campaign, in f32 and on the integer law; `twin lqr
//! --catch-gains` writes the shipped files and refuses what it cannot hold.

use serde_json::Value;
use test_support::{repo_root, scratch};

const COUNT_RAD: f64 = 2.0 * std::f64::consts::PI / 1024.0;

fn twin(args: &[&str]) -> std::process::Output {
    test_support::run(env!("CARGO_BIN_EXE_twin"), args)
}

fn json(path: &std::path::Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn gains_file(path: &std::path::Path) -> controllers::design::GainsFile {
    controllers::design::GainsFile::from_toml_str(&std::fs::read_to_string(path).unwrap(), &path.display().to_string()).unwrap()
}

/// The shipped start-up sequence, and the same with lifts of 1.5, 2 and
/// 3 s that the hand lets go of as they end (written into `dir`).
fn lifts(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let shipped = repo_root().join("scenarios/startup-sequence.toml");
    let text = std::fs::read_to_string(&shipped).unwrap();
    let mut out = vec![shipped];
    for lift_s in [1.5, 2.0, 3.0] {
        let release = 12.0 + lift_s;
        let variant = text
            .replace("lift_duration_s = 1.5", &format!("lift_duration_s = {lift_s}"))
            .replace("release_s = 13.55", &format!("release_s = {release}"))
            .replace("duration_s = 22.0", "duration_s = 24.0")
            .replace("running_by_s = 14.0", "running_by_s = 16.0");
        assert!(variant.contains(&format!("release_s = {release}")), "the shipped scenario's hand changed: update this test");
        let path = dir.join(format!("lift-{lift_s}.toml"));
        std::fs::write(&path, variant).unwrap();
        out.push(path);
    }
    out
}

#[test]
fn the_tuned_designs_lose_a_hand_lift_and_keep_it_when_caught_gently() {
    let dir = scratch("catch_lifts");
    let seed = repo_root().join("model/rigs/seed");
    for float_scenario in lifts(&dir) {
        // The same lift on the integer law: the scenario realises it.
        let integer_scenario = test_support::on_the_integer_law(&float_scenario, &dir);
        for (scenario, alone, caught) in [
            (&float_scenario, "gains-quiet.toml", "gains-quiet-catch.toml"),
            (&float_scenario, "gains-quiet-lqi.toml", "gains-quiet-lqi-catch.toml"),
            (&integer_scenario, "gains-quiet-lqi.toml", "gains-quiet-lqi-catch.toml"),
        ] {
            let s = scenario.to_str().unwrap();
            let out = twin(&["run", s, "--gains", seed.join(alone).to_str().unwrap(), "-q"]);
            assert_eq!(out.status.code(), Some(1), "{alone} on {s}: expected to lose the pendulum (max |θ| or the track end)");
            let summary = dir.join("caught.json");
            let out = twin(&["run", s, "--gains", seed.join(caught).to_str().unwrap(), "--json", summary.to_str().unwrap(), "-q"]);
            assert_eq!(out.status.code(), Some(0), "{caught} on {s}: {}", String::from_utf8_lossy(&out.stderr));
            let v = json(&summary);
            let (x, th) = (v["steady_rms_x_m"].as_f64().unwrap(), v["steady_rms_theta_rad"].as_f64().unwrap());
            assert!(x <= 0.01 && th <= COUNT_RAD, "{caught} on {s}: steady RMS x {x} m, θ {th} rad");
            assert!(v["max_abs_theta_rad"].as_f64().unwrap() < 0.1, "{caught} on {s}: the catch stays gentle");
        }
    }
}

#[test]
#[ignore = "long tier (.ci/long): 1000-run campaigns with taps, 35 s"]
fn the_caught_lqi_design_is_safe_and_quiet_across_a_campaign() {
    let dir = scratch("catch_campaign");
    for (name, tap) in [("no-tap", "0"), ("tap", "0.01")] {
        let path = dir.join(format!("{name}.json"));
        let out = twin(&[
            "validate", "--plant", "analytic", "--gains", "model/rigs/seed/gains-quiet-lqi-catch.toml", "--runs", "1000", "--duration", "20", "--tap", tap,
            "--json", path.to_str().unwrap(), "--out", dir.join(name).to_str().unwrap(),
        ]);
        assert_eq!(out.status.code(), Some(0), "{name}: {}", String::from_utf8_lossy(&out.stdout));
        let r = json(&path);
        assert_eq!(r["passed"].as_u64(), Some(1000), "{name}");
        let p95 = |m: &str| r["distributions"][m]["p95"].as_f64().unwrap();
        assert!(p95("steady_rms_x_m") <= 0.01, "{name}: p95 steady RMS x {}", p95("steady_rms_x_m"));
        if tap == "0" {
            assert!(p95("steady_rms_theta_rad") <= COUNT_RAD, "p95 steady RMS θ {}", p95("steady_rms_theta_rad"));
        }
    }
}

#[test]
fn twin_lqr_catch_gains_writes_the_shipped_files() {
    let dir = scratch("catch_lqr");
    // `--integer-law` checks the design folds and writes the same design:
    // the arithmetic is the build's or the run's to choose.
    let cases: [(&str, &[&str]); 3] = [
        ("gains-quiet-catch.toml", &["--q", "1,1,1000,10"]),
        ("gains-quiet-lqi-catch.toml", &["--q", "1,1,300,10", "--integral", "300", "--dead-band"]),
        ("gains-quiet-lqi-catch.toml", &["--q", "1,1,300,10", "--integral", "300", "--dead-band", "--integer-law"]),
    ];
    for (shipped, flags) in cases {
        let out_file = dir.join(shipped);
        let mut args = vec!["lqr", "--rig", "model/rigs/seed", "--method", "sampled", "--catch-gains", "model/rigs/seed/gains.toml", "--out", out_file.to_str().unwrap()];
        args.extend_from_slice(flags);
        let out = twin(&args);
        assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
        let (written, committed) = (gains_file(&out_file), gains_file(&repo_root().join("model/rigs/seed").join(shipped)));
        assert_eq!(written.k, committed.k, "{shipped}");
        assert_eq!(written.balance, committed.balance, "{shipped}");
        let catch = written.balance.catch.expect("a catch table");
        assert_eq!(catch.k, gains_file(&repo_root().join("model/rigs/seed/gains.toml")).k, "the builder's K");
        assert_eq!((catch.hold_s, catch.ramp_s), (1.0, 2.0));
    }
}

#[test]
fn catch_flags_that_cannot_hold_are_refused() {
    let dir = scratch("catch_refused");
    let out_file = dir.join("never.toml");
    let out = out_file.to_str().unwrap();
    let builder = "model/rigs/seed/gains.toml";
    let cases: [(&[&str], &str); 4] = [
        (&["--catch-hold", "1"], "--catch-gains"),
        (&["--catch-gains", builder, "--catch-hold", "0"], "--catch-hold"),
        (&["--catch-gains", "model/rigs/pendule-pi/gains.toml"], "--catch-gains model/rigs/pendule-pi/gains.toml"),
        (&["--catch-gains", "no/such/gains.toml"], "no/such/gains.toml"),
    ];
    for (flags, named) in cases {
        let mut args = vec!["lqr", "--rig", "model/rigs/seed", "--method", "sampled", "--out", out];
        args.extend_from_slice(flags);
        let o = twin(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{flags:?}: {err}");
        assert!(err.contains(named), "{flags:?}: {err}");
        assert!(!out_file.exists(), "{flags:?}: nothing is written");
    }
}

/// `twin validate` of `gains` (20 runs on the fast path): exit code, report.
fn validate(dir: &std::path::Path, name: &str, gains: &str) -> (Option<i32>, Value) {
    let path = dir.join(format!("{name}.json"));
    let out = twin(&["validate", "--plant", "analytic", "--runs", "20", "--gains", gains, "--json", path.to_str().unwrap(), "--out", dir.join(name).to_str().unwrap()]);
    (out.status.code(), json(&path))
}

#[test]
fn the_catchs_k_and_the_hand_overs_blends_are_judged_as_the_nominal_loop() {
    let dir = scratch("catch_margins");
    let (code, caught) = validate(&dir, "caught", "model/rigs/seed/gains-quiet-lqi-catch.toml");
    assert_eq!(code, Some(0), "{}", caught["verdict_reasons"]);
    let (_, builders) = validate(&dir, "builders", "model/rigs/seed/gains.toml");
    let blends = caught["catch_margins"].as_array().expect("the catch's loops");
    assert_eq!(blends.len(), 4);
    // Share 1 is the builder's loop: the same K, the same margins.
    assert_eq!(blends[0]["share"].as_f64(), Some(1.0));
    assert_eq!(blends[0]["k"], builders["k"]);
    assert_eq!(blends[0]["margins"], builders["margins"]);
    assert!(builders.get("catch_margins").is_none(), "no catch, no catch loops");
    // Every blend is stable, its phase margin between the two ends'.
    let pm = |m: &Value| m["phase_margin_deg"].as_f64().unwrap();
    let (catch_pm, own_pm) = (pm(&blends[0]["margins"]), pm(&caught["margins"]));
    for b in blends {
        assert_eq!(b["margins"]["stable"], Value::Bool(true), "{b}");
        let p = pm(&b["margins"]);
        assert!(p >= own_pm.min(catch_pm) - 1e-9 && p <= own_pm.max(catch_pm) + 1e-9, "share {}: {p}°", b["share"]);
    }

    // A catch whose K pushes the wrong way is refused on its loop alone.
    let text = std::fs::read_to_string(repo_root().join("model/rigs/seed/gains-quiet-lqi-catch.toml")).unwrap();
    let g = gains_file(&repo_root().join("model/rigs/seed/gains-quiet-lqi-catch.toml"));
    let k = g.balance.catch.unwrap().k;
    let line = text.lines().filter(|l| l.starts_with("k = [")).nth(1).expect("the catch's k");
    let flipped = format!("k = [{}]", k.map(|v| format!("{:?}", -v)).join(", "));
    let wrong = dir.join("wrong-catch.toml");
    std::fs::write(&wrong, text.replacen(line, &flipped, 1)).unwrap();
    assert_eq!(gains_file(&wrong).balance.catch.unwrap().k, k.map(|v| -v));
    let (code, r) = validate(&dir, "wrong", wrong.to_str().unwrap());
    assert_eq!(code, Some(1));
    let reasons: Vec<&str> = r["verdict_reasons"].as_array().unwrap().iter().filter_map(Value::as_str).collect();
    assert!(reasons.iter().any(|w| w.starts_with("the catch's loop at share 1 of its K is unstable")), "{reasons:?}");
}

#[test]
fn the_integer_law_runs_the_caught_lqi_design_through_the_start_up_as_the_float_law() {
    // One design, two realisations: the scenarios differ in the arithmetic only.
    let controller = |p: &str| twin::scenario::Scenario::load(&repo_root().join(p)).unwrap().controller;
    let (float, integer) = (controller("scenarios/startup-sequence-quiet.toml"), controller("scenarios/startup-sequence-quiet-integer.toml"));
    assert_eq!(integer.arithmetic, twin::scenario::ArithmeticKind::Integer);
    assert_eq!(twin::scenario::ControllerSpec { arithmetic: twin::scenario::ArithmeticKind::Float, ..integer }, float);
    let dir = scratch("catch_integer");
    let run = |scenario: &str| {
        let path = dir.join("summary.json");
        let out = twin(&["run", repo_root().join(scenario).to_str().unwrap(), "--json", path.to_str().unwrap(), "-q"]);
        assert_eq!(out.status.code(), Some(0), "{scenario}: {}", String::from_utf8_lossy(&out.stderr));
        let v = json(&path);
        let get = |k: &str| v[k].as_f64().unwrap();
        (get("steady_rms_x_m"), get("steady_rms_theta_rad"), get("max_abs_theta_rad"))
    };
    let (fx, fth, fmax) = run("scenarios/startup-sequence-quiet.toml");
    let (ix, ith, imax) = run("scenarios/startup-sequence-quiet-integer.toml");
    println!("caught LQI through the start-up: float x {:.3} mm θ {:.3} mrad, integer x {:.3} mm θ {:.3} mrad", fx * 1e3, fth * 1e3, ix * 1e3, ith * 1e3);
    assert!(ix <= 0.01 && ith <= COUNT_RAD, "integer law: steady RMS x {ix} m, θ {ith} rad");
    assert!((ix / fx - 1.0).abs() < 0.1 && (ith / fth - 1.0).abs() < 0.1, "integer {ix} m, {ith} rad vs float {fx} m, {fth} rad");
    assert!((imax - fmax).abs() < 0.01, "the catch's swing: integer {imax} rad vs float {fmax} rad");
}
