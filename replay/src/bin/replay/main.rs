//! `replay`: captured hardware logs against the twin (docs/replay.md).
//!
//! - `replay run FILE ...`: replay a firmware telemetry log or a CSV log
//!   against the twin (open- or closed-loop) and the first-order fit; print
//!   the metrics; `--json`, `--csv`, `--rrd` outputs; `--max-rmse-x` and
//!   `--max-rmse-theta` gate it (exit 1).
//! - `replay check FILE`: stream a firmware log and report its damage.
//! - `replay capture --port DEV --baud B --out FILE`: record a serial port.
//!
//! Exit codes: 0 fine, 1 a threshold exceeded, 2 bad input, 3 the run
//! itself failed (the twin diverged, an output could not be written).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use model::Rig;
use replay::ReplayError;
use twin::rig_choice::RigArgs;
use replay::csvlog::{Column, CsvMapping, MappingFile, StepStart, read_csv};
use replay::fwlog::{SegmentChoice, read_firmware_log};
use replay::output::{json_summary, write_csv, write_rrd};
use replay::run::{LoopMode, PendulumChoice, ReplayOptions, replay};
use replay::stream::{DEFAULT_FIRST_LINES, SegmentInfo, read_log};
use serde_json::json;

#[derive(Parser)]
#[command(name = "replay", version, about = "Replay captured cart-pole logs against the twin")]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
enum Format {
    /// By the file name: *.csv → csv, anything else → firmware.
    Auto,
    /// The firmware's telemetry log (docs/serial-log.md).
    Firmware,
    /// A CSV log with --columns (or --mapping).
    Csv,
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
enum PendulumArg {
    /// Detached when the log has no pendulum angle, else attached.
    Auto,
    Attached,
    Detached,
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
enum ModeArg {
    Open,
    Closed,
}

#[derive(Subcommand)]
enum Cmd {
    /// Replay a log against the twin and the first-order fit.
    Run(RunArgs),
    /// Stream a firmware log and report its damage (exit 1 if any).
    Check {
        file: PathBuf,
        /// Line numbers kept per damage kind.
        #[arg(long, default_value_t = DEFAULT_FIRST_LINES)]
        first_lines: usize,
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Record a serial port to a file (raw bytes, fsync every second).
    Capture {
        #[arg(long)]
        port: String,
        #[arg(long, default_value_t = 1_000_000)]
        baud: u32,
        #[arg(long)]
        out: PathBuf,
        /// Stop after S seconds (default: until Ctrl-C or the port closes).
        #[arg(long)]
        duration: Option<f64>,
        /// No live statistics.
        #[arg(short, long)]
        quiet: bool,
    },
}

#[derive(clap::Args)]
struct RunArgs {
    file: PathBuf,
    #[arg(long, value_enum, default_value_t = Format::Auto)]
    format: Format,
    /// CSV columns in order: index, time_us, time_ms, time_s,
    /// pulley_angle_rad, pulley_angle_deg, cart_counts, x_m, x_mm,
    /// theta_rad, theta_deg, pendulum_counts, duty, duty_fraction, skip.
    #[arg(long)]
    columns: Option<String>,
    /// A TOML column mapping (keys in docs/replay.md); flags win over it.
    #[arg(long)]
    mapping: Option<PathBuf>,
    /// A constant signed duty (counts of 255; + = the direction that
    /// increases the position column).
    #[arg(long, allow_hyphen_values = true)]
    duty: Option<f64>,
    /// Where a constant-duty step begins: first-sample (default), motion
    /// (the last sample before the position first changes) or seconds
    /// after the first sample.
    #[arg(long)]
    step_start: Option<String>,
    #[arg(long, allow_hyphen_values = true)]
    x_sign: Option<f64>,
    #[arg(long, allow_hyphen_values = true)]
    x_offset_m: Option<f64>,
    #[arg(long, allow_hyphen_values = true)]
    theta_sign: Option<f64>,
    #[arg(long, allow_hyphen_values = true)]
    theta_offset_rad: Option<f64>,
    /// Pulley radius for pulley_angle_*/cart_counts columns (default: the rig's).
    #[arg(long)]
    pulley_radius_m: Option<f64>,
    /// CSV delimiter: one character, `tab` or `whitespace`.
    #[arg(long)]
    delimiter: Option<String>,
    #[command(flatten)]
    rig: RigArgs,
    /// Firmware log segment (0-based, one per header); default the longest.
    #[arg(long)]
    segment: Option<usize>,
    /// open or closed; default closed for firmware logs with RUNNING records.
    #[arg(long, value_enum)]
    mode: Option<ModeArg>,
    /// Was the pendulum on the cart? (open-loop; closed-loop always attached)
    #[arg(long, value_enum, default_value_t = PendulumArg::Auto)]
    pendulum: PendulumArg,
    /// The twin's starting x, m (open-loop); default: the recorded excursion centred on the track.
    #[arg(long, allow_hyphen_values = true)]
    x0: Option<f64>,
    /// Latency from the sample to the motor, s (default: the log header's, 0 for CSV).
    #[arg(long)]
    latency_s: Option<f64>,
    /// |x error| that counts as divergence, m.
    #[arg(long, default_value_t = 0.01)]
    diverge_x: f64,
    /// |θ error| that counts as divergence, rad.
    #[arg(long, default_value_t = 0.05)]
    diverge_theta: f64,
    /// |duty error| that counts as divergence (closed-loop), counts.
    #[arg(long, default_value_t = 10.0)]
    diverge_duty: f64,
    /// Fail (exit 1) when the twin's position RMSE exceeds M metres.
    #[arg(long)]
    max_rmse_x: Option<f64>,
    /// Fail (exit 1) when the twin's angle RMSE exceeds R radians.
    #[arg(long)]
    max_rmse_theta: Option<f64>,
    /// Fail (exit 1) when the twin's position RMSE is above the fit's.
    #[arg(long)]
    require_beat_fit: bool,
    #[arg(long)]
    json: Option<PathBuf>,
    #[arg(long)]
    csv: Option<PathBuf>,
    #[arg(long)]
    rrd: Option<PathBuf>,
    /// Line numbers kept per damage kind.
    #[arg(long, default_value_t = DEFAULT_FIRST_LINES)]
    first_lines: usize,
    /// Only the verdict line.
    #[arg(short, long)]
    quiet: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Cmd::Run(a) => run(a),
        Cmd::Check { file, first_lines, json } => check(&file, first_lines, json.as_deref()),
        Cmd::Capture { port, baud, out, duration, quiet } => capture(port, baud, out, duration, quiet),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("replay: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

fn open(path: &Path) -> Result<std::fs::File, ReplayError> {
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

fn write_json(path: &Path, v: &serde_json::Value) -> Result<(), ReplayError> {
    let text = serde_json::to_string_pretty(v).map_err(|e| ReplayError::io(path, e))?;
    std::fs::write(path, text + "\n").map_err(|e| ReplayError::io(path, e))
}

fn csv_mapping(a: &RunArgs, rig: &Rig) -> Result<CsvMapping, ReplayError> {
    let h = rig.hardware.as_ref();
    let r = h.map_or(0.0, |h| h.transmission.pulley_radius_m.value);
    let cpr = h.map_or(1024.0, |h| h.cart_encoder.counts_per_rev.value);
    let ppr = h.map_or(1024.0, |h| h.pendulum_encoder.counts_per_rev.value);
    let mut m = CsvMapping::new(Vec::new(), r, cpr, ppr);
    if let Some(p) = &a.mapping {
        let text = std::fs::read_to_string(p).map_err(|e| ReplayError::Input(format!("{}: cannot read: {e}", p.display())))?;
        let f = MappingFile::parse(&text, p)?;
        m.apply_file(&f).map_err(|e| ReplayError::Input(format!("{}: {e}", p.display())))?;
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
    m.validate()?;
    Ok(m)
}

fn run(a: RunArgs) -> Result<ExitCode, ReplayError> {
    let rig = a.rig.load()?;
    let format = match a.format {
        Format::Auto if a.file.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")) => Format::Csv,
        Format::Auto => Format::Firmware,
        f => f,
    };
    let source = a.file.display().to_string();
    let f = open(&a.file)?;
    let (trace, segments): (_, Vec<SegmentInfo>) = match format {
        Format::Csv => {
            let m = csv_mapping(&a, &rig)?;
            (read_csv(f, &m, &source, a.first_lines)?, Vec::new())
        }
        _ => {
            if a.columns.is_some() || a.duty.is_some() {
                return Err(ReplayError::Input("--columns and --duty are for CSV logs: add --format csv".into()));
            }
            let choice = a.segment.map_or(SegmentChoice::Longest, SegmentChoice::Index);
            let (t, an) = read_firmware_log(f, &rig, &source, choice, a.first_lines)?;
            (t, an.segments)
        }
    };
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
    let r = replay(&trace, &rig, &opts)?;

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
        print_report(&trace, &r);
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
        write_json(p, &json_summary(&trace, &r, &rig, &segments, &thresholds, pass, &failures))?;
    }
    if let Some(p) = &a.csv {
        write_csv(p, &r)?;
    }
    if let Some(p) = &a.rrd {
        write_rrd(p, &trace, &r)?;
    }
    Ok(if pass { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

fn fmt_opt(v: Option<f64>, scale: f64, unit: &str) -> String {
    v.map_or("-".to_string(), |v| format!("{:.3} {unit}", v * scale))
}

fn print_report(trace: &replay::trace::Trace, r: &replay::run::Replay) {
    println!("source: {} ({}), {} lines, {} samples over {:.3} s", trace.source, trace.format, trace.lines, r.t_s.len(), r.t_s.last().copied().unwrap_or(0.0));
    println!(
        "initial state: x {:+.4} m, ẋ {:+.4} m/s, θ {:+.4} rad, θ̇ {:+.4} rad/s; latency {:.4} s",
        r.initial.x_m, r.initial.x_dot_m_s, r.initial.theta_rad, r.initial.theta_dot_rad_s, r.latency_s
    );
    for n in &r.notes {
        println!("note: {n}");
    }
    let lines = trace.damage.lines();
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

fn capture(port: String, baud: u32, out: PathBuf, duration: Option<f64>, quiet: bool) -> Result<ExitCode, ReplayError> {
    replay::serial::install_stop_handler()?;
    let opts = replay::serial::CaptureOptions { port, baud, out: out.clone(), duration_s: duration, live: !quiet };
    let s = replay::serial::capture(&opts)?;
    eprintln!("{}", s.line(if s.seconds > 0.0 { s.records as f64 / s.seconds } else { 0.0 }));
    eprintln!("capture: stopped by {}; {} written", s.stopped_by, out.display());
    Ok(ExitCode::SUCCESS)
}
