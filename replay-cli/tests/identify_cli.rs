//! `replay identify` on the seed's shared step tests, into a copy of the
//! seed rig: the seed's committed [measured] is what its recorded command
//! writes, the twin with it beats the builder's fit on every file, fitted
//! values land with their uncertainty and provenance, the rest of rig.toml
//! (comments included) stays, and a failed identification leaves the file
//! as it was.

use test_support::{repo_root, run, scratch, shared_or_skip};

const REPLAY: &str = env!("CARGO_BIN_EXE_replay");

fn seed_copy(name: &str) -> std::path::PathBuf {
    let dir = scratch(name);
    let src = repo_root().join("model/rigs/seed");
    for f in ["cartpole.urdf", "gains.toml", "rig.toml", "baseline.toml"] {
        std::fs::copy(src.join(f), dir.join(f)).unwrap();
    }
    std::fs::create_dir_all(dir.join("logs")).unwrap();
    for e in std::fs::read_dir(src.join("logs")).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, dir.join("logs").join(p.file_name().unwrap())).unwrap();
    }
    dir
}

fn measured_of(text: &str) -> toml::Value {
    let v: toml::Value = toml::from_str(text).unwrap();
    v["measured"].clone()
}

#[test]
fn the_seeds_measured_is_what_its_recorded_command_writes_and_beats_the_fit_on_every_file() {
    let Some(_shared) = shared_or_skip("the_seeds_measured_is_what_its_recorded_command_writes_and_beats_the_fit_on_every_file") else { return };
    let committed = std::fs::read_to_string(repo_root().join("model/rigs/seed/rig.toml")).unwrap();
    let m = measured_of(&committed);
    let ids = m["identified"].as_array().expect("the seed's [measured] records where its values came from");
    assert_eq!(ids.len(), 1, "one identification wrote all of the seed's values");
    let command = ids[0]["command"].as_str().expect("and its command");
    let dir = seed_copy("identify_cli_reproduce");
    let (dir_s, out_s, json) = (dir.display().to_string(), dir.join("rig.toml").display().to_string(), dir.join("id.json"));
    // The recorded command, run from the repository root, into the copy.
    let words: Vec<&str> = command.split_whitespace().collect();
    assert_eq!(&words[..2], &["replay", "identify"], "{command}");
    let mut args: Vec<String> = Vec::new();
    let mut k = 1;
    while k < words.len() {
        match words[k] {
            "--rig" => (args.push("--rig".into()), args.push(dir_s.clone()), k += 1).2,
            "--out" => (args.push("--out".into()), args.push(out_s.clone()), k += 1).2,
            w if w.ends_with(".csv") => args.push(repo_root().join(w).display().to_string()),
            w => args.push(w.to_string()),
        }
        k += 1;
    }
    let (rrd, svg) = (dir.join("id.rrd"), dir.join("id.svg"));
    let font = replay_cli::plot::check_plot_path(&svg);
    if let Err(e) = &font {
        // No font on this machine: the refusal must say what to install.
        assert!(e.to_string().contains("TrueType font") && e.to_string().contains("CARTPOLE_FONT"), "{e}");
        test_support::required("the_seeds_measured_is_what...", std::path::PathBuf::from(replay_cli::plot::FONT_CANDIDATES[0]), "a TrueType font for --plot (fonts-dejavu-core)");
    }
    args.extend(["--json".to_string(), json.display().to_string(), "--rrd".to_string(), rrd.display().to_string()]);
    if font.is_ok() {
        args.extend(["--plot".to_string(), svg.display().to_string()]);
    }
    let out = run(REPLAY, &args.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let written = measured_of(&std::fs::read_to_string(dir.join("rig.toml")).unwrap());
    for table in ["values", "standard_errors"] {
        let (a, b) = (written[table].as_table().unwrap(), m[table].as_table().unwrap());
        assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>(), "{table}");
        for (key, v) in a {
            let (v, c) = (v.as_float().unwrap(), b[key].as_float().unwrap());
            assert!(((v - c) / c).abs() < 1e-6, "{table}.{key}: the command writes {v}, rig.toml has {c}");
        }
    }
    assert_eq!(written["identified"][0]["files"].as_array().unwrap().len(), 6);
    let again = written["identified"][0]["command"].as_str().unwrap();
    assert!(again.starts_with("replay identify") && again.contains("--weigh relative-to-builder"), "{again}");
    assert!(!again.contains("--json") && !again.contains("--rrd") && !again.contains("--plot"), "output options are not part of the recipe: {again}");
    // The twin (rapier plant) with these values beats the builder's fit on
    // every one of the six files, and the report gives the cross-validated RMSE.
    let report: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let id = &report["identification"];
    let files = id["files"].as_array().unwrap();
    assert_eq!(files.len(), 6);
    for f in files {
        let (twin, fit) = (f["after"]["rmse_x"].as_f64().unwrap(), f["builder"]["rmse_x"].as_f64().unwrap());
        assert!(twin < fit, "{}: twin {twin} m, builder's fit {fit} m", f["name"]);
    }
    assert!(id["cross_validated"]["x"].as_f64().unwrap() > id["held_in"]["x"].as_f64().unwrap(), "held-out errors exceed held-in ones");
    // The recording overlays every log with the predictions before and
    // after, the builder's model and the errors, one row per scored sample.
    if let Some(python) = test_support::rerun_python() {
        let s = test_support::rrd_summary(&python, &rrd);
        for k in 0..6 {
            let rows = |p: &str| s[format!("/identify/log{k}/{p}")]["rows"].as_u64().unwrap_or_else(|| panic!("no {p} for log{k}: {:?}", s.as_object().unwrap().keys().collect::<Vec<_>>()));
            // Each piece's start sample is drawn but not scored; the series
            // carry one static row (their colour and name).
            let predicted = files[k]["after"]["samples"].as_u64().unwrap() + files[k]["pieces"].as_u64().unwrap();
            for p in ["error/x_after", "error/x_before"] {
                assert_eq!(rows(p), predicted, "log{k} {p}");
            }
            for p in ["x/after", "x/before", "x/builder"] {
                assert_eq!(rows(p), predicted + 1, "log{k} {p}");
            }
            assert!(rows("x/log") >= predicted);
        }
    }
    // The static summary: a panel pair per file, titled with its errors.
    if font.is_ok() {
        let text = std::fs::read_to_string(&svg).unwrap();
        for f in files {
            let name = f["name"].as_str().unwrap();
            assert!(text.contains(&format!("{name}: x [mm]")), "{name} panel in the SVG");
            let after = f["after"]["rmse_x"].as_f64().unwrap() * 1e3;
            assert!(text.contains(&format!("→ {after:.2} (builder")), "{name}: its RMSE after ({after:.2} mm) in a title");
        }
        assert_eq!(text.matches("x error [mm]").count(), 6);
    }
    // Every value's uncertainty is the larger of the Jacobian's and the jackknife's.
    for p in id["params"].as_array().unwrap() {
        let u = written["standard_errors"][p["key"].as_str().unwrap()].as_float().unwrap();
        assert_eq!(u, p["standard_error"].as_f64().unwrap().max(p["jackknife_error"].as_f64().unwrap()));
    }
}

