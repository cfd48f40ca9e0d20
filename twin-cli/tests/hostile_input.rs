//! Hostile input on the command line: absurd sizes are refused with the
//! file and the reason (exit 2), never a hang, an abort or an OOM kill.

fn twin(args: &[&str]) -> std::process::Output {
    test_support::run(env!("CARGO_BIN_EXE_twin"), args)
}

#[test]
fn devices_and_deep_nests_and_huge_campaigns_are_refused() {
    let dir = test_support::scratch("hostile_input");
    let deep = dir.join("deep.urdf");
    std::fs::write(&deep, format!("<robot name=\"x\">{}{}</robot>", "<a>".repeat(100_000), "</a>".repeat(100_000))).unwrap();
    let long = dir.join("long.toml");
    std::fs::write(&long, std::fs::read_to_string(test_support::repo_root().join("scenarios/balance-5deg.toml")).unwrap().replace("duration_s = 10.0", "duration_s = 1e9")).unwrap();
    for (args, expect) in [
        (vec!["model", "--urdf", deep.to_str().unwrap()], "nested more than 64 deep"),
        (vec!["run", "/dev/zero"], "longer than"),
        (vec!["run", "--gains", "/dev/zero"], "longer than"),
        (vec!["run", long.to_str().unwrap()], "duration_s"),
        (vec!["validate", "--runs", "1000000000"], "--shard i/N"),
    ] {
        let out = twin(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(expect), "{args:?}: {err}");
    }
}

#[test]
fn a_mesh_path_to_a_device_is_never_opened() {
    // The twin projects boxes, cylinders and spheres; a mesh is drawn as
    // nothing and its file is not read: /dev/zero cannot make it hang.
    let dir = test_support::scratch("hostile_input_mesh");
    let seed = std::fs::read_to_string(test_support::repo_root().join("model/rigs/seed/cartpole.urdf")).unwrap();
    let first = seed.find("<cylinder").expect("the seed URDF draws a cylinder");
    let end = first + seed[first..].find("/>").unwrap() + 2;
    let urdf = dir.join("mesh.urdf");
    std::fs::write(&urdf, format!("{}<mesh filename=\"/dev/zero\"/>{}", &seed[..first], &seed[end..])).unwrap();
    let out = twin(&["model", "--urdf", urdf.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
}
