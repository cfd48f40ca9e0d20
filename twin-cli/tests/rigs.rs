//! Every rig in model/rigs through the tools a builder uses: it loads,
//! linearises (upright unstable, controllable), its gains file is what the
//! design gives today, and its own balance and kill scenarios pass in SIL.

use std::path::PathBuf;
use std::process::Output;

use test_support::repo_root;

const RIGS: [&str; 3] = ["seed", "pendule-pi", "lab-mpc"];

fn twin(args: &[&str]) -> Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_twin")).args(args).current_dir(repo_root()).output().expect("twin runs")
}

fn rig_dir(rig: &str) -> PathBuf {
    repo_root().join("model/rigs").join(rig)
}

fn json_of(args: &[&str]) -> serde_json::Value {
    let out = twin(args);
    assert!(out.status.success(), "twin {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("twin {args:?} JSON: {e}"))
}

#[test]
fn every_rig_is_unstable_upright_and_controllable() {
    for rig in RIGS {
        let dir = rig_dir(rig);
        let v = json_of(&["model", "--rig", dir.to_str().unwrap(), "--json"]);
        assert_eq!(v["rig"].as_str(), Some(rig));
        assert_eq!(v["controllability_rank"], 4, "{rig}");
        let unstable = v["eigenvalues"].as_array().unwrap().iter().filter(|e| e[0].as_f64().unwrap() > 1e-6).count();
        assert_eq!(unstable, 1, "{rig}: one unstable pole upright");
    }
}

#[test]
fn every_rigs_gains_file_is_what_the_design_gives_today() {
    for rig in RIGS {
        let dir = rig_dir(rig);
        let text = std::fs::read_to_string(dir.join("gains.toml")).unwrap();
        let g = controllers::design::GainsFile::from_toml_str(&text, "gains.toml").unwrap();
        let period = g.period_s.expect("sampled designs").to_string();
        let q: Vec<String> = (0..4).map(|i| g.q[i][i].to_string()).collect();
        let v = json_of(&["lqr", "--rig", dir.to_str().unwrap(), "--method", "sampled", "--period", &period, "--q", &q.join(","), "--r", &g.r.to_string(), "--json"]);
        let k: Vec<f64> = v["K"].as_array().or(v["k"].as_array()).expect("K in the JSON").iter().map(|x| x.as_f64().unwrap()).collect();
        assert_eq!(k, g.k.to_vec(), "{rig}: gains.toml is not the design's output");
        assert_eq!(v["fingerprint"].as_str(), Some(g.rig.fingerprint.as_str()), "{rig}");
        assert_eq!(g.rig.id, rig);
    }
}

#[test]
fn the_new_rigs_pass_their_own_balance_and_kill_scenarios() {
    for rig in ["pendule-pi", "lab-mpc"] {
        let dir = rig_dir(rig);
        let scenarios = dir.join("scenarios");
        let out = twin(&["suite", scenarios.to_str().unwrap(), "--rig", dir.to_str().unwrap()]);
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert_eq!(out.status.code(), Some(0), "{rig}:\n{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
        for name in ["balance-5deg", "kill-angle", "kill-track-end"] {
            assert!(stdout.lines().any(|l| l.split_whitespace().take(2).eq([name, "pass"])), "{rig}: {name} must pass:\n{stdout}");
        }
    }
}

#[test]
fn a_rig_profile_with_an_unknown_key_is_refused_with_its_place() {
    let dir = test_support::scratch("rigs_unknown_key");
    let src = rig_dir("pendule-pi");
    for f in ["cartpole.urdf", "gains.toml"] {
        std::fs::copy(src.join(f), dir.join(f)).unwrap();
    }
    let text = std::fs::read_to_string(src.join("rig.toml")).unwrap().replace("command = \"pwm-counts\"", "command = \"pwm-counts\"\noffset_counts = 3");
    std::fs::write(dir.join("rig.toml"), text).unwrap();
    let out = twin(&["model", "--rig", dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("rig.toml:") && e.contains("offset_counts") && e.contains("driver"), "{e}");
}
