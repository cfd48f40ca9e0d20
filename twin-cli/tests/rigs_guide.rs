//! docs/rigs.md's worked example, built from the guide's own blocks and run
//! through the commands the guide gives: if the guide drifts from the
//! schema or the tools, this fails.

use std::path::Path;
use std::process::Output;

use test_support::{repo_root, scratch};

fn twin(dir: &Path, args: &[&str]) -> Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_twin")).args(args).current_dir(dir).output().expect("twin runs")
}

/// The fenced blocks tagged with a path (```lang PATH), in order.
fn tagged_blocks(md: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut open: Option<(String, String)> = None;
    for line in md.lines() {
        match &mut open {
            None => {
                if let Some(info) = line.strip_prefix("```")
                    && let Some((_, path)) = info.split_once(' ')
                {
                    open = Some((path.trim().to_string(), String::new()));
                }
            }
            Some((path, body)) => {
                if line.starts_with("```") {
                    out.push((path.clone(), std::mem::take(body)));
                    open = None;
                } else {
                    body.push_str(line);
                    body.push('\n');
                }
            }
        }
    }
    out
}

#[test]
fn the_guides_worked_example_loads_designs_and_balances() {
    let md = std::fs::read_to_string(repo_root().join("docs/rigs.md")).unwrap();
    let blocks = tagged_blocks(&md);
    let paths: Vec<&str> = blocks.iter().map(|(p, _)| p.as_str()).collect();
    assert_eq!(paths, ["my-rig/cartpole.urdf", "my-rig/rig.toml"], "the guide's files");
    let dir = scratch("rigs_guide");
    for (path, body) in &blocks {
        let p = dir.join(path);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, body).unwrap();
    }
    let ok = |out: Output, what: &str| {
        assert!(out.status.success(), "{what}: {}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stdout).to_string()
    };
    // Step 3 of the guide.
    let model = ok(twin(&dir, &["model", "--rig", "my-rig"]), "twin model");
    assert!(model.contains("rig my-rig") && model.contains("controllability rank: 4 of 4"), "{model}");
    ok(twin(&dir, &["lqr", "--rig", "my-rig", "--method", "sampled", "--period", "0.005", "--q", "1,1,100,1", "--out", "my-rig/gains.toml"]), "twin lqr");
    assert!(md.contains("twin lqr --rig my-rig --method sampled --period 0.005 --q 1,1,100,1 --out my-rig/gains.toml"), "the guide gives this command");
    // Step 4: name the gains under the urdf line.
    let profile = dir.join("my-rig/rig.toml");
    let text = std::fs::read_to_string(&profile).unwrap();
    assert!(text.contains("urdf = \"cartpole.urdf\"\n"));
    std::fs::write(&profile, text.replace("urdf = \"cartpole.urdf\"\n", "urdf = \"cartpole.urdf\"\ngains = \"gains.toml\"\n")).unwrap();
    let run = ok(twin(&dir, &["run", "--rig", "my-rig", "--json", "run.json"]), "twin run");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("run.json")).unwrap()).unwrap();
    assert_eq!(v["killed"], false, "{run}");
    assert!(v["max_abs_theta_rad"].as_f64().unwrap() < 0.15, "{run}");
    assert!(v["max_abs_x_m"].as_f64().unwrap() < 0.1, "the guide says within 0.085 m: {run}");
}
