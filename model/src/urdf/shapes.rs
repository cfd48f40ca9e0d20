//! The links' visual and collision shapes, projected onto the motion
//! plane in their body's frame (meshes are skipped and listed).

use std::collections::HashMap;

use nalgebra::Vector3;

use super::tree::{Body, Frame};
use crate::geometry::{RigGeometry, Shape2, ShapeKind};

pub(super) struct GeometryCtx<'a> {
    pub robot: &'a urdf_rs::Robot,
    pub frames: &'a HashMap<&'a str, Frame>,
    pub body_of: &'a HashMap<&'a str, Body>,
    /// Where physical x = 0 lies: the origin of the fixed geometry.
    pub track_centre: Vector3<f64>,
    pub cart_origin: Vector3<f64>,
    pub pivot: Vector3<f64>,
    pub theta0: f64,
}

impl GeometryCtx<'_> {
    pub fn collect(&self) -> RigGeometry {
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

