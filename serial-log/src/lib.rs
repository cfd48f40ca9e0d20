//! The firmware's serial log, read side (format: `docs/serial-log.md`).
//!
//! - [`line`]: one telemetry line → typed header, record or event
//!   ([`parse_line`], the inverse of `controllers::telemetry`).
//! - [`stream`]: the whole log, streamed in constant memory, with every kind
//!   of damage counted and located ([`stream::read_log`]); its
//!   [`stream::LineSplitter`] also cuts a live byte stream into lines.
//!
//! A crate of its own because two readers need it: `replay` (captured logs)
//! and the twin's processor-in-the-loop board (the firmware's UART in
//! simavr, parsed as it is sent).

pub mod items;
pub mod line;
pub mod stream;

pub use controllers::telemetry::{EventLine, Record};
pub use line::{HeaderLine, Line, LineError, MAX_LINE_LEN, parse_line};
