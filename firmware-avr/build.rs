//! Computes the firmware's constants from the rig, on the host.
//!
//! Reads the rig folder (`rig.toml`, the URDF it names, and its gains file)
//! through `model` and maps it with `controllers::design::controller_config`,
//! the very function the twin uses, then writes `$OUT_DIR/rig_config.rs`
//! (`include!`d by main.rs): the `ControllerConfig` bit for bit, the rig id
//! and fingerprint, the gains hash for the log header, and the timer values.
//! No gain is ever copied by hand.
//!
//! Environment (all optional):
//! - `FIRMWARE_RIG_DIR`: the rig folder (default `../model/rigs/seed`);
//! - `FIRMWARE_GAINS`: a gains file instead of the one rig.toml names;
//! - `FIRMWARE_ALLOW_GAINS_MISMATCH=1`: accept gains whose rig stamp differs
//!   from the rig (a warning instead of an error);
//! - `FIRMWARE_ARITHMETIC`: `float` (default) or `integer`, the balancing
//!   law's numbers (a realisation: the gains file never says it);
//! - `FIRMWARE_MUTATION`: a must-fail build's fault (`negate-k`,
//!   `flip-energy-gain`, `low-energy-target`:
//!   `controllers::design::realisation::Mutation`);
//! - `FIRMWARE_LATENCY_US`: the sample-to-PWM latency in whole µs instead of
//!   `controllers::design::sample_lead_s`'s rule;
//! - `FIRMWARE_SIM_CYCLES`: control cycles before a `sim` build halts
//!   (default 1500 = 3 s at 2 ms).
//!
//! With the cargo feature `swing-up` the gains file must hold a
//! `[swing_up]` table: it is mapped with `controllers::design::
//! swing_up_config`, the twin's mapping, into `CONFIG.swing_up`.

use std::fmt::Write as _;
use std::path::PathBuf;

use controllers::Arithmetic;
use controllers::design::realisation::{Mutation, parse_arithmetic};
use controllers::design::{FirmwareTiming, GainsChoice, Realisation, config_rust_expr, resolve_gains, resolve_realisation};
use controllers::firmware::StartMode;
use model::Rig;

fn fail(message: String) -> ! {
    // A build script's panic prints the message with the build output.
    panic!("\n\nfirmware-avr build.rs: {message}\n\n");
}

