//! `replay`: captured hardware logs against the twin (docs/replay.md).
//!
//! - `replay run FILE ...`: replay a firmware telemetry log or a CSV log
//!   against the twin (open- or closed-loop) and the first-order fit; print
//!   the metrics; `--json`, `--csv`, `--rrd` outputs; `--max-rmse-x` and
//!   `--max-rmse-theta` gate it (exit 1).
//! - `replay check FILE`: stream a firmware log and report its damage.
//! - `replay capture --port DEV --baud B --out FILE [--append] [--reconnect]`:
//!   record a serial port.
//!
//! Exit codes: 0 fine, 1 a threshold exceeded, 2 bad input, 3 the run
//! itself failed (the twin diverged, an output could not be written).

mod args;
mod identify_cmd;
mod measured;
mod pieces_cmd;
mod run_cmd;

use std::path::Path;
use std::process::ExitCode;

use clap::Parser;
use replay::ReplayError;
use replay::stream::read_log;
use serde_json::json;

use args::{Cli, Cmd};

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Cmd::Run(a) => run_cmd::run(a),
        Cmd::Identify(a) => identify_cmd::run(a),
        Cmd::Check { file, first_lines, json } => check(&file, first_lines, json.as_deref()),
        Cmd::Capture { port, baud, out, duration, quiet, append, reconnect } => {
            let opts = replay_cli::serial::CaptureOptions { port, baud, out, duration_s: duration, live: !quiet, append, reconnect };
            capture(&opts)
        }
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("replay: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

pub(crate) fn open(path: &Path) -> Result<std::fs::File, ReplayError> {
    std::fs::File::open(path).map_err(|e| ReplayError::Log(format!("{}: cannot read: {e}", path.display())))
}

fn check(file: &Path, first_lines: usize, json_out: Option<&Path>) -> Result<ExitCode, ReplayError> {
    let f = open(file)?;
    let a = read_log(std::io::BufReader::new(f), first_lines, |_| {}).map_err(|e| ReplayError::Log(format!("{}: {e}", file.display())))?;
    println!("{}: {} lines, {} records, {} events, {} segments", file.display(), a.lines, a.records, a.events, a.segments.len());
    for s in &a.segments {
        println!(
            "segment {}: header line {}, start {}, fw {}, rig {}, {} records ({} running, {} missing), {:.3} s",
            s.index, s.header_line, s.start_mode, s.firmware, s.rig_id, s.records, s.running_records, s.missing_records, s.duration_s
        );
    }
    for l in a.damage.lines() {
        println!("{l}");
    }
    let total = a.damage.total_damage();
    if let Some(p) = json_out {
        let v = json!({ "lines": a.lines, "records": a.records, "events": a.events, "segments": a.segments, "damage": a.damage, "damage_total": total });
        write_json(p, &v)?;
    }
    if a.segments.is_empty() {
        eprintln!("replay check: no header: not a firmware telemetry log");
        return Ok(ExitCode::from(1));
    }
    println!("damage total: {total}");
    Ok(if total > 0 { ExitCode::from(1) } else { ExitCode::SUCCESS })
}

pub(crate) fn write_json(path: &Path, v: &serde_json::Value) -> Result<(), ReplayError> {
    let text = serde_json::to_string_pretty(v).map_err(|e| ReplayError::io(path, e))?;
    std::fs::write(path, text + "\n").map_err(|e| ReplayError::io(path, e))
}

fn capture(opts: &replay_cli::serial::CaptureOptions) -> Result<ExitCode, ReplayError> {
    replay_cli::serial::install_stop_handler()?;
    let s = replay_cli::serial::capture(opts)?;
    eprintln!("{}", s.line(if s.seconds > 0.0 { s.records as f64 / s.seconds } else { 0.0 }));
    eprintln!("capture: stopped by {}; {} written", s.stopped_by, opts.out.display());
    Ok(ExitCode::SUCCESS)
}

