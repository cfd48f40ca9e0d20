//! Golden test of the `twin` binary on the firmware in simavr (feature
//! `pil`; `test_support::golden` says how golden tests work): a balance run
//! on balance.elf and the start-up sequence on startup.elf.
#![cfg(feature = "pil")]

use serde_json::json;
use test_support::golden;

mod common;
use common::run_digest;

#[test]
fn two_runs_on_the_firmware_in_simavr_are_as_pinned() {
    let test = "two_runs_on_the_firmware_in_simavr_are_as_pinned";
    let (Some(balance), Some(startup)) = (test_support::pil_elf_or_skip(test, "balance"), test_support::pil_elf_or_skip(test, "startup")) else { return };
    let (balance, startup) = (balance.to_str().unwrap().to_string(), startup.to_str().unwrap().to_string());
    let dir = test_support::scratch("pil");
    let a = run_digest("scenarios/balance-5deg.toml", &["--firmware", &balance], &dir);
    let b = run_digest("scenarios/startup-sequence.toml", &["--firmware", &startup], &dir);
    golden::check("pil-runs", &json!({ "balance-5deg": a, "startup-sequence": b }));
}
