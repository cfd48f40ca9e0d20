//! Captured hardware logs.
//!
//! Today: the telemetry line parser ([`parse_line`], the inverse of
//! `controllers::telemetry`; format in `docs/serial-log.md`) and a capture
//! summary ([`capture::summarize`]) that the simavr smoke test and
//! `replay-check` use. Replay of a log against the twin comes with its issue.

pub mod capture;
pub mod line;

pub use controllers::telemetry::{EventLine, Record};
pub use line::{HeaderLine, Line, LineError, MAX_LINE_LEN, parse_line};
