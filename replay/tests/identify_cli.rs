//! `replay identify` on the seed's shared step tests, into a copy of the
//! seed rig: the fitted values land in [measured] with their standard
//! errors and provenance, the rest of rig.toml (comments included) stays,
//! and a result outside the profile's tolerance is refused without
//! touching the file.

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

#[test]
fn identified_values_land_in_measured_and_out_of_tolerance_ones_are_refused() {
    let Some(shared) = shared_or_skip("identified_values_land_in_measured_and_out_of_tolerance_ones_are_refused") else { return };
    let dir = seed_copy("identify_cli");
    let logs: Vec<String> = ["l20", "l40", "l60", "r20", "r40", "r60"].iter().map(|n| shared.join(format!("data/seed-step-tests/{n}.csv")).display().to_string()).collect();
    let rig_toml = dir.join("rig.toml");
    let before = std::fs::read_to_string(&rig_toml).unwrap();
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
    let v: toml::Value = toml::from_str(&after).unwrap();
    let m = &v["measured"];
    let kt = m["values"]["motor.torque_constant_n_m_a"].as_float().unwrap();
    assert!(kt > 0.0 && kt != 0.00953, "a new torque constant: {kt}");
    assert!(m["standard_errors"]["motor.torque_constant_n_m_a"].as_float().unwrap() > 0.0);
    // The back-EMF constant moves with it (equal in SI on this rig).
    assert_eq!(m["values"]["motor.back_emf_v_s_rad"].as_float(), Some(kt));
    // Values not fitted now keep their earlier identification.
    assert_eq!(m["values"]["cart_coulomb_n"].as_float(), Some(0.054));
    assert_eq!(m["values"]["motor.resistance_ohm"].as_float(), Some(6.03));
    assert_eq!(m["files"].as_array().unwrap().len(), 6);
    assert!(m["command"].as_str().unwrap().starts_with("replay identify"));
    // The rig still loads and runs.
    let twin = run(env!("CARGO_BIN_EXE_replay"), &["run", &logs[1], "--mapping", &dir.join("logs/l40.toml").display().to_string(), "-q"]);
    assert_eq!(twin.status.code(), Some(0), "{}", String::from_utf8_lossy(&twin.stderr));

    // The Coulomb friction these logs give (≈ 0.12 N) lies outside the
    // profile's 0.06 ± 0.04 N: refused, the file as it was.
    let written = std::fs::read_to_string(&rig_toml).unwrap();
    let mut args = vec!["identify"];
    args.extend(logs.iter().map(String::as_str));
    args.extend(["--rig", &dir_s, "--fit", "motor.torque_constant_n_m_a,cart_coulomb_n", "--no-cross-validation", "--out", &out_s]);
    let out = run(REPLAY, &args);
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{e}");
    assert!(e.contains("not written") && e.contains("cart_coulomb_n") && e.contains("tolerance"), "{e}");
    assert_eq!(std::fs::read_to_string(&rig_toml).unwrap(), written);
}
