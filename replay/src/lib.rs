//! Captured hardware logs, replayed against the twin.
//!
//! - [`line`], [`stream`]: the `serial-log` crate's parser and damage-counting
//!   streaming reader, re-exported (format in `docs/serial-log.md`).
//! - [`capture`]: a summary of a capture in memory (the simavr smoke test and
//!   `replay-check` use it).
//! - [`csvlog`]: CSV logs of other rigs through a column mapping.
//! - [`predict`], [`fit`], [`run`], [`metrics`]: the twin (its own loop)
//!   driven open- or closed-loop by a recording, the builder's first-order
//!   fit as a baseline, and the comparison.
//! - [`pieces`], [`piecewise`], [`baseline`]: a log cut into segments or
//!   short-horizon windows, each predicted from its logged start by the
//!   twin, by the rig builder's own model and by holding the start.
//! - [`error`]: what can go wrong, and the exit codes.
//! - [`output`], [`rows`]: the JSON summary and the compared traces as CSV.
//!
//! The core reads, replays and identifies without a command line, a
//! recording format, plotting or a serial port: the `replay` command (crate
//! `replay-cli`, docs/replay.md) adds those at the edge.

pub mod baseline;
pub mod capture;
pub mod csvlog;
pub mod engine;
pub mod error;
pub mod fit;
pub mod fwlog;
pub mod identify;
pub mod logfile;
pub mod metrics;
pub mod output;
pub mod pieces;
pub mod piecewise;
pub mod predict;
pub mod rows;
pub mod run;
pub mod scan;
pub mod schedule;
pub mod trace;

pub use error::ReplayError;
pub use serial_log::{items, line, stream};
pub use controllers::telemetry::{EventLine, Record};
pub use serial_log::line::{HeaderLine, Line, LineError, MAX_LINE_LEN, parse_line};
