//! `twin suite`: every scenario in a folder, headless and in parallel, with a
//! table for people and JUnit XML for CI systems.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::Args;
use rayon::prelude::*;

use super::RigArgs;
use crate::scenario::Scenario;
use crate::sim::{self, Observer, RunOutcome};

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

/// A firmware ELF and the mode it starts in (read from its header).
#[derive(Debug, Clone)]
pub struct FirmwareElf {
    pub path: PathBuf,
    pub starts_running: bool,
}

/// How a scenario of the suite ended.
pub enum Verdict {
    Ran(RunOutcome),
    /// It cannot run in this mode (PIL), and why.
    Skipped(String),
    /// It could not run: a bad file, a diverged simulation.
    Error(String),
}

/// One scenario's result, or why it could not run.
pub struct Entry {
    pub file: PathBuf,
    pub name: String,
    pub result: Verdict,
    pub wall_s: f64,
}

impl Entry {
    fn passed(&self) -> bool {
        matches!(&self.result, Verdict::Ran(o) if o.pass)
    }
    fn failed(&self) -> bool {
        matches!(&self.result, Verdict::Ran(o) if !o.pass)
    }
}

/// The ELF a scenario runs on in PIL mode, or why none can run it.
fn firmware_for(scenario: &Scenario, firmware: &[FirmwareElf]) -> Result<PathBuf, String> {
    use crate::scenario::ControllerKind;
    let want_running = match scenario.controller.kind {
        ControllerKind::Lqr => true,
        ControllerKind::Supervisor => false,
        ControllerKind::None => return Err("no controller: nothing for a firmware to run".into()),
    };
    if scenario.controller.k.is_some() || scenario.controller.gains.is_some() {
        return Err("the scenario sets its own gains; a firmware's gains are built in (FIRMWARE_GAINS, docs/pil.md)".into());
    }
    if scenario.controller.x_ref_m != 0.0 {
        return Err("the scenario sets controller.x_ref_m; the firmware balances about x = 0".into());
    }
    firmware.iter().find(|f| f.starts_running == want_running).map(|f| f.path.clone()).ok_or_else(|| {
        if want_running {
            "balances from t = 0: needs a firmware that starts in RUNNING (start-running, balance.elf)".to_string()
        } else {
            "runs the start-up sequence: needs the firmware as flashed (starts in HOMING, startup.elf)".to_string()
        }
    })
}

fn scenario_files(dir: &Path) -> Result<Vec<PathBuf>, String> {
    let rd = std::fs::read_dir(dir).map_err(|e| format!("{}: cannot list the scenarios: {e}", dir.display()))?;
    let mut files: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(format!("{}: no scenario files (*.toml): expected at least one", dir.display()));
    }
    Ok(files)
}

fn run_one(file: &Path, rig: &model::Rig, gains: Option<&Path>, rrd_dir: Option<&Path>, firmware: &[FirmwareElf]) -> Entry {
    let start = Instant::now();
    let name = file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let result = (|| {
        let scenario = Scenario::load(file).map_err(|e| Verdict::Error(e.to_string()))?;
        let mut setup = sim::prepare(&scenario, file, rig, gains).map_err(Verdict::Error)?;
        if !firmware.is_empty() {
            let elf = firmware_for(&scenario, firmware).map_err(Verdict::Skipped)?;
            setup = setup.with_firmware(&elf).map_err(Verdict::Skipped)?;
        }
        let setup = setup;
        let mut recorder = match rrd_dir {
            Some(d) => Some(
                crate::record::Recorder::create(&d.join(format!("{name}.rrd")), &setup.rig, &scenario.name, crate::cli::run_cmd::record_every(&setup))
                    .map_err(Verdict::Error)?,
            ),
            None => None,
        };
        let outcome = {
            let mut obs: Vec<&mut dyn Observer> = Vec::new();
            if let Some(r) = recorder.as_mut() {
                obs.push(r);
            }
            sim::run(&setup, &mut obs).map_err(Verdict::Error)?
        };
        if let Some(r) = recorder {
            r.finish().map_err(Verdict::Error)?;
        }
        Ok(outcome)
    })();
    let result = match result {
        Ok(o) => Verdict::Ran(o),
        Err(v) => v,
    };
    Entry { file: file.to_path_buf(), name, result, wall_s: start.elapsed().as_secs_f64() }
}

/// Run every scenario of `dir` against `rig` (on `firmware` in simavr when
/// it is not empty).
pub fn run_suite(dir: &Path, rig: &model::Rig, gains: Option<&Path>, rrd_dir: Option<&Path>, jobs: Option<usize>, firmware: &[FirmwareElf]) -> Result<Vec<Entry>, String> {
    let files = scenario_files(dir)?;
    if let Some(d) = rrd_dir {
        std::fs::create_dir_all(d).map_err(|e| format!("{}: cannot create: {e}", d.display()))?;
    }
    let pool = rayon::ThreadPoolBuilder::new().num_threads(jobs.unwrap_or(0)).build().map_err(|e| e.to_string())?;
    Ok(pool.install(|| files.par_iter().map(|f| run_one(f, rig, gains, rrd_dir, firmware)).collect()))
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
                        "    PIL: step max {} cycles (deadline {}, missed {}), INT0/INT1 latency max {}/{} cycles, {} records, {} damaged",
                        p.step_cycles_running_max.max(p.step_cycles_max), p.deadline_cycles, p.missed_deadlines,
                        p.int0_latency_max_cycles, p.int1_latency_max_cycles, p.records, p.damaged_lines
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
    let skipped = entries.iter().filter(|e| matches!(e.result, Verdict::Skipped(_))).count();
    let failed = entries.len() - passed - skipped;
    if skipped > 0 {
        println!("{passed} passed, {failed} failed, {skipped} skipped");
    } else {
        println!("{passed} passed, {failed} failed");
    }
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;").replace('\'', "&apos;")
}

