//! The rig's sensors, part of the world the twin models: two incremental
//! encoders and the limit switch. Every board reads them: a native board
//! as counts at its sample instants ([`Sensors::read`]), the firmware in
//! simavr as the edges on its pins ([`QuadratureEdges`]), from the same
//! encoder models, noise included.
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

use model::{Rig, State};

use crate::rng::Rng;

mod encoder;
mod limit_switch;
mod quadrature;

pub use encoder::{Encoder, EncoderNoise, Quantisation};
pub use limit_switch::LimitSwitch;
pub use quadrature::{Channel, ChannelEdge, QuadratureEdges};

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

    /// The encoders and the switch, for a board that drives pins from them
    /// (it draws the encoders' jitter and moves the switch itself).
    pub fn parts_mut(&mut self) -> (&mut Encoder, &mut Encoder, &mut LimitSwitch) {
        (&mut self.cart, &mut self.pendulum, &mut self.switch)
    }

    /// Whether either encoder has angle jitter.
    pub fn has_jitter(&self) -> bool {
        self.cart.has_jitter() || self.pendulum.has_jitter()
    }

    /// The cart encoder's shaft angle (the timing pulley's) for a cart at `x_m`.
    pub fn cart_shaft_rad(&self, x_m: f64) -> f64 {
        x_m / self.pulley_radius_m
    }

    /// Cart travel per count, m (59.2 µm on the seed).
    pub fn m_per_count(&self) -> f64 {
        self.cart.rad_per_count() * self.pulley_radius_m
    }
}
