//! Step 13's quieter balance, checked by computing it: the tuned gains
//! (model/rigs/seed/gains-quiet.toml, `twin tune`) hold the cart within
//! 1 cm RMS and the pendulum within one count RMS once settled — in the
//! default start and across a 1000-run campaign — where the builder's
//! gains limit-cycle at ≈ 5 cm; and `twin tune` writes that file.

use serde_json::Value;
use test_support::scratch;

const COUNT_RAD: f64 = 2.0 * std::f64::consts::PI / 1024.0;

fn twin(args: &[&str]) -> std::process::Output {
    test_support::run(env!("CARGO_BIN_EXE_twin"), args)
}

fn json(path: &std::path::Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The gains file at `path` (absolute, or from the repository's root).
fn gains_file(path: impl AsRef<std::path::Path>) -> controllers::design::GainsFile {
    let path = test_support::repo_root().join(path);
    controllers::design::GainsFile::from_toml_str(&std::fs::read_to_string(&path).unwrap(), &path.display().to_string()).unwrap()
}

fn steady(summary: &Value) -> (f64, f64) {
    (summary["steady_rms_x_m"].as_f64().unwrap(), summary["steady_rms_theta_rad"].as_f64().unwrap())
}

#[test]
fn the_tuned_gains_are_quiet_where_the_builders_limit_cycle() {
    let dir = scratch("quiet_balance_scenario");
    let tuned = dir.join("tuned.json");
    let out = twin(&["run", "scenarios/quiet-balance.toml", "--json", tuned.to_str().unwrap(), "-q"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let (x, th) = steady(&json(&tuned));
    assert!(x <= 0.01 && th <= COUNT_RAD, "tuned: steady RMS x {x} m, θ {th} rad");
    // The same run with the builder's gains: the limit cycle users complain of.
    let builder = dir.join("builder.json");
    let out = twin(&["run", "scenarios/quiet-balance.toml", "--gains", "model/rigs/seed/gains.toml", "--json", builder.to_str().unwrap(), "-q"]);
    assert_eq!(out.status.code(), Some(1), "the builder's gains fail the quiet criteria");
    let (bx, _) = steady(&json(&builder));
    assert!(bx > 0.04, "builder: steady RMS x {bx} m");
}

#[test]
fn the_velocity_estimates_lag_as_the_backward_difference_predicts() {
    let dir = scratch("quiet_balance_estimates");
    let path = dir.join("run.json");
    let out = twin(&["run", "scenarios/quiet-balance.toml", "--json", path.to_str().unwrap(), "-q"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let q = &json(&path)["estimate_quality"];
    // Ten samples 2 ms apart: the difference's centre is 9 ms back; the
    // sample is 0.5 ms before the boundary and held for a period (1 ms on
    // average): ≈ 10.5 ms, within a physics step either way.
    for v in ["theta_dot", "x_dot"] {
        let lag = q[v]["lag_s"].as_f64().unwrap();
        assert!((0.009..=0.012).contains(&lag), "{v} lag {lag} s");
        assert!(q[v]["noise_rms"].as_f64().unwrap() > 0.0);
    }
    assert!((q["window_s"].as_f64().unwrap() - 15.0).abs() < 0.01);
}

fn campaign_p95(dir: &std::path::Path, name: &str, extra: &[&str]) -> (f64, f64, Value) {
    let path = dir.join(format!("{name}.json"));
    let out_dir = dir.join(name);
    let mut args = vec!["validate", "--plant", "analytic", "--gains", "model/rigs/seed/gains-quiet.toml", "--runs", "1000", "--duration", "20", "--json", path.to_str().unwrap(), "--out", out_dir.to_str().unwrap()];
    args.extend_from_slice(extra);
    let out = twin(&args);
    assert_eq!(out.status.code(), Some(0), "{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    let r = json(&path);
    let p95 = |m: &str| r["distributions"][m]["p95"].as_f64().unwrap();
    (p95("steady_rms_x_m"), p95("steady_rms_theta_rad"), r)
}

#[test]
#[ignore = "long tier (.ci/long): a 1000-run campaign, 21 s"]
fn across_a_1000_run_campaign_the_p95_steady_rms_meets_the_targets() {
    let dir = scratch("quiet_balance_campaign");
    // Over the rig's tolerances, encoder jitter and loop timing, no tap.
    let (x, th, r) = campaign_p95(&dir, "no-tap", &["--tap", "0"]);
    assert_eq!(r["passed"].as_u64(), Some(1000));
    assert!(x <= 0.01 && th <= COUNT_RAD, "p95 steady RMS x {x} m, θ {th} rad");
    // With the default tap (up to 0.01 N·s between 2 and 8 s), x still
    // within 1 cm; θ's p95 then carries the tap's recovery (docs/quiet-balance.md).
    let (x, th, _) = campaign_p95(&dir, "tap", &[]);
    assert!(x <= 0.01, "p95 steady RMS x with taps {x} m");
    assert!(th < 0.015, "p95 steady RMS θ with taps {th} rad");
}

#[test]
#[ignore = "long tier (.ci/long): a full twin tune, 77 s"]
fn twin_tune_writes_the_committed_tuned_gains() {
    let dir = scratch("quiet_balance_tune");
    // Onto a copy of the swing-up design: its [swing_up] table is kept.
    let out_file = dir.join("gains.toml");
    std::fs::copy(test_support::repo_root().join("model/rigs/seed/gains-swingup.toml"), &out_file).unwrap();
    // Chosen before the catch from a hand was judged: it loses that catch
    // (twin/tests/hand_lift.rs), so the search that chose it leaves it out.
    let out = twin(&["tune", "--hand-lifts", "0", "--out", out_file.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("chosen: Q = diag(") && stdout.contains("SAFE TO FLASH"), "{stdout}");
    let (written, committed) = (gains_file(&out_file), gains_file("model/rigs/seed/gains-quiet.toml"));
    assert_eq!(written.k, committed.k, "model/rigs/seed/gains-quiet.toml is what `twin tune` writes");
    assert!(written.designed_with.starts_with("twin tune"));
    assert!(written.swing_up.is_some(), "the swing-up already in the file is kept");
}

#[test]
fn twin_lqr_out_keeps_the_files_swing_up() {
    let dir = scratch("quiet_balance_lqr_keeps");
    let file = dir.join("gains.toml");
    std::fs::copy(test_support::repo_root().join("model/rigs/seed/gains-swingup.toml"), &file).unwrap();
    let out = twin(&["lqr", "--method", "sampled", "--q", "1,1,300,1", "--out", file.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let (g, before) = (gains_file(&file), gains_file("model/rigs/seed/gains-swingup.toml"));
    assert_ne!(g.k, before.k, "the new design's K");
    assert_eq!(g.swing_up, before.swing_up, "the swing-up kept as it was");
}

#[test]
fn bad_tune_arguments_are_refused() {
    for (args, expect) in [(vec!["tune", "--runs", "0"], "at least one run"), (vec!["tune", "--duration", "4"], "--duration 4")] {
        let out = twin(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(String::from_utf8_lossy(&out.stderr).contains(expect), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    }
}

#[test]
fn the_integer_law_balances_the_tuned_design_as_quietly_as_the_float_law() {
    let root = test_support::repo_root();
    // One design, two realisations: the scenarios differ in the arithmetic only.
    let controller = |p: &str| twin::scenario::Scenario::load(&root.join(p)).unwrap().controller;
    let integer = controller("scenarios/quiet-balance-integer.toml");
    assert_eq!(integer.arithmetic, twin::scenario::ArithmeticKind::Integer);
    assert_eq!(twin::scenario::ControllerSpec { arithmetic: twin::scenario::ArithmeticKind::Float, ..integer }, controller("scenarios/quiet-balance.toml"));

    let dir = scratch("quiet_balance_integer");
    let run = |scenario: &str, extra: &[&str], name: &str| {
        let path = dir.join(format!("{name}.json"));
        let mut args = vec!["run", scenario, "--json", path.to_str().unwrap(), "-q"];
        args.extend_from_slice(extra);
        let out = twin(&args);
        assert_eq!(out.status.code(), Some(0), "{name}: {}", String::from_utf8_lossy(&out.stderr));
        json(&path)
    };
    let (fx, fth) = steady(&run("scenarios/quiet-balance.toml", &[], "float"));
    let (ix, ith) = steady(&run("scenarios/quiet-balance-integer.toml", &[], "integer"));
    assert!(ix <= 0.01 && ith <= COUNT_RAD, "integer law: steady RMS x {ix} m, θ {ith} rad");
    assert!((ix / fx - 1.0).abs() < 0.1 && (ith / fth - 1.0).abs() < 0.1, "integer {ix} m, {ith} rad vs float {fx} m, {fth} rad");
    // Through the start-up (homing moves the cart's zero to the switch,
    // the lift the pendulum's): the law re-centres and balances. With the
    // builder's K, whose float law passes this scenario (the tuned K does
    // not, in either arithmetic: the catch from the hand's lift runs it
    // into the track's end).
    let float_startup = run("scenarios/startup-sequence.toml", &[], "startup-float");
    let startup_integer = test_support::on_the_integer_law(&root.join("scenarios/startup-sequence.toml"), &dir);
    let s = run(startup_integer.to_str().unwrap(), &[], "startup-integer");
    assert_eq!(s["pass"].as_bool(), Some(true), "{s}");
    assert_eq!(s["balancing_from_s"], float_startup["balancing_from_s"], "the same start-up, caught at the same instant");
    let (sx, fx) = (s["steady_rms_x_m"].as_f64().unwrap(), float_startup["steady_rms_x_m"].as_f64().unwrap());
    assert!((sx / fx - 1.0).abs() < 0.1, "builder's limit cycle after the start-up: integer {sx} m, float {fx} m");
}

#[test]
fn the_integer_law_runs_the_lqi_design_as_quietly_as_the_float_law() {
    let shipped = gains_file("model/rigs/seed/gains-quiet-lqi.toml");
    assert!(shipped.balance.integral.is_some() && shipped.balance.dead_band.is_some());
    let root = test_support::repo_root();
    let controller = |p: &str| twin::scenario::Scenario::load(&root.join(p)).unwrap().controller;
    let integer = controller("scenarios/quiet-balance-lqi-integer.toml");
    assert_eq!(integer.arithmetic, twin::scenario::ArithmeticKind::Integer);
    assert_eq!(twin::scenario::ControllerSpec { arithmetic: twin::scenario::ArithmeticKind::Float, ..integer }, controller("scenarios/quiet-balance-lqi.toml"));
    let dir = scratch("quiet_balance_lqi_integer");
    let run = |scenario: &str, name: &str| {
        let path = dir.join(format!("{name}.json"));
        let out = twin(&["run", scenario, "--json", path.to_str().unwrap(), "-q"]);
        assert_eq!(out.status.code(), Some(0), "{name}: {}", String::from_utf8_lossy(&out.stderr));
        json(&path)
    };
    let (fx, fth) = steady(&run("scenarios/quiet-balance-lqi.toml", "float"));
    let (ix, ith) = steady(&run("scenarios/quiet-balance-lqi-integer.toml", "integer"));
    println!("LQI design: float steady RMS x {:.3} mm, θ {:.3} mrad; integer {:.3} mm, {:.3} mrad", fx * 1e3, fth * 1e3, ix * 1e3, ith * 1e3);
    assert!(ix <= 0.01 && ith <= COUNT_RAD, "integer law: steady RMS x {ix} m, θ {ith} rad");
    assert!((ix / fx - 1.0).abs() < 0.1 && (ith / fth - 1.0).abs() < 0.1, "integer {ix} m, {ith} rad vs float {fx} m, {fth} rad");
    // twin lqr designs it again: the same K, integral and feed-forward.
    let file = dir.join("gains.toml");
    let out = twin(&["lqr", "--method", "sampled", "--q", "1,1,300,10", "--integral", "300", "--dead-band", "--integer-law", "--out", file.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let written = gains_file(&file);
    assert_eq!((written.k, &written.balance), (shipped.k, &shipped.balance), "twin lqr --integer-law --integral 300 --dead-band");
}

#[test]
fn twin_lqr_integer_law_writes_the_design_it_checked_and_refuses_what_it_cannot_hold() {
    let dir = scratch("quiet_balance_lqr_integer");
    let file = dir.join("gains.toml");
    let out = twin(&["lqr", "--method", "sampled", "--q", "1,1,1000,10", "--integer-law", "--out", file.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let (written, shipped) = (gains_file(&file), gains_file("model/rigs/seed/gains-quiet.toml"));
    assert_eq!(written.k, shipped.k, "twin tune's Q, designed again by twin lqr");
    assert_eq!(written.balance, shipped.balance, "the arithmetic is not the file's");
    // It runs on the integer law as the shipped design does.
    let summary = dir.join("run.json");
    let out = twin(&["run", "scenarios/quiet-balance-integer.toml", "--gains", file.to_str().unwrap(), "--json", summary.to_str().unwrap(), "-q"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    // Refused: with the Kalman filter, without a sampled period, with gains too
    // large for i32 on this rig; nothing written.
    for (args, expect) in [
        (vec!["lqr", "--method", "sampled", "--integer-law", "--observer"], "cannot be used with"),
        (vec!["lqr", "--method", "continuous", "--integer-law"], "--integer-law are for a sampled design"),
        (vec!["lqr", "--method", "sampled", "--q", "1e9,1,1,1", "--r", "1e-6", "--integer-law"], "too large for the integer law"),
    ] {
        let refused = dir.join("refused.toml");
        let mut a = args.clone();
        a.extend_from_slice(&["--out", refused.to_str().unwrap()]);
        let out = twin(&a);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(expect), "{args:?}: {stderr}");
        assert!(!refused.exists(), "{args:?} wrote {}", refused.display());
    }
}
