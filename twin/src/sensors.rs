//! What the board reads: two incremental encoders and the limit switch.
//!
//! - [`Encoder`]: a count per edge of the decoding the profile names, counted
//!   from a power-on offset. The seed interrupts on every change of channel
//!   A (x2): an edge every 2π/1024 rad, so the counter reads
//!   floor(φ·cpr/2π) − floor(φ₀·cpr/2π), φ₀ the shaft angle at power-on
//!   (the firmware finds its zeros by homing and by the hanging pendulum,
//!   never by where it was switched on). The cart's shaft is the timing
//!   pulley, φ = x / r; the pendulum's is θ. Optional noise (off by
//!   default): Gaussian angle jitter before quantisation, missed counts.
//! - [`LimitSwitch`]: a parry2d intersection test between the cart's
//!   collision shape and the switch's actuation region, with release
//!   hysteresis.
//! - [`Sensors`]: both encoders and the switch, built from the rig, giving
//!   [`SensorReadings`] (the fields of `controllers::BoardInputs`).

use model::geometry::{Shape2, ShapeKind};
use model::{Rig, State};
use parry2d_f64::math::{Pose, Vector};
use parry2d_f64::query::intersection_test;
use parry2d_f64::shape::{Cuboid, SharedShape};

use crate::rng::Rng;

/// How an angle becomes a count.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantisation {
    /// The real decoder: edges fixed to the disc at multiples of 2π/cpr,
    /// counted from the power-on angle: floor(φ·n) − floor(φ₀·n), n = cpr/2π.
    /// The decoded angle lags the true one by 0..1 count depending on the
    /// direction of the last edge crossed.
    Edges,
    /// The best a count can do: round((φ − φ₀)·n), the nearest count to the
    /// true displacement since power-on (|error| ≤ half a count, unbiased).
    /// Still counts (the controller only takes counts), so still quantised.
    Nearest,
}

/// Encoder imperfections, all off by default.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EncoderNoise {
    /// σ of a Gaussian error added to the shaft angle before quantisation,
    /// rad (edge-position error of the disc and the electronics). Drawn anew
    /// at every reading.
    pub angle_jitter_rad: f64,
    /// Probability that one count (one edge) is missed by the interrupt; a
    /// missed count is lost for good, as on the real counter.
    pub missed_count_probability: f64,
}

impl EncoderNoise {
    pub const NONE: EncoderNoise = EncoderNoise { angle_jitter_rad: 0.0, missed_count_probability: 0.0 };

    pub fn is_none(&self) -> bool {
        self.angle_jitter_rad == 0.0 && self.missed_count_probability <= 0.0
    }
}

/// An incremental encoder on a shaft.
#[derive(Debug, Clone, PartialEq)]
pub struct Encoder {
    counts_per_rev: u32,
    /// +1 when the counter increases with the shaft angle, −1 otherwise.
    sign: i64,
    quantisation: Quantisation,
    power_on_angle_rad: f64,
    /// The quantised index at power-on (Edges) or 0 (Nearest).
    origin_index: i64,
    /// The index at the previous reading (for missed counts).
    last_index: i64,
    /// Net counts missed, in the shaft's direction.
    missed_net: i64,
    noise: EncoderNoise,
    rng: Option<Rng>,
}

impl Encoder {
    /// An ideal-electronics encoder (edges at exact multiples, nothing missed)
    /// switched on with the shaft at `power_on_angle_rad`; its counter starts at 0 there.
    pub fn new(power_on_angle_rad: f64, counts_per_rev: u32, counts_increase_with_angle: bool) -> Encoder {
        Self::with_quantisation(power_on_angle_rad, counts_per_rev, counts_increase_with_angle, Quantisation::Edges)
    }

    pub fn with_quantisation(power_on_angle_rad: f64, counts_per_rev: u32, counts_increase_with_angle: bool, quantisation: Quantisation) -> Encoder {
        let counts_per_rev = counts_per_rev.max(1);
        let mut e = Encoder {
            counts_per_rev,
            sign: if counts_increase_with_angle { 1 } else { -1 },
            quantisation,
            power_on_angle_rad,
            origin_index: 0,
            last_index: 0,
            missed_net: 0,
            noise: EncoderNoise::NONE,
            rng: None,
        };
        e.origin_index = match quantisation {
            Quantisation::Edges => e.edge_index(power_on_angle_rad),
            Quantisation::Nearest => 0,
        };
        e.last_index = e.index(power_on_angle_rad);
        e
    }

    /// Adds noise drawn from `rng` (give each encoder its own stream).
    pub fn with_noise(mut self, noise: EncoderNoise, rng: Rng) -> Encoder {
        self.noise = noise;
        self.rng = if noise.is_none() { None } else { Some(rng) };
        self
    }

    pub fn counts_per_rev(&self) -> u32 {
        self.counts_per_rev
    }

    /// Shaft angle per count, rad (6.136 mrad on the seed).
    pub fn rad_per_count(&self) -> f64 {
        core::f64::consts::TAU / self.counts_per_rev as f64
    }

    pub fn power_on_angle_rad(&self) -> f64 {
        self.power_on_angle_rad
    }

    pub fn quantisation(&self) -> Quantisation {
        self.quantisation
    }

    /// Number of edges at or below `angle` counted from angle 0: floor(φ·cpr/2π).
    pub fn edge_index(&self, angle_rad: f64) -> i64 {
        (angle_rad * self.counts_per_rev as f64 / core::f64::consts::TAU).floor() as i64
    }

