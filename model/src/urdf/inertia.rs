//! The bodies' mass properties: the cart's mass, and the pendulum's mass,
//! centre of mass and in-plane inertia about it, summed over every link a
//! body's fixed joints fuse into it.

use std::path::Path;

use nalgebra::{Matrix3, Vector3};

use super::err;
use super::tree::{Body, Tree};
use super::xml::XmlFacts;
use crate::error::ModelError;

pub(super) struct MassProperties {
    pub cart_mass_kg: f64,
    pub pendulum_mass_kg: f64,
    /// The pendulum's centre of mass in the world at q = 0.
    pub pendulum_com: Vector3<f64>,
    /// About the centre of mass, in the x–z plane (about world y).
    pub inertia_com_kg_m2: f64,
}

pub(super) fn mass_properties(file: &Path, robot: &urdf_rs::Robot, tree: &Tree, facts: &XmlFacts) -> Result<MassProperties, ModelError> {
    let (slider, hinge) = (tree.slider, tree.hinge);
    let mut cart_mass = 0.0;
    let mut pend_mass = 0.0;
    let mut pend_moment = Vector3::zeros();
    for link in &robot.links {
        let body = tree.body_of[link.name.as_str()];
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
        let com = tree.frames[link.name.as_str()].compose(&link.inertial.origin).pos;
        match body {
            Body::Cart => cart_mass += m,
            Body::Pendulum => {
                pend_mass += m;
                pend_moment += com * m;
            }
            Body::Fixed => unreachable!(),
        }
    }
    let com = pend_moment / pend_mass;
    let mut inertia_com = 0.0;
    for link in &robot.links {
        if tree.body_of[link.name.as_str()] != Body::Pendulum || !facts.links[link.name.as_str()].has_inertial {
            continue;
        }
        let lf = tree.frames[link.name.as_str()].compose(&link.inertial.origin);
        let i = &link.inertial.inertia;
        let local = Matrix3::new(i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz);
        let world = lf.rot.matrix() * local * lf.rot.matrix().transpose();
        let d = lf.pos - com;
        inertia_com += world[(1, 1)] + link.inertial.mass.value * (d.x * d.x + d.z * d.z);
    }
    Ok(MassProperties { cart_mass_kg: cart_mass, pendulum_mass_kg: pend_mass, pendulum_com: com, inertia_com_kg_m2: inertia_com })
}
