//! Firmware logic shared, bit for bit, by the AVR firmware and the twin.
//!
//! The core is `no_std`, allocation-free and `f32`, with every math function
//! from `libm` and no `mul_add`, so the host and the ATmega328P compute the
//! same bits. Host-only gain design lives behind the `design` feature.
#![cfg_attr(not(feature = "std"), no_std)]
// Reading constants from the AVR's flash takes `lpm` (telemetry::crc_table, progmem).
#![cfg_attr(target_arch = "avr", feature(asm_experimental_arch))]

#[cfg(feature = "design")]
pub mod design;

pub mod actuator;
pub mod board;
pub mod catch;
pub mod compensation;
pub mod config;
pub mod controller;
pub mod counts_additions;
pub mod counts_catch;
pub mod counts_gains;
pub mod counts_law;
pub mod derived;
pub mod encoder;
pub mod estimator;
pub mod fbits;
pub mod fixed;
pub mod firmware;
#[cfg(feature = "fixtures")]
pub mod fixtures;
pub mod gains;
pub mod law;
pub mod lqr;
pub mod observer;
pub mod progmem;
pub mod supervisor;
pub mod swing_up;
pub mod telemetry;

pub use config::{Arithmetic, BalanceOptions, ControllerConfig, EncoderConfig, Gains, VelocityEstimatorKind};
pub use derived::DerivedConstants;
pub use controller::{BoardInputs, BoardOutput, Controller, StepOutput};
pub use estimator::StateEstimate;
pub use supervisor::{Event, KillReason, Mode};
pub use swing_up::SwingUpConfig;
