//! The rig, immutable: a URDF plus a hardware profile become a typed [`Rig`];
//! the analytic equations of motion, their linearisation, stability and
//! controllability.
//!
//! Conventions, everywhere in the project: state (θ, θ̇, x, ẋ); θ = 0 upright;
//! θ > 0 puts the bob toward −x (bob at X = x − l·sinθ, Y = l·cosθ); the force F
//! on the cart acts along +x; x is measured from the track centre.

pub mod dynamics;
pub mod error;
pub mod geometry;
pub mod linear;
pub mod params;
pub mod profile;
pub mod rig;
pub mod spread;
pub mod text_file;
pub mod toml_place;
pub mod urdf;

pub use dynamics::{PlantParams, State};
pub use error::ModelError;
pub use linear::{Analysis, Equilibrium, LinearModel, Stability};
pub use profile::HardwareProfile;
pub use rig::{ActuatorModel, Rig, RigOrigin};
pub use spread::IdentifiedSpread;
pub use urdf::Mechanics;
