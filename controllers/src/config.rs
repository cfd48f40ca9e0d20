//! The plain-number configuration of the firmware core.
//!
//! Everything the core needs is a constant here, so the firmware can keep the
//! whole configuration in a `const` and the twin can build one from its rig
//! model. No serde: the core must build for AVR without `std`.

use crate::actuator::ActuatorScales;
use crate::encoder::{m_per_count, rad_per_count};
use crate::estimator::TrackingGains;
use crate::catch::CatchGains;
use crate::compensation::{DeadBandFeedForward, IntegralAction};
use crate::observer::ObserverGains;
use crate::swing_up::SwingUpConfig;

/// The LQR gain row and the cart set-point it regulates to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// K for the state (θ, θ̇, x − x_ref, ẋ); F = −K·state.
    pub k: [f32; 4],
    /// Cart set-point in metres from the track centre.
    pub x_ref_m: f32,
}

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

/// Which velocity estimator the controller runs for both encoders.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum VelocityEstimatorKind {
    /// A backward difference over the last `samples` samples (2..=10; the
    /// seed firmware's spans 10).
    BackwardDifference { samples: u8 },
    /// A steady-state α-β-γ tracking filter (see `estimator.rs`).
    Tracking(TrackingGains),
}

/// One incremental encoder as the firmware decodes it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EncoderConfig {
    /// Counts per revolution after decoding (x2 decoding of 512 pulses: 1024).
    pub counts_per_rev: i32,
    /// +1 or −1: maps the decoder's count direction onto the state convention
    /// (θ > 0 bob toward −x; x > 0 toward the motor end). Anything negative is
    /// treated as −1, anything else as +1.
    pub sign: i8,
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
    /// The seed rig (chrisdoble/self-balancing-inverted-pendulum) with its
    /// flashed 2 ms sampled-data gains and its backward-difference estimator.
    pub const fn seed() -> Self {
        Self {
            cart_encoder: EncoderConfig { counts_per_rev: 1024, sign: 1 },
            pendulum_encoder: EncoderConfig { counts_per_rev: 1024, sign: 1 },
            pulley_radius_m: 0.00965,
            actuator_c_m_s2_per_v: 6.50454,
            actuator_d_per_s: -33.0202,
            cart_mass_kg: 0.103,
            supply_v: 24.0,
            pwm_max: 255,
            duty_cap: 100,
            control_period_s: 0.002,
            // At rest the cap gives m1·c·(100/255·24 V) ≈ 6.3 N; 20 N only
            // catches nonsense and never binds before the duty cap does.
            force_limit_n: 20.0,
            half_travel_m: 0.4625,
            kill_margin_m: 0.1,
            kill_angle_rad: core::f32::consts::FRAC_PI_4,
            lift_window_rad: 5.0 * core::f32::consts::PI / 180.0,
            still_band_rad: 0.0175,
            still_samples: 20,
            still_sample_period_us: 100_000,
            homing_duty: 10,
            centring_duty: 10,
            jog_duty: 5,
            jog_duration_us: 100_000,
            velocity_estimator: VelocityEstimatorKind::BackwardDifference { samples: 10 },
            gains: Gains { k: [9.35777, 2.05238, -0.968795, -1.56884], x_ref_m: 0.0 },
            balance: BalanceOptions::NONE,
            swing_up: None,
        }
    }

    /// The seed rig, but with the tracking filter instead of the seed's
    /// backward difference.
    pub const fn seed_with_tracking() -> Self {
        let mut config = Self::seed();
        config.velocity_estimator = VelocityEstimatorKind::Tracking(TrackingGains::SEED_2MS);
        config
    }

    /// |x| beyond which Running is killed (0.3625 m on the seed rig).
    pub const fn track_kill_m(&self) -> f32 {
        self.half_travel_m - self.kill_margin_m
    }

    /// The constants the control step uses, derived once from this
    /// configuration (see [`DerivedConstants`]).
    pub const fn derived(&self) -> DerivedConstants {
        DerivedConstants::new(self)
    }
}

/// Everything the control step needs that follows from the configuration
/// alone: computed once (the controller's `const` constructor does it), so
/// no step recomputes a per-count scale or divides by a constant.
///
/// Each value is the very expression the per-step code used to evaluate,
/// rounded once to f32 the same way, so positions and the kill limit are bit
/// for bit what they were; only force → duty multiplies by reciprocals where
/// it used to divide (see `actuator.rs`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DerivedConstants {
    /// Pendulum radians per count: 2π / counts_per_rev (0 if that is ≤ 0).
    pub theta_rad_per_count: f32,
    /// Cart metres per count: (2π / counts_per_rev) · pulley radius.
    pub x_m_per_count: f32,
    /// |x| beyond which Running is killed: half_travel_m − kill_margin_m.
    pub track_kill_m: f32,
    /// Force → duty scales (1/m1, 1/c, PWM counts per volt, the cap).
    pub actuator: ActuatorScales,
}

impl DerivedConstants {
    pub const fn new(config: &ControllerConfig) -> Self {
        Self {
            theta_rad_per_count: rad_per_count(&config.pendulum_encoder),
            x_m_per_count: m_per_count(&config.cart_encoder, config.pulley_radius_m),
            track_kill_m: config.track_kill_m(),
            actuator: ActuatorScales::new(config),
        }
    }
}
