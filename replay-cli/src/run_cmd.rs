//! `replay run` on a whole log: open- or closed-loop against the twin and
//! the first-order fit (pieces: [`crate::pieces_cmd`]).

use std::process::ExitCode;

use model::Rig;
use replay::ReplayError;
use replay::csvlog::{Column, CsvMapping, MappingFile, PendulumMount, StepStart, read_csv};
use replay::fwlog::SegmentChoice;
use replay::logfile::scan_log_file;
use replay::output::{json_summary, write_csv};
use replay::piecewise::Cut;
use replay::rows::{CsvRows, RowSink, Tee};
use replay::run::{LoopMode, PendulumChoice, Replay, ReplayOptions, replay};
use replay::trace::LogFacts;
use replay::stream::SegmentInfo;
use serde_json::json;

use crate::args::{Format, ModeArg, PendulumArg, RunArgs};
use replay_cli::rrd::{RrdRows, write_rrd};
use crate::{open, write_json};

fn csv_mapping(a: &RunArgs, rig: &Rig, file: Option<&MappingFile>) -> Result<CsvMapping, ReplayError> {
    let mut m = CsvMapping::for_rig(rig);
    if let (Some(f), Some(p)) = (file, &a.mapping) {
        m.apply_file(f).map_err(|e| ReplayError::Input(format!("{}: {e}", p.display())))?;
    }
    if let Some(c) = &a.columns {
        m.columns = Column::parse_list(c).map_err(|e| ReplayError::Input(format!("--columns: {e}")))?;
    }
    if m.columns.is_empty() {
        return Err(ReplayError::Input("a CSV log needs --columns (or a --mapping file with columns)".into()));
    }
    if a.duty.is_some() {
        m.duty = a.duty;
    }
    if let Some(s) = &a.step_start {
        m.step_start = StepStart::parse(s).map_err(|e| ReplayError::Input(format!("--step-start: {e}")))?;
    }
    if let Some(v) = a.x_sign {
        m.x_sign = v;
    }
    if let Some(v) = a.x_offset_m {
        m.x_offset_m = v;
    }
    if let Some(v) = a.theta_sign {
        m.theta_sign = v;
    }
    if let Some(v) = a.theta_offset_rad {
        m.theta_offset_rad = v;
    }
    if let Some(v) = a.pulley_radius_m {
        m.pulley_radius_m = v;
    }
    if let Some(d) = &a.delimiter {
        m.apply_file(&MappingFile { delimiter: Some(d.clone()), ..MappingFile::default() })?;
    }
    if let Some(l) = a.latency_s {
        m.latency_s = l;
    }
    if let Some(h) = a.horizon {
        m.horizon_s = Some(h);
    }
    if a.segments {
        m.segments = true;
    }
    m.validate()?;
    Ok(m)
}

/// The rig: `--rig`/`--urdf` if given, else the mapping's, else the seed;
/// with the folder it came from (for its builder's model).
pub(crate) fn load_rig(args: &twin_cli::RigArgs, mapping: Option<(&MappingFile, &std::path::Path)>) -> Result<(Rig, Option<std::path::PathBuf>), ReplayError> {
    if args.rig.is_none() && args.urdf.is_none()
        && let Some((f, p)) = mapping
        && let Some(dir) = f.rig_dir(p)
    {
        let rig = Rig::load_dir(&dir).map_err(twin::TwinError::from)?;
        let rig = match args.gravity {
            Some(g) => rig.with_gravity(g),
            None => rig,
        };
        return Ok((rig, Some(dir)));
    }
    Ok((args.load()?, args.rig.clone()))
}

/// `--pendulum` unless left at auto, else the mapping's `pendulum`.
pub(crate) fn pendulum_choice(arg: PendulumArg, mapping: Option<&MappingFile>) -> PendulumChoice {
    match (arg, mapping.and_then(|m| m.pendulum)) {
        (PendulumArg::Attached, _) | (PendulumArg::Auto, Some(PendulumMount::Attached)) => PendulumChoice::Attached,
        (PendulumArg::Detached, _) | (PendulumArg::Auto, Some(PendulumMount::Detached)) => PendulumChoice::Detached,
        (PendulumArg::Auto, None) => PendulumChoice::Auto,
    }
}

