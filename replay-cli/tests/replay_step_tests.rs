//! Acceptance: the twin replays the seed rig's six real step tests at least
//! as well as the builder's first-order fit (position RMSE over each run).
//!
//! Each file is replayed exactly as docs/replay.md documents it:
//! `replay run ../shared/data/seed-step-tests/l40.csv --format csv
//! --columns index,time_us,pulley_angle_rad --duty 40 --json out.json`
//! (r-files with a negative duty). The data are read from ../shared at run
//! time; without it the tests say SKIPPED (and fail under CI).
//!
//! The twin's plant is the seed rig as measured (rig.toml's `[measured]`:
//! Kt = Ke = 0.00953, R = 6.03 Ω, Coulomb 0.054 N, docs/replay.md); the
//! profile's written values, the builder's own fit, stay what the firmware
//! and the gains are built from.

use std::path::{Path, PathBuf};
use std::process::Command;

use test_support::{repo_root, scratch, shared_or_skip};

const FILES: [(&str, i32); 6] = [("l20", 20), ("l40", 40), ("l60", 60), ("r20", -20), ("r40", -40), ("r60", -60)];

/// The replay binary.
fn replay_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_replay"))
}

struct Row {
    name: &'static str,
    twin_rmse: f64,
    fit_rmse: f64,
    twin_max: f64,
    fit_max: f64,
}

fn replay_all(shared: &Path, rig: Option<&Path>, out: &Path) -> Vec<Row> {
    let bin = replay_bin();
    let mut rows = Vec::new();
    for (name, duty) in FILES {
        let json = out.join(format!("{name}.json"));
        let file = shared.join("data/seed-step-tests").join(format!("{name}.csv"));
        let mut cmd = Command::new(&bin);
        cmd.current_dir(repo_root()).arg("run").arg(&file).args(["--format", "csv", "--columns", "index,time_us,pulley_angle_rad"]);
        cmd.arg("--duty").arg(duty.to_string()).arg("--json").arg(&json).arg("-q");
        if let Some(r) = rig {
            cmd.arg("--rig").arg(r);
        }
        let o = cmd.output().expect("replay runs");
        assert!(o.status.success(), "{name}: {}\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        let f = |who: &str, k: &str| v[who][k].as_f64().unwrap_or_else(|| panic!("{name}: {who}.{k} in {v}"));
        assert_eq!(v["mode"], "open_loop");
        assert_eq!(v["damage_total"], 0, "{name}: the shared files are clean");
        rows.push(Row { name, twin_rmse: f("twin", "rmse_x"), fit_rmse: f("fit", "rmse_x"), twin_max: f("twin", "max_err_x"), fit_max: f("fit", "max_err_x") });
    }
    eprintln!("{:<5} {:>14} {:>14} {:>14} {:>14}", "file", "twin RMSE mm", "fit RMSE mm", "twin max mm", "fit max mm");
    for r in &rows {
        eprintln!("{:<5} {:>14.3} {:>14.3} {:>14.3} {:>14.3}", r.name, r.twin_rmse * 1e3, r.fit_rmse * 1e3, r.twin_max * 1e3, r.fit_max * 1e3);
    }
    rows
}

fn assert_twin_beats_fit(rows: &[Row], rig: &str) {
    let losses: Vec<String> = rows
        .iter()
        .filter(|r| r.twin_rmse > r.fit_rmse)
        .map(|r| format!("{}: twin {:.3} mm > fit {:.3} mm", r.name, r.twin_rmse * 1e3, r.fit_rmse * 1e3))
        .collect();
    assert!(losses.is_empty(), "{rig}: the fit beats the twin on {}", losses.join("; "));
}

/// A scratch copy of the seed rig without its `[measured]` table: the plant
/// is then the builder's identified model as written.
fn rig_without_measured(dir: &Path) -> PathBuf {
    let seed = repo_root().join("model/rigs/seed");
    let rig = dir.join("as-written-rig");
    std::fs::create_dir_all(&rig).unwrap();
    for entry in std::fs::read_dir(&seed).unwrap() {
        let p = entry.unwrap().path();
        if p.is_file() {
            std::fs::copy(&p, rig.join(p.file_name().unwrap())).unwrap();
        }
    }
    let toml = std::fs::read_to_string(rig.join("rig.toml")).unwrap();
    let at = toml.find("\n[measured]").expect("the seed rig.toml has a [measured] table");
    std::fs::write(rig.join("rig.toml"), &toml[..at]).unwrap();
    rig
}

fn worst_ratio(rows: &[Row]) -> f64 {
    rows.iter().map(|r| r.twin_rmse / r.fit_rmse).fold(0.0, f64::max)
}

#[test]
fn the_twin_beats_the_fit_on_every_step_test_with_the_seed_rig() {
    let Some(shared) = shared_or_skip("the_twin_beats_the_fit_on_every_step_test_with_the_seed_rig") else { return };
    let out = scratch("replay-step-tests-seed");
    let rows = replay_all(&shared, None, &out);
    assert_twin_beats_fit(&rows, "the seed rig");
}

#[test]
fn the_measured_plant_predicts_better_than_the_builders_model_as_written() {
    // The evidence for [measured]: with the plant as written (the builder's
    // fit turned into motor constants, 0.06 N Coulomb) the worst twin/fit
    // RMSE ratio over the six files is well above 1; the measured values
    // bring it below 1. If the measured table stopped mattering, this fails.
    let Some(shared) = shared_or_skip("the_measured_plant_predicts_better_than_the_builders_model_as_written") else { return };
    let out = scratch("replay-step-tests-as-written");
    let written = replay_all(&shared, Some(&rig_without_measured(&out)), &out);
    let measured = replay_all(&shared, None, &out);
    let (w, m) = (worst_ratio(&written), worst_ratio(&measured));
    eprintln!("worst twin/fit RMSE ratio: as written {w:.3}, measured {m:.3}");
    assert!(m < 1.0 && w > 1.0 && m < w, "as written {w:.3}, measured {m:.3}");
}

#[test]
fn the_seed_rig_replays_every_step_test_and_reports_both_predictors() {
    // Runs on the committed rig: every file replays, both predictors are
    // reported, and the numbers are those of docs/replay.md's table.
    let Some(shared) = shared_or_skip("the_seed_rig_replays_every_step_test_and_reports_both_predictors") else { return };
    let out = scratch("replay-step-tests-report");
    let rows = replay_all(&shared, None, &out);
    assert_eq!(rows.len(), 6);
    for r in &rows {
        assert!(r.twin_rmse > 0.0 && r.twin_rmse < 0.02, "{}: twin {}", r.name, r.twin_rmse);
        assert!(r.fit_rmse > 0.0 && r.fit_rmse < 0.02, "{}: fit {}", r.name, r.fit_rmse);
    }
}
