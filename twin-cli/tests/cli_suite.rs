//! `twin suite` end to end: the shipped suite passes with the seed's gains,
//! and a deliberately broken gains file fails it with a readable table.

use test_support::{repo_root, scratch};

fn twin(args: &[&str]) -> std::process::Output {
    test_support::run(env!("CARGO_BIN_EXE_twin"), args)
}

#[test]
fn the_suite_passes_and_writes_junit() {
    let dir = scratch("cli_suite_pass");
    let junit = dir.join("junit.xml");
    let out = twin(&["suite", "scenarios", "--junit", junit.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    let n = std::fs::read_dir(repo_root().join("scenarios")).unwrap().filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "toml")).count();
    assert!(stdout.contains(&format!("{n} passed, 0 failed; {n} of {n} as expected")), "{stdout}");
    let xml = std::fs::read_to_string(&junit).unwrap();
    assert!(xml.contains(&format!("tests=\"{n}\" failures=\"0\" errors=\"0\"")), "{xml}");
    assert_eq!(xml.matches("<testcase ").count(), n);
}

#[test]
fn gains_with_the_wrong_sign_fail_the_suite_with_a_readable_table() {
    let dir = scratch("cli_suite_broken_gains");
    let good = dir.join("good.toml");
    let out = twin(&["lqr", "--method", "sampled", "--out", good.to_str().unwrap()]);
    assert!(out.status.success());
    // Flip the sign of K: positive feedback on the angle.
    let text = std::fs::read_to_string(&good).unwrap();
    let g = controllers::design::GainsFile::from_toml_str(&text, "good.toml").unwrap();
    let bad = controllers::design::GainsFile { k: g.k.map(|v| -v), ..g };
    let bad_path = dir.join("wrong-sign.toml");
    std::fs::write(&bad_path, bad.to_toml_string().unwrap()).unwrap();

    let junit = dir.join("junit.xml");
    let out = twin(&["suite", "scenarios", "--gains", bad_path.to_str().unwrap(), "--junit", junit.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    // The balancing scenarios fail, each with the criterion that broke.
    let row = stdout.lines().find(|l| l.starts_with("balance-5deg")).expect("a row per scenario");
    assert!(row.contains("FAIL") && row.contains("angle"), "{row}");
    assert!(stdout.contains("✗ must_not_be_killed"), "{stdout}");
    assert!(stdout.contains(" failed"), "{stdout}");
    let xml = std::fs::read_to_string(&junit).unwrap();
    assert!(xml.contains("<failure message=\"not as expected: failed (must_not_be_killed"), "{xml}");
}

#[test]
fn an_unreadable_scenario_is_an_error_row_and_exit_code_2() {
    let dir = scratch("cli_suite_bad_file");
    std::fs::copy(repo_root().join("scenarios/balance-5deg.toml"), dir.join("ok.toml")).unwrap();
    std::fs::write(dir.join("broken.toml"), "name = \"x\"\nduration_s = \"ten\"\n").unwrap();
    let out = twin(&["suite", dir.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(2), "{stdout}");
    assert!(stdout.contains("ERROR") && stdout.contains("broken.toml:2:"), "{stdout}");
    assert!(stdout.contains("1 passed, 1 failed"), "{stdout}");
}

/// A scenario is held to what it states: one that fails as it says it will
/// leaves the suite green, and one that passes where it says it fails, or
/// is killed otherwise than it says, fails the suite (exit 1) by name.
#[test]
fn the_suite_holds_each_scenario_to_its_expect() {
    let dir = scratch("cli_suite_expect");
    let base = std::fs::read_to_string(repo_root().join("scenarios/balance-5deg.toml")).unwrap();
    let body = base.split("\n[expect]").next().unwrap().to_string();
    assert_ne!(body, base, "balance-5deg.toml states its [expect]");
    // A criterion it cannot meet, and it says so.
    let failing = body.replace("[criteria]", "[criteria]\nmax_abs_force_n = 0.01");
    assert_ne!(failing, body);
    std::fs::write(dir.join("fails-as-stated.toml"), format!("{failing}\n[expect]\nverdict = \"fail\"\nkilled = \"none\"\n")).unwrap();
    let out = twin(&["suite", dir.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}");
    assert!(stdout.contains("0 passed, 1 failed; 1 of 1 as expected"), "{stdout}");

    std::fs::write(dir.join("passes-but-says-fail.toml"), format!("{body}\n[expect]\nverdict = \"fail\"\nkilled = \"none\"\n")).unwrap();
    std::fs::write(dir.join("not-killed-but-says-so.toml"), format!("{body}\n[expect]\nverdict = \"pass\"\nkilled = \"angle\"\n")).unwrap();
    let out = twin(&["suite", dir.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("1 of 3 as expected"), "{stdout}");
    assert!(stdout.contains("NOT AS EXPECTED passes-but-says-fail: passed, expected to fail"), "{stdout}");
    assert!(stdout.contains("NOT AS EXPECTED not-killed-but-says-so: killed: none, expected angle"), "{stdout}");
}
