//! URDFs other than the seed's parse into the project's conventions:
//! θ = 0 upright, θ > 0 puts the bob toward −x, x from the track centre.

use std::f64::consts::PI;
use std::path::Path;

use model::error::ModelError;
use model::geometry::ShapeKind;
use model::urdf::{Mechanics, parse_urdf};
use model::{Rig, RigOrigin};

const MINIMAL: &str = include_str!("fixtures/minimal.urdf");
const ROS_STYLE: &str = include_str!("fixtures/ros_style.urdf");
const ROD_AND_BOB: &str = include_str!("fixtures/rod_and_bob.urdf");

/// Replace the one occurrence of `from` (the test fails if it is not there
/// exactly once, so an edit can never silently do nothing).
fn edit(text: &str, from: &str, to: &str) -> String {
    assert_eq!(text.matches(from).count(), 1, "expected exactly one {from:?} in the fixture");
    text.replacen(from, to, 1)
}

fn parse(name: &str, text: &str) -> Mechanics {
    parse_urdf(Path::new(name), text).unwrap_or_else(|e| panic!("{name} should parse: {e}"))
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

fn same_angle(a: f64, b: f64) -> bool {
    let d = (a - b).rem_euclid(2.0 * PI);
    d < 1e-9 || 2.0 * PI - d < 1e-9
}

type M3 = [[f64; 3]; 3];
const IDENTITY: M3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

fn mul(a: &M3, v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| a[i][0] * v[0] + a[i][1] * v[1] + a[i][2] * v[2])
}

/// Rotate `v` about the unit vector `a` by `q` (Rodrigues).
fn rotate(a: [f64; 3], q: f64, v: [f64; 3]) -> [f64; 3] {
    let (s, c) = q.sin_cos();
    let cross = [a[1] * v[2] - a[2] * v[1], a[2] * v[0] - a[0] * v[2], a[0] * v[1] - a[1] * v[0]];
    let dot = a[0] * v[0] + a[1] * v[1] + a[2] * v[2];
    [0, 1, 2].map(|i| v[i] * c + cross[i] * s + a[i] * dot * (1.0 - c))
}

/// The project's θ of a bob whose COM sits at `com_local` in the pendulum
/// link, the hinge having origin rotation `origin_rot`, axis `axis_local`,
/// and joint angle `q`: the COM relative to the pivot is (−l·sinθ, l·cosθ).
fn physical_theta(origin_rot: &M3, axis_local: [f64; 3], com_local: [f64; 3], q: f64) -> f64 {
    let v = mul(origin_rot, rotate(axis_local, q, com_local));
    (-v[0]).atan2(v[2])
}

#[test]
fn minimal_urdf_without_world_or_collisions_parses() {
    let m = parse("minimal.urdf", MINIMAL);
    assert_eq!(m.robot_name, "minimal");
    assert_eq!(m.cart_mass_kg, 0.5);
    assert_eq!(m.pendulum_mass_kg, 0.2);
    assert!(close(m.com_distance_m, 0.25, 1e-12), "l = {}", m.com_distance_m);
    assert!(close(m.inertia_com_kg_m2, 2e-4, 1e-15), "I = {}", m.inertia_com_kg_m2);
    assert!(close(m.travel_half_m, 0.3, 1e-12));
    assert_eq!(m.cart_viscous_n_s_m, 0.1);
    assert_eq!(m.cart_coulomb_n, 0.05);
    assert_eq!(m.pivot_damping_n_m_s_rad, 0.001);
    assert_eq!(m.pivot_coulomb_n_m, 0.002);
    assert_eq!(m.effort_limit_n, Some(10.0));
    assert_eq!(m.cart_joint_name, "cart_slider");
    assert_eq!(m.pendulum_joint_name, "pendulum_hinge");
    assert!(close(m.pivot_in_cart_m[0], 0.0, 1e-12) && close(m.pivot_in_cart_m[1], 0.03, 1e-12), "{:?}", m.pivot_in_cart_m);
    // No collision geometry anywhere: empty lists, not an error.
    let g = &m.geometry;
    assert!(g.fixed_collision.is_empty() && g.cart_collision.is_empty() && g.pendulum_collision.is_empty(), "{g:?}");
    assert_eq!(g.cart_visual.len(), 1);
    assert_eq!(g.pendulum_visual.len(), 1);
    assert!(g.fixed_visual.is_empty());
    assert!(g.skipped_meshes.is_empty());
    // The rod's visual: a 0.5 m cylinder along the pendulum, centred on its COM.
    let rod = &g.pendulum_visual[0];
    assert!(close(rod.x_m, 0.0, 1e-12) && close(rod.y_m, 0.25, 1e-12), "{rod:?}");
    match rod.kind {
        ShapeKind::Rect { half_x_m, half_y_m } => {
            assert!(close(half_x_m, 0.25, 1e-12) && close(half_y_m, 0.005, 1e-12), "{rod:?}");
            assert!(close(rod.angle_rad.rem_euclid(PI), PI / 2.0, 1e-9), "the rod is vertical: {rod:?}");
        }
        other => panic!("a cylinder in the plane projects to a rectangle, got {other:?}"),
    }
}

