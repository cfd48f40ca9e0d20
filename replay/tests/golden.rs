//! Golden tests of the `replay` binary (tests/golden/golden.rs says how they
//! work): an open-loop replay of a seed step test and (feature `pil`) a
//! closed-loop replay of a log the firmware wrote in simavr.

#[path = "../../tests/golden/golden.rs"]
mod golden;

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
    let Some(shared) = golden::shared_or_skip("an_open_loop_replay_of_a_step_test_is_as_pinned") else { return };
    let dir = golden::scratch("replay-open");
    let file = shared.join("data/seed-step-tests/l40.csv");
    let v = replay_digest(&["run", file.to_str().unwrap(), "--format", "csv", "--columns", "index,time_us,pulley_angle_rad", "--duty", "40"], &dir);
    golden::check("replay-open-l40", &v);
}

#[cfg(feature = "pil")]
#[test]
fn a_closed_loop_replay_of_a_firmware_log_is_as_pinned() {
    let Some(balance) = golden::pil_elf_or_skip("balance") else { return };
    let dir = golden::scratch("replay-closed");
    let log = dir.join("balance.log");
    // The log: the firmware balancing from 5° in simavr, its UART from reset.
    let path = golden::repo().join("scenarios/balance-5deg.toml");
    let sc = twin::scenario::Scenario::load(&path).unwrap();
    let setup = twin::sim::SimSetup::prepare(&sc, &path, &model::Rig::seed(), None).unwrap();
    let setup = setup.with_firmware(&golden::repo().join(&balance)).unwrap().with_uart_log(&log);
    twin::sim::run(&setup, &mut []).unwrap();
    let v = replay_digest(&["run", log.to_str().unwrap()], &dir);
    golden::check("replay-closed-pil", &json!({ "log": golden::file_digest(&log), "replay": v }));
}
