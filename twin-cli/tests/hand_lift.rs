//! The catch from a hand, judged: `twin validate --hand-lift` (runs start
//! hanging still and zeroed, a drawn hand lifts the pendulum to the catch;
//! docs/validate.md) passes the builder's gains and the designs caught with
//! them, and refuses the quiet designs alone, which lose that catch
//! (docs/quiet-balance.md); `twin tune` judges it for every feasible
//! candidate.

use serde_json::Value;
use test_support::{repo_root, scratch};

fn twin(args: &[&str]) -> std::process::Output {
    test_support::run(env!("CARGO_BIN_EXE_twin"), args)
}

fn seed(file: &str) -> String {
    repo_root().join("model/rigs/seed").join(file).display().to_string()
}

/// `twin validate --hand-lift` of `gains` on the fast path: its exit code
/// and JSON report.
fn hand_lifts(dir: &std::path::Path, gains: &str, runs: u64) -> (Option<i32>, Value) {
    let name = gains.trim_end_matches(".toml");
    let json = dir.join(format!("{name}.json"));
    let out = twin(&[
        "validate", "--hand-lift", "--plant", "analytic", "--gains", &seed(gains), "--runs", &runs.to_string(),
        "--json", json.to_str().unwrap(), "--out", dir.join(name).to_str().unwrap(),
    ]);
    let text = std::fs::read_to_string(&json).unwrap_or_else(|_| panic!("{gains}: no report: {}", String::from_utf8_lossy(&out.stderr)));
    (out.status.code(), serde_json::from_str(&text).unwrap())
}

#[test]
fn the_builders_and_the_caught_designs_catch_every_hand_lift_and_the_quiet_designs_alone_do_not() {
    let dir = scratch("hand_lift_verdicts");
    for gains in ["gains.toml", "gains-quiet-catch.toml", "gains-quiet-lqi-catch.toml"] {
        let (code, r) = hand_lifts(&dir, gains, 200);
        assert_eq!(code, Some(0), "{gains}: {}", r["verdict_reasons"]);
        // 199 of 200 measured, the one lost at the track end, for all three.
        assert!(r["passed"].as_u64().unwrap() >= 198, "{gains}: {} of 200", r["passed"]);
        // Every run was a hand's lift, caught once, before the lift ended.
        assert!(r["limits"]["hand"].is_object());
        let catches = &r["distributions"]["catches"];
        assert_eq!((catches["min"].as_f64(), catches["max"].as_f64(), catches["count"].as_u64()), (Some(1.0), Some(1.0), Some(200)), "{gains}");
        let latest_lift_end_s = 1.0 + 3.0;
        assert!(r["distributions"]["time_to_catch_s"]["max"].as_f64().unwrap() <= latest_lift_end_s, "{gains}");
    }
    for gains in ["gains-quiet.toml", "gains-quiet-lqi.toml"] {
        let (code, r) = hand_lifts(&dir, gains, 200);
        assert_eq!(code, Some(1), "{gains}: the catch from a hand must be judged");
        assert_eq!(r["safe_to_flash"], Value::Bool(false));
        // 171 and 159 of 200 measured, most at the track end.
        let failed = r["failed"].as_u64().unwrap();
        assert!(failed >= 100, "{gains}: {failed} of 200 lifts lost");
    }
}

#[test]
fn a_lost_hand_lift_is_written_as_a_scenario_that_twin_run_replays() {
    let dir = scratch("hand_lift_failure");
    let (code, r) = hand_lifts(&dir, "gains-quiet.toml", 20);
    assert_eq!(code, Some(1));
    let first = r["records"].as_array().unwrap().iter().find(|x| x["pass"] == Value::Bool(false)).expect("a lost lift");
    let path = dir.join("gains-quiet").join(format!("failure-{:06}.toml", first["index"].as_u64().unwrap()));
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("kind = \"waiting-lift\"") && text.contains("[hand]"), "{text}");
    let summary = dir.join("replay.json");
    let out = twin(&["run", path.to_str().unwrap(), "--json", summary.to_str().unwrap(), "-q"]);
    assert_eq!(out.status.code(), Some(1), "the failure replays");
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert_eq!(v["max_abs_theta_rad"], first["max_abs_theta_rad"], "bit for bit");
    assert_eq!(v["max_abs_x_m"], first["max_abs_x_m"]);
}

#[test]
fn waiting_for_a_lift_without_a_hand_and_bad_hand_lift_flags_are_refused() {
    let dir = scratch("hand_lift_refused");
    let no_hand = dir.join("no-hand.toml");
    std::fs::write(&no_hand, "name = \"x\"\nduration_s = 5.0\n[initial]\ntheta_rad = 3.141592653589793\n[controller]\nkind = \"waiting-lift\"\n[sensors]\nkind = \"encoders\"\n").unwrap();
    let no_hand = no_hand.display().to_string();
    for (args, expect) in [
        (vec!["run", no_hand.as_str()], "expected a [hand] table"),
        (vec!["validate", "--hand-lift", "--swing-up"], "cannot be used with"),
        (vec!["validate", "--hand-lift", "--duration", "4"], "the latest release (4.2 s)"),
    ] {
        let out = twin(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(expect), "{args:?}: {err}");
    }
}

#[test]
#[ignore = "long tier (.ci/long): three full twin tunes with hand lifts, 112 s"]
fn twin_tune_refuses_every_design_that_loses_the_hand_and_with_the_builders_catch_finds_one_that_keeps_it() {
    let dir = scratch("hand_lift_tune");
    // Alone, every candidate of the grid loses hand lifts or lives at the
    // duty cap (measured: 4 to 88 of 100 lifts lost). The lifts are the
    // full search's (they depend on the seed, not on --runs).
    let alone = dir.join("alone.toml");
    let out = twin(&["tune", "--runs", "20", "--confirm", "20", "--out", alone.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("no candidate is feasible") && stdout.contains("hand lifts lost"), "{stdout}");
    assert!(!alone.exists(), "nothing written");

    let caught = dir.join("caught.toml");
    let out = twin(&["tune", "--runs", "50", "--confirm", "200", "--catch-gains", &seed("gains.toml"), "--out", caught.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    let line = stdout.lines().find(|l| l.trim_start().starts_with("hand lifts:")).expect("the check's hand lifts");
    let n: u64 = line.split_whitespace().nth(2).unwrap().parse().unwrap();
    assert!(n >= 99, "{line}");
    let text = std::fs::read_to_string(&caught).unwrap();
    let g = controllers::design::GainsFile::from_toml_str(&text, "caught.toml").unwrap();
    let builders = controllers::design::GainsFile::from_toml_str(&std::fs::read_to_string(seed("gains.toml")).unwrap(), "gains.toml").unwrap();
    assert_eq!(g.balance.catch.as_ref().map(|c| c.k), Some(builders.k), "caught with the builder's K");
    assert!(g.k[2] < 3.0 * builders.k[2], "a heavier weight on x than the builder's: K = {:?}", g.k);
    assert!(text.contains("hand lifts caught") && text.contains("SAFE TO FLASH"), "{text}");
}