    fn index(&self, angle_rad: f64) -> i64 {
        match self.quantisation {
            Quantisation::Edges => self.edge_index(angle_rad),
            Quantisation::Nearest => {
                ((angle_rad - self.power_on_angle_rad) * self.counts_per_rev as f64 / core::f64::consts::TAU).round() as i64
            }
        }
    }

    /// The counter for the shaft at `angle_rad`. Wraps like the firmware's
    /// 32-bit counter. Stateful only through the noise (missed counts).
    pub fn counts(&mut self, angle_rad: f64) -> i32 {
        let angle = match (&mut self.rng, self.noise.angle_jitter_rad) {
            (Some(rng), sigma) if sigma > 0.0 => angle_rad + sigma * rng.gaussian(),
            _ => angle_rad,
        };
        let index = self.index(angle);
        let p = self.noise.missed_count_probability;
        if p > 0.0
            && let Some(rng) = &mut self.rng
        {
            let delta = index - self.last_index;
            let step = delta.signum();
            for _ in 0..delta.unsigned_abs() {
                if rng.bernoulli(p) {
                    self.missed_net += step;
                }
            }
        }
        self.last_index = index;
        let net = index - self.origin_index - self.missed_net;
        (self.sign * net) as i32
    }
}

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

fn no_profile(rig: &Rig, what: &str) -> String {
    format!("rig '{}' has no hardware profile (rig.toml): {what}; a bare URDF cannot run the sensors", rig.id)
}

/// What the board reads in one sample: the fields of `controllers::BoardInputs`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SensorReadings {
    pub cart_counts: i32,
    pub pendulum_counts: i32,
    pub limit_switch_pressed: bool,
}

impl From<SensorReadings> for controllers::BoardInputs {
    fn from(r: SensorReadings) -> Self {
        controllers::BoardInputs { cart_counts: r.cart_counts, pendulum_counts: r.pendulum_counts, limit_switch_pressed: r.limit_switch_pressed }
    }
}

/// How the encoders quantise.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensorMode {
    /// The seed's decoding: counts at the disc's edges from the power-on
    /// angle ([`Quantisation::Edges`]). The default.
    Encoders,
    /// Nearest count to the true displacement ([`Quantisation::Nearest`]):
    /// still counts, because the controller only takes counts, but with the
    /// smallest possible, zero-mean error; for checks that want the
    /// controller to see the state as nearly as counts allow.
    Ideal,
}

/// Noise of both encoders, all off by default.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SensorNoise {
    pub cart: EncoderNoise,
    pub pendulum: EncoderNoise,
}

/// Both encoders and the limit switch of a rig.
#[derive(Debug, Clone)]
pub struct Sensors {
    cart: Encoder,
    pendulum: Encoder,
    switch: LimitSwitch,
    pulley_radius_m: f64,
}

impl Sensors {
    /// Switched on with the mechanism at `power_on` (both counters read 0
    /// there). Needs the rig's hardware profile.
    pub fn from_rig(rig: &Rig, power_on: &State, mode: SensorMode) -> Result<Sensors, String> {
        let h = rig.hardware.as_ref().ok_or_else(|| no_profile(rig, "the encoders need its [cart_encoder], [pendulum_encoder] and [transmission] tables"))?;
        let quantisation = match mode {
            SensorMode::Encoders => Quantisation::Edges,
            SensorMode::Ideal => Quantisation::Nearest,
        };
        let pulley_radius_m = h.transmission.pulley_radius_m.value;
        let cart = Encoder::with_quantisation(
            power_on.x_m / pulley_radius_m,
            h.cart_encoder.counts_per_rev.value as u32,
            h.cart_encoder.counts_increase_toward_positive_x,
            quantisation,
        );
        let pendulum = Encoder::with_quantisation(
            power_on.theta_rad,
            h.pendulum_encoder.counts_per_rev.value as u32,
            h.pendulum_encoder.counts_increase_with_theta,
            quantisation,
        );
        let mut switch = LimitSwitch::from_rig(rig)?;
        switch.reset(power_on.x_m);
        Ok(Sensors { cart, pendulum, switch, pulley_radius_m })
    }

    /// Adds encoder noise; each encoder draws from its own stream derived
    /// from `seed` (streams 0: cart, 1: pendulum).
    pub fn with_noise(mut self, noise: SensorNoise, seed: u64) -> Sensors {
        self.cart = self.cart.with_noise(noise.cart, Rng::derive(seed, 0));
        self.pendulum = self.pendulum.with_noise(noise.pendulum, Rng::derive(seed, 1));
        self
    }

    /// One sample of the mechanism in state `s`. Call once per board sample:
    /// the switch's hysteresis and the missed counts remember the previous one.
    pub fn read(&mut self, s: &State) -> SensorReadings {
        SensorReadings {
            cart_counts: self.cart.counts(s.x_m / self.pulley_radius_m),
            pendulum_counts: self.pendulum.counts(s.theta_rad),
            limit_switch_pressed: self.switch.update(s.x_m),
        }
    }

    pub fn cart_encoder(&self) -> &Encoder {
        &self.cart
    }

    pub fn pendulum_encoder(&self) -> &Encoder {
        &self.pendulum
    }

    pub fn limit_switch(&self) -> &LimitSwitch {
        &self.switch
    }

    /// Cart travel per count, m (59.2 µm on the seed).
    pub fn m_per_count(&self) -> f64 {
        self.cart.rad_per_count() * self.pulley_radius_m
    }
}
