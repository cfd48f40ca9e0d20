//! Golden test of the `replay` binary on a log the firmware wrote in simavr
//! (feature `pil`; `test_support::golden` says how golden tests work),
//! pinned by behaviour, not by the firmware's code layout. A change to the
//! firmware's code moves the instant the loop reads the encoders by a few
//! cycles, so an edge now and then lands on the other side of a sample and
//! the limit cycle takes another phase: the log's bytes and the trajectory
//! are not pinned. What is: exactly, how the replay reads the log (format,
//! segments, records, damage, notes) and that the replayed controller
//! computes every logged duty from the logged counts (no mismatch); within
//! 15 % the size of the errors of the twin and of the fit (the limit
//! cycle's size, which its phase does not change; twin/tests/pil.rs holds
//! PIL to SIL the same way).
#![cfg(feature = "pil")]

use serde_json::{Value, json};
use test_support::golden;

mod common;
use common::replay_digest;

/// How far an error's size may move from its figure at the bless.
const SIZE_TOLERANCE: f64 = 0.15;

/// The summary's trajectory-dependent figures, by name.
fn sizes(summary: &Value) -> Value {
    json!({
        "twin_rmse_x_m": summary["twin"]["rmse_x"],
        "twin_rmse_theta_rad": summary["twin"]["rmse_theta"],
        "twin_rmse_duty": summary["twin"]["duty"]["rmse"],
        "fit_rmse_x_m": summary["fit"]["rmse_x"],
    })
}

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
    let mut summary = v["summary"].clone();
    let now_sizes = sizes(&summary);
    for k in ["twin", "fit"] {
        summary.as_object_mut().unwrap().remove(k);
    }
    let reading = json!({ "exit": v["exit"], "summary": summary });
    let golden = golden::pinned("replay-closed-pil", &json!({ "reading": reading, "sizes": now_sizes }));
    let mut wrong = golden::diff(&golden["reading"], &reading, "reading");
    assert_eq!(reading["summary"]["controller_mismatches"], json!(0), "the replayed controller differs from the firmware");
    for (k, pinned) in golden["sizes"].as_object().unwrap() {
        let (p, n) = (pinned.as_f64().unwrap(), now_sizes[k].as_f64().unwrap());
        if (n / p - 1.0).abs() > SIZE_TOLERANCE {
            wrong.push(format!("sizes.{k}: pinned {p}, now {n} (more than {} % apart)", SIZE_TOLERANCE * 100.0));
        }
    }
    assert!(wrong.is_empty(), "the replay differs from tests/golden/replay-closed-pil.json:\n  {}", wrong.join("\n  "));
}
