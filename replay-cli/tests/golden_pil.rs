//! Golden test of the `replay` binary on a log the firmware wrote in simavr
//! (feature `pil`; `test_support::golden` says how golden tests work). The
//! replay is pinned, not the log's bytes: each record carries the step's
//! cycle count, which moves with every change to the firmware's code, while
//! what the replay reads (positions, duties, modes, times) is behaviour.
#![cfg(feature = "pil")]

use serde_json::json;
use test_support::golden;

mod common;
use common::replay_digest;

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
    golden::check("replay-closed-pil", &json!({ "replay": v }));
}
