//! `twin model` and `twin lqr` end to end: the acceptance numbers of the
//! foundation and the controller-design steps, computed by the CLI.

use serde_json::Value;
use test_support::scratch;

fn twin(args: &[&str]) -> std::process::Output {
    test_support::run(env!("CARGO_BIN_EXE_twin"), args)
}

fn json_of(args: &[&str]) -> Value {
    let out = twin(args);
    assert!(out.status.success(), "twin {args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("stdout is one JSON object")
}

fn f(v: &Value) -> f64 {
    v.as_f64().expect("a number")
}

#[test]
fn model_json_on_the_embedded_rig_has_the_published_eigenvalues_and_full_rank() {
    let v = json_of(&["model", "--json"]);
    for key in ["cart_mass", "pendulum_mass", "com_distance", "inertia_com", "gravity"] {
        assert!(v["params"][key].is_number(), "params.{key} missing");
    }
    assert_eq!(f(&v["params"]["gravity"]), 9.8);
    let mut re: Vec<f64> = v["eigenvalues"].as_array().unwrap().iter().map(|e| f(&e[0])).collect();
    let im: Vec<f64> = v["eigenvalues"].as_array().unwrap().iter().map(|e| f(&e[1])).collect();
    re.sort_by(f64::total_cmp);
    assert!(im.iter().all(|&i| i == 0.0));
    assert!((re[0] + 6.11510).abs() < 5e-6 && re[1] == 0.0 && re[2] == 0.0 && (re[3] - 6.11510).abs() < 5e-6, "{re:?}");
    assert_eq!(v["stable"], Value::Bool(false));
    assert_eq!(v["controllability_rank"].as_u64(), Some(4));
    // Row-major A and B in state order (θ, θ̇, x, ẋ).
    let a = v["A"].as_array().unwrap();
    assert_eq!(a.len(), 4);
    assert_eq!(f(&a[0][1]), 1.0);
    assert_eq!(f(&a[2][3]), 1.0);
    assert_eq!(v["B"].as_array().unwrap().len(), 4);
}

#[test]
fn model_from_a_bare_urdf_uses_standard_gravity_unless_told() {
    let urdf = "model/rigs/seed/cartpole.urdf";
    let v = json_of(&["model", "--urdf", urdf, "--json"]);
    assert_eq!(f(&v["params"]["gravity"]), 9.81);
    let v = json_of(&["model", "--urdf", urdf, "--gravity", "9.8", "--json"]);
    assert_eq!(f(&v["params"]["gravity"]), 9.8);
    let top = v["eigenvalues"].as_array().unwrap().iter().map(|e| f(&e[0])).fold(f64::MIN, f64::max);
    assert!((top - 6.11510).abs() < 5e-6);
}

#[test]
fn model_reports_bad_input_with_the_file_and_exit_code_2() {
    let dir = scratch("cli_model_bad_input");
    let bad = dir.join("broken.urdf");
    std::fs::write(&bad, "<robot name=\"x\">\n  <link name=\"a\">\n</robot>\n").unwrap();
    let out = twin(&["model", "--urdf", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("broken.urdf:") && err.contains("malformed URDF"), "{err}");
    let out = twin(&["model", "--rig", dir.join("no-such-rig").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("rig.toml"));
}

fn k_of(v: &Value) -> Vec<f64> {
    v["K"].as_array().unwrap().iter().map(f).collect()
}

fn assert_six_digits(k: &[f64], reference: &[f64]) {
    for (a, b) in k.iter().zip(reference) {
        // Six significant digits: the reference's rounding, half a unit in the sixth place.
        let unit = 10f64.powi(b.abs().log10().floor() as i32 - 5);
        assert!((a - b).abs() <= 0.5 * unit + 1e-12, "K = {k:?} vs {reference:?}");
    }
}

#[test]
fn lqr_reproduces_the_builders_published_gains() {
    let v = json_of(&["lqr", "--json"]);
    assert_eq!(v["method"], "continuous");
    assert!(v["period"].is_null());
    assert_six_digits(&k_of(&v), &[9.58986, 2.10880, -1.0, -1.61837]);
    assert!(f(&v["riccati_residual"]) < 1e-9);
    assert!(v["closed_loop_eigenvalues"].as_array().unwrap().iter().all(|e| f(&e[0]) < 0.0));

    let v = json_of(&["lqr", "--method", "sampled", "--period", "0.002", "--json"]);
    assert_eq!(v["method"], "sampled");
    assert_eq!(f(&v["period"]), 0.002);
    let sampled = k_of(&v);
    assert_six_digits(&sampled, &[9.35777, 2.05238, -0.968795, -1.56884]);

    // The plain DARE is a different, equally legitimate design: ≈1.5e-4 apart.
    let dare = k_of(&json_of(&["lqr", "--method", "discrete", "--json"]));
    let rel = dare.iter().zip(&sampled).map(|(a, b)| ((a - b) / b).abs()).fold(0.0, f64::max);
    assert!(rel > 5e-5 && rel < 5e-4, "DARE {dare:?} vs sampled {sampled:?}: {rel:e}");
}

#[test]
fn lqr_writes_a_gains_file_that_reads_back() {
    let dir = scratch("cli_lqr_out");
    let path = dir.join("gains.toml");
    let out = twin(&["lqr", "--method", "sampled", "--q", "1,1,10,1", "--r", "0.5", "--out", path.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&path).unwrap();
    let g = controllers::design::GainsFile::from_toml_str(&text, "gains.toml").expect("the written file parses");
    assert_eq!(g.r, 0.5);
    assert_eq!(g.q[2][2], 10.0);
    assert_eq!(g.period_s, Some(0.002));
    assert_eq!(g.rig.id, "seed");
    // The printed K is the one in the file.
    let v = json_of(&["lqr", "--method", "sampled", "--q", "1,1,10,1", "--r", "0.5", "--json"]);
    assert_eq!(k_of(&v), g.k.to_vec());
}

#[test]
fn lqr_rejects_bad_weights_with_exit_code_2() {
    for args in [&["lqr", "--q", "1,1,1"][..], &["lqr", "--r", "0"], &["lqr", "--r", "-1"], &["lqr", "--method", "sampled", "--period", "0"]] {
        let out = twin(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(!out.stderr.is_empty());
    }
    // A bare URDF has no control period to default to.
    let out = twin(&["lqr", "--urdf", "model/rigs/seed/cartpole.urdf", "--method", "sampled"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--period"));
}

#[test]
fn the_seed_rigs_gains_file_is_what_the_design_gives_today() {
    // The firmware build and the twin both read this file; it must be the
    // tool's output, never a hand edit that drifts from the rig.
    let text = std::fs::read_to_string(test_support::repo_root().join("model/rigs/seed/gains.toml")).unwrap();
    let g = controllers::design::GainsFile::from_toml_str(&text, "model/rigs/seed/gains.toml").unwrap();
    let v = json_of(&["lqr", "--method", "sampled", "--period", "0.002", "--json"]);
    assert_eq!(k_of(&v), g.k.to_vec());
    assert_eq!(g.period_s, Some(0.002));
    assert_eq!(v["fingerprint"].as_str(), Some(g.rig.fingerprint.as_str()));
    assert_six_digits(&g.k, &[9.35777, 2.05238, -0.968795, -1.56884]);
}
