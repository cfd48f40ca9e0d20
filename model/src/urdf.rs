//! URDF → [`Mechanics`]: any standard URDF describing a cart-pole, not only ours.
//!
//! urdf-rs reads the values; a light roxmltree pass first checks what urdf-rs
//! forgives silently (a link without `<inertial>` becomes mass 0, a joint
//! without `<limit>` becomes the range 0..0) and gives every complaint a line
//! and column.
//!
//! What is accepted: one root link; any number of fixed joints (they fuse
//! links into one body); exactly one prismatic joint (the cart on the rail)
//! whose parent is the static body; exactly one revolute or continuous joint
//! (the pendulum) whose parent is the cart body. The prismatic axis must be
//! horizontal (URDF ±x) and the hinge normal to the x–z plane (URDF ±y), both
//! after the joint origins' rotations.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::error::{ModelError, TextPos};
use crate::geometry::{RigGeometry, Shape2, ShapeKind};

/// How a URDF joint coordinate maps to the project's physical coordinate:
/// `physical = sign · urdf + offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointMap {
    pub sign: f64,
    pub offset: f64,
}

impl JointMap {
    pub fn to_physical(&self, urdf: f64) -> f64 {
        self.sign * urdf + self.offset
    }
    pub fn to_urdf(&self, physical: f64) -> f64 {
        (physical - self.offset) * self.sign
    }
}

/// The mechanics of a cart-pole, in the project's conventions: x from the
/// track centre along +x, θ = 0 upright, θ > 0 puts the bob toward −x.
#[derive(Debug, Clone, PartialEq)]
pub struct Mechanics {
    pub robot_name: String,
    pub cart_mass_kg: f64,
    pub pendulum_mass_kg: f64,
    /// Pivot to the pendulum's centre of mass.
    pub com_distance_m: f64,
    /// In-plane moment of inertia of the pendulum about its centre of mass.
    pub inertia_com_kg_m2: f64,
    /// The cart moves within ±travel_half_m of the track centre.
    pub travel_half_m: f64,
    pub cart_viscous_n_s_m: f64,
    pub cart_coulomb_n: f64,
    pub pivot_damping_n_m_s_rad: f64,
    pub pivot_coulomb_n_m: f64,
    /// The prismatic joint's `<limit effort>`; `None` when the URDF gives 0.
    pub effort_limit_n: Option<f64>,
    /// Pivot position in the cart frame (plane coordinates), metres.
    pub pivot_in_cart_m: [f64; 2],
    pub cart_joint_name: String,
    pub pendulum_joint_name: String,
    pub cart_joint: JointMap,
    pub pendulum_joint: JointMap,
    pub geometry: RigGeometry,
}

struct XmlFacts {
    links: HashMap<String, XmlLink>,
    joints: HashMap<String, XmlJoint>,
}

struct XmlLink {
    pos: TextPos,
    has_inertial: bool,
    /// `<inertial><mass>` and `<inertial><inertia>`, to point at a bad value.
    mass_pos: Option<TextPos>,
    inertia_pos: Option<TextPos>,
}

struct XmlJoint {
    pos: TextPos,
    has_limit: bool,
    limit_pos: Option<TextPos>,
    axis_pos: Option<TextPos>,
    dynamics_pos: Option<TextPos>,
}

fn err(file: &Path, pos: Option<TextPos>, element: impl Into<String>, message: impl Into<String>) -> ModelError {
    ModelError::Urdf { file: file.to_path_buf(), pos, element: element.into(), message: message.into() }
}

