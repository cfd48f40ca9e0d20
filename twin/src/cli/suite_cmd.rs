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
}

/// One scenario's result, or why it could not run.
pub struct Entry {
    pub file: PathBuf,
    pub name: String,
    pub result: Result<RunOutcome, String>,
    pub wall_s: f64,
}

impl Entry {
    fn passed(&self) -> bool {
        matches!(&self.result, Ok(o) if o.pass)
    }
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

fn run_one(file: &Path, rig: &model::Rig, gains: Option<&Path>, rrd_dir: Option<&Path>) -> Entry {
    let start = Instant::now();
    let name = file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let result = (|| {
        let scenario = Scenario::load(file).map_err(|e| e.to_string())?;
        let setup = sim::prepare(&scenario, file, rig, gains)?;
        let mut recorder = match rrd_dir {
            Some(d) => Some(crate::record::Recorder::create(&d.join(format!("{name}.rrd")), &setup.rig, &scenario.name, crate::cli::run_cmd::record_every(&setup))?),
            None => None,
        };
        let outcome = {
            let mut obs: Vec<&mut dyn Observer> = Vec::new();
            if let Some(r) = recorder.as_mut() {
                obs.push(r);
            }
            sim::run(&setup, &mut obs)?
        };
        if let Some(r) = recorder {
            r.finish()?;
        }
        Ok(outcome)
    })();
    Entry { file: file.to_path_buf(), name, result, wall_s: start.elapsed().as_secs_f64() }
}

/// Run every scenario of `dir` against `rig`.
pub fn run_suite(dir: &Path, rig: &model::Rig, gains: Option<&Path>, rrd_dir: Option<&Path>, jobs: Option<usize>) -> Result<Vec<Entry>, String> {
    let files = scenario_files(dir)?;
    if let Some(d) = rrd_dir {
        std::fs::create_dir_all(d).map_err(|e| format!("{}: cannot create: {e}", d.display()))?;
    }
    let pool = rayon::ThreadPoolBuilder::new().num_threads(jobs.unwrap_or(0)).build().map_err(|e| e.to_string())?;
    Ok(pool.install(|| files.par_iter().map(|f| run_one(f, rig, gains, rrd_dir)).collect()))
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
            Ok(o) => {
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
            }
            Err(msg) => {
                println!("{:<28} {:<7} {:>9} {:>9} {:>9} {:<14} {:>7.2}", e.name, "ERROR", "—", "—", "—", "—", e.wall_s);
                println!("    ✗ {msg}");
            }
        }
    }
    let passed = entries.iter().filter(|e| e.passed()).count();
    println!("{} passed, {} failed", passed, entries.len() - passed);
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;").replace('\'', "&apos;")
}

/// JUnit XML: one testcase per scenario; failed criteria as <failure>, runs
/// that could not start as <error>.
pub fn junit_xml(entries: &[Entry]) -> String {
    let failures = entries.iter().filter(|e| matches!(&e.result, Ok(o) if !o.pass)).count();
    let errors = entries.iter().filter(|e| e.result.is_err()).count();
    let total: f64 = entries.iter().map(|e| e.wall_s).sum();
    let mut x = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    x += &format!(
        "<testsuites name=\"twin suite\" tests=\"{}\" failures=\"{failures}\" errors=\"{errors}\" time=\"{total:.3}\">\n",
        entries.len()
    );
    x += &format!(
        "  <testsuite name=\"scenarios\" tests=\"{}\" failures=\"{failures}\" errors=\"{errors}\" time=\"{total:.3}\">\n",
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
            Ok(o) if o.pass => {}
            Ok(o) => {
                let failed: Vec<String> = o.criteria.iter().filter(|c| !c.pass).map(|c| format!("{} = {} (limit {})", c.name, c.value, c.limit)).collect();
                x += &format!("\n      <failure message=\"{}\">{}</failure>\n    ", xml_escape(&failed.join("; ")), xml_escape(&failed.join("\n")));
            }
            Err(msg) => {
                x += &format!("\n      <error message=\"{}\">{}</error>\n    ", xml_escape(msg), xml_escape(msg));
            }
        }
        x += "</testcase>\n";
    }
    x += "  </testsuite>\n</testsuites>\n";
    x
}

pub fn run(args: &SuiteArgs) -> Result<ExitCode, String> {
    let dir = args.dir.clone().unwrap_or_else(|| PathBuf::from("scenarios"));
    let rig = args.rig.load()?;
    let start = Instant::now();
    let entries = run_suite(&dir, &rig, args.gains.as_deref(), args.rrd_dir.as_deref(), args.jobs)?;
    print_table(&entries);
    println!("suite wall time {:.2} s", start.elapsed().as_secs_f64());
    if let Some(p) = &args.junit {
        std::fs::write(p, junit_xml(&entries)).map_err(|e| format!("{}: cannot write: {e}", p.display()))?;
    }
    Ok(if entries.iter().any(|e| e.result.is_err()) {
        ExitCode::from(2)
    } else if entries.iter().all(Entry::passed) {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
