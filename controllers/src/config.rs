//! The plain-number configuration of the firmware core.
//!
//! Everything the core needs is a constant here, so the firmware can keep the
//! whole configuration in a `const` and the twin can build one from its rig
//! model. No serde: the core must build for AVR without `std`.

use crate::catch::CatchGains;
use crate::compensation::{DeadBandFeedForward, IntegralAction};
use crate::observer::ObserverGains;
use crate::swing_up::SwingUpConfig;

// The parameter types of the stages below, where a configuration names
// them (each is defined with the stage that uses it).
pub use crate::encoder::EncoderConfig;
pub use crate::estimator::VelocityEstimatorKind;
pub use crate::gains::Gains;

/// What the balancing law uses beyond the gain row and the per-axis
/// estimator; each is absent on the seed (`None`: as the seed firmware).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BalanceOptions {
    /// A steady-state Kalman filter estimates the state while balancing
    /// (see `observer.rs`); the per-axis estimator stands in elsewhere.
    pub observer: Option<ObserverGains>,
    /// Integral action on x − x_ref (LQI; see `compensation.rs`).
    pub integral: Option<IntegralAction>,
    /// Feed-forward through the dead band (see `compensation.rs`).
    pub dead_band: Option<DeadBandFeedForward>,
    /// The balancing law's arithmetic: the seed's f32, or the same law
    /// (and its integral and feed-forward) folded into integers per
    /// encoder count (`counts_law.rs`).
    pub arithmetic: Arithmetic,
    /// Other gains for the first moments of balancing (see `catch.rs`).
    pub catch: Option<CatchGains>,
}

/// How the balancing law computes K·state and force → duty.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Arithmetic {
    /// f32, operation for operation as the seed firmware.
    Float,
    /// i32 gains folded per count ([`crate::counts_law::CountsLaw`]):
    /// within one duty count of the float law at a third of its cycles on
    /// the AVR. For state feedback on the backward difference, with or
    /// without integral action and the dead-band feed-forward (no filter,
    /// no catch);
    /// [`crate::counts_law::CountsLaw::fold`] says why a design is refused.
    Integer,
}

impl BalanceOptions {
    /// None of them, in f32: the seed firmware's law.
    pub const NONE: Self = Self { observer: None, integral: None, dead_band: None, arithmetic: Arithmetic::Float, catch: None };

    /// True for the seed firmware's law: no addition, no catch, in f32.
    pub const fn is_none(&self) -> bool {
        !self.has_additions() && self.catch.is_none() && matches!(self.arithmetic, Arithmetic::Float)
    }

    /// True when an observer, integral action or dead-band feed-forward is
    /// configured (the law is then more than state feedback).
    pub const fn has_additions(&self) -> bool {
        self.observer.is_some() || self.integral.is_some() || self.dead_band.is_some()
    }
}

/// All constants of the firmware core.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerConfig {
    pub cart_encoder: EncoderConfig,
    pub pendulum_encoder: EncoderConfig,
    /// Timing pulley radius: cart position = pulley angle × radius.
    pub pulley_radius_m: f32,
    /// Actuator model ẍ = c·V + d·ẋ: c in m/s² per volt.
    pub actuator_c_m_s2_per_v: f32,
    /// Actuator model ẍ = c·V + d·ẋ: d in 1/s (negative: back-EMF drag).
    pub actuator_d_per_s: f32,
    /// The cart mass m1 the force → voltage inverse divides by.
    pub cart_mass_kg: f32,
    /// Motor supply voltage (full PWM duty).
    pub supply_v: f32,
    /// PWM counts at 100 % duty (analogWrite: 255).
    pub pwm_max: i16,
    /// The largest |duty| the firmware ever commands (seed: 100 of 255).
    pub duty_cap: i16,
    /// Nominal control period; the LQR gains were designed for it.
    pub control_period_s: f32,
    /// |F| limit applied to the LQR force before the inverse. The seed has no
    /// force limit; the duty cap is what really binds, so the seed value is
    /// wide and only guards against absurd forces.
    pub force_limit_n: f32,
    /// Usable half-travel: the switch closes at x = +half_travel_m.
    pub half_travel_m: f32,
    /// Running is killed when |x| > half_travel_m − kill_margin_m.
    pub kill_margin_m: f32,
    /// Running is killed when |θ| > kill_angle_rad.
    pub kill_angle_rad: f32,
    /// The lift is accepted when |θ from hanging| > π − lift_window_rad.
    pub lift_window_rad: f32,
    /// The pendulum counts as still when `still_samples` consecutive samples
    /// of θ span no more than this band (max − min).
    pub still_band_rad: f32,
    /// How many consecutive samples must lie inside the band (at most
    /// `supervisor::MAX_STILL_SAMPLES`; larger values are clamped).
    pub still_samples: u32,
    /// Spacing of the stillness samples.
    pub still_sample_period_us: u32,
    /// Duty while seeking the switch (+) and backing off it (−).
    pub homing_duty: i16,
    /// Duty magnitude while driving back to the centre (applied as −).
    pub centring_duty: i16,
    /// Duty magnitude of the "ready" jog (− then +).
    pub jog_duty: i16,
    /// Length of each half of the jog.
    pub jog_duration_us: u32,
    pub velocity_estimator: VelocityEstimatorKind,
    pub gains: Gains,
    /// Observer, integral action and dead-band feed-forward while balancing.
    pub balance: BalanceOptions,
    /// The swing-up after WaitingStill; `None`: the pendulum is lifted by
    /// hand (WaitingLift), as on the seed firmware.
    pub swing_up: Option<SwingUpConfig>,
}

impl ControllerConfig {
    /// |x| beyond which Running is killed (0.3625 m on the seed rig).
    pub const fn track_kill_m(&self) -> f32 {
        self.half_travel_m - self.kill_margin_m
    }
}
