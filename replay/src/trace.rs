//! A recorded run in one form, whatever file it came from: sample times,
//! the cart position (and the pendulum angle when the log has it) and the
//! command held from each sample to the next.

use controllers::Mode;
use controllers::telemetry::Record;

use crate::line::HeaderLine;
use crate::stream::DamageReport;

/// The firmware-log part of a trace: what closed-loop replay needs.
#[derive(Debug, Clone)]
pub struct FirmwareTrace {
    pub header: HeaderLine,
    pub segment: usize,
    /// The segment's records, in order (the good ones).
    pub records: Vec<Record>,
    /// Their 1-based line numbers.
    pub lines: Vec<u64>,
}

/// One recorded run.
#[derive(Debug, Clone)]
pub struct Trace {
    /// Where it came from, for the report.
    pub source: String,
    /// `firmware` or `csv`.
    pub format: &'static str,
    /// Sample times from the first sample, s (strictly increasing).
    pub t_s: Vec<f64>,
    /// Cart position relative to the first sample, m, along the rig's +x
    /// (all 0 when the log has none: a cart held still).
    pub x_m: Vec<f64>,
    /// The first sample's position from the track centre, m, when the log
    /// gives absolute positions.
    pub x_start_m: Option<f64>,
    /// Whether the log recorded the cart's position.
    pub x_recorded: bool,
    /// Pendulum angle (project convention: 0 upright, π hanging), rad.
    pub theta_rad: Option<Vec<f64>>,
    /// Signed duty (counts of 255, + toward +x) from each sample to the next.
    pub duty: Vec<i16>,
    /// The duty came from the file (false: a constant given on the command line).
    pub duty_recorded: bool,
    /// The command as logged, in its own unit (CSV command columns).
    pub command_raw: Option<Vec<f64>>,
    /// A key whose change starts a new segment (a packet number).
    pub segment_key: Option<Vec<i64>>,
    /// The logger's error flag per sample.
    pub error_flag: Option<Vec<bool>>,
    /// Whether the rig's driver offsets were active in the recording.
    pub driver_offsets: bool,
    /// The cart was held still (free swings).
    pub cart_held: bool,
    /// The controller's mode per sample (firmware logs).
    pub modes: Option<Vec<Mode>>,
    /// Where the command step begins (constant-duty CSV), s.
    pub step_start_s: Option<f64>,
    /// The command's latency from the sample to the motor, s.
    pub latency_s: f64,
    pub firmware: Option<FirmwareTrace>,
    pub damage: DamageReport,
    /// Lines read.
    pub lines: u64,
    /// Notes for the report (choices made, assumptions).
    pub notes: Vec<String>,
}

impl Trace {
    /// A trace of `t_s`, `x_m` (from the first sample, absolute at 0) and
    /// `duty`, with nothing else logged: no angle, no keys or flags, no
    /// latency, no damage.
    pub fn new(source: &str, format: &'static str, t_s: Vec<f64>, x_m: Vec<f64>, duty: Vec<i16>) -> Trace {
        let lines = t_s.len() as u64;
        Trace {
            source: source.to_string(),
            format,
            t_s,
            x_m,
            x_start_m: Some(0.0),
            x_recorded: true,
            theta_rad: None,
            duty,
            duty_recorded: true,
            command_raw: None,
            segment_key: None,
            error_flag: None,
            driver_offsets: true,
            cart_held: false,
            modes: None,
            step_start_s: None,
            latency_s: 0.0,
            firmware: None,
            damage: DamageReport::new(1),
            lines,
            notes: Vec::new(),
        }
    }

    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    pub fn duration_s(&self) -> f64 {
        self.t_s.last().copied().unwrap_or(0.0)
    }

    /// What the report says of the file.
    pub fn facts(&self) -> LogFacts<'_> {
        LogFacts { source: &self.source, format: self.format, lines: self.lines, step_start_s: self.step_start_s, damage: &self.damage }
    }

    /// Smallest and largest recorded x (relative to the first sample).
    pub fn x_range(&self) -> (f64, f64) {
        self.x_m.iter().fold((0.0f64, 0.0f64), |(lo, hi), &x| (lo.min(x), hi.max(x)))
    }
}

/// What a replay's report says of the log it read (a trace's, or a streamed
/// log's from its reader).
#[derive(Debug, Clone, Copy)]
pub struct LogFacts<'a> {
    pub source: &'a str,
    pub format: &'a str,
    pub lines: u64,
    pub step_start_s: Option<f64>,
    pub damage: &'a DamageReport,
}
