//! Every scenario in a folder, headless and in parallel: the entries a
//! table or a JUnit report is made of (the CLI writes those). With
//! firmware ELFs, each scenario runs on the one whose start mode suits it.

use std::path::{Path, PathBuf};
use std::time::Instant;

use controllers::firmware::{GainsHash, StartMode};
use rayon::prelude::*;

use crate::error::TwinError;
use crate::record::{RecordingSink, run_recorded};
use crate::scenario::{Expect, Scenario};
use crate::sim::{RunOutcome, SimSetup};

/// A firmware ELF, how it starts and the gains it carries (its header).
#[derive(Debug, Clone)]
pub struct FirmwareElf {
    pub path: PathBuf,
    pub start: StartMode,
    pub gains: GainsHash,
}

/// How a scenario of the suite ended.
pub enum Verdict {
    Ran(RunOutcome),
    /// It cannot run in this mode (PIL), and why.
    Skipped(String),
    /// It could not run: a bad file, a diverged simulation.
    Error(TwinError),
}

/// One scenario's result, or why it could not run.
pub struct Entry {
    pub file: PathBuf,
    pub name: String,
    pub result: Verdict,
    /// What the scenario states it gives (`[expect]`), if it does.
    pub expect: Option<Expect>,
    pub wall_s: f64,
}

impl Entry {
    pub fn passed(&self) -> bool {
        matches!(&self.result, Verdict::Ran(o) if o.pass)
    }
    pub fn failed(&self) -> bool {
        matches!(&self.result, Verdict::Ran(o) if !o.pass)
    }
    pub fn skipped(&self) -> bool {
        matches!(self.result, Verdict::Skipped(_))
    }
    /// A run that is not what its scenario states, and how; a scenario that
    /// states nothing is held to passing.
    pub fn unexpected(&self) -> Option<String> {
        let Verdict::Ran(o) = &self.result else { return None };
        match &self.expect {
            Some(e) => e.check(o).err(),
            None => (!o.pass).then(|| "failed (the scenario states no [expect])".to_string()),
        }
    }
}

/// Reads each ELF's start mode from its header (a short boot in simavr);
/// at most one ELF per start mode.
pub fn probe_firmware(elfs: &[PathBuf]) -> Result<Vec<FirmwareElf>, TwinError> {
    let mut out: Vec<FirmwareElf> = Vec::new();
    for elf in elfs {
        let header = crate::board::pil::read_header(elf)?;
        let start = StartMode::of(header.start_mode, header.swing_up)
            .ok_or_else(|| TwinError::Input(format!("{}: starts in {}: expected a firmware that starts in HOMING or RUNNING", elf.display(), header.start_mode.as_str())))?;
        if let Some(other) = out.iter().find(|f| f.start == start) {
            return Err(TwinError::Input(format!("{}: starts in {}, as {} does: give one ELF per start mode", elf.display(), start.as_str(), other.path.display())));
        }
        out.push(FirmwareElf { path: elf.clone(), start, gains: header.gains_hash });
    }
    Ok(out)
}

/// The scenario files of a folder, sorted.
pub fn scenario_files(dir: &Path) -> Result<Vec<PathBuf>, TwinError> {
    let rd = std::fs::read_dir(dir).map_err(|e| TwinError::Input(format!("{}: cannot list the scenarios: {e}", dir.display())))?;
    let mut files: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "toml")).collect();
    files.sort();
    if files.is_empty() {
        return Err(TwinError::Input(format!("{}: no scenario files (*.toml): expected at least one", dir.display())));
    }
    Ok(files)
}

/// What every scenario of a suite runs with.
pub struct SuiteOptions<'a> {
    pub rig: &'a model::Rig,
    /// Gains that replace every scenario's own.
    pub gains: Option<&'a Path>,
    /// One recording per scenario in this folder (NAME.EXT), by this sink.
    pub record: Option<(&'a Path, &'a dyn RecordingSink)>,
    /// The firmware ELFs to run on (empty: SIL).
    pub firmware: &'a [FirmwareElf],
}

fn run_entry(file: &Path, o: &SuiteOptions) -> Entry {
    let start = Instant::now();
    let name = file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let mut expect = None;
    let result = (|| {
        let scenario = Scenario::load(file).map_err(|e| Verdict::Error(e.into()))?;
        expect = scenario.expect;
        let mut setup = SimSetup::prepare(&scenario, file, o.rig, o.gains).map_err(Verdict::Error)?;
        if !o.firmware.is_empty() {
            let needs = setup.firmware_needs().map_err(Verdict::Skipped)?;
            let elf = o.firmware.iter().find(|f| f.start == needs.start).ok_or_else(|| {
                Verdict::Skipped(match needs.start {
                    StartMode::Running => "balances from t = 0: needs a firmware that starts in RUNNING (start-running, balance.elf)".to_string(),
                    StartMode::Homing => "runs the start-up sequence: needs the firmware as flashed (starts in HOMING, startup.elf)".to_string(),
                    StartMode::SwingUp => "runs the start-up sequence and the swing-up: needs the firmware built with it (feature swing-up, swingup.elf)".to_string(),
                })
            })?;
            needs.check(elf.start.mode(), elf.start.swings_up(), elf.gains).map_err(|why| Verdict::Skipped(format!("{}: {why}", elf.path.display())))?;
            setup = setup.with_firmware(&elf.path).map_err(|e| Verdict::Skipped(e.to_string()))?;
        }
        let file = o.record.map(|(dir, sink)| (sink, dir.join(format!("{name}.{}", sink.extension()))));
        run_recorded(&setup, &mut [], file.as_ref().map(|(sink, p)| (*sink, p.as_path(), scenario.name.as_str()))).map_err(Verdict::Error)
    })();
    let result = match result {
        Ok(o) => Verdict::Ran(o),
        Err(v) => v,
    };
    Entry { file: file.to_path_buf(), name, result, expect, wall_s: start.elapsed().as_secs_f64() }
}

/// Runs every scenario of `dir` on `jobs` threads (0: one per core).
pub fn run_suite(dir: &Path, options: &SuiteOptions, jobs: usize) -> Result<Vec<Entry>, TwinError> {
    let files = scenario_files(dir)?;
    if let Some((d, _)) = options.record {
        std::fs::create_dir_all(d).map_err(|e| TwinError::io(d, format!("cannot create: {e}")))?;
    }
    let pool = rayon::ThreadPoolBuilder::new().num_threads(jobs).build().map_err(|e| TwinError::Input(format!("cannot start {jobs} threads: {e}")))?;
    Ok(pool.install(|| files.par_iter().map(|f| run_entry(f, options)).collect()))
}