#[test]
fn ros_style_urdf_with_world_link_and_transmissions_parses() {
    let m = parse("ros_style.urdf", ROS_STYLE);
    assert_eq!(m.robot_name, "ros_cartpole");
    assert_eq!(m.cart_mass_kg, 1.2);
    assert_eq!(m.pendulum_mass_kg, 0.1);
    assert!(close(m.com_distance_m, 0.3, 1e-12));
    assert!(close(m.inertia_com_kg_m2, 0.003, 1e-15));
    assert!(close(m.travel_half_m, 0.4, 1e-12));
    assert_eq!(m.cart_joint_name, "slider_to_cart");
    assert_eq!(m.pendulum_joint_name, "cart_to_pole");
    assert_eq!((m.cart_viscous_n_s_m, m.cart_coulomb_n), (0.5, 0.2));
    assert_eq!((m.pivot_damping_n_m_s_rad, m.pivot_coulomb_n_m), (0.0, 0.0));
    assert_eq!(m.effort_limit_n, Some(20.0));
    assert_eq!(m.cart_joint.sign, 1.0);
    assert_eq!(m.cart_joint.offset, 0.0);
    // Axis +y: a positive joint angle swings the bob toward +x, θ falls.
    assert_eq!(m.pendulum_joint.sign, -1.0);
    assert_eq!(m.pendulum_joint.offset, 0.0);
    // The base sits 0.1 m up (the world joint); its bar 0.01 m below the cart
    // joint: the fixed geometry is relative to the track centre at joint height.
    let g = &m.geometry;
    assert_eq!(g.fixed_visual.len(), 1);
    let bar = &g.fixed_visual[0];
    assert!(close(bar.x_m, 0.0, 1e-12) && close(bar.y_m, -0.01, 1e-12), "{bar:?}");
    assert_eq!(g.cart_collision.len(), 1);
    assert!(g.pendulum_collision.is_empty() && g.fixed_collision.is_empty());
}

