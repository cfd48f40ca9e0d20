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

//!
//! The steps, a module each: [`xml`] (positions and what urdf-rs forgives),
//! [`tree`] (joints, bodies, frames), [`joints`] (the cart's and the
//! pendulum's joint), [`inertia`] (mass properties), [`shapes`] (geometry
//! on the motion plane).

use std::path::{Path, PathBuf};

use crate::error::{ModelError, TextPos};
use crate::geometry::RigGeometry;

mod inertia;
mod joints;
mod shapes;
mod tree;
mod xml;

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

pub(crate) fn err(file: &Path, pos: Option<TextPos>, element: impl Into<String>, message: impl Into<String>) -> ModelError {
    ModelError::Urdf { file: file.to_path_buf(), pos, element: element.into(), message: message.into() }
}

/// Parse a URDF file from disk.
pub fn read_urdf_file(path: &Path) -> Result<Mechanics, ModelError> {
    let text = crate::text_file::read_bounded(path, crate::text_file::MAX_TEXT_FILE_BYTES)
        .map_err(|message| ModelError::Io { file: path.to_path_buf(), message })?;
    parse_urdf(path, &text)
}

/// Parse URDF text; `file` names it in error messages.
pub fn parse_urdf(file: &Path, text: &str) -> Result<Mechanics, ModelError> {
    // Before any recursive parser sees it: a deep nest would overflow the
    // stack (an abort, not an error).
    xml::check_depth(file, text, xml::MAX_DEPTH)?;
    let facts = xml::scan(file, text)?;
    let robot = urdf_rs::read_from_string(text)
        .map_err(|e| ModelError::UrdfSyntax { file: file.to_path_buf(), pos: None, message: e.to_string() })?;
    xml::check_names(file, &robot, &facts)?;
    let tree = tree::Tree::of(file, &robot, &facts)?;
    let cart = joints::cart_joint(file, &tree, &facts)?;
    let hinge = joints::hinge(file, &tree, &facts)?;
    let mass = inertia::mass_properties(file, &robot, &tree, &facts)?;

    let rel = mass.pendulum_com - hinge.pivot;
    let l = (rel.x * rel.x + rel.z * rel.z).sqrt();
    if l < 1e-9 {
        let child = &tree.hinge.child.link;
        return Err(err(file, facts.links.get(child.as_str()).map(|f| f.pos), format!("link '{child}' <inertial>"),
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
    // Cart-frame quantities are relative to where the cart sits at q = 0.
    let pivot_in_cart = hinge.pivot - cart.origin;
    let geometry: RigGeometry = shapes::GeometryCtx {
        robot: &robot,
        frames: &tree.frames,
        body_of: &tree.body_of,
        track_centre: cart.track_centre,
        cart_origin: cart.origin,
        pivot: hinge.pivot,
        theta0,
    }
    .collect();

    Ok(Mechanics {
        robot_name: robot.name.clone(),
        cart_mass_kg: mass.cart_mass_kg,
        pendulum_mass_kg: mass.pendulum_mass_kg,
        com_distance_m: l,
        inertia_com_kg_m2: mass.inertia_com_kg_m2,
        travel_half_m: cart.travel_half_m,
        cart_viscous_n_s_m: cart.viscous_n_s_m,
        cart_coulomb_n: cart.coulomb_n,
        pivot_damping_n_m_s_rad: hinge.damping_n_m_s_rad,
        pivot_coulomb_n_m: hinge.coulomb_n_m,
        effort_limit_n: if cart.effort_n > 0.0 { Some(cart.effort_n) } else { None },
        pivot_in_cart_m: [pivot_in_cart.x, pivot_in_cart.z],
        cart_joint_name: tree.slider.name.clone(),
        pendulum_joint_name: tree.hinge.name.clone(),
        cart_joint: cart.map,
        pendulum_joint: JointMap { sign: -hinge.sign_y, offset: theta0 },
        geometry,
    })
}

/// The file name to show for embedded text.
pub fn embedded_path(name: &str) -> PathBuf {
    PathBuf::from(format!("<embedded>/{name}"))
}
