//! Planar geometry of the rig, projected from the URDF's 3D shapes onto the
//! motion plane (URDF x, z → plane x, y).

/// A shape in the motion plane, placed in the frame of the body it belongs to.
#[derive(Debug, Clone, PartialEq)]
pub struct Shape2 {
    /// `link/visual-name` or `link/collision#i`: where it came from.
    pub name: String,
    pub kind: ShapeKind,
    /// Centre in the body frame, metres.
    pub x_m: f64,
    pub y_m: f64,
    /// Rotation in the plane, counter-clockwise, radians.
    pub angle_rad: f64,
    /// RGBA from the URDF material, when the URDF gives one.
    pub rgba: Option<[f32; 4]>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ShapeKind {
    Rect { half_x_m: f64, half_y_m: f64 },
    Circle { radius_m: f64 },
    /// A segment of length 2·half_length along the shape's local x, swept by a radius.
    Capsule { half_length_m: f64, radius_m: f64 },
}

/// Shapes of the three bodies. Frames: `fixed` in the world (origin at the
/// track centre, y up); `cart` in the cart frame (origin at the cart joint);
/// `pendulum` in the pendulum frame (origin at the pivot, the COM on +y when
/// θ = 0, rotating with θ counter-clockwise as the bob moves toward −x).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RigGeometry {
    pub fixed_visual: Vec<Shape2>,
    pub fixed_collision: Vec<Shape2>,
    pub cart_visual: Vec<Shape2>,
    pub cart_collision: Vec<Shape2>,
    pub pendulum_visual: Vec<Shape2>,
    pub pendulum_collision: Vec<Shape2>,
    /// Mesh geometry cannot be projected without loading the mesh: it is listed
    /// here so tools can say what they did not draw.
    pub skipped_meshes: Vec<String>,
}
