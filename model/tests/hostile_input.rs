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

/// From the fuzzing (docs/fuzzing.md): the URDF target once flagged a
/// pendulum with inertia 0 about its centre of mass. That is a point mass, a
/// valid pendulum the loader accepts on purpose (`≥ 0`); what the dynamics
/// divide by is the inertia about the pivot, which stays positive. Pinned
/// here so the rule is a decision, not an accident.
#[test]
fn a_point_mass_pendulum_loads_and_linearises() {
    let text = model::rig::SEED_URDF.replace(
        r#"<inertia ixx="1e-9" ixy="0" ixz="0" iyy="1e-9" iyz="0" izz="1e-9"/>"#,
        r#"<inertia ixx="0" ixy="0" ixz="0" iyy="0e-9" iyz="0" izz="0"/>"#,
    );
    assert_ne!(text, model::rig::SEED_URDF, "the seed's pendulum inertia line moved");
    let rig = model::Rig::from_texts(model::RigOrigin::Embedded, Path::new("rig.toml"), model::rig::SEED_PROFILE, Path::new("point.urdf"), &text).unwrap();
    let p = rig.plant();
    assert_eq!(p.inertia_com_kg_m2, 0.0);
    for eq in [model::Equilibrium::Upright, model::Equilibrium::Hanging] {
        let lin = model::linear::linearise(&p, eq);
        assert!(lin.a.iter().chain(lin.b.iter()).all(|v| v.is_finite()), "{eq:?}: {lin:?}");
    }
    // A negative one is still refused, naming the file and the key.
    let bad = text.replace(r#"iyy="0e-9""#, r#"iyy="-1e-9""#);
    let e = parse_urdf(Path::new("point.urdf"), &bad).unwrap_err().to_string();
    assert!(e.contains("point.urdf") && e.contains("iyy"), "{e}");
}

/// From the fuzzing (docs/fuzzing.md): a joint name with a line break in it
/// reads as "a b" to the XML scan (attribute normalisation) and as "a\nb" to
/// urdf-rs; the loader used to panic looking up the scan's facts for it.
#[test]
fn a_name_the_two_parsers_read_differently_is_refused_not_a_panic() {
    let text = model::rig::SEED_URDF.replace(r#"<joint name="pendulum_hinge""#, "<joint name=\"pendulum\nhinge\"");
    assert_ne!(text, model::rig::SEED_URDF, "the seed's hinge joint name moved");
    let e = parse_urdf(Path::new("crlf.urdf"), &text).unwrap_err().to_string();
    assert!(e.contains("crlf.urdf") && e.contains(r"pendulum\nhinge") && e.contains("plain name"), "{e}");
    // A tab in a link name too.
    let text = model::rig::SEED_URDF.replace(r#"<link name="cart">"#, "<link name=\"ca\trt\">");
    assert_ne!(text, model::rig::SEED_URDF);
    assert!(parse_urdf(Path::new("tab.urdf"), &text).is_err());
}