/// Two URDFs identical except the hinge axis sign describe the same rig; the
/// joint angle that puts the bob at +X must read as θ < 0 from both.
#[test]
fn flipped_hinge_axis_gives_the_same_physical_theta() {
    let minus = parse("minus.urdf", MINIMAL);
    let plus_text = edit(MINIMAL, r#"<axis xyz="0 -1 0"/>"#, r#"<axis xyz="0 1 0"/>"#);
    let plus = parse("plus.urdf", &plus_text);
    assert_eq!(minus.pendulum_joint.sign, 1.0);
    assert_eq!(plus.pendulum_joint.sign, -1.0);
    for (m, axis) in [(&minus, [0.0, -1.0, 0.0]), (&plus, [0.0, 1.0, 0.0])] {
        // The joint angle that rotates the bob to +X by 0.3 rad.
        let q = [0.3, -0.3].into_iter().find(|&q| rotate(axis, q, [0.0, 0.0, 0.25])[0] > 0.0).unwrap();
        let theta = m.pendulum_joint.to_physical(q);
        assert!(close(theta, -0.3, 1e-12), "axis {axis:?}: q = {q} gives θ = {theta}, expected −0.3");
        assert!(close(m.pendulum_joint.to_urdf(-0.3), q, 1e-12));
        for q in [-2.0, -0.7, 0.0, 0.1, 1.3, 3.0] {
            let expected = physical_theta(&IDENTITY, axis, [0.0, 0.0, 0.25], q);
            assert!(same_angle(m.pendulum_joint.to_physical(q), expected), "axis {axis:?}, q = {q}");
        }
    }
    // Everything else is the same.
    assert_eq!(minus.com_distance_m, plus.com_distance_m);
    assert_eq!(minus.inertia_com_kg_m2, plus.inertia_com_kg_m2);
    assert_eq!(minus.geometry, plus.geometry);
}

#[test]
fn pendulum_hanging_down_at_zero_gets_offset_pi() {
    let text = edit(MINIMAL, r#"<origin xyz="0 0 0.25" rpy="0 0 0"/>
      <mass value="0.2"/>"#, r#"<origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <mass value="0.2"/>"#);
    let text = edit(&text, r#"<origin xyz="0 0 0.25" rpy="0 0 0"/>
      <geometry><cylinder"#, r#"<origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <geometry><cylinder"#);
    let m = parse("down.urdf", &text);
    assert!(close(m.com_distance_m, 0.25, 1e-12));
    assert_eq!(m.pendulum_joint.sign, 1.0);
    assert!(close(m.pendulum_joint.offset, PI, 1e-12), "offset = {}, expected π", m.pendulum_joint.offset);
    for q in [-1.0, 0.0, 0.4, 2.5] {
        let expected = physical_theta(&IDENTITY, [0.0, -1.0, 0.0], [0.0, 0.0, -0.25], q);
        assert!(same_angle(m.pendulum_joint.to_physical(q), expected), "q = {q}");
    }
    // In the pendulum frame the rod still points along +y (θ = 0 upright).
    let rod = &m.geometry.pendulum_visual[0];
    assert!(close(rod.x_m, 0.0, 1e-12) && close(rod.y_m, 0.25, 1e-12), "{rod:?}");
}

#[test]
fn reversed_prismatic_axis_flips_the_cart_sign() {
    let text = edit(MINIMAL, r#"<axis xyz="1 0 0"/>"#, r#"<axis xyz="-1 0 0"/>"#);
    let m = parse("reversed.urdf", &text);
    assert_eq!(m.cart_joint.sign, -1.0);
    assert_eq!(m.cart_joint.to_physical(0.1), -0.1);
    assert_eq!(m.cart_joint.to_urdf(0.25), -0.25);
    assert!(close(m.travel_half_m, 0.3, 1e-12));
}

#[test]
fn asymmetric_rail_limits_measure_x_from_the_midpoint() {
    let text = edit(MINIMAL, r#"lower="-0.3" upper="0.3""#, r#"lower="-0.2" upper="0.6""#);
    // A rail bar centred on the middle of the travel (URDF x = 0.2).
    let text = edit(&text, r#"<link name="rail"/>"#, r#"<link name="rail">
    <visual><origin xyz="0.2 0 -0.02" rpy="0 0 0"/><geometry><box size="0.9 0.04 0.01"/></geometry></visual>
  </link>"#);
    let m = parse("asym.urdf", &text);
    assert!(close(m.travel_half_m, 0.4, 1e-12), "travel ±{}", m.travel_half_m);
    assert_eq!(m.cart_joint.sign, 1.0);
    assert!(close(m.cart_joint.offset, -0.2, 1e-12), "offset = {}", m.cart_joint.offset);
    assert!(close(m.cart_joint.to_physical(0.2), 0.0, 1e-12));
    assert!(close(m.cart_joint.to_physical(0.6), 0.4, 1e-12));
    assert!(close(m.cart_joint.to_physical(-0.2), -0.4, 1e-12));
    assert!(close(m.cart_joint.to_urdf(0.0), 0.2, 1e-12));
    // The fixed geometry's origin is the track centre too.
    let bar = &m.geometry.fixed_visual[0];
    assert!(close(bar.x_m, 0.0, 1e-12) && close(bar.y_m, -0.02, 1e-12), "{bar:?}");

    // Reversed axis with the same limits: q = 0.2 is still x = 0, q = 0.6 is x = −0.4.
    let rev = edit(&text, r#"<axis xyz="1 0 0"/>"#, r#"<axis xyz="-1 0 0"/>"#);
    let m = parse("asym_rev.urdf", &rev);
    assert!(close(m.cart_joint.to_physical(0.2), 0.0, 1e-12));
    assert!(close(m.cart_joint.to_physical(0.6), -0.4, 1e-12));
    let bar = &m.geometry.fixed_visual[0];
    // The track centre is now at world x = −0.2 (q = 0.2 along world −x), so
    // the bar, still at world x = 0.2, sits 0.4 m toward +x of it.
    assert!(close(bar.x_m, 0.4, 1e-12), "{bar:?}");
}

#[test]
fn rod_and_bob_give_composite_mass_com_and_inertia() {
    let m = parse("rod_and_bob.urdf", ROD_AND_BOB);
    // By hand: rod 0.1 kg with its COM at 0.2 m and I_c = 0.00133333 (m L²/12);
    // bob 0.3 kg at 0.4 m with I_c = 0.000048 (2/5 m r², r = 0.02).
    let (m_rod, z_rod, i_rod): (f64, f64, f64) = (0.1, 0.2, 0.00133333);
    let (m_bob, z_bob, i_bob): (f64, f64, f64) = (0.3, 0.4, 0.000048);
    let mass = m_rod + m_bob;
    let com = (m_rod * z_rod + m_bob * z_bob) / mass; // 0.35
    let inertia = i_rod + m_rod * (z_rod - com).powi(2) + i_bob + m_bob * (z_bob - com).powi(2);
    assert!(close(m.pendulum_mass_kg, mass, 1e-12), "m = {}", m.pendulum_mass_kg);
    assert!(close(m.com_distance_m, com, 1e-12), "l = {}", m.com_distance_m);
    assert!(close(m.com_distance_m, 0.35, 1e-12));
    assert!(close(m.inertia_com_kg_m2, inertia, 1e-12), "I = {}, expected {inertia}", m.inertia_com_kg_m2);
    assert!(close(inertia, 0.00438133, 1e-12));
    // The massless imu frame adds nothing to the cart.
    assert_eq!(m.cart_mass_kg, 0.8);
    assert_eq!(m.effort_limit_n, None, "effort 0 means no limit");
    assert_eq!(m.pendulum_joint.sign, 1.0);
    assert_eq!(m.pendulum_joint.offset, 0.0);
}

#[test]
fn pitched_hinge_origin_is_accepted_and_tilts_the_zero_angle() {
    // Pitch 0.3 rad about y keeps the hinge axis along −y; the COM at local
    // z = 0.25 is then at (0.25·sin 0.3, 0.25·cos 0.3): toward +x, θ0 = −0.3.
    let text = edit(MINIMAL, r#"<origin xyz="0 0 0.03" rpy="0 0 0"/>"#, r#"<origin xyz="0 0 0.03" rpy="0 0.3 0"/>"#);
    let m = parse("pitched.urdf", &text);
    let (s, c) = 0.3f64.sin_cos();
    let pitch: M3 = [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]];
    assert!(close(m.com_distance_m, 0.25, 1e-12));
    assert!(close(m.pendulum_joint.offset, -0.3, 1e-12), "offset = {}", m.pendulum_joint.offset);
    assert!(close(m.inertia_com_kg_m2, 2e-4, 1e-15), "iyy is unchanged by a pitch");
    for q in [-1.0, 0.0, 0.5] {
        let expected = physical_theta(&pitch, [0.0, -1.0, 0.0], [0.0, 0.0, 0.25], q);
        assert!(same_angle(m.pendulum_joint.to_physical(q), expected), "q = {q}");
    }

    // Roll π turns the −y axis into +y and the COM to hang below the pivot.
    let text = edit(MINIMAL, r#"<origin xyz="0 0 0.03" rpy="0 0 0"/>"#, r#"<origin xyz="0 0 0.03" rpy="3.141592653589793 0 0"/>"#);
    let m = parse("rolled.urdf", &text);
    let roll: M3 = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]];
    assert_eq!(m.pendulum_joint.sign, -1.0);
    assert!(same_angle(m.pendulum_joint.offset, PI), "offset = {}", m.pendulum_joint.offset);
    for q in [-1.0, 0.0, 0.5] {
        let expected = physical_theta(&roll, [0.0, -1.0, 0.0], [0.0, 0.0, 0.25], q);
        assert!(same_angle(m.pendulum_joint.to_physical(q), expected), "q = {q}");
    }

    // A pitched slider whose local axis is z: pitch +π/2 takes local z to world +x.
    let text = edit(MINIMAL, r#"<origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>"#, r#"<origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
    <axis xyz="0 0 1"/>"#);
    // The cart frame is now pitched: put the hinge's pivot and the pendulum's
    // COM back above the cart in world terms by un-pitching the hinge origin.
    let text = edit(&text, r#"<origin xyz="0 0 0.03" rpy="0 0 0"/>"#, r#"<origin xyz="-0.03 0 0" rpy="0 -1.5707963267948966 0"/>"#);
    let m = parse("pitched_slider.urdf", &text);
    assert_eq!(m.cart_joint.sign, 1.0);
    assert!(close(m.com_distance_m, 0.25, 1e-12));
    assert!(close(m.pendulum_joint.offset, 0.0, 1e-9), "offset = {}", m.pendulum_joint.offset);
    assert!(close(m.pivot_in_cart_m[0], 0.0, 1e-12) && close(m.pivot_in_cart_m[1], 0.03, 1e-12), "{:?}", m.pivot_in_cart_m);
}

#[test]
fn massless_frame_fixed_to_the_cart_is_accepted() {
    let text = edit(MINIMAL, r#"<link name="pendulum">"#, r#"<link name="cart_sensor"/>
  <joint name="cart_sensor_mount" type="fixed">
    <parent link="cart"/>
    <child link="cart_sensor"/>
    <origin xyz="0.03 0 0.02" rpy="0 0 0"/>
  </joint>
  <link name="pendulum">"#);
    let m = parse("sensor.urdf", &text);
    assert_eq!(m.cart_mass_kg, 0.5);
    assert_eq!(m.pendulum_mass_kg, 0.2);
}

#[test]
fn rig_from_a_urdf_file_on_disk() {
    let dir = std::env::temp_dir().join(format!("model-urdf-parsing-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("ros_style.urdf");
    std::fs::write(&path, ROS_STYLE).unwrap();
    let rig = Rig::from_urdf_file(&path, 9.81).expect("the file parses");
    assert_eq!(rig.id, "ros_cartpole");
    assert_eq!(rig.origin, RigOrigin::Urdf(path.clone()));
    assert_eq!(rig.gravity_m_s2, 9.81);
    assert!(rig.hardware.is_none());
    assert_eq!(rig.mechanics, parse("ros_style.urdf", ROS_STYLE));
    std::fs::remove_file(&path).unwrap();

    let missing = dir.join("no_such_rig.urdf");
    let e = Rig::from_urdf_file(&missing, 9.81).unwrap_err();
    assert!(matches!(&e, ModelError::Io { file, .. } if file == &missing), "{e:?}");
    let msg = e.to_string();
    assert!(msg.contains(&missing.display().to_string()) && msg.contains("cannot read"), "{msg}");
    let _ = std::fs::remove_dir(&dir);
}