#[test]
fn identified_values_land_in_measured_and_a_failed_identification_leaves_the_file() {
    let Some(shared) = shared_or_skip("identified_values_land_in_measured_and_a_failed_identification_leaves_the_file") else { return };
    let dir = seed_copy("identify_cli");
    let logs: Vec<String> = ["l20", "l40", "l60", "r20", "r40", "r60"].iter().map(|n| shared.join(format!("data/seed-step-tests/{n}.csv")).display().to_string()).collect();
    let rig_toml = dir.join("rig.toml");
    let before = std::fs::read_to_string(&rig_toml).unwrap();
    let earlier = measured_of(&before);
    let mut args = vec!["identify"];
    args.extend(logs.iter().map(String::as_str));
    let dir_s = dir.display().to_string();
    let out_s = rig_toml.display().to_string();
    args.extend(["--rig", &dir_s, "--fit", "motor.torque_constant_n_m_a", "--no-cross-validation", "--out", &out_s]);
    let out = run(REPLAY, &args);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let after = std::fs::read_to_string(&rig_toml).unwrap();
    // The profile's own text (up to [measured]) is untouched, comments too.
    let head = |t: &str| t[..t.find("[measured]").unwrap()].to_string();
    assert_eq!(head(&after), head(&before));
    let m = measured_of(&after);
    let kt = m["values"]["motor.torque_constant_n_m_a"].as_float().unwrap();
    assert!(kt > 0.0 && kt != earlier["values"]["motor.torque_constant_n_m_a"].as_float().unwrap(), "a new torque constant: {kt}");
    assert!(m["standard_errors"]["motor.torque_constant_n_m_a"].as_float().unwrap() > 0.0);
    // The back-EMF constant moves with it (equal in SI on this rig).
    let ke = m["values"]["motor.back_emf_v_s_rad"].as_float().unwrap();
    assert!((ke / kt - 1.0).abs() < 1e-12, "back-EMF {ke}, torque constant {kt}");
    // Values not fitted now keep their earlier identification, and their uncertainty.
    for key in ["cart_coulomb_n", "motor.resistance_ohm"] {
        assert_eq!(m["values"][key].as_float(), earlier["values"][key].as_float(), "{key}");
        assert_eq!(m["standard_errors"][key].as_float(), earlier["standard_errors"][key].as_float(), "{key}");
    }
    // Two identifications now: the earlier one keeps the keys it still
    // holds, the new one names its own (the back-EMF constant with it).
    let ids = m["identified"].as_array().unwrap();
    assert_eq!(ids.len(), 2);
    let keys = |i: usize| {
        let mut k = ids[i]["keys"].as_array().unwrap().iter().map(|k| k.as_str().unwrap().to_string()).collect::<Vec<_>>();
        k.sort();
        k
    };
    assert_eq!(keys(0), vec!["cart_coulomb_n", "motor.resistance_ohm"]);
    assert_eq!(keys(1), vec!["motor.back_emf_v_s_rad", "motor.torque_constant_n_m_a"]);
    assert_eq!(ids[1]["files"].as_array().unwrap().len(), 6);
    assert!(ids[1]["command"].as_str().unwrap().starts_with("replay identify") && ids[1]["command"].as_str().unwrap().contains("--no-cross-validation"));
    // The correlation of the two values kept stays; pairs with a refitted key go.
    assert!(m["correlations"]["motor.resistance_ohm"]["cart_coulomb_n"].as_float().is_some(), "{:?}", m["correlations"]);
    assert!(m["correlations"].get("motor.torque_constant_n_m_a").is_none());
    // The rig still loads and runs.
    let twin = run(env!("CARGO_BIN_EXE_replay"), &["run", &logs[1], "--mapping", &dir.join("logs/l40.toml").display().to_string(), "-q"]);
    assert_eq!(twin.status.code(), Some(0), "{}", String::from_utf8_lossy(&twin.stderr));

    // The step tests have no pendulum to identify: refused with the
    // reason, the file as it was.
    let written = std::fs::read_to_string(&rig_toml).unwrap();
    let mut args = vec!["identify"];
    args.extend(logs.iter().map(String::as_str));
    args.extend(["--rig", &dir_s, "--fit", "pendulum", "--no-cross-validation", "--out", &out_s]);
    let out = run(REPLAY, &args);
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{e}");
    assert!(e.contains("not identifiable") && e.contains("inertia_com_kg_m2"), "{e}");
    assert_eq!(std::fs::read_to_string(&rig_toml).unwrap(), written);
}

#[test]
fn a_log_with_a_non_finite_position_is_refused_at_its_line() {
    let dir = scratch("identify_cli_nan");
    let csv = dir.join("nan.csv");
    let rows: String = (1..=40).map(|i| if i == 30 { format!("{i},{},nan\n", 1_000_000 + 2000 * i) } else { format!("{i},{},{:.4}\n", 1_000_000 + 2000 * i, 0.01 * i as f64) }).collect();
    std::fs::write(&csv, rows).unwrap();
    let map = repo_root().join("model/rigs/seed/logs/l20.toml").display().to_string();
    let out = run(REPLAY, &["identify", &csv.display().to_string(), "--mapping", &map, "--fit", "cart"]);
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{e}");
    assert!(e.contains("nan.csv:30") && e.contains("expected a finite number"), "{e}");
}
