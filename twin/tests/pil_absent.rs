//! Without the `pil` feature, `--firmware` is refused with what to install
//! and how to build (the default build, which the README's tests run).
#![cfg(not(feature = "pil"))]

use std::path::Path;

use model::Rig;
use twin::scenario::Scenario;
use twin::sim::SimSetup;

#[test]
fn a_firmware_run_without_the_pil_feature_says_how_to_get_it() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/balance-5deg.toml");
    let sc = Scenario::load(&path).unwrap();
    let setup = SimSetup::prepare(&sc, &path, &Rig::seed(), None).unwrap().with_firmware(Path::new("some/firmware.elf")).unwrap();
    let e = twin::sim::run(&setup, &mut []).unwrap_err();
    assert_eq!(e.exit_code(), 2, "a twin without simavr cannot take --firmware: bad input ({e})");
    let e = e.to_string();
    assert!(e.contains("some/firmware.elf") && e.contains("libsimavr-dev") && e.contains("--features pil"), "{e}");
    let e = twin::board::pil::read_header(Path::new("some/firmware.elf")).unwrap_err().to_string();
    assert!(e.contains("--features pil"), "{e}");
}
