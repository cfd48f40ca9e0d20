//! The cart-pole digital twin.
//!
//! The world the twin models is everything outside the microcontroller:
//! [`plant`] (rail, cart, pendulum: rapier2d, or the analytic reference),
//! [`actuator`] (the DC motor behind the [`driver`]), [`sensors`] (the
//! encoders and the limit switch) and the [`disturbance`]s a scenario puts
//! on it. The controller side is a [`board`] behind the Arduino's pins:
//! ideal, software in the loop, the firmware in simavr, or a recorded log.
//! [`sim`] wires them into one deterministic loop on the integer-nanosecond
//! clock of [`time`]; [`metrics`], [`output`] and [`agreement`] observe it
//! through [`sample`], and [`record`] is the seam a recording format plugs
//! into. [`scenario`] files say what to run, [`suite`] runs a folder of
//! them, [`campaign`] validates gains over the rig's tolerances with the
//! loop's [`margins`]. Errors and their exit codes are [`error`]'s.
//!
//! The core has no command line and writes no recording format: the
//! `twin-cli` crate is the `twin` command, the `recording` crate writes
//! Rerun recordings.

pub mod actuator;
pub mod agreement;
pub mod board;
pub mod campaign;
pub mod disturbance;
pub mod driver;
pub mod error;
pub mod estimate_quality;
pub mod margins;
pub mod metrics;
pub mod motion;
pub mod output;
pub mod plant;
pub mod record;
pub mod rng;
pub mod sample;
pub mod scenario;
pub mod sensors;
pub mod sim;
pub mod suite;
pub mod time;

pub use error::TwinError;
