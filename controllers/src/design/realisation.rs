//! How a design is realised, and the one resolution of rig + design +
//! realisation into what a firmware flashes and the twin runs.
//!
//! Three layers, each chosen once: the rig (physical facts, `rig.toml`),
//! the design (K and its additions, catch and swing-up: the gains file),
//! and the realisation — the arithmetic, the start mode and the sample lead
//! — chosen when the firmware is built (`FIRMWARE_ARITHMETIC`, features) or
//! a run starts (`[controller] arithmetic`, `--arithmetic`), never by
//! copying a gains file. [`resolve`] is the firmware build's
//! (`firmware-avr/build.rs`); campaigns and closed-loop replay build the
//! same constants with [`design_config`], and SIL (`twin::sim::setup`, which
//! also sets a run's set-point and estimator) with [`apply_arithmetic`]; all
//! of them take the loop period from [`loop_period_s`] and the sample lead
//! from [`sample_lead_s`].

use model::Rig;

use super::compensation::BalanceParams;
use super::gains_choice::ResolvedGains;
use super::rig_config::{ConfigError, EstimatorChoice, controller_config};
use super::swing_up::swing_up_config;
use crate::config::{Arithmetic, ControllerConfig};
use crate::counts_law::CountsLaw;
use crate::firmware::{F_CPU_HZ, GainsHash, SWING_UP_LEAD_US, StartMode};

/// Least time from the input sample to the period boundary on the AVR: the
/// control step must finish inside it. Measured in simavr
/// (docs/firmware.md), the f32 step in Running takes at most ≈ 4 800 cycles
/// = 0.30 ms; 400 µs = 6 400 cycles leaves room for encoder interrupts.
pub const STEP_ROOM_US: u32 = 400;

/// What a build or a run chooses about a design.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Realisation {
    /// The balancing law's numbers: f32, or folded per encoder count.
    pub arithmetic: Arithmetic,
    /// How the firmware starts; `SwingUp` maps the gains file's
    /// `[swing_up]` into the controller.
    pub start: StartMode,
    /// A sample-to-PWM lead in whole µs instead of [`sample_lead_s`]'s.
    pub lead_us: Option<u32>,
}

impl Realisation {
    /// The design as the seed firmware realises it: f32, from homing.
    pub const FLASHED: Realisation = Realisation { arithmetic: Arithmetic::Float, start: StartMode::Homing, lead_us: None };
}

/// `"float"` or `"integer"`, as builds and scenarios name the arithmetic.
pub fn parse_arithmetic(name: &str) -> Result<Arithmetic, String> {
    match name {
        "float" => Ok(Arithmetic::Float),
        "integer" => Ok(Arithmetic::Integer),
        other => Err(format!("{other:?}: expected \"float\" or \"integer\"")),
    }
}

/// Sets the law's arithmetic on a configuration whose design is already in
/// it, refusing — with the reason — a design the integer law cannot hold,
/// so that no controller is ever built on one that does not fold.
pub fn apply_arithmetic(arithmetic: Arithmetic, config: &mut ControllerConfig) -> Result<(), String> {
    if arithmetic == Arithmetic::Integer {
        CountsLaw::fold(config).map_err(|e| format!("arithmetic = \"integer\": {e}"))?;
    }
    config.balance.arithmetic = arithmetic;
    Ok(())
}

/// Why a design has no controller on a rig.
#[derive(Clone, Debug, PartialEq)]
pub enum RealiseError {
    /// The rig cannot carry the controller (`controller_config`'s reason).
    Rig(ConfigError),
    /// The design's additions or its arithmetic cannot be realised on it.
    Design(String),
}

impl core::fmt::Display for RealiseError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Rig(e) => write!(f, "{e}"),
            Self::Design(e) => f.write_str(e),
        }
    }
}

/// The controller's constants for K and its additions on `rig` at
/// `period_s`, on the seed firmware's estimator, realised in `arithmetic`:
/// what a firmware flashes for that design and loop.
pub fn design_config(rig: &Rig, k: [f64; 4], period_s: f64, balance: &BalanceParams, arithmetic: Arithmetic) -> Result<ControllerConfig, RealiseError> {
    let mut config = controller_config(rig, k, period_s, EstimatorChoice::BackwardDifference).map_err(RealiseError::Rig)?;
    balance.apply(rig, period_s, &mut config).map_err(RealiseError::Design)?;
    apply_arithmetic(arithmetic, &mut config).map_err(RealiseError::Design)?;
    Ok(config)
}

/// The loop period a design runs at: the period it was designed for (a
/// 1 kHz design runs a 1 kHz loop), else — a continuous-time or inline
/// gain — the rig's.
pub fn loop_period_s(design_period_s: Option<f64>, rig_period_s: Option<f64>) -> Option<f64> {
    design_period_s.or(rig_period_s)
}