/// JUnit XML: one testcase per scenario; failed criteria as <failure>, runs
/// that could not start as <error>.
pub fn junit_xml(entries: &[Entry]) -> String {
    let failures = entries.iter().filter(|e| e.failed()).count();
    let errors = entries.iter().filter(|e| matches!(e.result, Verdict::Error(_))).count();
    let skipped = entries.iter().filter(|e| matches!(e.result, Verdict::Skipped(_))).count();
    let total: f64 = entries.iter().map(|e| e.wall_s).sum();
    let mut x = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    x += &format!(
        "<testsuites name=\"twin suite\" tests=\"{}\" failures=\"{failures}\" errors=\"{errors}\" skipped=\"{skipped}\" time=\"{total:.3}\">\n",
        entries.len()
    );
    x += &format!(
        "  <testsuite name=\"scenarios\" tests=\"{}\" failures=\"{failures}\" errors=\"{errors}\" skipped=\"{skipped}\" time=\"{total:.3}\">\n",
        entries.len()
    );
    for e in entries {
        x += &format!(
            "    <testcase classname=\"scenarios\" name=\"{}\" file=\"{}\" time=\"{:.3}\">",
            xml_escape(&e.name),
            xml_escape(&e.file.display().to_string()),
            e.wall_s
        );
        match &e.result {
            Verdict::Ran(o) if o.pass => {}
            Verdict::Ran(o) => {
                let failed: Vec<String> = o.criteria.iter().filter(|c| !c.pass).map(|c| format!("{} = {} (limit {})", c.name, c.value, c.limit)).collect();
                x += &format!("\n      <failure message=\"{}\">{}</failure>\n    ", xml_escape(&failed.join("; ")), xml_escape(&failed.join("\n")));
            }
            Verdict::Skipped(why) => {
                x += &format!("\n      <skipped message=\"{}\"/>\n    ", xml_escape(why));
            }
            Verdict::Error(msg) => {
                x += &format!("\n      <error message=\"{}\">{}</error>\n    ", xml_escape(msg), xml_escape(msg));
            }
        }
        x += "</testcase>\n";
    }
    x += "  </testsuite>\n</testsuites>\n";
    x
}

/// Reads each `--firmware` ELF's start mode from its header (a short boot
/// in simavr).
fn probe_firmware(elfs: &[PathBuf], gains: Option<&Path>) -> Result<Vec<FirmwareElf>, String> {
    if !elfs.is_empty() && gains.is_some() {
        return Err("--gains with --firmware: a firmware's gains are built in; build it with FIRMWARE_GAINS=FILE (docs/pil.md)".into());
    }
    let mut out: Vec<FirmwareElf> = Vec::new();
    for elf in elfs {
        let header = crate::pil::read_header(elf)?;
        let starts_running = header.start_mode == controllers::Mode::Running;
        if let Some(other) = out.iter().find(|f| f.starts_running == starts_running) {
            return Err(format!(
                "--firmware {}: starts in {}, as {} does: give one ELF per start mode",
                elf.display(), header.start_mode.as_str(), other.path.display()
            ));
        }
        out.push(FirmwareElf { path: elf.clone(), starts_running });
    }
    Ok(out)
}

pub fn run(args: &SuiteArgs) -> Result<ExitCode, String> {
    let dir = args.dir.clone().unwrap_or_else(|| PathBuf::from("scenarios"));
    let rig = args.rig.load()?;
    let firmware = probe_firmware(&args.firmware, args.gains.as_deref())?;
    let start = Instant::now();
    let entries = run_suite(&dir, &rig, args.gains.as_deref(), args.rrd_dir.as_deref(), args.jobs, &firmware)?;
    print_table(&entries);
    println!("suite wall time {:.2} s", start.elapsed().as_secs_f64());
    if let Some(p) = &args.junit {
        std::fs::write(p, junit_xml(&entries)).map_err(|e| format!("{}: cannot write: {e}", p.display()))?;
    }
    if !firmware.is_empty() && entries.iter().all(|e| matches!(e.result, Verdict::Skipped(_))) {
        return Err(format!("{}: no scenario could run on the given --firmware (every one was skipped)", dir.display()));
    }
    Ok(if entries.iter().any(|e| matches!(e.result, Verdict::Error(_))) {
        ExitCode::from(2)
    } else if !entries.iter().any(Entry::failed) {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
