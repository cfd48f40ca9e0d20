//! The other rigs' real logs (../shared/data/pendule-pi, lab-mpc) replayed
//! through the mapping files that live with each rig, and malformed logs
//! refused with their place.

use std::path::{Path, PathBuf};

use serde_json::Value;
use test_support::{repo_root, run, scratch, shared_or_skip};

const REPLAY: &str = env!("CARGO_BIN_EXE_replay");

/// Every mapping of `rig` with the shared file it maps.
fn mappings(rig: &str, shared: &Path) -> Vec<(PathBuf, PathBuf)> {
    let dir = repo_root().join("model/rigs").join(rig).join("logs");
    let mut out: Vec<(PathBuf, PathBuf)> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|m| {
            let stem = m.file_stem().unwrap().to_str().unwrap().to_string();
            (m, shared.join("data").join(rig).join(format!("{stem}.csv")))
        })
        .collect();
    out.sort();
    out
}

fn replay_json(log: &Path, mapping: &Path, name: &str) -> Value {
    let out_dir = scratch(name);
    let json = out_dir.join("r.json");
    let out = run(REPLAY, &["run", log.to_str().unwrap(), "--mapping", mapping.to_str().unwrap(), "--json", json.to_str().unwrap(), "-q"]);
    assert_eq!(out.status.code(), Some(0), "{}: {}", log.display(), String::from_utf8_lossy(&out.stderr));
    serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap()
}

fn num(v: &Value, path: &[&str]) -> Option<f64> {
    path.iter().try_fold(v, |v, k| v.get(k)).and_then(Value::as_f64)
}

#[test]
fn every_shared_file_of_the_two_rigs_has_a_mapping_and_replays() {
    let Some(shared) = shared_or_skip("every_shared_file_of_the_two_rigs_has_a_mapping_and_replays") else { return };
    for rig in ["pendule-pi", "lab-mpc"] {
        let maps = mappings(rig, &shared);
        // One mapping per shared CSV, no more, no fewer.
        let mut csvs: Vec<PathBuf> = std::fs::read_dir(shared.join("data").join(rig)).unwrap().map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|e| e == "csv")).collect();
        csvs.sort();
        let mut mapped: Vec<PathBuf> = maps.iter().map(|(_, c)| c.clone()).collect();
        mapped.sort();
        assert_eq!(mapped, csvs, "{rig}: a mapping for every shared file");
        for (m, csv) in &maps {
            let v = replay_json(csv, m, &format!("rig_logs_{rig}"));
            assert_eq!(v["rig"], rig);
            assert!(v["builder_model"].is_string(), "{}: the builder's model beside the twin", csv.display());
            // Scored on the angle, the position or both (logged_motion has
            // no angle, the free swings no position).
            let scored: Vec<f64> = [num(&v, &["twin", "rmse_theta"]), num(&v, &["twin", "rmse_x"])].into_iter().flatten().collect();
            assert!(!scored.is_empty() && scored.iter().all(|e| e.is_finite() && *e > 0.0), "{}: {scored:?}", csv.display());
            match v["mode"].as_str() {
                Some("horizon") => {
                    assert_eq!(v["horizon_s"], 0.25);
                    assert!(v["windows"].as_u64().unwrap() > 20, "{}", csv.display());
                    assert!(v["skipped"].is_object());
                    assert!(num(&v, &["twin", "rmse_x"]).is_some() && num(&v, &["hold", "rmse_x"]).is_some());
                }
                Some("segments") => assert!(!v["segments"].as_array().unwrap().is_empty()),
                other => panic!("mode {other:?}"),
            }
        }
    }
}

#[test]
fn the_twin_predicts_the_pendulum_swinging_on_pendule_pi() {
    let Some(shared) = shared_or_skip("the_twin_predicts_the_pendulum_swinging_on_pendule_pi") else { return };
    let maps = repo_root().join("model/rigs/pendule-pi/logs");
    let data = shared.join("data/pendule-pi");
    // The cart's acceleration swings the hanging pendulum, and the free
    // swings decay from their start: holding the start angle is far off,
    // the twin (through the real composite inertia) is not.
    for (file, segments) in [("logged_motion_with_angle", 40), ("logged_angles_packets_0-4", 5)] {
        let v = replay_json(&data.join(format!("{file}.csv")), &maps.join(format!("{file}.toml")), "rig_logs_swing");
        assert_eq!(v["segments"].as_array().unwrap().len(), segments, "{file}");
        let twin = num(&v, &["twin", "rmse_theta"]).unwrap();
        let hold = num(&v, &["hold", "rmse_theta"]).unwrap();
        assert!(twin < 0.25 * hold, "{file}: twin θ RMSE {twin} against holding the start {hold}");
    }
    // Position only, on the builder's own identification file: within 1 cm.
    let v = replay_json(&data.join("logged_motion.csv"), &maps.join("logged_motion.toml"), "rig_logs_motion");
    let x = num(&v, &["twin", "rmse_x"]).unwrap();
    assert!(x < 0.01, "pendule-pi logged_motion: twin x RMSE {x} m");
}

