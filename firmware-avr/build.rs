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
//! - `FIRMWARE_LATENCY_US`: the sample-to-PWM latency in whole µs instead of
//!   max(rig.toml's control.latency_s, 400 µs);
//! - `FIRMWARE_SIM_CYCLES`: control cycles before a `sim` build halts
//!   (default 1500 = 3 s at 2 ms).
//!
//! With the cargo feature `swing-up` the gains file must hold a
//! `[swing_up]` table: it is mapped with `controllers::design::
//! swing_up_config`, the twin's mapping, into `CONFIG.swing_up`.

use std::fmt::Write as _;
use std::path::PathBuf;

use controllers::design::{EstimatorChoice, GainsChoice, config_rust_expr, controller_config, resolve_gains, swing_up_config};
use controllers::firmware::GainsHash;
use model::Rig;

/// The Uno's crystal (the firmware contract's).
const F_CPU_HZ: f64 = controllers::firmware::F_CPU_HZ as f64;
/// Least time from the input sample to the period boundary: the control step
/// must finish inside it. Measured in simavr (docs/firmware.md), the step
/// in Running takes at most ≈4 800 cycles = 0.30 ms; 400 µs = 6 400 cycles
/// leaves room for encoder interrupts. The seed rig's 500 µs is above it, so
/// its latency is used as it is.
const STEP_ROOM_US: f64 = 400.0;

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
    for var in ["FIRMWARE_RIG_DIR", "FIRMWARE_GAINS", "FIRMWARE_LATENCY_US", "FIRMWARE_ALLOW_GAINS_MISMATCH", "FIRMWARE_SIM_CYCLES"] {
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
    let gains_path = gains.source.clone();

    // The loop runs at the period the gains were designed for (a 1 kHz
    // design flashes a 1 kHz loop); a continuous-time gain at the rig's.
    let rig_period_s = hardware.control.period_s.value;
    let period_s = match gains.period_s {
        Some(p) => {
            if (p - rig_period_s).abs() > 1e-12 {
                println!("cargo:warning={gains_path}: designed for a {p} s period: the loop runs at it, not at rig.toml's {rig_period_s} s");
            }
            p
        }
        None => {
            println!("cargo:warning={gains_path}: a continuous-time gain, flashed for the {rig_period_s} s loop");
            rig_period_s
        }
    };

    let mut config = controller_config(&rig, gains.k, period_s, EstimatorChoice::BackwardDifference)
        .unwrap_or_else(|e| fail(format!("{}: {e}", rig_dir.display())));
    gains.balance.apply(&rig, period_s, &mut config).unwrap_or_else(|e| fail(format!("{gains_path}: {e}")));
    if std::env::var_os("CARGO_FEATURE_SWING_UP").is_some() {
        let params = gains.swing_up.unwrap_or_else(|| fail(format!(
            "{gains_path}: the swing-up feature needs a gains file with a [swing_up] table (twin swingup --out FILE); set FIRMWARE_GAINS")));
        config.swing_up = Some(swing_up_config(&rig, &params, &config).unwrap_or_else(|p| fail(format!(
            "{gains_path}: invalid `swing_up.{}` for rig '{}': {}", p.key, rig.id, p.message))));
    }

    // Timer1 runs at the CPU clock; one PWM period is one control period, so
    // it must be a whole number of cycles that fits the 16-bit counter.
    let period_cycles = period_s * F_CPU_HZ;
    if period_cycles.fract() != 0.0 || !(1024.0..=65536.0).contains(&period_cycles) {
        fail(format!("control.period_s = {period_s} s is {period_cycles} cycles at 16 MHz: expected a whole number in 1024..=65536 (Timer1, prescaler 1)"));
    }
    let period_cycles = period_cycles as u32;
    if period_cycles % 16 != 0 {
        fail(format!("control.period_s = {period_s} s: expected a whole number of microseconds"));
    }
    // The inputs are sampled `lead` before the period boundary at which the
    // hardware loads the new duty, so the sample-to-motor latency is fixed.
    // It is the rig's control.latency_s, unless the control step needs more
    // room than that: the measured Running step (docs/firmware.md) is at most
    // ≈4 800 cycles ≈ 0.30 ms, so the lead is at least STEP_ROOM_US. The
    // telemetry encoding runs after the duty is written and does not count.
    // A step that overran the lead would apply its duty one period late.
    let rig_latency_us = (hardware.control.latency_s.value * 1e6).round();
    // The swing-up's step is longer: it needs a longer lead (the contract's
    // SWING_UP_LEAD_US, which the twin applies to swing-up runs too).
    let step_room_us = if config.swing_up.is_some() { STEP_ROOM_US.max(f64::from(controllers::firmware::SWING_UP_LEAD_US)) } else { STEP_ROOM_US };
    // A balancing filter was designed for its latency: sample that early
    // (at least OBSERVER_LEAD_US, which `twin lqr --observer` designs for).
    let step_room_us = match &gains.balance.observer {
        Some(o) => step_room_us.max((o.latency_s * 1e6).round()),
        None => step_room_us,
    };
    let lead_us = match std::env::var("FIRMWARE_LATENCY_US") {
        Ok(v) => v.parse::<f64>().ok().filter(|x| x.fract() == 0.0)
            .unwrap_or_else(|| fail(format!("FIRMWARE_LATENCY_US = {v:?}: expected whole microseconds"))),
        Err(_) => {
            if rig_latency_us < step_room_us {
                println!("cargo:warning=rig.toml control.latency_s = {} s is shorter than the control step needs; the firmware samples {step_room_us} µs before the duty takes effect (header latency_us); model that latency in the twin", hardware.control.latency_s.value);
            }
            rig_latency_us.max(step_room_us)
        }
    };
    let lead_cycles = lead_us * 16.0;
    if !(lead_us >= 128.0 && lead_cycles < period_cycles as f64) {
        fail(format!("sample-to-PWM latency {lead_us} µs: expected at least 128 µs (room for the control step) and less than the period"));
    }
    let sample_compare = period_cycles - lead_cycles as u32;
    let latency_us = lead_us as u32;

    let sim_cycles: u32 = match std::env::var("FIRMWARE_SIM_CYCLES") {
        Ok(v) => v.parse().unwrap_or_else(|_| fail(format!("FIRMWARE_SIM_CYCLES = {v:?}: expected a whole number"))),
        Err(_) => 1500,
    };

    header_safe("rig id", &rig.id);
    let fingerprint = rig.fingerprint();
    header_safe("rig fingerprint", &fingerprint);
    let hash = GainsHash::of_config(&config);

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
    writeln!(w, "pub const PERIOD_US: u32 = {};", period_cycles / 16).unwrap();
    writeln!(w, "/// Timer1 count at which the inputs are sampled, {lead_cycles} cycles before the duty takes effect.").unwrap();
    writeln!(w, "pub const SAMPLE_COMPARE: u16 = {sample_compare};").unwrap();
    writeln!(w, "/// Sample-to-PWM latency, µs (the header's latency_us).").unwrap();
    writeln!(w, "pub const LATENCY_US: u32 = {latency_us};").unwrap();
    writeln!(w, "/// [driver] direction_low_is_positive_x.").unwrap();
    writeln!(w, "pub const DIRECTION_LOW_IS_POSITIVE_X: bool = {};", hardware.driver.direction_low_is_positive_x).unwrap();
    writeln!(w, "/// Control cycles before a `sim` build halts.").unwrap();
    writeln!(w, "#[allow(dead_code)]\npub const SIM_CYCLES: u32 = {sim_cycles};").unwrap();

    let out_dir = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    let path = out_dir.join("rig_config.rs");
    std::fs::write(&path, out).unwrap_or_else(|e| fail(format!("{}: {e}", path.display())));
}
