//! Golden test of the `twin` binary on the firmware in simavr (feature
//! `pil`): a balance run on balance.elf and the start-up sequence on
//! startup.elf, pinned by what they do, not by how the firmware's code is
//! laid out, so a firmware change that keeps its behaviour passes unchanged
//! (docs/pil.md, "Goldens"):
//!
//! - exactly: the verdict and kill (each scenario's `[expect]` too), the
//!   events in order, the catches, the records the firmware sent and what
//!   the simulator counted wrong (missed deadlines, edges, PWM periods,
//!   damaged or missing records: none), the header's facts;
//! - within a tolerance: the events' times (one control period), and the
//!   trajectory against SIL on the same scenario (the twin's PIL tolerance,
//!   `twin::agreement`);
//! - as bounds: the step's cycles (the longest within the firmware's
//!   deadline, the mean within the pinned budget: the figure at the bless
//!   plus 10 %), RAM never touched at least 512 B.
//!
//! Exact cycle counts and the simavr log's bytes are not pinned: they move
//! with every change to the firmware's code.
#![cfg(feature = "pil")]

use serde_json::{Value, json};
use test_support::golden;

mod common;
use common::run_digest;

/// The mean step may grow this much over its figure at the bless before
/// the golden fails (a code move costs or saves a few per cent).
const MEAN_HEADROOM: f64 = 1.10;
/// RAM a firmware must leave untouched (docs/firmware.md).
const RAM_FLOOR_BYTES: u64 = 512;

/// What a run does, to pin exactly.
fn behaviour(summary: &Value, exit: &Value) -> Value {
    let p = &summary["pil"];
    let pick = |keys: &[&str]| keys.iter().map(|k| (k.to_string(), p[*k].clone())).collect::<serde_json::Map<_, _>>();
    json!({
        "exit": exit,
        "pass": summary["pass"],
        "kill_reason": summary["kill_reason"],
        "catches": summary["catches"],
        "events": summary["events"].as_array().unwrap().iter().map(|e| e["text"].clone()).collect::<Vec<_>>(),
        "pil": pick(&[
            "firmware", "start_mode", "gains_hash", "period_us", "latency_us", "records", "dropped_records", "missing_records",
            "damaged_lines", "missed_deadlines", "missed_encoder_edges", "pwm_periods_off", "sample_jitter_max_us",
        ]),
    })
}

/// Checks a fresh run against its golden entry; what differs, if anything.
fn compare(name: &str, golden: &Value, summary: &Value, exit: &Value) -> Vec<String> {
    let mut wrong = Vec::new();
    let now = behaviour(summary, exit);
    if now != golden["behaviour"] {
        wrong.push(format!("{name}: behaviour\n    golden {}\n    now    {now}", golden["behaviour"]));
    }
    let period_s = summary["control_period_s"].as_f64().unwrap();
    let times: Vec<f64> = summary["events"].as_array().unwrap().iter().map(|e| e["t_s"].as_f64().unwrap()).collect();
    let pinned: Vec<f64> = golden["event_times_s"].as_array().unwrap().iter().map(|t| t.as_f64().unwrap()).collect();
    if times.len() != pinned.len() || times.iter().zip(&pinned).any(|(a, b)| (a - b).abs() > period_s * 1.000_001) {
        wrong.push(format!("{name}: event times {times:?}, pinned {pinned:?} (within {period_s} s)"));
    }
    for a in summary["pil_vs_sil"].as_array().unwrap() {
        if a["within_tolerance"] != json!(true) {
            wrong.push(format!("{name}: PIL against {} outside the PIL tolerance: {a}", a["sil"]));
        }
    }
    let p = &summary["pil"];
    let (max, deadline, mean) = (p["step_cycles_max"].as_u64().unwrap(), p["deadline_cycles"].as_u64().unwrap(), p["step_cycles_running_mean"].as_f64().unwrap());
    if max > deadline {
        wrong.push(format!("{name}: the longest step took {max} cycles, past the {deadline}-cycle deadline"));
    }
    let budget = golden["step_cycles_running_mean_budget"].as_f64().unwrap();
    if mean > budget {
        wrong.push(format!("{name}: RUNNING step mean {mean:.0} cycles, over the pinned budget {budget:.0}"));
    }
    let free = p["ram_free_bytes"].as_u64().unwrap();
    if free < RAM_FLOOR_BYTES {
        wrong.push(format!("{name}: {free} B of RAM never touched, under {RAM_FLOOR_BYTES} B"));
    }
    wrong
}

#[test]
fn two_runs_on_the_firmware_in_simavr_do_what_is_pinned() {
    let test = "two_runs_on_the_firmware_in_simavr_do_what_is_pinned";
    let (Some(balance), Some(startup)) = (test_support::pil_elf_or_skip(test, "balance"), test_support::pil_elf_or_skip(test, "startup")) else { return };
    let (balance, startup) = (balance.to_str().unwrap().to_string(), startup.to_str().unwrap().to_string());
    let dir = test_support::scratch("pil");
    let runs = [("balance-5deg", run_digest("scenarios/balance-5deg.toml", &["--firmware", &balance], &dir)), ("startup-sequence", run_digest("scenarios/startup-sequence.toml", &["--firmware", &startup], &dir))];
    let fresh: serde_json::Map<String, Value> = runs
        .iter()
        .map(|(name, r)| {
            let s = &r["summary"];
            let times: Vec<Value> = s["events"].as_array().unwrap().iter().map(|e| e["t_s"].clone()).collect();
            let budget = (s["pil"]["step_cycles_running_mean"].as_f64().unwrap() * MEAN_HEADROOM).ceil();
            (name.to_string(), json!({ "behaviour": behaviour(s, &r["exit"]), "event_times_s": times, "step_cycles_running_mean_budget": budget }))
        })
        .collect();
    let golden = golden::pinned("pil-runs", &Value::Object(fresh));
    let mut wrong = Vec::new();
    for (name, r) in &runs {
        wrong.extend(compare(name, &golden[*name], &r["summary"], &r["exit"]));
    }
    assert!(wrong.is_empty(), "the PIL runs differ from tests/golden/pil-runs.json:\n  {}", wrong.join("\n  "));
}