pub fn run(a: RunArgs) -> Result<ExitCode, ReplayError> {
    let mapping = a.mapping.as_deref().map(MappingFile::read).transpose()?;
    let (rig, rig_dir) = load_rig(&a.rig, mapping.as_ref().zip(a.mapping.as_deref()))?;
    let format = match a.format {
        Format::Auto if a.mapping.is_some() => Format::Csv,
        Format::Auto if a.file.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")) => Format::Csv,
        Format::Auto => Format::Firmware,
        f => f,
    };
    let source = a.file.display().to_string();
    let opts = ReplayOptions {
        mode: a.mode.map(|m| match m {
            ModeArg::Open => LoopMode::OpenLoop,
            ModeArg::Closed => LoopMode::ClosedLoop,
        }),
        initial_x_m: a.x0,
        threshold_x_m: a.diverge_x,
        threshold_theta_rad: a.diverge_theta,
        threshold_duty: a.diverge_duty,
        latency_s: a.latency_s,
        pendulum: match a.pendulum {
            PendulumArg::Auto => PendulumChoice::Auto,
            PendulumArg::Attached => PendulumChoice::Attached,
            PendulumArg::Detached => PendulumChoice::Detached,
        },
        ..ReplayOptions::default()
    };
    match format {
        Format::Csv => {
            let f = open(&a.file)?;
            let m = csv_mapping(&a, &rig, mapping.as_ref())?;
            let trace = read_csv(f, &m, &source, a.first_lines)?;
            let cut = match (m.horizon_s, m.segments) {
                (Some(h), _) => Some(Cut::Windows { horizon_s: h }),
                (None, true) => Some(Cut::Segments { on_command: m.segment_on_command }),
                (None, false) => None,
            };
            if let Some(cut) = cut {
                let pendulum = pendulum_choice(a.pendulum, mapping.as_ref());
                return crate::pieces_cmd::run(&a, &trace, &rig, rig_dir.as_deref(), cut, pendulum);
            }
            let r = replay(&trace, &rig, &opts)?;
            if let Some(p) = &a.csv {
                write_csv(p, &r)?;
            }
            if let Some(p) = &a.rrd {
                write_rrd(p, &trace, &r)?;
            }
            report(&a, trace.facts(), &r, &rig, &[])
        }
        _ => {
            if a.columns.is_some() || a.duty.is_some() {
                return Err(ReplayError::Input("--columns and --duty are for CSV logs: add --format csv".into()));
            }
            if a.horizon.is_some() || a.segments {
                return Err(ReplayError::Input("--horizon and --segments are for CSV logs (a firmware log replays closed-loop from its RUNNING records)".into()));
            }
            let choice = a.segment.map_or(SegmentChoice::Longest, SegmentChoice::Index);
            // Streamed: the rows are written as the twin produces them, to
            // outputs made only once the log has been taken.
            let scanned = scan_log_file(&a.file, &rig, &opts, choice, a.first_lines)?;
            let mut csv = a.csv.as_deref().map(|p| CsvRows::create(p, true)).transpose()?;
            let mut rrd = a.rrd.as_deref().map(|p| RrdRows::create(p, &source)).transpose()?;
            let mut sinks: Vec<&mut dyn RowSink> = Vec::new();
            if let Some(c) = csv.as_mut() {
                sinks.push(c);
            }
            if let Some(r) = rrd.as_mut() {
                sinks.push(r);
            }
            let (r, an) = scanned.replay(&rig, &opts, &mut Tee(sinks))?;
            let facts = LogFacts { source: &source, format: "firmware", lines: an.lines, step_start_s: None, damage: &an.damage };
            report(&a, facts, &r, &rig, &an.segments)
        }
    }
}

