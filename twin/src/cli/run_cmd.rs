//! `twin run`: one scenario, headless.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use super::RigArgs;
use crate::output::{CsvWriter, print_summary, summary_json};
use crate::scenario::{DEFAULT_SCENARIO, DEFAULT_SCENARIO_NAME, Scenario};
use crate::record::Recorder;
use crate::sim::{self, Observer, RunSetup};

/// Recording rows at the control rate: every control period's worth of physics steps.
pub fn record_every(setup: &RunSetup) -> u64 {
    ((setup.control_period_s / setup.physics_dt_s).round() as u64).max(1)
}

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

pub fn run(args: &RunArgs) -> Result<ExitCode, String> {
    let (scenario, path) = match &args.scenario {
        Some(p) => (Scenario::load(p).map_err(|e| e.to_string())?, p.clone()),
        None => (
            Scenario::parse(std::path::Path::new(DEFAULT_SCENARIO_NAME), DEFAULT_SCENARIO).map_err(|e| e.to_string())?,
            PathBuf::from(DEFAULT_SCENARIO_NAME),
        ),
    };
    let rig = args.rig.load()?;
    let sil_setup = sim::prepare(&scenario, &path, &rig, args.gains.as_deref())?;
    let setup = match &args.firmware {
        Some(elf) => RunSetup { uart_log: args.uart_log.clone(), ..sil_setup.clone().with_firmware(elf)? },
        None => sil_setup.clone(),
    };
    let every = match args.rrd_period {
        Some(p) if p.is_finite() && p > 0.0 => ((p / setup.physics_dt_s).round() as u64).max(1),
        Some(p) => return Err(format!("--rrd-period {p}: expected a period > 0 s")),
        None => record_every(&setup),
    };
    let mut recorder = match (&args.rrd, args.spawn) {
        (Some(p), _) => Some(Recorder::create(p, &setup.rig, &scenario.name, every)?),
        (None, true) => Some(Recorder::spawn(&setup.rig, &scenario.name, every)?),
        (None, false) => None,
    };
    let mut csv = match &args.csv {
        Some(p) => Some(CsvWriter::create(p, scenario.output.csv_period_s)?),
        None => None,
    };
    let mut trace = crate::pil::TrajectoryTrace::default();
    let outcome = {
        let mut observers: Vec<&mut dyn Observer> = Vec::new();
        if let Some(c) = csv.as_mut() {
            observers.push(c);
        }
        if let Some(r) = recorder.as_mut() {
            observers.push(r);
        }
        if setup.firmware.is_some() {
            observers.push(&mut trace);
        }
        sim::run(&setup, &mut observers)?
    };
    // PIL: the same scenario with the controllers crate run natively, on
    // the same pulse train (like for like) and on the averaged duty.
    // Only a firmware with the rig's gains can be compared with SIL on them.
    let rig_hash = sil_setup.config.map(|c| format!("{:08x}", controllers::telemetry::gains_hash(&c.gains.k)));
    let mut not_compared = None;
    let comparable = match (&outcome.pil, &rig_hash) {
        (Some(p), Some(h)) if &p.gains_hash != h => {
            not_compared = Some(format!("the firmware's gains (hash {}) are not the gains SIL runs (hash {h}, {})", p.gains_hash, sil_setup.gains_source));
            false
        }
        (Some(_), _) => true,
        _ => false,
    };
    let agreement = if comparable {
        let mut against = Vec::new();
        for pulses in [true, false] {
            let mut sil_trace = crate::pil::TrajectoryTrace::default();
            let sil = RunSetup { pwm_pulses: pulses, ..sil_setup.clone() };
            sim::run(&sil, &mut [&mut sil_trace])?;
            against.push(crate::pil::agreement(&trace, &sil_trace, if pulses { "sil-pulses" } else { "sil-average" }));
        }
        Some(against)
    } else {
        None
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
            obj.insert("pil_vs_sil".into(), serde_json::to_value(a).map_err(|e| e.to_string())?);
        }
        if let (Some(n), Some(obj)) = (&not_compared, json.as_object_mut()) {
            obj.insert("pil_vs_sil_not_compared".into(), serde_json::Value::String(n.clone()));
        }
        let text = serde_json::to_string_pretty(&json).map_err(|e| e.to_string())?;
        std::fs::write(p, text + "\n").map_err(|e| format!("{}: cannot write: {e}", p.display()))?;
    }
    if !args.quiet {
        print_summary(&setup, &outcome);
        for a in agreement.iter().flatten() {
            crate::output::print_agreement(a);
        }
        if let Some(n) = &not_compared {
            println!("  PIL vs SIL: not compared: {n}");
        }
    }
    Ok(if outcome.pass { ExitCode::SUCCESS } else { ExitCode::from(1) })
}
