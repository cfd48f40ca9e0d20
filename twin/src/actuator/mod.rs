//! What turns the driver's output into a force on the cart.
//!
//! Two kinds behind one enum:
//!
//! - [`IdealForce`]: the controller's force is applied exactly (clamped to the
//!   URDF effort limit, if the URDF gives one). For model checks: the plant
//!   and the LQR without any motor in between.
//! - [`DcMotor`]: the hardware chain of the rig's profile, signed PWM duty →
//!   driver (averaged PWM) → brushed DC motor (R, L, Kt, Ke) → gear → timing
//!   pulley → force on the cart. docs/motor-model.md derives it and shows
//!   that, without friction and inductance, it reproduces the identified
//!   ẍ = c·V + d·ẋ exactly.
//!
//! The rotor inertia is not a force: [`DcMotor::reflected_inertia_kg`] gives
//! J·G²/r², which the plant adds to the cart mass.

use model::Rig;

use crate::driver::Drive;

mod motor;

pub use motor::{DcMotor, DcMotorParams};

/// What one actuator step produced, held constant over the step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ActuatorOutput {
    /// Force on the cart along +x, N.
    pub force_n: f64,
    /// Motor current at the end of the step, A (0 for [`IdealForce`]).
    pub current_a: f64,
    /// The driver's average terminal voltage over the step, V, before any
    /// current limiting (0 for [`IdealForce`]).
    pub voltage_v: f64,
}

/// Which actuator to build from a rig.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActuatorKind {
    IdealForce,
    DcMotor,
}

/// One of the two actuator kinds; the loop owns one per run (it has state:
/// the motor current).
#[derive(Debug, Clone, PartialEq)]
pub enum Actuator {
    IdealForce(IdealForce),
    DcMotor(DcMotor),
}

impl Actuator {
    /// Builds the chosen kind from the rig. A `DcMotor` needs the rig's
    /// hardware profile; the error says so for a bare URDF.
    pub fn from_rig(rig: &Rig, kind: ActuatorKind) -> Result<Actuator, String> {
        Ok(match kind {
            ActuatorKind::IdealForce => Actuator::IdealForce(IdealForce::from_rig(rig)),
            ActuatorKind::DcMotor => Actuator::DcMotor(DcMotor::from_rig(rig)?),
        })
    }

    pub fn kind(&self) -> ActuatorKind {
        match self {
            Actuator::IdealForce(_) => ActuatorKind::IdealForce,
            Actuator::DcMotor(_) => ActuatorKind::DcMotor,
        }
    }

    /// One step of `dt_s` with the driver's `drive` and the cart moving at
    /// `x_dot_m_s`, both held over the step. Each kind reads its own field:
    /// the motor the duty at its terminals, the ideal actuator the force.
    pub fn step(&mut self, drive: Drive, x_dot_m_s: f64, dt_s: f64) -> ActuatorOutput {
        match self {
            Actuator::IdealForce(a) => a.step(drive.force_n),
            Actuator::DcMotor(m) => m.step(drive.duty, x_dot_m_s, dt_s),
        }
    }

    /// Mass the plant must add to the cart: the rotor's inertia seen through
    /// gear and pulley (0 for the ideal actuator).
    pub fn reflected_inertia_kg(&self) -> f64 {
        match self {
            Actuator::IdealForce(_) => 0.0,
            Actuator::DcMotor(m) => m.reflected_inertia_kg(),
        }
    }
}

/// Applies the commanded force exactly, clamped to ±the effort limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdealForce {
    /// |F| limit, N; `None`: no limit.
    pub effort_limit_n: Option<f64>,
}

impl IdealForce {
    /// With the URDF's prismatic `<limit effort>` (None when the URDF gives 0).
    pub fn from_rig(rig: &Rig) -> IdealForce {
        IdealForce { effort_limit_n: rig.mechanics.effort_limit_n }
    }

    /// Non-finite forces give 0 (nothing physical can apply them).
    pub fn step(&mut self, force_n: f64) -> ActuatorOutput {
        let force_n = if !force_n.is_finite() {
            0.0
        } else {
            match self.effort_limit_n {
                Some(limit) if limit > 0.0 => force_n.clamp(-limit, limit),
                _ => force_n,
            }
        };
        ActuatorOutput { force_n, current_a: 0.0, voltage_v: 0.0 }
    }
}