#[test]
fn closed_loop_windows_skip_flagged_and_stale_data_and_the_twin_tracks_the_cart() {
    let Some(shared) = shared_or_skip("closed_loop_windows_skip_flagged_and_stale_data_and_the_twin_tracks_the_cart") else { return };
    let maps = repo_root().join("model/rigs/lab-mpc/logs");
    let data = shared.join("data/lab-mpc");
    let v = replay_json(&data.join("dados_esp32_20260323_Disturbio.csv"), &maps.join("dados_esp32_20260323_Disturbio.toml"), "rig_logs_dist");
    for reason in ["error_flag", "gap", "stale_command"] {
        assert!(v["skipped"][reason].as_u64().unwrap_or(0) > 0, "Disturbio: some windows skipped for {reason}: {}", v["skipped"]);
    }
    // While tracking a moving reference the cart moves a lot in 0.25 s:
    // the twin predicts it better than holding it still.
    for f in ["dados_esp32_20260323_Trajetoria_01Hz", "dados_esp32_20260323_Trajetoria_02Hz"] {
        let v = replay_json(&data.join(format!("{f}.csv")), &maps.join(format!("{f}.toml")), "rig_logs_traj");
        let (twin, hold) = (num(&v, &["twin", "rmse_x"]).unwrap(), num(&v, &["hold", "rmse_x"]).unwrap());
        assert!(twin < hold, "{f}: twin x RMSE {twin} against hold {hold}");
    }
}

fn refused(args: &[&str], needles: &[&str]) {
    let out = run(REPLAY, args);
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {e}");
    for n in needles {
        assert!(e.contains(n), "{args:?}: '{n}' not in: {e}");
    }
}

#[test]
fn malformed_or_mismatched_logs_are_errors_with_file_and_line() {
    let dir = scratch("rig_logs_malformed");
    let w = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let rig = repo_root().join("model/rigs/lab-mpc");
    let map = w("m.toml", &format!("rig = {:?}\ncolumns = [\"time_ms\", \"theta_deg\", \"x_cm\", \"voltage_v\"]\nhorizon_s = 0.25\n", rig.to_str().unwrap()));
    let wrong_count = w("count.csv", "t_ms,theta_deg,x_cm,u\n0,180,0,0\n10,180,0.1\n");
    refused(&["run", &wrong_count, "--mapping", &map], &["count.csv:3:", "3 fields: expected 4"]);
    let header = w("header.csv", "t_ms,theta_deg,x_cm\n0,180,0,0\n");
    refused(&["run", &header, "--mapping", &map], &["header.csv:1:", "header has 3 columns"]);
    let backwards = w("back.csv", "0,180,0,0\n10,180,0,0\n20,180,0,0\n15,180,0,0\n");
    refused(&["run", &backwards, "--mapping", &map], &["back.csv:4:", "strictly increasing"]);
    let no_time = w("notime.toml", &format!("rig = {:?}\ncolumns = [\"skip\", \"theta_deg\", \"x_cm\", \"voltage_v\"]\n", rig.to_str().unwrap()));
    refused(&["run", &backwards, "--mapping", &no_time], &["time column"]);
    let mount = w("mount.toml", "pendulum = \"sideways\"\ncolumns = [\"time_ms\", \"x_cm\"]\n");
    refused(&["run", &backwards, "--mapping", &mount], &["mount.toml:1:", "sideways"]);
    let bad_key = w("badkey.toml", "colums = [\"time_ms\"]\n");
    refused(&["run", &backwards, "--mapping", &bad_key], &["badkey.toml:1:", "colums"]);
    // A rig whose profile has an unknown key: its file and line.
    let bad_rig = dir.join("rig");
    std::fs::create_dir_all(&bad_rig).unwrap();
    for f in ["cartpole.urdf", "gains.toml"] {
        std::fs::copy(rig.join(f), bad_rig.join(f)).unwrap();
    }
    let text = std::fs::read_to_string(rig.join("rig.toml")).unwrap().replace("[supply]", "[supply]\nvolts = 12");
    std::fs::write(bad_rig.join("rig.toml"), text).unwrap();
    refused(&["run", &backwards, "--mapping", &map, "--rig", bad_rig.to_str().unwrap()], &["rig.toml:", "volts"]);
}

#[test]
fn a_single_segment_replay_agrees_with_the_whole_log_replay_on_the_seed_step_tests() {
    // The same step test through both paths: the piecewise twin is the
    // whole-log twin, and the seed's baseline.toml (the builder's fit as a
    // lumped cart law, integrated by RK4) is the closed-form fit. The only
    // difference allowed is the unscored first sample (1/(2n) relative).
    let Some(shared) = shared_or_skip("a_single_segment_replay_agrees_with_the_whole_log_replay_on_the_seed_step_tests") else { return };
    let maps = repo_root().join("model/rigs/seed/logs");
    for name in ["l20", "l40", "l60", "r20", "r40", "r60"] {
        let csv = shared.join(format!("data/seed-step-tests/{name}.csv"));
        let map = maps.join(format!("{name}.toml"));
        let whole = replay_json(&csv, &map, "rig_logs_seed_whole");
        let dir = scratch("rig_logs_seed_pieces");
        let json = dir.join("p.json");
        let out = run(REPLAY, &["run", csv.to_str().unwrap(), "--mapping", map.to_str().unwrap(), "--segments", "--json", json.to_str().unwrap(), "-q"]);
        assert_eq!(out.status.code(), Some(0), "{name}: {}", String::from_utf8_lossy(&out.stderr));
        let pieces: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        assert_eq!(pieces["segments"].as_array().unwrap().len(), 1, "{name}");
        let n = pieces["twin"]["samples"].as_f64().unwrap();
        for (a, b) in [(num(&whole, &["twin", "rmse_x"]), num(&pieces, &["twin", "rmse_x"])), (num(&whole, &["fit", "rmse_x"]), num(&pieces, &["builder", "rmse_x"]))] {
            let (a, b) = (a.unwrap(), b.unwrap());
            assert!((a - b).abs() <= a * (1.0 / n + 1e-6), "{name}: whole-log {a} vs piecewise {b} over {n} samples");
        }
    }
}
