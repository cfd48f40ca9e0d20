//! Files that ask for absurd sizes get an error naming the file and the
//! place, never a stack overflow, an out-of-memory kill or a hang.

use std::path::Path;

use model::error::ModelError;
use model::urdf::{parse_urdf, read_urdf_file};

#[test]
fn deeply_nested_xml_is_refused_at_the_element_that_goes_too_deep() {
    // 200 000 levels overflowed the stack before the check (an abort).
    let text = format!("<robot name=\"x\">\n{}{}</robot>", "<a>".repeat(200_000), "</a>".repeat(200_000));
    let e = parse_urdf(Path::new("deep.urdf"), &text).unwrap_err();
    let shown = e.to_string();
    assert!(matches!(e, ModelError::UrdfSyntax { .. }), "{e:?}");
    assert!(shown.contains("deep.urdf:2:") && shown.contains("nested more than 64 deep"), "{shown}");
}

#[test]
fn nesting_the_scan_must_not_count_is_not_counted() {
    // Comments, CDATA, quoted '>' and empty elements do not nest: the seed's
    // URDF with 100 of each still parses.
    let seed = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/rigs/seed/cartpole.urdf")).unwrap();
    let noise = "<!-- <a><a><a> --><x note=\"a>b\"/>".repeat(100);
    let text = seed.replacen("<link", &format!("{noise}<link"), 1);
    assert!(parse_urdf(Path::new("seed.urdf"), &text).is_ok());
}

#[test]
fn a_device_given_as_the_urdf_is_refused_after_a_bounded_read() {
    let e = read_urdf_file(Path::new("/dev/zero")).unwrap_err().to_string();
    assert!(e.contains("/dev/zero") && e.contains("longer than"), "{e}");
}
