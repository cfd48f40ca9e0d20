//! Each fuzz target's property, as a function of the input's bytes: the
//! fuzz binaries (fuzz_targets/) call them under libFuzzer, and the
//! workspace's tests (tests/tests/fuzz_corpus.rs) call them on every input
//! of the committed corpus (fuzz/seeds/) and the regression inputs
//! (fuzz/regressions/).

pub mod csv_log;
pub mod gains_toml;
pub mod rig_toml;
pub mod scenario_toml;
pub mod telemetry_line;
pub mod telemetry_roundtrip;
pub mod telemetry_stream;
pub mod urdf;

pub use self::{csv_log::csv_log, gains_toml::gains_toml, rig_toml::rig_toml, scenario_toml::scenario_toml, telemetry_line::telemetry_line, telemetry_roundtrip::telemetry_roundtrip, telemetry_stream::telemetry_stream, urdf::urdf};

/// Every target by name, for running a corpus through it.
pub const ALL: [(&str, fn(&[u8])); 8] = [("csv_log", csv_log), ("gains_toml", gains_toml), ("rig_toml", rig_toml), ("scenario_toml", scenario_toml), ("telemetry_line", telemetry_line), ("telemetry_roundtrip", telemetry_roundtrip), ("telemetry_stream", telemetry_stream), ("urdf", urdf)];