fn scan_xml(file: &Path, text: &str) -> Result<XmlFacts, ModelError> {
    let doc = roxmltree::Document::parse(text).map_err(|e| {
        let p = e.pos();
        ModelError::UrdfSyntax {
            file: file.to_path_buf(),
            pos: Some(TextPos { line: p.row as usize, column: p.col as usize }),
            message: e.to_string(),
        }
    })?;
    let pos_of = |n: roxmltree::Node| {
        let p = doc.text_pos_at(n.range().start);
        TextPos { line: p.row as usize, column: p.col as usize }
    };
    let root = doc.root_element();
    if root.tag_name().name() != "robot" {
        return Err(err(file, Some(pos_of(root)), format!("<{}>", root.tag_name().name()), "expected the root element <robot>"));
    }
    let mut links = HashMap::new();
    let mut joints = HashMap::new();
    for child in root.children().filter(|n| n.is_element()) {
        match child.tag_name().name() {
            "link" => {
                let Some(name) = child.attribute("name") else {
                    return Err(err(file, Some(pos_of(child)), "<link>", "expected a name attribute"));
                };
                let inertial = child.children().find(|n| n.has_tag_name("inertial"));
                let part = |tag: &str| inertial.and_then(|i| i.children().find(|n| n.has_tag_name(tag))).map(pos_of);
                let facts = XmlLink {
                    pos: pos_of(child),
                    has_inertial: inertial.is_some(),
                    mass_pos: part("mass"),
                    inertia_pos: part("inertia"),
                };
                if links.insert(name.to_string(), facts).is_some() {
                    return Err(err(file, Some(pos_of(child)), format!("link '{name}'"), "expected unique link names; this name is used twice"));
                }
            }
            "joint" => {
                let Some(name) = child.attribute("name") else {
                    return Err(err(file, Some(pos_of(child)), "<joint>", "expected a name attribute"));
                };
                let limit = child.children().find(|n| n.has_tag_name("limit"));
                let axis = child.children().find(|n| n.has_tag_name("axis"));
                let dynamics = child.children().find(|n| n.has_tag_name("dynamics"));
                let facts = XmlJoint {
                    pos: pos_of(child),
                    has_limit: limit.is_some(),
                    limit_pos: limit.map(pos_of),
                    axis_pos: axis.map(pos_of),
                    dynamics_pos: dynamics.map(pos_of),
                };
                if joints.insert(name.to_string(), facts).is_some() {
                    return Err(err(file, Some(pos_of(child)), format!("joint '{name}'"), "expected unique joint names; this name is used twice"));
                }
            }
            _ => {} // <material>, <transmission>, <gazebo>, ... carry nothing we need
        }
    }
    Ok(XmlFacts { links, joints })
}

/// A rigid transform (rotation, translation) of a link frame in the world at
/// the zero configuration.
#[derive(Clone, Copy)]
struct Frame {
    rot: Rotation3<f64>,
    pos: Vector3<f64>,
}

impl Frame {
    fn identity() -> Frame {
        Frame { rot: Rotation3::identity(), pos: Vector3::zeros() }
    }
    fn compose(&self, pose: &urdf_rs::Pose) -> Frame {
        let local = pose_rotation(pose);
        let t = Vector3::new(pose.xyz.0[0], pose.xyz.0[1], pose.xyz.0[2]);
        Frame { rot: self.rot * local, pos: self.pos + self.rot * t }
    }
}

fn pose_rotation(pose: &urdf_rs::Pose) -> Rotation3<f64> {
    // URDF rpy: roll about x, then pitch about y, then yaw about z, all about
    // fixed axes; nalgebra's from_euler_angles is the same composition.
    Rotation3::from_euler_angles(pose.rpy.0[0], pose.rpy.0[1], pose.rpy.0[2])
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Body {
    Fixed,
    Cart,
    Pendulum,
}

/// Parse a URDF file from disk.
pub fn read_urdf_file(path: &Path) -> Result<Mechanics, ModelError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| ModelError::Io { file: path.to_path_buf(), message: e.to_string() })?;
    parse_urdf(path, &text)
}

