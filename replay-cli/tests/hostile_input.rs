//! Hostile input to `replay`: a device given as a mapping file is an
//! error naming it (exit 2), not an endless read.

const REPLAY: &str = env!("CARGO_BIN_EXE_replay");

#[test]
fn a_device_as_the_mapping_is_refused() {
    let dir = test_support::scratch("replay_hostile_input");
    let log = dir.join("log.csv");
    std::fs::write(&log, "t,x\n0,0\n").unwrap();
    let out = test_support::run(REPLAY, &["run", log.to_str().unwrap(), "--mapping", "/dev/zero", "-q"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("/dev/zero") && err.contains("longer than"), "{err}");
}
