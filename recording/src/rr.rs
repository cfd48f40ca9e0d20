//! The names of the Rerun SDK this project logs with, in one place, so the
//! crates that record (this one, `replay-cli`) name the SDK's pieces and not
//! its umbrella crate: `rerun` would also build its catalogue client, with
//! TLS and an OAuth stack, which writing a file never uses.

pub use re_sdk::blueprint;
pub use re_sdk::log::TimeColumn;
pub use re_sdk::{RecordingStream, RecordingStreamBuilder};
pub use re_sdk_types::archetypes::{
    Arrows2D, BarChart, Boxes2D, Boxes3D, Ellipses2D, Ellipsoids3D, LineStrips2D, Scalars, SeriesLines, TextLog, Transform3D, ViewCoordinates,
};
pub use re_sdk_types::components;
pub use re_sdk_types::components::{Color, FillMode, Position2D, TextLogLevel, Vector2D};
pub use re_sdk_types::datatypes::{Angle, RotationAxisAngle};
