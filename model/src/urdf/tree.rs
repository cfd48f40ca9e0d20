//! The URDF's kinematic tree: exactly one prismatic joint (the cart on the
//! rail) off the static body, exactly one revolute or continuous joint (the
//! pendulum) off the cart, any number of fixed joints fusing links into
//! bodies; which body every link belongs to, and every link's frame in the
//! world at the zero configuration.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Rotation3, Vector3};

use super::err;
use super::xml::XmlFacts;
use crate::error::ModelError;

/// A rigid transform (rotation, translation) of a link frame in the world at
/// the zero configuration.
#[derive(Clone, Copy)]
pub(super) struct Frame {
    pub rot: Rotation3<f64>,
    pub pos: Vector3<f64>,
}

impl Frame {
    fn identity() -> Frame {
        Frame { rot: Rotation3::identity(), pos: Vector3::zeros() }
    }

    pub fn compose(&self, pose: &urdf_rs::Pose) -> Frame {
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

/// The three rigid bodies a cart-pole has.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(super) enum Body {
    Fixed,
    Cart,
    Pendulum,
}

/// The tree, checked.
pub(super) struct Tree<'r> {
    pub slider: &'r urdf_rs::Joint,
    pub hinge: &'r urdf_rs::Joint,
    pub body_of: HashMap<&'r str, Body>,
    pub frames: HashMap<&'r str, Frame>,
}

impl<'r> Tree<'r> {
    pub fn of(file: &Path, robot: &'r urdf_rs::Robot, facts: &XmlFacts) -> Result<Tree<'r>, ModelError> {
        let link_pos = |name: &str| facts.links.get(name).map(|l| l.pos);
        let joint_pos = |name: &str| facts.joints.get(name).map(|j| j.pos);

        // Joint kinds and the links they name.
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

        // One parent per link, one root.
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
        for link in &robot.links {
            frame_of(link.name.as_str(), &parent_joint, &mut frames);
        }
        Ok(Tree { slider, hinge, body_of, frames })
    }
}

fn frame_of<'a>(name: &'a str, parent_joint: &HashMap<&'a str, &'a urdf_rs::Joint>, frames: &mut HashMap<&'a str, Frame>) -> Frame {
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