/// Parse URDF text; `file` names it in error messages.
pub fn parse_urdf(file: &Path, text: &str) -> Result<Mechanics, ModelError> {
    let facts = scan_xml(file, text)?;
    let robot = urdf_rs::read_from_string(text)
        .map_err(|e| ModelError::UrdfSyntax { file: file.to_path_buf(), pos: None, message: e.to_string() })?;
    let link_pos = |name: &str| facts.links.get(name).map(|l| l.pos);
    let joint_pos = |name: &str| facts.joints.get(name).map(|j| j.pos);

    // Joint kinds and the tree.
    let mut prismatic = Vec::new();
    let mut hinges = Vec::new();
    for j in &robot.joints {
        use urdf_rs::JointType as T;
        match j.joint_type {
            T::Prismatic => prismatic.push(j),
            T::Revolute | T::Continuous => hinges.push(j),
            T::Fixed => {}
            ref other => {
                return Err(err(file, joint_pos(&j.name), format!("joint '{}'", j.name),
                    format!("type {other:?} is not supported: expected fixed, prismatic, revolute or continuous")));
            }
        }
        for (role, link) in [("parent", &j.parent.link), ("child", &j.child.link)] {
            if !facts.links.contains_key(link.as_str()) {
                return Err(err(file, joint_pos(&j.name), format!("joint '{}'", j.name),
                    format!("its {role} link '{link}' is not defined: expected a <link name=\"{link}\">")));
            }
        }
    }
    let names = |js: &[&urdf_rs::Joint]| js.iter().map(|j| format!("'{}'", j.name)).collect::<Vec<_>>().join(", ");
    if prismatic.len() != 1 {
        let pos = prismatic.get(1).and_then(|j| joint_pos(&j.name));
        return Err(err(file, pos, "<joint type=\"prismatic\">", format!(
            "expected exactly one prismatic joint (the cart on the rail), found {}{}",
            prismatic.len(), if prismatic.is_empty() { String::new() } else { format!(": {}", names(&prismatic)) })));
    }
    if hinges.len() != 1 {
        let pos = hinges.get(1).and_then(|j| joint_pos(&j.name));
        return Err(err(file, pos, "<joint type=\"revolute|continuous\">", format!(
            "expected exactly one revolute or continuous joint (the pendulum hinge), found {}{}",
            hinges.len(), if hinges.is_empty() { String::new() } else { format!(": {}", names(&hinges)) })));
    }
    let slider = prismatic[0];
    let hinge = hinges[0];

    let mut parent_joint: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
    for j in &robot.joints {
        if let Some(first) = parent_joint.insert(j.child.link.as_str(), j) {
            return Err(err(file, joint_pos(&j.name), format!("joint '{}'", j.name), format!(
                "link '{}' is already the child of joint '{}': expected a tree (each link has one parent)",
                j.child.link, first.name)));
        }
    }
    let roots: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).filter(|n| !parent_joint.contains_key(n)).collect();
    if roots.len() != 1 {
        return Err(err(file, None, "<robot>", format!(
            "expected one root link (the world or the rail) with every other link connected to it, found {} roots: {}",
            roots.len(), roots.join(", "))));
    }

    // Which body each link belongs to, walking up to the root.
    let mut body_of: HashMap<&str, Body> = HashMap::new();
    for link in &robot.links {
        let mut body = Body::Fixed;
        let mut cur = link.name.as_str();
        let mut seen = 0usize;
        while let Some(j) = parent_joint.get(cur) {
            if j.name == hinge.name {
                body = Body::Pendulum;
                break;
            }
            if j.name == slider.name {
                body = Body::Cart;
                break;
            }
            cur = j.parent.link.as_str();
            seen += 1;
            if seen > robot.joints.len() {
                return Err(err(file, link_pos(&link.name), format!("link '{}'", link.name), "is part of a joint loop: expected a tree"));
            }
        }
        body_of.insert(link.name.as_str(), body);
    }
    let chain_msg = "expected the chain rail → (prismatic) → cart → (revolute) → pendulum";
    if body_of.get(slider.parent.link.as_str()) != Some(&Body::Fixed) {
        return Err(err(file, joint_pos(&slider.name), format!("joint '{}'", slider.name), format!(
            "its parent '{}' moves: {chain_msg}", slider.parent.link)));
    }
    if body_of.get(hinge.parent.link.as_str()) != Some(&Body::Cart) {
        return Err(err(file, joint_pos(&hinge.name), format!("joint '{}'", hinge.name), format!(
            "its parent '{}' is not the cart (the child of the prismatic joint '{}'): {chain_msg}",
            hinge.parent.link, slider.name)));
    }

    // World frames at the zero configuration.
    let mut frames: HashMap<&str, Frame> = HashMap::new();
    fn frame_of<'a>(
        name: &'a str,
        parent_joint: &HashMap<&'a str, &'a urdf_rs::Joint>,
        frames: &mut HashMap<&'a str, Frame>,
    ) -> Frame {
        if let Some(f) = frames.get(name) {
            return *f;
        }
        let f = match parent_joint.get(name) {
            None => Frame::identity(),
            Some(j) => frame_of(j.parent.link.as_str(), parent_joint, frames).compose(&j.origin),
        };
        frames.insert(name, f);
        f
    }
    for link in &robot.links {
        frame_of(link.name.as_str(), &parent_joint, &mut frames);
    }

    // The cart joint: axis along world ±x, limits required.
    let slider_frame = frames[slider.child.link.as_str()];
    let slider_facts = &facts.joints[slider.name.as_str()];
    let axis_world = unit_axis(file, slider, slider_facts, &slider_frame)?;
    if axis_world.x.abs() < 1.0 - 1e-6 {
        return Err(err(file, slider_facts.axis_pos.or(Some(slider_facts.pos)), format!("joint '{}' <axis>", slider.name), format!(
            "the prismatic axis is ({:.3}, {:.3}, {:.3}) in the world: expected it along x (horizontal, in the x–z motion plane)",
            axis_world.x, axis_world.y, axis_world.z)));
    }
    if !slider_facts.has_limit {
        return Err(err(file, Some(slider_facts.pos), format!("joint '{}'", slider.name),
            "a prismatic joint needs <limit lower upper effort velocity> (without it urdf-rs reads the range 0..0): expected the rail's usable travel"));
    }
    let (lower, upper) = (slider.limit.lower, slider.limit.upper);
    if !(lower.is_finite() && upper.is_finite() && upper > lower) {
        return Err(err(file, slider_facts.limit_pos, format!("joint '{}' <limit>", slider.name), format!(
            "lower = {lower}, upper = {upper}: expected finite lower < upper (the usable travel)")));
    }
    let sign_x = axis_world.x.signum();
    let cart_joint = JointMap { sign: sign_x, offset: -sign_x * 0.5 * (lower + upper) };
    // The track centre (physical x = 0) in the world: the cart joint frame
    // moved to the middle of the limits along the joint axis.
    let track_centre = slider_frame.pos + axis_world * (0.5 * (lower + upper));
    let effort = slider.limit.effort;
    if !(effort.is_finite() && effort >= 0.0) {
        return Err(err(file, slider_facts.limit_pos, format!("joint '{}' <limit effort>", slider.name), format!(
            "effort = {effort}: expected the motor's force limit in newtons, ≥ 0 (0 = no limit)")));
    }
    let (cart_viscous, cart_coulomb) = dynamics_of(file, slider, slider_facts)?;

    // The hinge: axis along world ±y.
    let hinge_frame = frames[hinge.child.link.as_str()];
    let hinge_facts = &facts.joints[hinge.name.as_str()];
    let hinge_axis = unit_axis(file, hinge, hinge_facts, &hinge_frame)?;
    if hinge_axis.y.abs() < 1.0 - 1e-6 {
        return Err(err(file, hinge_facts.axis_pos.or(Some(hinge_facts.pos)), format!("joint '{}' <axis>", hinge.name), format!(
            "the hinge axis is ({:.3}, {:.3}, {:.3}) in the world: expected it normal to the x–z motion plane (along ±y)",
            hinge_axis.x, hinge_axis.y, hinge_axis.z)));
    }
    let sign_y = hinge_axis.y.signum();
    let (pivot_damping, pivot_coulomb) = dynamics_of(file, hinge, hinge_facts)?;

    // Mass properties of the cart and pendulum bodies.
    let mut cart_mass = 0.0;
    let mut pend_mass = 0.0;
    let mut pend_moment = Vector3::zeros();
    for link in &robot.links {
        let body = body_of[link.name.as_str()];
        if body == Body::Fixed {
            continue;
        }
        let primary = link.name == slider.child.link || link.name == hinge.child.link;
        let lf = &facts.links[link.name.as_str()];
        if !lf.has_inertial {
            if primary {
                return Err(err(file, Some(lf.pos), format!("link '{}'", link.name), format!(
                    "has no <inertial> (urdf-rs would silently give it mass 0): expected <inertial> with <mass> and <inertia> for the {}",
                    if body == Body::Cart { "cart" } else { "pendulum" })));
            }
            continue; // a massless frame fixed to a moving body
        }
        let m = link.inertial.mass.value;
        if !(m.is_finite() && m > 0.0) {
            return Err(err(file, lf.mass_pos.or(Some(lf.pos)), format!("link '{}' <mass>", link.name), format!("mass = {m}: expected a positive mass in kg")));
        }
        let i = &link.inertial.inertia;
        for (n, v) in [("ixx", i.ixx), ("iyy", i.iyy), ("izz", i.izz)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(err(file, lf.inertia_pos.or(Some(lf.pos)), format!("link '{}' <inertia {n}>", link.name), format!("{n} = {v}: expected a moment of inertia ≥ 0 in kg·m²")));
            }
        }
        let com = frames[link.name.as_str()].compose(&link.inertial.origin).pos;
        match body {
            Body::Cart => cart_mass += m,
            Body::Pendulum => {
                pend_mass += m;
                pend_moment += com * m;
            }
            Body::Fixed => unreachable!(),
        }
    }
    let pivot = hinge_frame.pos;
    let com = pend_moment / pend_mass;
    let mut inertia_com = 0.0;
    for link in &robot.links {
        if body_of[link.name.as_str()] != Body::Pendulum || !facts.links[link.name.as_str()].has_inertial {
            continue;
        }
        let lf = frames[link.name.as_str()].compose(&link.inertial.origin);
        let i = &link.inertial.inertia;
        let local = Matrix3::new(i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz);
        let world = lf.rot.matrix() * local * lf.rot.matrix().transpose();
        let d = lf.pos - com;
        inertia_com += world[(1, 1)] + link.inertial.mass.value * (d.x * d.x + d.z * d.z);
    }
    let rel = com - pivot;
    let l = (rel.x * rel.x + rel.z * rel.z).sqrt();
    if l < 1e-9 {
        return Err(err(file, link_pos(&hinge.child.link), format!("link '{}' <inertial>", hinge.child.link),
            "the pendulum's centre of mass lies on the hinge axis: expected it at a distance from the pivot"));
    }
    // θ of the zero configuration, then how a hinge rotation moves θ: a
    // rotation about world +y swings an upright bob toward +x, i.e. θ falls.
    // atan2 gives −π for a bob hanging straight down (−0.0 in x): report
    // θ0 in (−π, π] so "hanging down" is always +π.
    let mut theta0 = (-rel.x).atan2(rel.z);
    if theta0 <= -std::f64::consts::PI {
        theta0 += 2.0 * std::f64::consts::PI;
    }
    let pendulum_joint = JointMap { sign: -sign_y, offset: theta0 };

    // Cart-frame quantities are relative to where the cart sits at q = 0.
    let cart_origin = slider_frame.pos;
    let pivot_in_cart = pivot - cart_origin;

    let ctx = GeometryCtx { robot: &robot, frames: &frames, body_of: &body_of, track_centre, cart_origin, pivot, theta0 };
    let geometry = ctx.collect();

    Ok(Mechanics {
        robot_name: robot.name.clone(),
        cart_mass_kg: cart_mass,
        pendulum_mass_kg: pend_mass,
        com_distance_m: l,
        inertia_com_kg_m2: inertia_com,
        travel_half_m: 0.5 * (upper - lower),
        cart_viscous_n_s_m: cart_viscous,
        cart_coulomb_n: cart_coulomb,
        pivot_damping_n_m_s_rad: pivot_damping,
        pivot_coulomb_n_m: pivot_coulomb,
        effort_limit_n: if effort > 0.0 { Some(effort) } else { None },
        pivot_in_cart_m: [pivot_in_cart.x, pivot_in_cart.z],
        cart_joint_name: slider.name.clone(),
        pendulum_joint_name: hinge.name.clone(),
        cart_joint,
        pendulum_joint,
        geometry,
    })
}

