//! A run's immutable setup (MuJoCo's mjModel to the run's mjData): a
//! scenario resolved against a rig — the world's rig after the scenario's
//! overrides, the gains and where they came from, the loop's timing, the
//! controller's constants, and which board runs the controller.

use std::path::{Path, PathBuf};

use controllers::ControllerConfig;
use controllers::design::{EstimatorChoice, GainsChoice, apply_arithmetic, controller_config, loop_period_s, resolve_gains, sample_lead_s, swing_up_config};
use controllers::firmware::{FirmwareNeeds, GainsHash, StartMode};
use model::Rig;

use crate::driver::PwmModel;
use crate::error::TwinError;
use crate::plant::rapier_plant::{DEFAULT_PHYSICS_DT_S, DEFAULT_SOLVER_ITERATIONS};
use crate::scenario::{ActuatorKind, ControllerKind, EstimatorKind, Scenario, SensorKind};
use crate::time::to_ns;

/// The bandwidth of the tracking estimator when a scenario picks it.
pub const TRACKING_BANDWIDTH_RAD_S: f64 = 60.0;

/// Which board runs the controller.
#[derive(Debug, Clone, PartialEq)]
pub enum BoardSpec {
    /// No controller: the motor is off.
    Unpowered,
    /// The LQR law on the true state.
    Ideal,
    /// The controllers crate on the world's encoders (software in the loop).
    Sil,
    /// The firmware ELF in simavr (processor in the loop); its UART from
    /// reset to `uart_log` when given.
    Firmware { elf: PathBuf, uart_log: Option<PathBuf> },
}

/// Everything a run needs, resolved from a scenario, a rig and the options.
#[derive(Debug, Clone)]
pub struct SimSetup {
    pub scenario: Scenario,
    /// Where the scenario came from (for messages and relative paths).
    pub scenario_path: PathBuf,
    /// The world's rig: the rig as measured, after the scenario's overrides.
    pub rig: Rig,
    pub physics_dt_s: f64,
    pub solver_iterations: usize,
    pub control_period_s: f64,
    pub latency_s: f64,
    /// K for the LQR (absent for `kind = "none"`).
    pub k: Option<[f64; 4]>,
    /// Where K came from, for the summary.
    pub gains_source: String,
    /// K was chosen for this run (`--gains`, an inline `k`, the scenario's
    /// gains file), not the rig's own gains file.
    pub gains_chosen: bool,
    /// Things the user should know (gains for another rig, ...).
    pub warnings: Vec<String>,
    /// The controller's constants when the rig has a hardware profile: the
    /// rig as written (the firmware is built from it), not the world's.
    pub config: Option<ControllerConfig>,
    /// The base rig's `[measured]` values the world runs with (empty: the
    /// world is the profile as written).
    pub measured: Vec<(String, f64)>,
    pub board: BoardSpec,
    /// How a written duty reaches the motor.
    pub pwm: PwmModel,
    /// A killed run goes on this long (the fall is worth seeing), then
    /// stops; `None`: to the end (a replay follows its whole recording).
    pub linger_after_kill_s: Option<f64>,
}

/// How long a scenario run goes on after a kill, s.
pub const LINGER_AFTER_KILL_S: f64 = 1.0;