/// The sample-to-PWM latency of a firmware, s: the rig's, but never less
/// than the room its step needs — [`STEP_ROOM_US`] for any step, the
/// swing-up's longer lead ([`SWING_UP_LEAD_US`]) when it swings up, and as
/// early as a balancing filter was designed for (at least
/// [`crate::firmware::OBSERVER_LEAD_US`], which `twin lqr --observer` designs for). The twin
/// runs its SIL loop with the same latency, so both model one loop.
pub fn sample_lead_s(rig_latency_s: f64, swings_up: bool, observer_latency_s: Option<f64>) -> f64 {
    let us = |v: u32| f64::from(v) * 1e-6;
    let mut lead_s = rig_latency_s.max(us(STEP_ROOM_US));
    if swings_up {
        lead_s = lead_s.max(us(SWING_UP_LEAD_US));
    }
    if let Some(o) = observer_latency_s {
        lead_s = lead_s.max(o);
    }
    lead_s
}

/// The loop's timing as the ATmega328P's Timer1 makes it: one PWM period
/// is one control period, the inputs sampled `lead` before its end.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FirmwareTiming {
    /// The control period in CPU cycles (Timer1, prescaler 1).
    pub period_cycles: u32,
    /// The same in µs.
    pub period_us: u32,
    /// Sample-to-PWM latency, µs (the log header's `latency_us`).
    pub lead_us: u32,
    /// Timer1's count at which the inputs are sampled.
    pub sample_compare: u16,
}

impl FirmwareTiming {
    /// The timer values for `period_s` and a lead of `lead_us`, or why the
    /// timer cannot make them.
    pub fn new(period_s: f64, lead_us: u32) -> Result<FirmwareTiming, String> {
        let f_cpu = f64::from(F_CPU_HZ);
        let period_cycles = period_s * f_cpu;
        if period_cycles.fract() != 0.0 || !(1024.0..=65536.0).contains(&period_cycles) {
            return Err(format!(
                "control period {period_s} s is {period_cycles} cycles at {} MHz: expected a whole number in 1024..=65536 (Timer1, prescaler 1)",
                F_CPU_HZ / 1_000_000
            ));
        }
        let period_cycles = period_cycles as u32;
        let cycles_per_us = F_CPU_HZ / 1_000_000;
        if period_cycles % cycles_per_us != 0 {
            return Err(format!("control period {period_s} s: expected a whole number of microseconds"));
        }
        let lead_cycles = u64::from(lead_us) * u64::from(cycles_per_us);
        if !(lead_us >= 128 && lead_cycles < u64::from(period_cycles)) {
            return Err(format!("sample-to-PWM latency {lead_us} µs: expected at least 128 µs (room for the control step) and less than the period"));
        }
        Ok(FirmwareTiming {
            period_cycles,
            period_us: period_cycles / cycles_per_us,
            lead_us,
            sample_compare: (u64::from(period_cycles) - lead_cycles) as u16,
        })
    }
}

/// A deliberate fault for a must-fail check: applied by the harness to a
/// design after it is read, so no wrong gains file is ever written. Each
/// must make the suite fail; a check that passes with one is broken.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mutation {
    /// Every gain of K with its sign flipped.
    NegateK,
    /// The swing-up's energy gain with its sign flipped: it pumps energy out.
    FlipEnergyGain,
    /// The swing-up's energy target 30 % low: it never reaches upright.
    LowEnergyTarget,
}

