//! The limit switch at one end of the track: a parry2d intersection test
//! between the cart's collision shapes and the switch's actuation region.

use model::Rig;
use model::geometry::{Shape2, ShapeKind};
use parry2d_f64::math::{Pose, Vector};
use parry2d_f64::query::intersection_test;
use parry2d_f64::shape::{Cuboid, SharedShape};

use super::no_profile;

/// The limit switch at one end of the track, as a collision query.
///
/// The actuation region is a box in the world whose inner face sits where
/// the cart's outer face (+x face for a switch at +x) is when the cart centre
/// is at `position_m − actuation_travel_m`: the switch closes when the cart's
/// collision shape touches it. Once closed it opens only when the shape no
/// longer touches the release region, the same box grown inward by the
/// hysteresis: the cart must come back `release_hysteresis_m` beyond the
/// closing point. The boxes reach 5 cm past the fully pressed point so a cart
/// pushed beyond it (a plant overshoot) still reads pressed.
#[derive(Debug, Clone)]
pub struct LimitSwitch {
    /// The cart's collision shapes in the cart frame.
    cart_shapes: Vec<(Pose, SharedShape)>,
    close_region: (Pose, Cuboid),
    release_region: (Pose, Cuboid),
    closing_x_m: f64,
    release_x_m: f64,
    /// +1: the switch is at the +x end; −1: at the −x end.
    side: f64,
    pressed: bool,
}

/// How far the actuation region reaches beyond the fully pressed point, m.
const REGION_OVERTRAVEL_M: f64 = 0.05;

impl LimitSwitch {
    /// From the rig: the cart's collision shapes (or, when the URDF gives
    /// none, a box of the profile's cart width) and the profile's switch.
    pub fn from_rig(rig: &Rig) -> Result<LimitSwitch, String> {
        let h = rig.hardware.as_ref().ok_or_else(|| no_profile(rig, "the limit switch needs its [limit_switch] table"))?;
        let s = &h.limit_switch;
        let mut shapes = rig.mechanics.geometry.cart_collision.clone();
        if shapes.is_empty() {
            let half = 0.5 * h.track.cart_width_m.value;
            shapes.push(Shape2 {
                name: "cart/track.cart_width_m".to_string(),
                kind: ShapeKind::Rect { half_x_m: half, half_y_m: half },
                x_m: 0.0,
                y_m: 0.0,
                angle_rad: 0.0,
                rgba: None,
            });
        }
        LimitSwitch::new(&shapes, s.position_m.value, s.actuation_travel_m.value, s.release_hysteresis_m.value)
    }

    /// `position_m`: cart-centre x at which the switch is fully pressed; its
    /// sign says which end the switch is at (≥ 0: +x).
    pub fn new(cart_collision: &[Shape2], position_m: f64, actuation_travel_m: f64, release_hysteresis_m: f64) -> Result<LimitSwitch, String> {
        if cart_collision.is_empty() {
            return Err("the limit switch needs at least one cart collision shape".to_string());
        }
        if !(position_m.is_finite() && actuation_travel_m >= 0.0 && release_hysteresis_m >= 0.0) {
            return Err(format!(
                "limit switch: position {position_m} m, actuation travel {actuation_travel_m} m, hysteresis {release_hysteresis_m} m: expected a finite position and travel, hysteresis ≥ 0"));
        }
        let cart_shapes: Vec<(Pose, SharedShape)> = cart_collision.iter().map(to_parry).collect();
        // The cart's extent in its own frame.
        let (mut min, mut max) = (Vector::new(f64::INFINITY, f64::INFINITY), Vector::new(f64::NEG_INFINITY, f64::NEG_INFINITY));
        for (pose, shape) in &cart_shapes {
            let aabb = shape.compute_aabb(pose);
            min = min.min(aabb.mins);
            max = max.max(aabb.maxs);
        }
        let side = if position_m >= 0.0 { 1.0 } else { -1.0 };
        let face_in_cart = if side > 0.0 { max.x } else { min.x };
        let closing_x_m = position_m - side * actuation_travel_m;
        let release_x_m = closing_x_m - side * release_hysteresis_m;
        let depth = actuation_travel_m + REGION_OVERTRAVEL_M;
        let half_y = 0.5 * (max.y - min.y) + 0.01;
        let centre_y = 0.5 * (max.y + min.y);
        let region = |inner_face_x: f64, depth: f64| {
            let pose = Pose::translation(inner_face_x + side * 0.5 * depth, centre_y);
            (pose, Cuboid::new(Vector::new(0.5 * depth, half_y)))
        };
        Ok(LimitSwitch {
            close_region: region(closing_x_m + face_in_cart, depth),
            release_region: region(release_x_m + face_in_cart, depth + release_hysteresis_m),
            cart_shapes,
            closing_x_m,
            release_x_m,
            side,
            pressed: false,
        })
    }

    /// Cart-centre x at which the switch closes (0.4605 m on the seed).
    pub fn closing_x_m(&self) -> f64 {
        self.closing_x_m
    }

    /// Once closed, it opens when the cart centre is back beyond this x
    /// (0.4600 m on the seed).
    pub fn release_x_m(&self) -> f64 {
        self.release_x_m
    }

    /// +1 for a switch at the +x end, −1 at the −x end.
    pub fn side(&self) -> f64 {
        self.side
    }

    pub fn is_pressed(&self) -> bool {
        self.pressed
    }

    /// Whether the cart's shape at `x_m` touches the closing region
    /// (stateless; `update` adds the hysteresis).
    pub fn touches_closing_region(&self, x_m: f64) -> bool {
        self.touches(x_m, &self.close_region)
    }

    fn touches(&self, x_m: f64, region: &(Pose, Cuboid)) -> bool {
        let cart = Pose::translation(x_m, 0.0);
        self.cart_shapes.iter().any(|(local, shape)| {
            let pose = cart * *local;
            intersection_test(&pose, &**shape, &region.0, &region.1).map(|r| r.intersecting).unwrap_or(false)
        })
    }

    /// The switch with the cart at `x_m`: closes on touching the actuation
    /// region, opens only on leaving the (larger) release region.
    pub fn update(&mut self, x_m: f64) -> bool {
        self.pressed = if self.pressed {
            self.touches(x_m, &self.release_region)
        } else {
            self.touches(x_m, &self.close_region)
        };
        self.pressed
    }

    /// Sets the state without history (start of a run): pressed iff the
    /// cart touches the closing region.
    pub fn reset(&mut self, x_m: f64) {
        self.pressed = false;
        self.update(x_m);
    }
}

fn to_parry(s: &Shape2) -> (Pose, SharedShape) {
    let pose = Pose::new(Vector::new(s.x_m, s.y_m), s.angle_rad);
    let shape = match s.kind {
        ShapeKind::Rect { half_x_m, half_y_m } => SharedShape::cuboid(half_x_m, half_y_m),
        ShapeKind::Circle { radius_m } => SharedShape::ball(radius_m),
        ShapeKind::Capsule { half_length_m, radius_m } => SharedShape::capsule_x(half_length_m, radius_m),
    };
    (pose, shape)
}

