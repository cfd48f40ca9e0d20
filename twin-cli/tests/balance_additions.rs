//! Step 13's balancing additions, computed: integral action (LQI) and the
//! dead-band feed-forward in the shipped design
//! (model/rigs/seed/gains-quiet-lqi.toml, `twin tune --tap 0 --integral 300
//! --dead-band`), and the Kalman filter (`twin lqr --observer`), on the twin.

use serde_json::Value;
use test_support::scratch;

const COUNT_RAD: f64 = 2.0 * std::f64::consts::PI / 1024.0;
const LQI: &str = "model/rigs/seed/gains-quiet-lqi.toml";

fn twin(args: &[&str]) -> std::process::Output {
    test_support::run(env!("CARGO_BIN_EXE_twin"), args)
}

fn json(path: &std::path::Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn run_json(dir: &std::path::Path, name: &str, args: &[&str]) -> Value {
    let path = dir.join(format!("{name}.json"));
    let mut all = vec!["run", "scenarios/quiet-balance.toml", "--json", path.to_str().unwrap(), "-q"];
    all.extend_from_slice(args);
    let out = twin(&all);
    assert!(matches!(out.status.code(), Some(0 | 1)), "{name}: {}", String::from_utf8_lossy(&out.stderr));
    json(&path)
}

fn steady(v: &Value) -> (f64, f64) {
    (v["steady_rms_x_m"].as_f64().unwrap(), v["steady_rms_theta_rad"].as_f64().unwrap())
}

#[test]
fn the_integral_centres_the_cart_the_gains_alone_leave_off_centre() {
    let dir = scratch("balance_additions_lqi");
    let plain = run_json(&dir, "plain", &[]);
    let lqi = run_json(&dir, "lqi", &["--gains", LQI]);
    let (px, _) = steady(&plain);
    let (x, th) = steady(&lqi);
    assert!(x <= 0.01 && th <= COUNT_RAD, "LQI: steady RMS x {x} m, θ {th} rad");
    // The tuned gains alone sit ≈ 5 mm off centre (the dead band holds
    // them); the integral removes it.
    assert!(x < 0.5 * px, "LQI {x} m vs gains alone {px} m");
    // The summary names what the law adds.
    assert_eq!(lqi["gains"]["balance"], serde_json::json!(["integral", "dead_band"]));
    assert_eq!(plain["gains"]["balance"], serde_json::json!([]));
    let fx = lqi["final_x_m"].as_f64().unwrap();
    assert!(fx.abs() < 0.003, "final x {fx}");
}

#[test]
#[ignore = "long tier (.ci/long): a full twin tune, 82 s"]
fn twin_tune_with_the_additions_writes_the_committed_design() {
    let dir = scratch("balance_additions_tune");
    let out_file = dir.join("gains.toml");
    // Chosen before the catch from a hand was judged (it loses that catch,
    // twin/tests/hand_lift.rs): the search that chose it leaves it out.
    let out = twin(&["tune", "--tap", "0", "--hand-lifts", "0", "--integral", "300", "--dead-band", "--out", out_file.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    let read = |p: &std::path::Path| controllers::design::GainsFile::from_toml_str(&std::fs::read_to_string(p).unwrap(), "gains").unwrap();
    let (written, committed) = (read(&out_file), read(&test_support::repo_root().join(LQI)));
    assert_eq!(written.k, committed.k, "{LQI} is what `twin tune` writes");
    assert_eq!(written.balance.integral, committed.balance.integral);
    assert_eq!(written.balance.dead_band, committed.balance.dead_band);
    assert!(written.balance.integral.is_some() && written.balance.dead_band.is_some() && written.balance.observer.is_none());
    let text = std::fs::read_to_string(&out_file).unwrap();
    assert!(text.contains("--tap 0 --hand-lifts 0 --integral 300 --dead-band"), "the header says how: {text}");
}

fn campaign(dir: &std::path::Path, name: &str, gains: &str, extra: &[&str]) -> Value {
    let path = dir.join(format!("{name}.json"));
    let mut args = vec!["validate", "--plant", "analytic", "--gains", gains, "--runs", "1000", "--duration", "20", "--json", path.to_str().unwrap()];
    args.extend_from_slice(extra);
    let out = twin(&args);
    assert_eq!(out.status.code(), Some(0), "{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    json(&path)
}

fn p95(r: &Value, m: &str) -> f64 {
    r["distributions"][m]["p95"].as_f64().unwrap()
}

#[test]
#[ignore = "long tier (.ci/long): 1000-run campaigns, 22 s"]
fn across_a_1000_run_campaign_the_lqi_design_meets_the_targets_and_is_safe_with_taps() {
    let dir = scratch("balance_additions_campaign");
    let quiet = campaign(&dir, "no-tap", LQI, &["--tap", "0"]);
    assert_eq!(quiet["passed"].as_u64(), Some(1000));
    let (x, th) = (p95(&quiet, "steady_rms_x_m"), p95(&quiet, "steady_rms_theta_rad"));
    assert!(x <= 0.01 && th <= COUNT_RAD, "p95 steady RMS x {x} m, θ {th} rad");
    // The campaign carries the file's integral and dead band to every run:
    // the gains alone (the same K without them) are worse in x.
    assert!(quiet["balance"]["integral"]["k_i"].as_f64().is_some(), "the report names the additions");
    // With the default tap the design is still safe to flash, x within 1 cm.
    let tapped = campaign(&dir, "tap", LQI, &[]);
    assert_eq!(tapped["safe_to_flash"].as_bool(), Some(true));
    assert!(p95(&tapped, "steady_rms_x_m") <= 0.01);
}

#[test]
fn the_kalman_filter_quietens_the_velocity_estimates() {
    let dir = scratch("balance_additions_observer");
    let gains = dir.join("observer.toml");
    let out = twin(&["lqr", "--method", "sampled", "--q", "1,1,1000,10", "--observer", "--out", gains.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("steady-state Kalman filter") && stdout.contains("latency 0.0009 s"), "{stdout}");
    let plain = run_json(&dir, "plain", &[]);
    let filtered = run_json(&dir, "filtered", &["--gains", gains.to_str().unwrap()]);
    let q = |v: &Value, s: &str, f: &str| v["estimate_quality"][s][f].as_f64().unwrap();
    // The filter's θ̇: a fraction of the backward difference's noise and lag.
    assert!(q(&filtered, "theta_dot", "noise_rms") < 0.5 * q(&plain, "theta_dot", "noise_rms"));
    assert!(q(&filtered, "theta_dot", "lag_s") < 0.5 * q(&plain, "theta_dot", "lag_s"));
    // and a quieter pendulum.
    assert!(steady(&filtered).1 < steady(&plain).1);
    // The run sampled as early as the filter was designed for.
    assert!((filtered["latency_s"].as_f64().unwrap() - 0.0009).abs() < 1e-9);
    assert!((plain["latency_s"].as_f64().unwrap() - 0.0005).abs() < 1e-9);
}

#[test]
fn bad_additions_are_refused_with_the_file_and_key() {
    let dir = scratch("balance_additions_bad");
    // The integral needs the sampled design; the noise flags need --observer.
    for (args, expect) in [
        (vec!["lqr", "--integral", "300"], "sampled"),
        (vec!["lqr", "--method", "sampled", "--force-noise", "0.1"], "--observer"),
        (vec!["lqr", "--method", "sampled", "--integral=-3"], "> 0"),
    ] {
        let out = twin(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", String::from_utf8_lossy(&out.stdout));
        assert!(String::from_utf8_lossy(&out.stderr).contains(expect), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    }
    // A filter designed for one rig and edited: refused when used.
    let gains = dir.join("stale.toml");
    let out = twin(&["lqr", "--method", "sampled", "--q", "1,1,1000,10", "--observer", "--out", gains.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0));
    let text = std::fs::read_to_string(&gains).unwrap();
    let edited: String = text.lines().map(|l| if l.starts_with("force_sd_n = ") { "force_sd_n = 0.5\n".to_string() } else { format!("{l}\n") }).collect();
    std::fs::write(&gains, edited).unwrap();
    let out = twin(&["run", "scenarios/quiet-balance.toml", "--gains", gains.to_str().unwrap(), "-q"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("stale.toml") && err.contains("balance.observer.correction differs"), "{err}");
}