impl Mutation {
    /// Every mutation, by the name builds and tests give it.
    pub const ALL: [(&'static str, Mutation); 3] =
        [("negate-k", Mutation::NegateK), ("flip-energy-gain", Mutation::FlipEnergyGain), ("low-energy-target", Mutation::LowEnergyTarget)];

    /// The name [`Mutation::parse`] reads.
    pub fn name(self) -> &'static str {
        Self::ALL.iter().find(|(_, m)| *m == self).map_or("mutated", |(n, _)| *n)
    }

    pub fn parse(name: &str) -> Result<Mutation, String> {
        Self::ALL.iter().find(|(n, _)| *n == name).map(|(_, m)| *m).ok_or_else(|| {
            let names: Vec<&str> = Self::ALL.iter().map(|(n, _)| *n).collect();
            format!("{name:?}: expected one of {}", names.join(", "))
        })
    }

    /// The design with the fault in it; a swing-up fault on a design
    /// without `[swing_up]` is refused.
    pub fn apply(self, gains: &mut ResolvedGains) -> Result<(), String> {
        match self {
            Mutation::NegateK => gains.k = gains.k.map(|v| -v),
            Mutation::FlipEnergyGain | Mutation::LowEnergyTarget => {
                let su = gains.swing_up.as_mut().ok_or_else(|| format!("{}: this mutation changes the swing-up, and the design has no [swing_up]", gains.source))?;
                if self == Mutation::FlipEnergyGain {
                    su.energy_gain_m_s = -su.energy_gain_m_s;
                } else {
                    su.energy_target *= 0.7;
                }
            }
        }
        gains.source = format!("{} ({})", gains.source, self.name());
        Ok(())
    }
}

/// What a design realises to: the controller's constants and its loop.
#[derive(Clone, Debug, PartialEq)]
pub struct Resolved {
    pub config: ControllerConfig,
    /// The loop period, s ([`loop_period_s`]).
    pub period_s: f64,
    /// The sample-to-PWM latency, s ([`sample_lead_s`], or the realisation's).
    pub latency_s: f64,
    /// The law's identity, as the firmware's log header carries it.
    pub gains_hash: GainsHash,
    /// What the resolution chose that a user should know (said once, by
    /// the caller: a build script as a warning, the twin in its output).
    pub notes: Vec<String>,
}

/// Resolves a rig, its design and a realisation into what is flashed: the
/// constants ([`design_config`]), the loop period and the sample lead, the
/// gains hash, and what a user should be told about them.
pub fn resolve(rig: &Rig, gains: &ResolvedGains, realisation: &Realisation) -> Result<Resolved, String> {
    let h = rig.hardware.as_ref().ok_or_else(|| format!("rig '{}' has no hardware profile (rig.toml): nothing to flash", rig.id))?;
    let rig_period_s = h.control.period_s.value;
    let period_s = loop_period_s(gains.period_s, Some(rig_period_s)).unwrap_or(rig_period_s);
    let mut notes = Vec::new();
    match gains.period_s {
        Some(p) if (p - rig_period_s).abs() > 1e-12 => notes.push(format!("{}: designed for a {p} s period: the loop runs at it, not at rig.toml's {rig_period_s} s", gains.source)),
        None => notes.push(format!("{}: a continuous-time gain, realised for the {rig_period_s} s loop", gains.source)),
        _ => {}
    }
    let mut config = design_config(rig, gains.k, period_s, &gains.balance, realisation.arithmetic).map_err(|e| match e {
        RealiseError::Rig(e) => e.to_string(),
        RealiseError::Design(e) => format!("{}: {e}", gains.source),
    })?;
    let swings_up = realisation.start == StartMode::SwingUp;
    if swings_up {
        let params = gains.swing_up.as_ref().ok_or_else(|| format!("{}: swinging up needs a gains file with a [swing_up] table (twin swingup --out FILE)", gains.source))?;
        config.swing_up = Some(swing_up_config(rig, params, &config).map_err(|p| format!("{}: invalid `swing_up.{}` for rig '{}': {}", gains.source, p.key, rig.id, p.message))?);
    }
    let observer_latency_s = gains.balance.observer.as_ref().map(|o| o.latency_s);
    let rig_latency_s = h.control.latency_s.value;
    let latency_s = match realisation.lead_us {
        Some(us) => f64::from(us) * 1e-6,
        None => {
            let lead_s = sample_lead_s(rig_latency_s, swings_up, observer_latency_s);
            if lead_s > rig_latency_s + 1e-12 {
                notes.push(format!("rig.toml control.latency_s = {rig_latency_s} s is shorter than the control step needs: the inputs are sampled {} µs before the duty takes effect", (lead_s * 1e6).round()));
            }
            lead_s
        }
    };
    let gains_hash = GainsHash::of_config(&config);
    Ok(Resolved { config, period_s, latency_s, gains_hash, notes })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lead_is_the_rigs_unless_the_step_needs_more() {
        let close = |a: f64, b: f64| (a - b).abs() < 1e-15;
        assert_eq!(sample_lead_s(0.0005, false, None), 0.0005);
        assert!(close(sample_lead_s(0.0001, false, None), 0.0004));
        assert!(close(sample_lead_s(0.0005, true, None), 0.0007));
        assert_eq!(sample_lead_s(0.0005, false, Some(0.0009)), 0.0009);
        assert_eq!(sample_lead_s(0.0045, true, Some(0.0009)), 0.0045);
    }

    #[test]
    fn the_timer_makes_whole_cycle_periods_within_its_counter() {
        let t = FirmwareTiming::new(0.002, 500).unwrap();
        assert_eq!((t.period_cycles, t.period_us, t.sample_compare), (32_000, 2_000, 32_000 - 8_000));
        assert!(FirmwareTiming::new(0.005, 500).unwrap_err().contains("1024..=65536"));
        assert!(FirmwareTiming::new(0.002, 100).unwrap_err().contains("at least 128"));
        assert!(FirmwareTiming::new(0.002, 2000).unwrap_err().contains("less than the period"));
        assert!(FirmwareTiming::new(0.001_000_5, 500).unwrap_err().contains("whole number"));
    }

    #[test]
    fn arithmetic_names_are_read_and_others_are_refused() {
        assert_eq!(parse_arithmetic("float"), Ok(Arithmetic::Float));
        assert_eq!(parse_arithmetic("integer"), Ok(Arithmetic::Integer));
        assert!(parse_arithmetic("fixed").unwrap_err().contains("expected \"float\" or \"integer\""));
    }

    #[test]
    fn mutations_are_read_by_the_names_they_give() {
        for (name, m) in Mutation::ALL {
            assert_eq!((Mutation::parse(name), m.name()), (Ok(m), name));
        }
    }
}