fn unit_axis(file: &Path, joint: &urdf_rs::Joint, facts: &XmlJoint, child_frame: &Frame) -> Result<Vector3<f64>, ModelError> {
    let a = Vector3::new(joint.axis.xyz.0[0], joint.axis.xyz.0[1], joint.axis.xyz.0[2]);
    let n = a.norm();
    if !(n.is_finite() && n > 1e-12) {
        return Err(err(file, facts.axis_pos.or(Some(facts.pos)), format!("joint '{}' <axis>", joint.name), "expected a non-zero axis vector"));
    }
    Ok(child_frame.rot * (a / n))
}

fn dynamics_of(file: &Path, joint: &urdf_rs::Joint, facts: &XmlJoint) -> Result<(f64, f64), ModelError> {
    let Some(d) = &joint.dynamics else { return Ok((0.0, 0.0)) };
    for (n, v) in [("damping", d.damping), ("friction", d.friction)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(err(file, facts.dynamics_pos.or(Some(facts.pos)), format!("joint '{}' <dynamics {n}>", joint.name), format!("{n} = {v}: expected a value ≥ 0")));
        }
    }
    Ok((d.damping, d.friction))
}

struct GeometryCtx<'a> {
    robot: &'a urdf_rs::Robot,
    frames: &'a HashMap<&'a str, Frame>,
    body_of: &'a HashMap<&'a str, Body>,
    /// Where physical x = 0 lies: the origin of the fixed geometry.
    track_centre: Vector3<f64>,
    cart_origin: Vector3<f64>,
    pivot: Vector3<f64>,
    theta0: f64,
}

