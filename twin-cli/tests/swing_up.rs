//! The swing-up in the twin (SIL): the seed's design swings up and
//! balances; its campaign is deterministic whatever the threads; a wrong
//! sign or a low energy target is caught by the scenarios and by validate;
//! bad swing-up tables are refused with their place.

use serde_json::Value;
use test_support::scratch;

fn twin(args: &[&str]) -> std::process::Output {
    test_support::run(env!("CARGO_BIN_EXE_twin"), args)
}

fn repo(path: &str) -> String {
    format!("{}/../{path}", env!("CARGO_MANIFEST_DIR"))
}

fn json(path: &std::path::Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The seed's gains-swingup.toml with one `[swing_up]` value replaced.
fn gains_with(dir: &std::path::Path, name: &str, key: &str, value: impl Fn(f64) -> f64) -> std::path::PathBuf {
    let text = std::fs::read_to_string(repo("model/rigs/seed/gains-swingup.toml")).unwrap();
    let mut found = false;
    let edited: Vec<String> = text
        .lines()
        .map(|l| match l.strip_prefix(&format!("{key} = ")) {
            Some(v) => {
                found = true;
                format!("{key} = {:?}", value(v.parse().unwrap()))
            }
            None => l.to_string(),
        })
        .collect();
    assert!(found, "{key} not in the gains file");
    let path = dir.join(name);
    std::fs::write(&path, edited.join("\n") + "\n").unwrap();
    path
}

#[test]
fn the_seed_swings_up_from_hanging_at_rest_and_balances() {
    let dir = scratch("swing_up_seed");
    let out_json = dir.join("run.json");
    let out = twin(&["run", &repo("scenarios/swing-up.toml"), "--quiet", "--json", out_json.to_str().unwrap()]);
    let s = json(&out_json);
    assert_eq!(out.status.code(), Some(0), "{s:#}");
    let caught = s["balancing_from_s"].as_f64().unwrap();
    println!("seed swing-up: caught at {caught:.3} s, track used {:.3} m", s["track_used_m"]);
    // The aim: under 10 s; balanced the 10 s after, inside the kill line.
    assert!(caught < 10.0, "{caught}");
    assert!(s["balanced_to_end_s"].as_f64().unwrap() >= 10.0);
    assert!(s["track_used_m"].as_f64().unwrap() < 0.3625);
    assert_eq!(s["killed"], Value::Bool(false));
    assert_eq!(s["catches"], 1);
}

fn validate(dir: &std::path::Path, name: &str, gains: &str, runs: &str, extra: &[&str]) -> (Option<i32>, Value) {
    let path = dir.join(format!("{name}.json"));
    let out_dir = dir.join(format!("{name}-out"));
    let mut args = vec!["validate", "--swing-up", "--gains", gains, "--runs", runs, "--seed", "3", "--json", path.to_str().unwrap(), "--out", out_dir.to_str().unwrap()];
    args.extend_from_slice(extra);
    let out = twin(&args);
    let mut v = json(&path);
    v.as_object_mut().unwrap().remove("wall_time_s");
    (out.status.code(), v)
}

#[test]
fn the_swing_up_campaign_is_the_same_whatever_the_threads() {
    let dir = scratch("swing_up_jobs");
    let gains = repo("model/rigs/seed/gains-swingup.toml");
    let (_, one) = validate(&dir, "j1", &gains, "16", &["--jobs", "1"]);
    let (_, two) = validate(&dir, "j2", &gains, "16", &["--jobs", "2"]);
    assert_eq!(one, two);
    let records = one["records"].as_array().unwrap();
    assert_eq!(records.len(), 16);
    // Every run is a swing-up: it starts hanging and reports its catch.
    assert!(records.iter().all(|r| r.get("track_used_m").is_some()));
    assert!(one["distributions"]["time_to_catch_s"]["count"].as_u64().unwrap() > 0);
    assert!(one["swing_up"].is_object());
}

/// The two mistakes a builder flashes by accident: the pumping's sign
/// flipped (a pendulum encoder wired the other way round does exactly
/// this), or the energy target 30 % short of upright. Both fail the
/// scenario and the campaign's verdict.
#[test]
fn a_flipped_energy_gain_or_a_low_target_is_caught_before_flashing() {
    let dir = scratch("swing_up_wrong");
    let flipped = gains_with(&dir, "flipped.toml", "energy_gain_m_s", |v| -v);
    let low = gains_with(&dir, "low.toml", "energy_target", |v| 0.7 * v);
    for (name, gains) in [("flipped", &flipped), ("low", &low)] {
        let run_json = dir.join(format!("{name}-run.json"));
        let out = twin(&["run", &repo("scenarios/swing-up.toml"), "--gains", gains.to_str().unwrap(), "--quiet", "--json", run_json.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(1), "{name}: the scenario must fail");
        let s = json(&run_json);
        assert!(s["balancing_from_s"].is_null() || s["killed"] == Value::Bool(true), "{name}: {s:#}");
        let (code, report) = validate(&dir, name, gains.to_str().unwrap(), "12", &[]);
        assert_eq!(code, Some(1), "{name}: validate must say NOT SAFE");
        assert_eq!(report["safe_to_flash"], Value::Bool(false));
        assert!(report["pass_rate"].as_f64().unwrap() < 0.5, "{name}: {}", report["pass_rate"]);
        println!("{name}: campaign pass rate {}", report["pass_rate"]);
    }
}

#[test]
fn bad_swing_up_tables_are_refused_with_their_place() {
    let dir = scratch("swing_up_bad");
    let zero = gains_with(&dir, "zero.toml", "energy_gain_m_s", |_| 0.0);
    let out = twin(&["run", &repo("scenarios/swing-up.toml"), "--gains", zero.to_str().unwrap(), "--quiet"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("zero.toml:") && err.contains("swing_up.energy_gain_m_s") && err.contains("non-zero"), "{err}");
    // Above the rig's duty cap: refused when mapped for the rig.
    let over = gains_with(&dir, "over.toml", "max_duty", |_| 200.0);
    let out = twin(&["run", &repo("scenarios/swing-up.toml"), "--gains", over.to_str().unwrap(), "--quiet"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("swing_up.max_duty") && err.contains("duty cap"), "{err}");
    // An unknown key in the table.
    let text = std::fs::read_to_string(repo("model/rigs/seed/gains-swingup.toml")).unwrap() + "pump_gain = 3.0\n";
    let typo = dir.join("typo.toml");
    std::fs::write(&typo, text).unwrap();
    let out = twin(&["run", &repo("scenarios/swing-up.toml"), "--gains", typo.to_str().unwrap(), "--quiet"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("typo.toml:") && err.contains("pump_gain"), "{err}");
    // Gains without a swing-up cannot swing up...
    let inline = dir.join("inline.toml");
    std::fs::write(&inline, "name = \"x\"\nduration_s = 1.0\n[initial]\ntheta_rad = 3.14\n[controller]\nkind = \"swing-up\"\nk = [1.0, 1.0, 1.0, 1.0]\n").unwrap();
    let out = twin(&["run", inline.to_str().unwrap(), "--quiet"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("[swing_up]"), "{}", String::from_utf8_lossy(&out.stderr));
    // ... but `--gains` without one keeps the scenario's swing-up and says so.
    let out = twin(&["run", &repo("scenarios/swing-up.toml"), "--gains", &repo("model/rigs/seed/gains.toml")]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("the swing-up's parameters from") && stdout.contains("gains-swingup.toml"), "{stdout}");
}
