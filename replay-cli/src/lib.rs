//! The edges of `replay` that the core (crate `replay`) leaves out: its Rerun
//! recordings ([`rrd`]), static plots of an identification ([`plot`]) and
//! capture from a serial port ([`serial`], on termios directly). The `replay` binary (src/main.rs)
//! puts them and the core on the command line.

pub mod plot;
pub mod rrd;
pub mod serial;
mod tty;