impl GeometryCtx<'_> {
    fn collect(&self) -> RigGeometry {
        let mut g = RigGeometry::default();
        let materials: HashMap<&str, [f32; 4]> = self
            .robot
            .materials
            .iter()
            .filter_map(|m| m.color.as_ref().map(|c| (m.name.as_str(), rgba(&c.rgba.0))))
            .collect();
        for link in &self.robot.links {
            let body = self.body_of[link.name.as_str()];
            let frame = self.frames[link.name.as_str()];
            for (i, v) in link.visual.iter().enumerate() {
                let name = format!("{}/{}", link.name, v.name.clone().unwrap_or_else(|| format!("visual{i}")));
                let color = v.material.as_ref().and_then(|m| {
                    m.color.as_ref().map(|c| rgba(&c.rgba.0)).or_else(|| materials.get(m.name.as_str()).copied())
                });
                match self.project(&name, &frame.compose(&v.origin), &v.geometry, body, color) {
                    Some(s) => self.visual_list(&mut g, body).push(s),
                    None => g.skipped_meshes.push(name),
                }
            }
            for (i, c) in link.collision.iter().enumerate() {
                let name = format!("{}/{}", link.name, c.name.clone().unwrap_or_else(|| format!("collision{i}")));
                match self.project(&name, &frame.compose(&c.origin), &c.geometry, body, None) {
                    Some(s) => self.collision_list(&mut g, body).push(s),
                    None => g.skipped_meshes.push(name),
                }
            }
        }
        g
    }

    fn visual_list<'g>(&self, g: &'g mut RigGeometry, body: Body) -> &'g mut Vec<Shape2> {
        match body {
            Body::Fixed => &mut g.fixed_visual,
            Body::Cart => &mut g.cart_visual,
            Body::Pendulum => &mut g.pendulum_visual,
        }
    }

    fn collision_list<'g>(&self, g: &'g mut RigGeometry, body: Body) -> &'g mut Vec<Shape2> {
        match body {
            Body::Fixed => &mut g.fixed_collision,
            Body::Cart => &mut g.cart_collision,
            Body::Pendulum => &mut g.pendulum_collision,
        }
    }

    /// Project a 3D shape at world frame `f` onto the plane, in its body's frame.
    fn project(&self, name: &str, f: &Frame, geom: &urdf_rs::Geometry, body: Body, rgba: Option<[f32; 4]>) -> Option<Shape2> {
        let r = f.rot.matrix();
        // In-plane angle of the shape's local x axis (plane x = URDF x, plane y = URDF z).
        let planar = r[(1, 1)].abs() > 1.0 - 1e-9;
        let angle = r[(2, 0)].atan2(r[(0, 0)]);
        let aabb = |half: Vector3<f64>| {
            let hx = (0..3).map(|k| r[(0, k)].abs() * half[k]).sum::<f64>();
            let hz = (0..3).map(|k| r[(2, k)].abs() * half[k]).sum::<f64>();
            (ShapeKind::Rect { half_x_m: hx, half_y_m: hz }, 0.0)
        };
        let (kind, angle) = match geom {
            urdf_rs::Geometry::Box { size } => {
                let half = Vector3::new(size.0[0], size.0[1], size.0[2]) * 0.5;
                if planar { (ShapeKind::Rect { half_x_m: half.x, half_y_m: half.z }, angle) } else { aabb(half) }
            }
            urdf_rs::Geometry::Sphere { radius } => (ShapeKind::Circle { radius_m: *radius }, 0.0),
            urdf_rs::Geometry::Cylinder { radius, length } | urdf_rs::Geometry::Capsule { radius, length } => {
                let axis = r.column(2);
                let capsule = matches!(geom, urdf_rs::Geometry::Capsule { .. });
                if axis.y.abs() > 1.0 - 1e-9 {
                    (ShapeKind::Circle { radius_m: *radius }, 0.0)
                } else if axis.y.abs() < 1e-9 {
                    // Axis in the plane: a rectangle (or capsule) along it.
                    let a = axis.z.atan2(axis.x);
                    if capsule {
                        (ShapeKind::Capsule { half_length_m: 0.5 * length, radius_m: *radius }, a)
                    } else {
                        (ShapeKind::Rect { half_x_m: 0.5 * length, half_y_m: *radius }, a)
                    }
                } else {
                    aabb(Vector3::new(*radius, *radius, 0.5 * length + if capsule { *radius } else { 0.0 }))
                }
            }
            urdf_rs::Geometry::Mesh { .. } => return None,
        };
        let (x, y, angle) = match body {
            Body::Fixed => (f.pos.x - self.track_centre.x, f.pos.z - self.track_centre.z, angle),
            Body::Cart => (f.pos.x - self.cart_origin.x, f.pos.z - self.cart_origin.z, angle),
            Body::Pendulum => {
                // Undo the zero configuration's θ0 so the frame reads θ = 0 upright.
                let (dx, dz) = (f.pos.x - self.pivot.x, f.pos.z - self.pivot.z);
                let (s, c) = (-self.theta0).sin_cos();
                (c * dx - s * dz, s * dx + c * dz, angle - self.theta0)
            }
        };
        Some(Shape2 { name: name.to_string(), kind, x_m: x, y_m: y, angle_rad: angle, rgba })
    }
}

fn rgba(c: &[f64; 4]) -> [f32; 4] {
    [c[0] as f32, c[1] as f32, c[2] as f32, c[3] as f32]
}

/// The file name to show for embedded text.
pub fn embedded_path(name: &str) -> PathBuf {
    PathBuf::from(format!("<embedded>/{name}"))
}