impl SimSetup {
    /// Resolve a scenario against a rig: overrides, gains, timing.
    /// `gains_override` is the command line's `--gains`, which beats the
    /// scenario's own.
    pub fn prepare(scenario: &Scenario, scenario_path: &Path, base_rig: &Rig, gains_override: Option<&Path>) -> Result<SimSetup, TwinError> {
        let shown = scenario_path.display();
        // The world is the rig as measured ([measured] in rig.toml); overrides
        // apply on top of it. The controller is built from `base_rig` below.
        let mut rig = base_rig.as_measured()?;
        for (key, value) in &scenario.overrides {
            rig = rig.overridden(key, *value).map_err(|e| TwinError::Input(format!("{shown}: [overrides] {e}")))?;
        }
        if let Some(g) = scenario.plant.gravity_m_s2 {
            rig = rig.with_gravity(g);
        }
        let needs_hw = |what: &str| -> Result<(), TwinError> {
            if rig.hardware.is_none() {
                Err(TwinError::Input(format!(
                    "{shown}: {what} needs the rig's hardware profile (rig.toml) but the rig '{}' is a bare URDF; use --rig DIR, or ideal-force / ideal sensors / inline k",
                    rig.id
                )))
            } else {
                Ok(())
            }
        };
        let c = &scenario.controller;
        if scenario.plant.actuator == ActuatorKind::Motor {
            needs_hw("actuator = \"motor\"")?;
        }
        if scenario.sensors.kind == SensorKind::Encoders && c.kind != ControllerKind::None {
            needs_hw("sensors.kind = \"encoders\"")?;
        }
        if c.kind.starts_before_balancing() {
            needs_hw(&format!("controller.kind = \"{}\"", c.kind.as_str()))?;
            if scenario.plant.actuator != ActuatorKind::Motor {
                return Err(TwinError::Input(format!("{shown}: the supervisor commands PWM duties: expected plant.actuator = \"motor\"")));
            }
        }
        let swings_up = c.kind == ControllerKind::SwingUp || (c.kind == ControllerKind::Supervisor && c.swing_up);

        let mut warnings = Vec::new();
        let mut swing_up_params = None;
        let (k, gains_source, design_period, gains_chosen, balance) = if c.kind == ControllerKind::None {
            (None, "none".to_string(), None, false, controllers::design::BalanceParams::default())
        } else {
            let scenario_gains = scenario.gains_path(scenario_path);
            let g = resolve_gains(
                base_rig,
                &[
                    GainsChoice::File(gains_override),
                    GainsChoice::Inline(c.k, "inline k"),
                    GainsChoice::File(scenario_gains.as_deref()),
                    GainsChoice::RigDefault,
                ],
            )
            .map_err(|e| match e {
                controllers::design::GainsError::NoGains(_) => TwinError::Input(format!(
                    "{shown}: controller.kind = \"lqr\" needs gains: give controller.k, controller.gains, --gains FILE, or a rig whose rig.toml names a gains file"
                )),
                e => e.into(),
            })?;
            warnings.extend(g.warning());
            swing_up_params = c.swing_up_gains.or(g.swing_up);
            // `--gains` replaced the scenario's gains file and has no
            // swing-up: keep the scenario's own swing-up, hand over to the
            // new K (what gating new balance gains on a swing-up asks).
            if swings_up && swing_up_params.is_none() && gains_override.is_some()
                && let Some(own) = scenario_gains.as_deref()
            {
                let file = controllers::design::gains_choice::load(own)?;
                if let Some(p) = file.swing_up {
                    warnings.push(format!("the swing-up's parameters from {} (the scenario's gains file), K from {}", own.display(), g.source));
                    swing_up_params = Some(p);
                }
            }
            let chosen = gains_override.is_some() || c.k.is_some() || c.gains.is_some();
            let balance = if c.balance.is_empty() { g.balance } else { c.balance.clone() };
            (Some(g.k), g.source, g.period_s, chosen, balance)
        };

        let rig_period = rig.hardware.as_ref().map(|h| h.control.period_s.value);
        let physics_dt_s = scenario.plant.physics_dt_s.unwrap_or(DEFAULT_PHYSICS_DT_S);
        // A bare URDF with inline gains and no period: control every physics step.
        let control_period_s = c.period_s.or(loop_period_s(design_period, rig_period)).unwrap_or(physics_dt_s);
        // The firmware's sample lead (the rig's, or longer where its step
        // needs it: `controllers::design::sample_lead_s`, the rule the
        // firmware's build applies); a bare URDF has no loop delay.
        let default_latency_s = match rig.hardware.as_ref() {
            Some(h) => sample_lead_s(h.control.latency_s.value, swings_up, balance.observer.as_ref().map(|o| o.latency_s)),
            None => 0.0,
        };
        let latency_s = c.latency_s.unwrap_or(default_latency_s);
        let solver_iterations = scenario.plant.solver_iterations.unwrap_or(DEFAULT_SOLVER_ITERATIONS);
        if to_ns(physics_dt_s) == 0 || to_ns(control_period_s) == 0 {
            return Err(TwinError::Input(format!("{shown}: the physics step and the control period must be at least 1 ns")));
        }
        if latency_s >= control_period_s + 1e-12 && c.kind != ControllerKind::None {
            warnings.push(format!("latency {latency_s} s is not shorter than the control period {control_period_s} s: commands queue up"));
        }

        let config = match (&base_rig.hardware, k) {
            (Some(_), Some(k)) => {
                let est = match c.estimator {
                    EstimatorKind::BackwardDifference => EstimatorChoice::BackwardDifference,
                    EstimatorKind::Tracking => EstimatorChoice::TrackingBandwidth { bandwidth_rad_s: TRACKING_BANDWIDTH_RAD_S },
                };
                // The firmware is built from the nominal rig: overrides change the
                // world the controller meets, never the constants it was flashed with.
                let mut config = controller_config(base_rig, k, control_period_s, est)?;
                config.gains.x_ref_m = c.x_ref_m as f32;
                // The filter and the integral are flashed for the design's
                // period; a run's period is the clock's spread about it.
                balance.apply(base_rig, design_period.unwrap_or(control_period_s), &mut config)
                    .map_err(|e| TwinError::Input(format!("{gains_source}: {e}")))?;
                apply_arithmetic(c.arithmetic.law(), &mut config).map_err(|e| TwinError::Input(format!("{shown}: {gains_source} realised with {e}")))?;
                if swings_up {
                    let params = swing_up_params.ok_or_else(|| TwinError::Input(format!(
                        "{shown}: the swing-up needs a gains file with a [swing_up] table ({} has none): design one with `twin swingup --out FILE`", gains_source)))?;
                    let params = match c.swing_up_max_duty {
                        Some(d) if d == 0 || f64::from(d) > params.max_duty => {
                            return Err(TwinError::Input(format!("{shown}: controller.swing_up_max_duty = {d}: expected 1 ..= the swing-up's max_duty ({})", params.max_duty)));
                        }
                        Some(d) => controllers::design::SwingUpParams { max_duty: f64::from(d), ..params },
                        None => params,
                    };
                    config.swing_up = Some(swing_up_config(base_rig, &params, &config).map_err(|p| TwinError::Input(format!(
                        "{gains_source}: invalid `swing_up.{}` for rig '{}': {}", p.key, base_rig.id, p.message)))?);
                }
                Some(config)
            }
            _ => None,
        };
        let board = match (c.kind, scenario.sensors.kind) {
            (ControllerKind::None, _) => BoardSpec::Unpowered,
            (_, SensorKind::Ideal) => BoardSpec::Ideal,
            (_, SensorKind::Encoders) => BoardSpec::Sil,
        };
        let measured = base_rig.measured_values().map(|(_, v)| v.into_iter().map(|(k, x)| (k.to_string(), x)).collect()).unwrap_or_default();
        Ok(SimSetup {
            scenario: scenario.clone(),
            scenario_path: scenario_path.to_path_buf(),
            rig,
            physics_dt_s,
            solver_iterations,
            control_period_s,
            latency_s,
            k,
            gains_source,
            gains_chosen,
            warnings,
            config,
            measured,
            board,
            pwm: scenario.plant.pwm,
            linger_after_kill_s: Some(LINGER_AFTER_KILL_S),
        })
    }