/// Judges, prints and writes the summary of a replay.
fn report(a: &RunArgs, log: LogFacts<'_>, r: &Replay, rig: &Rig, segments: &[SegmentInfo]) -> Result<ExitCode, ReplayError> {
    let source = log.source;

    let mut failures = Vec::new();
    if let Some(m) = a.max_rmse_x
        && !(r.twin.rmse_x <= m)
    {
        failures.push(format!("position RMSE {:.6} m above --max-rmse-x {m}", r.twin.rmse_x));
    }
    if let Some(m) = a.max_rmse_theta {
        match &r.twin.theta {
            Some(t) if t.rmse <= m => {}
            Some(t) => failures.push(format!("angle RMSE {:.6} rad above --max-rmse-theta {m}", t.rmse)),
            None => failures.push("--max-rmse-theta given but the log has no pendulum angle".into()),
        }
    }
    if a.require_beat_fit && !r.twin_beats_fit() {
        failures.push(format!("the twin's position RMSE {:.6} m is above the fit's {:.6} m", r.twin.rmse_x, r.fit.rmse_x));
    }
    let pass = failures.is_empty();
    let thresholds = json!({
        "diverge_x_m": a.diverge_x, "diverge_theta_rad": a.diverge_theta, "diverge_duty": a.diverge_duty,
        "max_rmse_x_m": a.max_rmse_x, "max_rmse_theta_rad": a.max_rmse_theta, "require_beat_fit": a.require_beat_fit,
    });

    if !a.quiet {
        print_report(log, r);
    }
    let verdict = if r.twin_beats_fit() { "the twin beats the fit" } else { "the fit beats the twin" };
    println!(
        "replay: {} {}: twin RMSE x {:.3} mm (max {:.3} mm), fit RMSE x {:.3} mm (max {:.3} mm): {verdict}; {}",
        source,
        match r.mode {
            LoopMode::OpenLoop => "open-loop",
            LoopMode::ClosedLoop => "closed-loop",
        },
        r.twin.rmse_x * 1e3,
        r.twin.max_err_x * 1e3,
        r.fit.rmse_x * 1e3,
        r.fit.max_err_x * 1e3,
        if pass { "PASS" } else { "FAIL" }
    );
    for f in &failures {
        eprintln!("replay: FAIL: {f}");
    }
    if let Some(p) = &a.json {
        write_json(p, &json_summary(log, r, rig, segments, &thresholds, pass, &failures))?;
    }
    Ok(if pass { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

fn fmt_opt(v: Option<f64>, scale: f64, unit: &str) -> String {
    v.map_or("-".to_string(), |v| format!("{:.3} {unit}", v * scale))
}

fn print_report(log: LogFacts<'_>, r: &Replay) {
    println!("source: {} ({}), {} lines, {} samples over {:.3} s", log.source, log.format, log.lines, r.samples, r.duration_s);
    println!(
        "initial state: x {:+.4} m, ẋ {:+.4} m/s, θ {:+.4} rad, θ̇ {:+.4} rad/s; latency {:.4} s",
        r.initial.x_m, r.initial.x_dot_m_s, r.initial.theta_rad, r.initial.theta_dot_rad_s, r.latency_s
    );
    for n in &r.notes {
        println!("note: {n}");
    }
    let lines = log.damage.lines();
    if lines.is_empty() {
        println!("damage: none");
    }
    for l in lines {
        println!("damage: {l}");
    }
    println!("{:<6} {:<6} {:>12} {:>12} {:>14} {:>12}", "who", "chan", "rmse", "max err", "diverges at", "lag");
    let row = |who: &str, chan: &str, m: &replay::metrics::ChannelMetrics, scale: f64, unit: &str| {
        println!(
            "{:<6} {:<6} {:>12} {:>12} {:>14} {:>12}",
            who,
            chan,
            format!("{:.3} {unit}", m.rmse * scale),
            format!("{:.3} {unit}", m.max_err * scale),
            fmt_opt(m.divergence_time_s, 1.0, "s"),
            fmt_opt(m.lag_s, 1e3, "ms")
        );
    };
    row("twin", "x", &r.twin.x, 1e3, "mm");
    row("fit", "x", &r.fit.x, 1e3, "mm");
    if let Some(t) = &r.twin.theta {
        row("twin", "theta", t, 1.0, "rad");
    }
    if let Some(d) = &r.twin.duty {
        row("twin", "duty", d, 1.0, "cnt");
    }
}
