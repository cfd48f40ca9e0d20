//! The board boundary: what sits behind the Arduino's pins.
//!
//! The twin's loop hands a [`Board`] the pin-level inputs (encoder counts,
//! the limit switch) once per control period and gets the signed duty back.
//! [`SilBoard`] runs the `controllers` crate natively (software in the loop);
//! a processor-in-the-loop board (the firmware in simavr) and a replay board
//! are further implementations of the same trait.
//!
//! [`controller_config`] builds the controller's constants from the rig's
//! hardware profile, so the twin runs the firmware logic with the numbers of
//! whichever rig it simulates.

use controllers::{BoardInputs, Controller, ControllerConfig, Event, Mode, StateEstimate, StepOutput};

/// What the board decided in one control period (mirrors
/// `controllers::StepOutput`, so every board reports the same things).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardStep {
    /// Signed PWM duty in counts; positive drives the cart toward +x.
    pub duty: i16,
    /// The supervisor's mode after this step.
    pub mode: Mode,
    /// The transition or kill of this step, if any.
    pub event: Option<Event>,
    /// The controller's state estimate (θ, θ̇, x, ẋ) after this step.
    pub estimate: StateEstimate,
    /// The saturated LQR force in Running, 0 otherwise, N.
    pub force_n: f32,
}

impl From<StepOutput> for BoardStep {
    fn from(o: StepOutput) -> Self {
        BoardStep { duty: o.duty, mode: o.mode, event: o.event, estimate: o.estimate, force_n: o.force_n }
    }
}

/// One control period of whatever runs the controller.
pub trait Board {
    /// `now_us` is the board's micros() at the sample (it may wrap).
    fn step(&mut self, inputs: BoardInputs, now_us: u32) -> BoardStep;
}

/// Software in the loop: the firmware's controller, compiled for the host.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SilBoard {
    controller: Controller,
}

impl SilBoard {
    /// Power-up: the controller starts in Homing, as the firmware does.
    pub fn new(config: ControllerConfig) -> SilBoard {
        SilBoard { controller: Controller::new(config) }
    }

    /// Starts balancing at once (`Controller::new_running`): x = 0 at
    /// `cart_zero_counts`, θ = 0 at `pendulum_zero_counts`.
    pub fn new_running(config: ControllerConfig, cart_zero_counts: i32, pendulum_zero_counts: i32) -> SilBoard {
        SilBoard { controller: Controller::new_running(config, cart_zero_counts, pendulum_zero_counts) }
    }

    pub fn from_controller(controller: Controller) -> SilBoard {
        SilBoard { controller }
    }

    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    pub fn mode(&self) -> Mode {
        self.controller.mode()
    }
}

impl Board for SilBoard {
    fn step(&mut self, inputs: BoardInputs, now_us: u32) -> BoardStep {
        self.controller.step(inputs, now_us).into()
    }
}

/// The rig → controller constants mapping lives in the controller crate's
/// host-side `design` module, so the firmware's build script computes the
/// very same constants the twin runs with. Re-exported here under the names
/// the twin has always used.
pub use controllers::design::rig_config::{EstimatorChoice, controller_config};
