//! Golden tests of the `replay` binary (tests/golden/golden.rs says how they
//! work): an open-loop replay of a seed step test and (feature `pil`) a
//! closed-loop replay of a log the firmware wrote in simavr.

use test_support::golden;

use serde_json::{Value, json};

const REPLAY: &str = env!("CARGO_BIN_EXE_replay");

fn replay_digest(args: &[&str], dir: &std::path::Path) -> Value {
    let csv = dir.join("replay.csv");
    let json = dir.join("replay.json");
    let mut all: Vec<&str> = args.to_vec();
    all.extend_from_slice(&["--quiet", "--csv", csv.to_str().unwrap(), "--json", json.to_str().unwrap()]);
    let (code, _, stderr) = golden::run(REPLAY, &all);
    assert!(code == 0 || code == 1, "replay {args:?}: exit {code}: {stderr}");
    json!({ "exit": code, "csv": golden::file_digest(&csv), "summary": golden::read_json(&json) })
}

#[test]
fn an_open_loop_replay_of_a_step_test_is_as_pinned() {
    if test_support::shared_or_skip("an_open_loop_replay_of_a_step_test_is_as_pinned").is_none() {
        return;
    }
    let dir = test_support::scratch("replay-open");
    // Paths relative to the repository (the binary runs there): the report
    // names its source, and a clone may sit anywhere.
    let file = "../shared/data/seed-step-tests/l40.csv";
    let v = replay_digest(&["run", file, "--format", "csv", "--columns", "index,time_us,pulley_angle_rad", "--duty", "40"], &dir);
    golden::check("replay-open-l40", &v);
}

#[cfg(feature = "pil")]
#[test]
fn a_closed_loop_replay_of_a_firmware_log_is_as_pinned() {
    let Some(balance) = test_support::pil_elf_or_skip("a_closed_loop_replay_of_a_firmware_log_is_as_pinned", "balance") else { return };
    let dir = test_support::scratch("replay-closed");
    let log = dir.join("balance.log");
    // The log: the firmware balancing from 5° in simavr, its UART from reset.
    let path = test_support::repo_root().join("scenarios/balance-5deg.toml");
    let sc = twin::scenario::Scenario::load(&path).unwrap();
    let setup = twin::sim::SimSetup::prepare(&sc, &path, &model::Rig::seed(), None).unwrap();
    let setup = setup.with_firmware(&test_support::repo_root().join(&balance)).unwrap().with_uart_log(&log);
    twin::sim::run(&setup, &mut []).unwrap();
    let v = replay_digest(&["run", "target/test-scratch/replay-closed/balance.log"], &dir);
    golden::check("replay-closed-pil", &json!({ "log": golden::file_digest(&log), "replay": v }));
}
