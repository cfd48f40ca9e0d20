//! The run's clock: exact integer nanoseconds.
//!
//! Every event time — a physics step's edges, a control tick, a command
//! reaching the driver after the latency, a push, an AVR cycle — is a whole
//! number of nanoseconds, so a run is bit-for-bit repeatable and no tick
//! drifts against the physics grid whatever the period (a Monte Carlo
//! sample, a measured loop, a recorded log's own sample times).

/// Seconds → nanoseconds, rounded; negative times clamp to 0.
pub fn to_ns(t_s: f64) -> u64 {
    (t_s * 1e9).round().max(0.0) as u64
}

/// Nanoseconds → seconds.
pub fn secs(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

/// The firmware's `micros()` at twin time `ns`: a wrapping u32.
pub fn micros(ns: u64) -> u32 {
    ((ns / 1000) & 0xffff_ffff) as u32
}
