//! The cart-pole digital twin: the rig's model and LQR design from the
//! command line, and (as it grows) the rapier2d plant, actuator, sensors and
//! the deterministic control loop.

pub mod cli;
pub mod gains;
pub mod margins;
pub mod plant;
pub mod record;
pub mod actuator;
pub mod board;
pub mod rng;
pub mod sensors;
pub mod metrics;
pub mod output;
pub mod pil;
pub mod scenario;
pub mod sim;
pub mod validate;
