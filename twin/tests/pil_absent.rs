//! Without the `pil` feature, `--firmware` is refused with what to install
//! and how to build (the default build, which the README's tests run).
#![cfg(not(feature = "pil"))]

use std::path::Path;

use model::Rig;
use twin::scenario::Scenario;
use twin::sim;

#[test]
fn a_firmware_run_without_the_pil_feature_says_how_to_get_it() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/balance-5deg.toml");
    let sc = Scenario::load(&path).unwrap();
    let setup = sim::prepare(&sc, &path, &Rig::seed(), None).unwrap().with_firmware(Path::new("some/firmware.elf")).unwrap();
    let e = sim::run(&setup, &mut []).unwrap_err();
    assert!(e.contains("some/firmware.elf") && e.contains("libsimavr-dev") && e.contains("--features pil"), "{e}");
    let e = twin::pil::read_header(Path::new("some/firmware.elf")).unwrap_err();
    assert!(e.contains("--features pil"), "{e}");
}
