//! `twin run`: one scenario, headless.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Args;

use crate::RigArgs;
use twin::agreement::{Agreement, TrajectoryTrace, agreement};
use twin::error::TwinError;
use twin::output::{CsvWriter, print_agreement, print_summary, summary_json};
use recording::Recorder;
use twin::scenario::{DEFAULT_SCENARIO, DEFAULT_SCENARIO_NAME, PwmModel, Scenario};
use twin::estimate_quality::EstimateTrace;
use twin::sim::{self, Observer, SimSetup};

#[derive(Args, Debug)]
pub struct RunArgs {
    /// The scenario file (TOML); default: the seed rig balancing from 5°.
    pub scenario: Option<PathBuf>,
    #[command(flatten)]
    pub rig: RigArgs,
    /// A gains file that replaces the scenario's and the rig's gains.
    #[arg(long, value_name = "FILE")]
    pub gains: Option<PathBuf>,
    /// Write the trace: t,x,xdot,theta,thetadot,force,pwm,mode.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Write the JSON summary.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Write a Rerun recording (.rrd) of the run.
    #[arg(long, value_name = "FILE")]
    pub rrd: Option<PathBuf>,
    /// Stream the run live to a Rerun viewer spawned from PATH.
    #[arg(long)]
    pub spawn: bool,
    /// Recording rows every this many seconds (default: every control period).
    #[arg(long, value_name = "S")]
    pub rrd_period: Option<f64>,
    /// Processor in the loop: run this firmware ELF in simavr as the board
    /// (needs the `pil` feature); the same scenario also runs in SIL and the
    /// summary shows how closely the two agree.
    #[arg(long, value_name = "ELF")]
    pub firmware: Option<PathBuf>,
    /// With --firmware: write the firmware's UART output, from its reset,
    /// to FILE — a log `replay` reads like one captured on the rig.
    #[arg(long, value_name = "FILE", requires = "firmware")]
    pub uart_log: Option<PathBuf>,
    /// Print nothing but errors (the exit code tells pass/fail).
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(args: &RunArgs) -> Result<ExitCode, TwinError> {
    let (scenario, path) = match &args.scenario {
        Some(p) => (Scenario::load(p)?, p.clone()),
        None => (Scenario::parse(Path::new(DEFAULT_SCENARIO_NAME), DEFAULT_SCENARIO)?, PathBuf::from(DEFAULT_SCENARIO_NAME)),
    };
    let rig = args.rig.load()?;
    let sil_setup = SimSetup::prepare(&scenario, &path, &rig, args.gains.as_deref())?;
    let setup = match &args.firmware {
        Some(elf) => {
            let s = sil_setup.clone().with_firmware(elf)?;
            match &args.uart_log {
                Some(log) => s.with_uart_log(log),
                None => s,
            }
        }
        None => sil_setup.clone(),
    };
    let every = match args.rrd_period {
        Some(p) if p.is_finite() && p > 0.0 => ((p / setup.physics_dt_s).round() as u64).max(1),
        Some(p) => return Err(TwinError::Input(format!("--rrd-period {p}: expected a period > 0 s"))),
        None => setup.record_every(),
    };
    let mut recorder = match (&args.rrd, args.spawn) {
        (Some(p), _) => Some(Recorder::create(p, &setup.rig, &scenario.name, every)?.with_energy_target(setup.energy_target())),
        (None, true) => Some(Recorder::spawn(&setup.rig, &scenario.name, every)?.with_energy_target(setup.energy_target())),
        (None, false) => None,
    };
    let mut csv = match &args.csv {
        Some(p) => Some(CsvWriter::create(p, scenario.output.csv_period_s)?),
        None => None,
    };
    let pil = args.firmware.is_some();
    let mut trace = TrajectoryTrace::default();
    let mut estimates = EstimateTrace::default();
    let outcome = {
        let mut observers: Vec<&mut dyn Observer> = vec![&mut estimates];
        if let Some(c) = csv.as_mut() {
            observers.push(c);
        }
        if let Some(r) = recorder.as_mut() {
            observers.push(r);
        }
        if pil {
            observers.push(&mut trace);
        }
        sim::run(&setup, &mut observers)?
    };
    let (agreement, not_compared) = match &outcome.pil {
        Some(p) => compare_with_sil(&sil_setup, &trace, p.gains_hash)?,
        None => (None, None),
    };
    if let Some(r) = recorder {
        r.finish()?;
    }
    if let Some(c) = csv {
        c.finish()?;
    }
    if let Some(p) = &args.json {
        let mut json = summary_json(&setup, &outcome);
        if let (Some(a), Some(obj)) = (&agreement, json.as_object_mut()) {
            obj.insert("pil_vs_sil".into(), serde_json::to_value(a).map_err(|e| TwinError::io(p, e))?);
        }
        if let (Some(q), Some(obj)) = (estimates.quality(), json.as_object_mut()) {
            obj.insert("estimate_quality".into(), serde_json::to_value(q).map_err(|e| TwinError::io(p, e))?);
        }
        if let (Some(n), Some(obj)) = (&not_compared, json.as_object_mut()) {
            obj.insert("pil_vs_sil_not_compared".into(), serde_json::Value::String(n.clone()));
        }
        let text = serde_json::to_string_pretty(&json).map_err(|e| TwinError::io(p, e))?;
        std::fs::write(p, text + "\n").map_err(|e| TwinError::io(p, format!("cannot write: {e}")))?;
    }
    if !args.quiet {
        print_summary(&setup, &outcome);
        if let Some(q) = estimates.quality() {
            println!(
                "  velocity estimates over the steady window ({:.1} s): θ̇ lag {:.1} ms, noise {:.4} rad/s RMS (signal {:.4}); ẋ lag {:.1} ms, noise {:.4} m/s RMS (signal {:.4})",
                q.window_s,
                q.theta_dot.lag_s * 1e3,
                q.theta_dot.noise_rms,
                q.theta_dot.signal_rms,
                q.x_dot.lag_s * 1e3,
                q.x_dot.noise_rms,
                q.x_dot.signal_rms
            );
        }
        for a in agreement.iter().flatten() {
            print_agreement(a);
        }
        if let Some(n) = &not_compared {
            println!("  PIL vs SIL: not compared: {n}");
        }
    }
    Ok(if outcome.pass { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

/// PIL: the same scenario with the controllers crate run natively, on the
/// same pulse train (like for like) and on the averaged duty. Only a
/// firmware with the gains SIL runs can be compared with it.
fn compare_with_sil(sil_setup: &SimSetup, trace: &TrajectoryTrace, firmware_gains: controllers::firmware::GainsHash) -> Result<(Option<Vec<Agreement>>, Option<String>), TwinError> {
    let sil_gains = sil_setup.config.as_ref().map(controllers::firmware::GainsHash::of_config);
    if let Some(h) = sil_gains
        && h != firmware_gains
    {
        return Ok((None, Some(format!("the firmware's gains (hash {firmware_gains}) are not the gains SIL runs (hash {h}, {})", sil_setup.gains_source))));
    }
    let mut against = Vec::new();
    for pwm in [PwmModel::Pulses, PwmModel::Average] {
        let mut sil_trace = TrajectoryTrace::default();
        let sil = SimSetup { pwm, ..sil_setup.clone() };
        sim::run(&sil, &mut [&mut sil_trace])?;
        against.push(agreement(trace, &sil_trace, if pwm == PwmModel::Pulses { "sil-pulses" } else { "sil-average" }));
    }
    Ok((Some(against), None))
}