/// Strings that go into the log header must not break its syntax.
fn header_safe(key: &str, value: &str) {
    let ok = !value.is_empty()
        && value.len() <= 24
        && value.bytes().all(|b| b.is_ascii_graphic() && !matches!(b, b',' | b'*' | b'=' | b';'));
    if !ok {
        fail(format!("{key} = {value:?}: the log header needs 1..=24 printable ASCII characters without , * = ;"));
    }
}

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
    for var in ["FIRMWARE_RIG_DIR", "FIRMWARE_GAINS", "FIRMWARE_ARITHMETIC", "FIRMWARE_MUTATION", "FIRMWARE_LATENCY_US", "FIRMWARE_ALLOW_GAINS_MISMATCH", "FIRMWARE_SIM_CYCLES"] {
        println!("cargo:rerun-if-env-changed={var}");
    }
    let rig_dir = match std::env::var_os("FIRMWARE_RIG_DIR") {
        Some(d) => PathBuf::from(d),
        None => manifest.join("../model/rigs/seed"),
    };
    let rig = Rig::load_dir(&rig_dir).unwrap_or_else(|e| fail(format!("rig folder {}: {e}", rig_dir.display())));
    let hardware = rig.hardware.as_ref().unwrap_or_else(|| fail(format!("{}: no hardware profile", rig_dir.display())));
    println!("cargo:rerun-if-changed={}", rig_dir.join("rig.toml").display());
    println!("cargo:rerun-if-changed={}", rig_dir.join(&hardware.urdf).display());

    // The one gains resolution and rig-stamp policy (controllers::design::
    // gains_choice), strict here: a firmware is flashed with gains for its
    // rig unless told otherwise.
    let explicit = std::env::var_os("FIRMWARE_GAINS").map(PathBuf::from);
    let gains = resolve_gains(&rig, &[GainsChoice::File(explicit.as_deref()), GainsChoice::RigDefault])
        .unwrap_or_else(|e| fail(format!("{}: {e}; set FIRMWARE_GAINS", rig_dir.display())));
    if let Some(p) = &explicit {
        println!("cargo:rerun-if-changed={}", p.display());
    } else if let Some(g) = &hardware.gains {
        println!("cargo:rerun-if-changed={}", rig_dir.join(g).display());
    }
    if let Err(e) = gains.require_match() {
        if std::env::var("FIRMWARE_ALLOW_GAINS_MISMATCH").as_deref() == Ok("1") {
            println!("cargo:warning={e}");
        } else {
            fail(format!("{e}; redesign the gains (twin lqr --out) or set FIRMWARE_ALLOW_GAINS_MISMATCH=1"));
        }
    }
    // A must-fail build's fault, put into the design here (never into a file).
    let mut gains = gains;
    if let Ok(name) = std::env::var("FIRMWARE_MUTATION") {
        let mutation = Mutation::parse(&name).unwrap_or_else(|e| fail(format!("FIRMWARE_MUTATION = {e}")));
        mutation.apply(&mut gains).unwrap_or_else(|e| fail(e));
        println!("cargo:warning=FIRMWARE_MUTATION={name}: a must-fail build, never to be flashed");
    }
    let gains_path = gains.source.clone();

    // Rig + design + realisation, resolved by the one function the twin's
    // SIL, PIL and campaigns call (controllers::design::realisation): the
    // loop period, the sample lead and the constants come from there alone.
    let arithmetic = match std::env::var("FIRMWARE_ARITHMETIC") {
        Ok(v) => parse_arithmetic(&v).unwrap_or_else(|e| fail(format!("FIRMWARE_ARITHMETIC = {e}"))),
        Err(_) => Arithmetic::Float,
    };
    let start = if std::env::var_os("CARGO_FEATURE_SWING_UP").is_some() {
        StartMode::SwingUp
    } else if std::env::var_os("CARGO_FEATURE_START_RUNNING").is_some() {
        StartMode::Running
    } else {
        StartMode::Homing
    };
    let lead_us = std::env::var("FIRMWARE_LATENCY_US").ok().map(|v| {
        v.parse::<u32>().unwrap_or_else(|_| fail(format!("FIRMWARE_LATENCY_US = {v:?}: expected whole microseconds")))
    });
    let realisation = Realisation { arithmetic, start, lead_us };
    let resolved = resolve_realisation(&rig, &gains, &realisation).unwrap_or_else(|e| fail(e));
    for note in &resolved.notes {
        println!("cargo:warning={note}");
    }
    let config = resolved.config;
    // The latency is in whole µs on the AVR (the resolution's is exact).
    let lead_us = (resolved.latency_s * 1e6).round() as u32;
    let timing = FirmwareTiming::new(resolved.period_s, lead_us).unwrap_or_else(|e| fail(e));
    let (period_cycles, sample_compare, latency_us) = (timing.period_cycles, timing.sample_compare, timing.lead_us);
    let lead_cycles = period_cycles - u32::from(sample_compare);

    let sim_cycles: u32 = match std::env::var("FIRMWARE_SIM_CYCLES") {
        Ok(v) => v.parse().unwrap_or_else(|_| fail(format!("FIRMWARE_SIM_CYCLES = {v:?}: expected a whole number"))),
        Err(_) => 1500,
    };

    header_safe("rig id", &rig.id);
    let fingerprint = rig.fingerprint();
    header_safe("rig fingerprint", &fingerprint);
    let hash = resolved.gains_hash;

    let mut out = String::new();
    let w = &mut out;
    writeln!(w, "// Written by build.rs from {} and {gains_path}; do not edit.", rig_dir.display()).unwrap();
    writeln!(w, "/// The controller's constants, from the rig through `controllers::design::controller_config`.").unwrap();
    writeln!(w, "pub const CONFIG: ::controllers::ControllerConfig = {};", config_rust_expr(&config)).unwrap();
    writeln!(w, "/// rig.toml's id.").unwrap();
    writeln!(w, "pub const RIG_ID: &str = {:?};", rig.id).unwrap();
    writeln!(w, "/// `model::Rig::fingerprint` of the rig.").unwrap();
    writeln!(w, "pub const RIG_FINGERPRINT: &str = {fingerprint:?};").unwrap();
    writeln!(w, "/// `controllers::firmware::GainsHash::of_config(&CONFIG)`: K and the balancing options.").unwrap();
    writeln!(w, "pub const GAINS_HASH: ::controllers::firmware::GainsHash = ::controllers::firmware::GainsHash(0x{hash});").unwrap();
    writeln!(w, "/// The control period = the PWM period, in CPU cycles and µs.").unwrap();
    writeln!(w, "pub const PERIOD_CYCLES: u32 = {period_cycles};").unwrap();
    writeln!(w, "pub const PERIOD_US: u32 = {};", timing.period_us).unwrap();
    writeln!(w, "/// Timer1 count at which the inputs are sampled, {lead_cycles} cycles before the duty takes effect.").unwrap();
    writeln!(w, "pub const SAMPLE_COMPARE: u16 = {sample_compare};").unwrap();
    writeln!(w, "/// Sample-to-PWM latency, µs (the header's latency_us).").unwrap();
    writeln!(w, "pub const LATENCY_US: u32 = {latency_us};").unwrap();
    writeln!(w, "/// [driver] direction_low_is_positive_x.").unwrap();
    writeln!(w, "pub const DIRECTION_LOW_IS_POSITIVE_X: bool = {};", hardware.driver.direction_low_is_positive_x).unwrap();
    writeln!(w, "/// Control cycles before a `sim` build halts.").unwrap();
    writeln!(w, "pub const SIM_CYCLES: u32 = {sim_cycles};").unwrap();

    let out_dir = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    let path = out_dir.join("rig_config.rs");
    std::fs::write(&path, out).unwrap_or_else(|e| fail(format!("{}: {e}", path.display())));
}
