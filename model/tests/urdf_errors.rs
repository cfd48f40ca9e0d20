//! Every URDF the model cannot use gets an error naming the file, the element,
//! where it is (line:column) and what was expected.

use std::path::Path;

use model::error::{ModelError, TextPos};
use model::urdf::parse_urdf;

const MINIMAL: &str = include_str!("fixtures/minimal.urdf");

fn edit(text: &str, from: &str, to: &str) -> String {
    assert_eq!(text.matches(from).count(), 1, "expected exactly one {from:?} in the fixture");
    text.replacen(from, to, 1)
}

/// 1-based line and column of the one occurrence of `needle` in `text`.
fn pos_of(text: &str, needle: &str) -> TextPos {
    assert_eq!(text.matches(needle).count(), 1, "expected exactly one {needle:?} in the test text");
    let at = text.find(needle).unwrap();
    let line = text[..at].matches('\n').count() + 1;
    let line_start = text[..at].rfind('\n').map_or(0, |i| i + 1);
    TextPos { line, column: text[line_start..at].chars().count() + 1 }
}

fn fail(file: &str, text: &str) -> ModelError {
    match parse_urdf(Path::new(file), text) {
        Ok(m) => panic!("{file} should be rejected, parsed as {m:?}"),
        Err(e) => e,
    }
}

/// A structural error: variant, element, position, and a message with the
/// file, the element and what was expected.
#[track_caller]
fn check(e: &ModelError, file: &str, element_has: &str, pos: Option<TextPos>, message_has: &[&str]) {
    let ModelError::Urdf { file: f, pos: p, element, message } = e else {
        panic!("expected ModelError::Urdf, got {e:?}");
    };
    assert_eq!(f, Path::new(file));
    assert!(element.contains(element_has), "element {element:?} should name {element_has:?}");
    assert_eq!(*p, pos, "position of {e}");
    assert!(message.contains("expected"), "message should say what was expected: {message}");
    let text = e.to_string();
    assert!(text.contains(file), "{text}");
    assert!(text.contains(element_has), "{text}");
    if let Some(p) = pos {
        assert!(text.starts_with(&format!("{file}:{}:{}: ", p.line, p.column)), "{text}");
    }
    for m in message_has {
        assert!(text.contains(m), "{text:?} should contain {m:?}");
    }
}

#[test]
fn the_fixture_itself_parses() {
    parse_urdf(Path::new("minimal.urdf"), MINIMAL).expect("the base of every edit below is valid");
}

