//! `twin run --rrd` writes a recording the Rerun SDK reads back with the
//! entities, components and row counts the run implies.
//!
//! Reading needs the Rerun SDK (PyPI rerun-sdk 0.36.3): `.ci/run` installs it
//! in target/ci/venv and sets RERUN_PYTHON; elsewhere the test skips visibly.

use serde_json::Value;
use test_support::scratch;

fn twin(args: &[&str]) -> std::process::Output {
    test_support::run(env!("CARGO_BIN_EXE_twin"), args)
}

use test_support::{rerun_python, rrd_summary as summary};

#[test]
fn default_run_recording_has_the_rig_the_signals_and_one_row_per_control_period() {
    let Some(python) = rerun_python() else {
        eprintln!("SKIPPED default_run_recording...: the Rerun SDK (pip install rerun-sdk==0.36.3) is not available; set RERUN_PYTHON");
        return;
    };
    let dir = scratch("recording_default");
    let rrd = dir.join("run.rrd");
    let json = dir.join("run.json");
    let out = twin(&["run", "--rrd", rrd.to_str().unwrap(), "--json", json.to_str().unwrap(), "-q"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let run: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let steps = run["steps"].as_u64().unwrap();
    let every = (run["control_period_s"].as_f64().unwrap() / run["physics_dt_s"].as_f64().unwrap()).round() as u64;
    let rows = steps.div_ceil(every);

    let s = summary(&python, &rrd);
    let entity = |p: &str| s.get(p).unwrap_or_else(|| panic!("no entity {p} in the recording; have {:?}", s.as_object().unwrap().keys().collect::<Vec<_>>()));
    for p in [
        "/plots/angle/theta", "/plots/angle/theta_est", "/plots/angle/theta_dot", "/plots/angle/theta_dot_est",
        "/plots/position/x", "/plots/position/x_est", "/plots/position/x_dot", "/plots/position/x_dot_est",
        "/plots/force/force", "/plots/force/duty", "/plots/motor/current", "/plots/motor/voltage",
        "/plots/encoders/cart_counts", "/plots/encoders/pendulum_counts", "/plots/mode", "/plots/energy/energy",
    ] {
        let e = entity(p);
        assert_eq!(e["rows"].as_u64(), Some(rows), "{p}");
        assert_eq!(e["timelines"], serde_json::json!(["sim_time"]), "{p}");
        assert!(e["components"].as_array().unwrap().iter().any(|c| c == "Scalars:scalars"), "{p}");
    }
    for p in ["/rig/plane/cart", "/rig/plane/cart/pendulum", "/rig3d/cart", "/rig3d/cart/pendulum"] {
        assert_eq!(entity(p)["rows"].as_u64(), Some(rows), "{p}");
    }
    assert_eq!(entity("/rig/plane/force")["rows"].as_u64(), Some(rows));
    // The geometry from the URDF: rail and two stops, the cart, rod and bob.
    for p in ["/rig/plane/fixed/0", "/rig/plane/fixed/1", "/rig/plane/fixed/2", "/rig/plane/cart/0", "/rig/plane/cart/pendulum/0", "/rig/plane/cart/pendulum/1", "/rig3d/cart/pendulum/1"] {
        assert_eq!(entity(p)["static"], Value::Bool(true), "{p}");
    }
    assert!(entity("/rig/plane/limit_switch")["rows"].as_u64().unwrap() >= 1);
    // No swing-up here: no energy target beside the energy.
    assert!(s.get("/plots/energy/target").is_none());
    // Size: a 10 s run at the default rate stays under 3 MB.
    let bytes = std::fs::metadata(&rrd).unwrap().len();
    assert!(bytes < 3_000_000, "{bytes} bytes");
}

#[test]
fn startup_recording_logs_every_transition_and_the_switch() {
    let Some(python) = rerun_python() else {
        eprintln!("SKIPPED startup_recording...: the Rerun SDK is not available; set RERUN_PYTHON");
        return;
    };
    let dir = scratch("recording_startup");
    let rrd = dir.join("startup.rrd");
    let json = dir.join("startup.json");
    let out = twin(&["run", "scenarios/startup-sequence.toml", "--rrd", rrd.to_str().unwrap(), "--json", json.to_str().unwrap(), "-q"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let run: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let events = run["events"].as_array().unwrap().len() as u64;
    assert!(events >= 5, "homing → backing off → centring → still → lift → running: {events}");
    let s = summary(&python, &rrd);
    assert_eq!(s["/events"]["rows"].as_u64(), Some(events));
    // Pressed during homing, released when backing off: at least three states logged.
    assert!(s["/rig/plane/limit_switch"]["rows"].as_u64().unwrap() >= 3, "{}", s["/rig/plane/limit_switch"]);
}

#[test]
fn a_swing_up_recording_has_the_energy_and_its_target_every_control_period() {
    let Some(python) = rerun_python() else {
        eprintln!("SKIPPED a_swing_up_recording...: the Rerun SDK is not available; set RERUN_PYTHON");
        return;
    };
    let dir = scratch("recording_swing_up");
    let rrd = dir.join("swing-up.rrd");
    let json = dir.join("swing-up.json");
    let out = twin(&["run", "scenarios/swing-up.toml", "--rrd", rrd.to_str().unwrap(), "--json", json.to_str().unwrap(), "-q"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let run: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let every = (run["control_period_s"].as_f64().unwrap() / run["physics_dt_s"].as_f64().unwrap()).round() as u64;
    let rows = run["steps"].as_u64().unwrap().div_ceil(every);
    let s = summary(&python, &rrd);
    for p in ["/plots/energy/energy", "/plots/energy/target", "/plots/mode"] {
        assert_eq!(s[p]["rows"].as_u64(), Some(rows), "{p}: {}", s[p]);
    }
}
