//! The two moving joints: the cart's prismatic joint along world ±x with
//! its limits (the usable travel), effort and friction; the pendulum's hinge
//! about world ±y with its damping.

use std::path::Path;

use nalgebra::Vector3;

use super::tree::{Frame, Tree};
use super::xml::{XmlFacts, XmlJoint};
use super::{JointMap, err};
use crate::error::ModelError;

/// What the cart's joint says.
pub(super) struct CartJoint {
    pub map: JointMap,
    /// Where physical x = 0 lies in the world: the joint frame moved to
    /// the middle of the limits along the axis.
    pub track_centre: Vector3<f64>,
    /// The cart joint frame's origin at q = 0.
    pub origin: Vector3<f64>,
    pub travel_half_m: f64,
    /// `<limit effort>`, N (0: no limit).
    pub effort_n: f64,
    pub viscous_n_s_m: f64,
    pub coulomb_n: f64,
}

/// What the hinge says.
pub(super) struct Hinge {
    /// +1 when the hinge axis is world +y.
    pub sign_y: f64,
    pub pivot: Vector3<f64>,
    pub damping_n_m_s_rad: f64,
    pub coulomb_n_m: f64,
}

pub(super) fn cart_joint(file: &Path, tree: &Tree, facts: &XmlFacts) -> Result<CartJoint, ModelError> {
    let slider = tree.slider;
    let slider_frame = tree.frames[slider.child.link.as_str()];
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
    let effort = slider.limit.effort;
    if !(effort.is_finite() && effort >= 0.0) {
        return Err(err(file, slider_facts.limit_pos, format!("joint '{}' <limit effort>", slider.name), format!(
            "effort = {effort}: expected the motor's force limit in newtons, ≥ 0 (0 = no limit)")));
    }
    let (viscous, coulomb) = dynamics_of(file, slider, slider_facts)?;
    Ok(CartJoint {
        map: JointMap { sign: sign_x, offset: -sign_x * 0.5 * (lower + upper) },
        track_centre: slider_frame.pos + axis_world * (0.5 * (lower + upper)),
        origin: slider_frame.pos,
        travel_half_m: 0.5 * (upper - lower),
        effort_n: effort,
        viscous_n_s_m: viscous,
        coulomb_n: coulomb,
    })
}

pub(super) fn hinge(file: &Path, tree: &Tree, facts: &XmlFacts) -> Result<Hinge, ModelError> {
    let hinge = tree.hinge;
    let hinge_frame = tree.frames[hinge.child.link.as_str()];
    let hinge_facts = &facts.joints[hinge.name.as_str()];
    let hinge_axis = unit_axis(file, hinge, hinge_facts, &hinge_frame)?;
    if hinge_axis.y.abs() < 1.0 - 1e-6 {
        return Err(err(file, hinge_facts.axis_pos.or(Some(hinge_facts.pos)), format!("joint '{}' <axis>", hinge.name), format!(
            "the hinge axis is ({:.3}, {:.3}, {:.3}) in the world: expected it normal to the x–z motion plane (along ±y)",
            hinge_axis.x, hinge_axis.y, hinge_axis.z)));
    }
    let (damping, coulomb) = dynamics_of(file, hinge, hinge_facts)?;
    Ok(Hinge { sign_y: hinge_axis.y.signum(), pivot: hinge_frame.pos, damping_n_m_s_rad: damping, coulomb_n_m: coulomb })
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