#[test]
fn malformed_xml_reports_line_and_column() {
    let text = edit(MINIMAL, "    <dynamics damping=\"0.1\" friction=\"0.05\"/>\n  </joint>", "    <dynamics damping=\"0.1\" friction=\"0.05\"/>\n  </jiont>");
    let e = fail("broken.urdf", &text);
    let ModelError::UrdfSyntax { file, pos: Some(pos), message } = &e else { panic!("expected UrdfSyntax with a position, got {e:?}") };
    assert_eq!(file, Path::new("broken.urdf"));
    assert_eq!(pos.line, pos_of(&text, "</jiont>").line, "{e}");
    assert!(message.contains("expected") || message.contains("joint"), "{message}");
    let s = e.to_string();
    assert!(s.starts_with(&format!("broken.urdf:{}:", pos.line)) && s.contains("malformed URDF"), "{s}");

    // An unterminated attribute value.
    let text = edit(MINIMAL, r#"<mass value="0.2"/>"#, r#"<mass value="0.2/>"#);
    let e = fail("quote.urdf", &text);
    assert!(matches!(e, ModelError::UrdfSyntax { pos: Some(_), .. }), "{e:?}");
    assert!(e.to_string().starts_with("quote.urdf:"), "{e}");

    // Not a robot at all.
    let e = fail("html.urdf", "<html>\n  <body/>\n</html>\n");
    check(&e, "html.urdf", "<html>", Some(TextPos { line: 1, column: 1 }), &["<robot>"]);
}

#[test]
fn no_prismatic_joint() {
    let text = edit(MINIMAL, r#"type="prismatic""#, r#"type="fixed""#);
    let e = fail("noslider.urdf", &text);
    check(&e, "noslider.urdf", "prismatic", None, &["exactly one prismatic joint", "found 0"]);
}

const SECOND_SLIDER: &str = r#"  <link name="carriage2">
    <inertial>
      <mass value="0.1"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/>
    </inertial>
  </link>
  <joint name="second_slider" type="prismatic">
    <parent link="rail"/>
    <child link="carriage2"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.1" upper="0.1" effort="1" velocity="1"/>
  </joint>
</robot>"#;

#[test]
fn two_prismatic_joints() {
    let text = edit(MINIMAL, "</robot>", SECOND_SLIDER);
    let e = fail("twosliders.urdf", &text);
    let at = pos_of(&text, r#"<joint name="second_slider""#);
    check(&e, "twosliders.urdf", "prismatic", Some(at), &["exactly one prismatic joint", "found 2", "'cart_slider'", "'second_slider'"]);
}

#[test]
fn no_hinge() {
    let text = edit(MINIMAL, r#"type="continuous""#, r#"type="fixed""#);
    let e = fail("nohinge.urdf", &text);
    check(&e, "nohinge.urdf", "revolute|continuous", None, &["exactly one revolute or continuous joint", "found 0"]);
}

#[test]
fn two_hinges() {
    let text = edit(MINIMAL, "</robot>", r#"  <link name="second_pole">
    <inertial>
      <origin xyz="0 0 0.1"/>
      <mass value="0.05"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
  </link>
  <joint name="second_hinge" type="revolute">
    <parent link="pendulum"/>
    <child link="second_pole"/>
    <origin xyz="0 0 0.5"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="0" velocity="1"/>
  </joint>
</robot>"#);
    let e = fail("double.urdf", &text);
    let at = pos_of(&text, r#"<joint name="second_hinge""#);
    check(&e, "double.urdf", "revolute|continuous", Some(at), &["found 2", "'pendulum_hinge'", "'second_hinge'"]);
}

#[test]
fn floating_and_planar_joints_are_not_supported() {
    for kind in ["floating", "planar"] {
        let text = edit(MINIMAL, r#"<joint name="pendulum_hinge" type="continuous">"#, &format!(r#"<joint name="pendulum_hinge" type="{kind}">"#));
        let file = format!("{kind}.urdf");
        let e = fail(&file, &text);
        let at = pos_of(&text, r#"<joint name="pendulum_hinge""#);
        check(&e, &file, "joint 'pendulum_hinge'", Some(at), &["not supported", "expected fixed, prismatic, revolute or continuous"]);
    }
}

#[test]
fn inverted_chain() {
    // The hinge hangs from the rail and the cart slides on the pendulum.
    let text = edit(MINIMAL, "<parent link=\"rail\"/>\n    <child link=\"cart\"/>", "<parent link=\"pendulum\"/>\n    <child link=\"cart\"/>");
    let text = edit(&text, "<parent link=\"cart\"/>\n    <child link=\"pendulum\"/>", "<parent link=\"rail\"/>\n    <child link=\"pendulum\"/>");
    let e = fail("inverted.urdf", &text);
    let at = pos_of(&text, r#"<joint name="cart_slider""#);
    check(&e, "inverted.urdf", "joint 'cart_slider'", Some(at), &["parent 'pendulum' moves", "rail → (prismatic) → cart → (revolute) → pendulum"]);
}

#[test]
fn hinge_not_on_the_cart() {
    // Both joints hang from the rail: the pendulum does not ride on the cart.
    let text = edit(MINIMAL, "<parent link=\"cart\"/>\n    <child link=\"pendulum\"/>", "<parent link=\"rail\"/>\n    <child link=\"pendulum\"/>");
    let e = fail("offcart.urdf", &text);
    let at = pos_of(&text, r#"<joint name="pendulum_hinge""#);
    check(&e, "offcart.urdf", "joint 'pendulum_hinge'", Some(at), &["parent 'rail' is not the cart", "'cart_slider'"]);
}

#[test]
fn prismatic_axis_out_of_the_rail_direction() {
    for (axis, file) in [("0 0 1", "slider_z.urdf"), ("0 1 0", "slider_y.urdf"), ("1 0 1", "slider_diag.urdf")] {
        let text = edit(MINIMAL, r#"<axis xyz="1 0 0"/>"#, &format!(r#"<axis xyz="{axis}"/>"#));
        let e = fail(file, &text);
        let at = pos_of(&text, &format!(r#"<axis xyz="{axis}"/>"#));
        check(&e, file, "joint 'cart_slider' <axis>", Some(at), &["prismatic axis", "expected it along x"]);
    }
}

#[test]
fn hinge_axis_not_normal_to_the_plane() {
    for (axis, file) in [("1 0 0", "hinge_x.urdf"), ("0 0 1", "hinge_z.urdf"), ("0 -1 1", "hinge_diag.urdf")] {
        let text = edit(MINIMAL, r#"<axis xyz="0 -1 0"/>"#, &format!(r#"<axis xyz="{axis}" />"#));
        let e = fail(file, &text);
        let at = pos_of(&text, &format!(r#"<axis xyz="{axis}" />"#));
        check(&e, file, "joint 'pendulum_hinge' <axis>", Some(at), &["hinge axis", "expected it normal to the x–z motion plane"]);
    }
    // A zero axis.
    let text = edit(MINIMAL, r#"<axis xyz="0 -1 0"/>"#, r#"<axis xyz="0 0 0"/>"#);
    let e = fail("zero.urdf", &text);
    check(&e, "zero.urdf", "joint 'pendulum_hinge' <axis>", Some(pos_of(&text, r#"<axis xyz="0 0 0"/>"#)), &["expected a non-zero axis"]);
}

const CART_INERTIAL: &str = r#"    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/>
    </inertial>
"#;

const PENDULUM_INERTIAL: &str = r#"    <inertial>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="2e-4" iyz="0" izz="1e-4"/>
    </inertial>
"#;

#[test]
fn cart_without_inertial() {
    let text = edit(MINIMAL, CART_INERTIAL, "");
    let e = fail("nocartmass.urdf", &text);
    let at = pos_of(&text, r#"<link name="cart">"#);
    check(&e, "nocartmass.urdf", "link 'cart'", Some(at), &["no <inertial>", "mass 0", "expected <inertial> with <mass> and <inertia> for the cart"]);
}

#[test]
fn pendulum_without_inertial() {
    let text = edit(MINIMAL, PENDULUM_INERTIAL, "");
    let e = fail("nobob.urdf", &text);
    let at = pos_of(&text, r#"<link name="pendulum">"#);
    check(&e, "nobob.urdf", "link 'pendulum'", Some(at), &["no <inertial>", "for the pendulum"]);
}

#[test]
fn non_positive_masses() {
    for (value, file) in [("0", "mass0.urdf"), ("-1", "massneg.urdf"), ("0.0", "mass00.urdf")] {
        let text = edit(MINIMAL, r#"<mass value="0.2"/>"#, &format!(r#"<mass value="{value}"/>"#));
        let e = fail(file, &text);
        let at = pos_of(&text, &format!(r#"<mass value="{value}"/>"#));
        check(&e, file, "link 'pendulum' <mass>", Some(at), &["expected a positive mass"]);
    }
    let text = edit(MINIMAL, r#"<mass value="0.5"/>"#, r#"<mass value="-0.5"/>"#);
    let e = fail("cartneg.urdf", &text);
    check(&e, "cartneg.urdf", "link 'cart' <mass>", Some(pos_of(&text, r#"<mass value="-0.5"/>"#)), &["mass = -0.5", "expected a positive mass"]);
}

#[test]
fn negative_inertia() {
    let text = edit(MINIMAL, r#"iyy="2e-4""#, r#"iyy="-2e-4""#);
    let e = fail("negiyy.urdf", &text);
    let at = pos_of(&text, r#"<inertia ixx="1e-4" ixy="0" ixz="0" iyy="-2e-4""#);
    check(&e, "negiyy.urdf", "link 'pendulum' <inertia iyy>", Some(at), &["iyy = -0.0002", "expected a moment of inertia ≥ 0"]);
}

#[test]
fn prismatic_without_limit() {
    let text = edit(MINIMAL, "    <limit lower=\"-0.3\" upper=\"0.3\" effort=\"10\" velocity=\"2\"/>\n", "");
    let e = fail("nolimit.urdf", &text);
    let at = pos_of(&text, r#"<joint name="cart_slider""#);
    check(&e, "nolimit.urdf", "joint 'cart_slider'", Some(at), &["<limit", "0..0", "expected the rail's usable travel"]);
}

#[test]
fn limit_lower_not_below_upper() {
    for (limits, file) in [(r#"lower="0.3" upper="-0.3""#, "swapped.urdf"), (r#"lower="0.3" upper="0.3""#, "equal.urdf")] {
        let text = edit(MINIMAL, r#"lower="-0.3" upper="0.3""#, limits);
        let e = fail(file, &text);
        let at = pos_of(&text, &format!("<limit {limits}"));
        check(&e, file, "joint 'cart_slider' <limit>", Some(at), &["expected finite lower < upper"]);
    }
}

#[test]
fn negative_effort_limit() {
    let text = edit(MINIMAL, r#"effort="10""#, r#"effort="-10""#);
    let e = fail("effort.urdf", &text);
    let at = pos_of(&text, r#"<limit lower="-0.3""#);
    check(&e, "effort.urdf", "joint 'cart_slider' <limit effort>", Some(at), &["effort = -10", "expected"]);
}

#[test]
fn joint_with_an_undefined_link() {
    let text = edit(MINIMAL, r#"<child link="pendulum"/>"#, r#"<child link="pendulm"/>"#);
    let e = fail("typo.urdf", &text);
    let at = pos_of(&text, r#"<joint name="pendulum_hinge""#);
    check(&e, "typo.urdf", "joint 'pendulum_hinge'", Some(at), &["child link 'pendulm' is not defined", r#"expected a <link name="pendulm">"#]);

    let text = edit(MINIMAL, r#"<parent link="rail"/>"#, r#"<parent link="ground"/>"#);
    let e = fail("noparent.urdf", &text);
    check(&e, "noparent.urdf", "joint 'cart_slider'", Some(pos_of(&text, r#"<joint name="cart_slider""#)), &["parent link 'ground' is not defined"]);
}

#[test]
fn duplicate_link_names() {
    let text = edit(MINIMAL, "</robot>", "  <link name=\"cart\"/>\n</robot>");
    let e = fail("dup.urdf", &text);
    let at = pos_of(&text, "<link name=\"cart\"/>");
    check(&e, "dup.urdf", "link 'cart'", Some(at), &["expected unique link names"]);
}

#[test]
fn duplicate_joint_names() {
    let text = edit(MINIMAL, "</robot>", "  <link name=\"extra\"/>\n  <joint name=\"cart_slider\" type=\"fixed\">\n    <parent link=\"cart\"/>\n    <child link=\"extra\"/>\n  </joint>\n</robot>");
    let e = fail("dupjoint.urdf", &text);
    let at = pos_of(&text, "<joint name=\"cart_slider\" type=\"fixed\">");
    check(&e, "dupjoint.urdf", "joint 'cart_slider'", Some(at), &["expected unique joint names"]);
}

#[test]
fn link_with_two_parents() {
    let text = edit(MINIMAL, "</robot>", "  <joint name=\"glue\" type=\"fixed\">\n    <parent link=\"rail\"/>\n    <child link=\"pendulum\"/>\n  </joint>\n</robot>");
    let e = fail("twoparents.urdf", &text);
    let at = pos_of(&text, "<joint name=\"glue\"");
    check(&e, "twoparents.urdf", "joint 'glue'", Some(at), &["already the child of joint 'pendulum_hinge'", "expected a tree"]);
}

#[test]
fn negative_dynamics() {
    let text = edit(MINIMAL, r#"<dynamics damping="0.1" friction="0.05"/>"#, r#"<dynamics damping="-0.1" friction="0.05"/>"#);
    let e = fail("damping.urdf", &text);
    let at = pos_of(&text, r#"<dynamics damping="-0.1""#);
    check(&e, "damping.urdf", "joint 'cart_slider' <dynamics damping>", Some(at), &["damping = -0.1", "expected a value ≥ 0"]);

    let text = edit(MINIMAL, r#"<dynamics damping="0.001" friction="0.002"/>"#, r#"<dynamics damping="0.001" friction="-0.002"/>"#);
    let e = fail("friction.urdf", &text);
    let at = pos_of(&text, r#"<dynamics damping="0.001" friction="-0.002"/>"#);
    check(&e, "friction.urdf", "joint 'pendulum_hinge' <dynamics friction>", Some(at), &["friction = -0.002", "expected a value ≥ 0"]);
}

#[test]
fn com_on_the_hinge_axis() {
    let text = edit(MINIMAL, r#"<origin xyz="0 0 0.25" rpy="0 0 0"/>
      <mass value="0.2"/>"#, r#"<origin xyz="0 0.1 0" rpy="0 0 0"/>
      <mass value="0.2"/>"#);
    let e = fail("oncentre.urdf", &text);
    check(&e, "oncentre.urdf", "link 'pendulum' <inertial>", Some(pos_of(&text, r#"<link name="pendulum">"#)), &["expected it at a distance from the pivot"]);
}
