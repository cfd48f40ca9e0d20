//! Captured hardware logs, replayed against the twin.
//!
//! - [`line`]: one telemetry line → typed header, record or event
//!   ([`parse_line`], the inverse of `controllers::telemetry`; format in
//!   `docs/serial-log.md`).
//! - [`stream`]: the whole log, streamed in constant memory, with every kind
//!   of damage counted and located ([`stream::read_log`]).
//! - [`capture`]: a summary of a capture in memory (the simavr smoke test and
//!   `replay-check` use it).
//! - [`csvlog`]: CSV logs of other rigs through a column mapping.
//! - [`drive`], [`fit`], [`run`], [`metrics`]: the twin driven open- or
//!   closed-loop by a recording, the builder's first-order fit as a baseline,
//!   and the comparison.
//! - [`output`]: JSON, CSV and Rerun outputs; [`serial`]: capture from a
//!   serial port.
//!
//! The `replay` binary puts them on the command line (docs/replay.md).

pub mod capture;
pub mod csvlog;
pub mod drive;
pub mod fit;
pub mod fwlog;
pub mod line;
pub mod metrics;
pub mod output;
pub mod run;
pub mod schedule;
pub mod serial;
pub mod stream;
pub mod trace;

pub use controllers::telemetry::{EventLine, Record};
pub use line::{HeaderLine, Line, LineError, MAX_LINE_LEN, parse_line};
