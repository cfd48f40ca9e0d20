//! `twin suite`: every scenario in a folder (`twin::suite`), a table for
//! people and JUnit XML for CI systems.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::Args;

use crate::RigArgs;
use twin::error::TwinError;
use crate::junit::junit_xml;
use twin::suite::{Entry, SuiteOptions, Verdict, probe_firmware, run_suite};

#[derive(Args, Debug)]
pub struct SuiteArgs {
    /// Folder of scenario files (*.toml); default: scenarios/.
    pub dir: Option<PathBuf>,
    #[command(flatten)]
    pub rig: RigArgs,
    /// A gains file that replaces every scenario's gains (to gate new gains).
    #[arg(long, value_name = "FILE")]
    pub gains: Option<PathBuf>,
    /// Write JUnit XML here.
    #[arg(long, value_name = "FILE")]
    pub junit: Option<PathBuf>,
    /// Write one recording per scenario into this folder (NAME.rrd).
    #[arg(long, value_name = "DIR")]
    pub rrd_dir: Option<PathBuf>,
    /// Scenarios run at once (default: the number of cores).
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Processor in the loop: run the scenarios on this firmware ELF in
    /// simavr (needs the `pil` feature). Repeatable: each scenario runs on
    /// the ELF whose start mode suits it (RUNNING for `lqr` scenarios,
    /// HOMING for `supervisor` ones); scenarios no ELF can run are skipped
    /// with the reason.
    #[arg(long, value_name = "ELF")]
    pub firmware: Vec<PathBuf>,
}

fn fmt_opt(v: Option<f64>, prec: usize) -> String {
    v.map_or("—".to_string(), |x| format!("{x:.prec$}"))
}

pub fn print_table(entries: &[Entry]) {
    println!(
        "{:<28} {:<7} {:>9} {:>9} {:>9} {:<14} {:>7}",
        "scenario", "verdict", "settle s", "max|x| m", "max|θ| rad", "killed", "wall s"
    );
    for e in entries {
        match &e.result {
            Verdict::Ran(o) => {
                let m = &o.metrics;
                println!(
                    "{:<28} {:<7} {:>9} {:>9.4} {:>9.4} {:<14} {:>7.2}",
                    e.name,
                    if o.pass { "pass" } else { "FAIL" },
                    fmt_opt(m.settle_time_s(), 2),
                    m.max_abs_x_m,
                    m.max_abs_theta_rad,
                    m.kill_reason.as_deref().unwrap_or("—"),
                    e.wall_s
                );
                for c in o.criteria.iter().filter(|c| !c.pass) {
                    println!("    ✗ {} = {} (limit {})", c.name, c.value, c.limit);
                }
                if let Some(p) = &o.pil {
                    println!(
                        "    PIL: step max {} cycles (deadline {}, missed {}), INT0/INT1 latency max {}/{} cycles, {} records, {} damaged, RAM free {} B (stack peak {} B)",
                        p.step_cycles_running_max.max(p.step_cycles_max), p.deadline_cycles, p.missed_deadlines,
                        p.int0_latency_max_cycles, p.int1_latency_max_cycles, p.records, p.damaged_lines, p.ram_free_bytes, p.stack_peak_bytes
                    );
                }
            }
            Verdict::Skipped(why) => {
                println!("{:<28} {:<7} {:>9} {:>9} {:>9} {:<14} {:>7.2}", e.name, "skip", "—", "—", "—", "—", e.wall_s);
                println!("    – {why}");
            }
            Verdict::Error(msg) => {
                println!("{:<28} {:<7} {:>9} {:>9} {:>9} {:<14} {:>7.2}", e.name, "ERROR", "—", "—", "—", "—", e.wall_s);
                println!("    ✗ {msg}");
            }
        }
    }
    let passed = entries.iter().filter(|e| e.passed()).count();
    let skipped = entries.iter().filter(|e| e.skipped()).count();
    let failed = entries.len() - passed - skipped;
    let unexpected: Vec<(&str, String)> = entries.iter().filter_map(|e| e.unexpected().map(|why| (e.name.as_str(), why))).collect();
    let ran = entries.iter().filter(|e| matches!(e.result, Verdict::Ran(_))).count();
    let counts = if skipped > 0 { format!("{passed} passed, {failed} failed, {skipped} skipped") } else { format!("{passed} passed, {failed} failed") };
    println!("{counts}; {} of {ran} as expected", ran - unexpected.len());
    for (name, why) in &unexpected {
        println!("  NOT AS EXPECTED {name}: {why}");
    }
}

pub fn run(args: &SuiteArgs) -> Result<ExitCode, TwinError> {
    let dir = args.dir.clone().unwrap_or_else(|| PathBuf::from("scenarios"));
    let rig = args.rig.load()?;
    if !args.firmware.is_empty() && args.gains.is_some() {
        return Err(TwinError::Input("--gains with --firmware: a firmware's gains are built in; build it with FIRMWARE_GAINS=FILE (docs/pil.md)".into()));
    }
    let firmware = probe_firmware(&args.firmware)?;
    let start = Instant::now();
    let options = SuiteOptions { rig: &rig, gains: args.gains.as_deref(), record: args.rrd_dir.as_deref().map(|d| (d, &recording::Rrd as &dyn twin::record::RecordingSink)), firmware: &firmware };
    let entries = run_suite(&dir, &options, args.jobs.unwrap_or(0))?;
    print_table(&entries);
    println!("suite wall time {:.2} s", start.elapsed().as_secs_f64());
    if let Some(p) = &args.junit {
        std::fs::write(p, junit_xml(&entries)?).map_err(|e| TwinError::io(p, format!("cannot write: {e}")))?;
    }
    if !firmware.is_empty() && entries.iter().all(Entry::skipped) {
        return Err(TwinError::Input(format!("{}: no scenario could run on the given --firmware (every one was skipped)", dir.display())));
    }
    Ok(ExitCode::from(exit_code(&entries)))
}

/// 2 if a scenario could not be loaded (bad input), else 3 if a run itself
/// failed, else 1 if a run is not what its scenario states (`[expect]`; one
/// that states nothing must pass), else 0.
fn exit_code(entries: &[Entry]) -> u8 {
    let errors: Vec<u8> = entries.iter().filter_map(|e| match &e.result {
        Verdict::Error(err) => Some(err.exit_code()),
        _ => None,
    }).collect();
    if errors.contains(&2) {
        2
    } else if !errors.is_empty() {
        3
    } else if entries.iter().any(|e| e.unexpected().is_some()) {
        1
    } else {
        0
    }
}