    /// What a firmware must be to run this setup, or why none can: the one
    /// firmware-vs-scenario check (run, suite and validate all use it; the
    /// firmware's own side, its header, is checked by
    /// `FirmwareNeeds::check`). Gains chosen for the run must be the ones
    /// the firmware was built with.
    pub fn firmware_needs(&self) -> Result<FirmwareNeeds, String> {
        let sc = &self.scenario;
        let start = match sc.controller.kind {
            ControllerKind::Lqr => StartMode::Running,
            ControllerKind::Supervisor if sc.controller.swing_up => StartMode::SwingUp,
            ControllerKind::Supervisor => StartMode::Homing,
            ControllerKind::SwingUp => return Err("starts pumping at t = 0, where no firmware starts: run the start-up sequence instead (controller.kind = \"supervisor\", swing_up = true)".into()),
            ControllerKind::WaitingLift => return Err("starts waiting for the lift at t = 0, where no firmware starts: run the start-up sequence instead (controller.kind = \"supervisor\")".into()),
            ControllerKind::None => return Err("no controller: nothing for a firmware to run".into()),
        };
        if sc.plant.actuator != ActuatorKind::Motor || sc.sensors.kind != SensorKind::Encoders {
            return Err("the firmware reads encoder pins and drives PWM: expected plant.actuator = \"motor\" and sensors.kind = \"encoders\"".into());
        }
        if sc.controller.x_ref_m != 0.0 {
            return Err("the scenario sets controller.x_ref_m; the firmware balances about x = 0".into());
        }
        // The law as the firmware would be built from it (K and the gains
        // file's balancing options); without a hardware profile there is
        // no firmware to build, only K to name.
        let gains = match (self.k, &self.config) {
            (Some(_), Some(config)) if self.gains_chosen => Some(GainsHash::of_config(config)),
            (Some(k), None) if self.gains_chosen => Some(GainsHash::of(&k.map(|v| v as f32))),
            _ => None,
        };
        Ok(FirmwareNeeds { start, gains })
    }

    /// The same setup with the firmware ELF as the board (PIL). What the
    /// firmware fixes at build time (period, latency, estimator, gains)
    /// cannot follow the scenario: the warnings say which settings it ignores.
    pub fn with_firmware(mut self, elf: &Path) -> Result<SimSetup, TwinError> {
        self.firmware_needs().map_err(|why| TwinError::Input(format!("{}: processor-in-the-loop (--firmware): {why}", self.scenario_path.display())))?;
        let c = &self.scenario.controller;
        if c.period_s.is_some() || c.latency_s.is_some() {
            self.warnings.push("PIL: the firmware's own period and latency apply (the scenario's controller.period_s / latency_s are ignored)".into());
        }
        if c.estimator != EstimatorKind::BackwardDifference {
            self.warnings.push("PIL: the firmware's estimator runs (backward difference), not the scenario's".into());
        }
        self.board = BoardSpec::Firmware { elf: elf.to_path_buf(), uart_log: None };
        Ok(self)
    }

    /// The swing-up's energy target when the run swings up (for recordings).
    pub fn energy_target(&self) -> Option<f64> {
        self.config.and_then(|c| c.swing_up).map(|s| f64::from(s.energy_target))
    }

    /// Recording rows at the control rate: every control period's worth of
    /// physics steps.
    pub fn record_every(&self) -> u64 {
        ((self.control_period_s / self.physics_dt_s).round() as u64).max(1)
    }

    /// With the firmware board: its UART, from reset, also to `path`.
    pub fn with_uart_log(mut self, path: &Path) -> SimSetup {
        if let BoardSpec::Firmware { uart_log, .. } = &mut self.board {
            *uart_log = Some(path.to_path_buf());
        }
        self
    }
}
