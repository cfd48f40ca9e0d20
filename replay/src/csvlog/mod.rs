//! CSV logs of other rigs (and of the seed's step tests): a column mapping
//! from a fixed vocabulary, units, signs and offsets, and a command source
//! (a column or a constant duty).
//!
//! Read line by line through the same bounded [`LineSplitter`] as firmware
//! logs; bad rows are counted (`bad_row`, `too_long`, `garbage`) with their
//! line numbers, never fatal. A first row that is not numbers is taken as a
//! column header and skipped.

use std::io::Read;

use serde::Deserialize;

use crate::error::ReplayError;
use crate::stream::{DamageKind, DamageReport, LineSplitter, RawLine};
use crate::trace::Trace;

/// One column of the file, from the fixed vocabulary.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Column {
    /// A sample counter (ignored: time comes from a time column).
    Index,
    TimeUs,
    TimeMs,
    TimeS,
    /// Timing-pulley angle: cart position = angle × pulley radius.
    PulleyAngleRad,
    PulleyAngleDeg,
    /// Cart encoder counts: angle = counts × 2π / counts per rev.
    CartCounts,
    XM,
    XMm,
    ThetaRad,
    ThetaDeg,
    PendulumCounts,
    /// Signed duty, counts of 255.
    Duty,
    /// Signed duty as a fraction of full scale (−1 … 1).
    DutyFraction,
    /// A column to ignore.
    Skip,
}

impl Column {
    pub const VOCABULARY: [(&'static str, Column); 15] = [
        ("index", Column::Index),
        ("time_us", Column::TimeUs),
        ("time_ms", Column::TimeMs),
        ("time_s", Column::TimeS),
        ("pulley_angle_rad", Column::PulleyAngleRad),
        ("pulley_angle_deg", Column::PulleyAngleDeg),
        ("cart_counts", Column::CartCounts),
        ("x_m", Column::XM),
        ("x_mm", Column::XMm),
        ("theta_rad", Column::ThetaRad),
        ("theta_deg", Column::ThetaDeg),
        ("pendulum_counts", Column::PendulumCounts),
        ("duty", Column::Duty),
        ("duty_fraction", Column::DutyFraction),
        ("skip", Column::Skip),
    ];

    pub fn parse(name: &str) -> Result<Column, ReplayError> {
        let n = name.trim();
        Column::VOCABULARY.iter().find(|(k, _)| *k == n).map(|(_, c)| *c).ok_or_else(|| {
            ReplayError::Input(format!("unknown column '{n}': expected one of {}", Column::VOCABULARY.iter().map(|(k, _)| *k).collect::<Vec<_>>().join(", ")))
        })
    }

    pub fn parse_list(list: &str) -> Result<Vec<Column>, ReplayError> {
        list.split(',').map(Column::parse).collect()
    }

    fn is_time(self) -> bool {
        matches!(self, Column::TimeUs | Column::TimeMs | Column::TimeS)
    }
    fn is_x(self) -> bool {
        matches!(self, Column::PulleyAngleRad | Column::PulleyAngleDeg | Column::CartCounts | Column::XM | Column::XMm)
    }
    fn is_theta(self) -> bool {
        matches!(self, Column::ThetaRad | Column::ThetaDeg | Column::PendulumCounts)
    }
    fn is_duty(self) -> bool {
        matches!(self, Column::Duty | Column::DutyFraction)
    }
}

/// Where the step of a constant-duty test begins.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepStart {
    /// At the first sample.
    FirstSample,
    /// At the last sample before the recorded position first changes.
    Motion,
    /// At this time after the first sample, s.
    At(f64),
}

impl StepStart {
    pub fn parse(s: &str) -> Result<StepStart, ReplayError> {
        match s.trim() {
            "first-sample" => Ok(StepStart::FirstSample),
            "motion" => Ok(StepStart::Motion),
            other => other
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v >= 0.0)
                .map(StepStart::At)
                .ok_or_else(|| ReplayError::Input(format!("step start '{other}': expected first-sample, motion or seconds ≥ 0"))),
        }
    }
}

/// The mapping file (TOML); every key optional, the command line wins.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MappingFile {
    pub columns: Option<Vec<String>>,
    pub duty: Option<f64>,
    pub step_start: Option<String>,
    pub pulley_radius_m: Option<f64>,
    pub cart_counts_per_rev: Option<f64>,
    pub pendulum_counts_per_rev: Option<f64>,
    pub x_sign: Option<f64>,
    pub x_offset_m: Option<f64>,
    pub theta_sign: Option<f64>,
    pub theta_offset_rad: Option<f64>,
    pub delimiter: Option<String>,
    pub latency_s: Option<f64>,
}

impl MappingFile {
    /// Reads a mapping file's text; an error names `file`, the line and
    /// the column.
    pub fn parse(text: &str, file: &std::path::Path) -> Result<MappingFile, ReplayError> {
        toml::from_str(text).map_err(|e| {
            let place = e.span().map_or(String::new(), |s| format!(":{}", model::error::TextPos::of_offset(text, s.start)));
            ReplayError::Input(format!("{}{place}: {}", file.display(), e.message().trim()))
        })
    }
}

/// Everything needed to read one CSV log.
#[derive(Debug, Clone)]
pub struct CsvMapping {
    pub columns: Vec<Column>,
    /// A constant signed duty (positive = the direction that increases the
    /// position column), when no duty column is given.
    pub duty: Option<f64>,
    pub step_start: StepStart,
    pub pulley_radius_m: f64,
    pub cart_counts_per_rev: f64,
    pub pendulum_counts_per_rev: f64,
    /// +1: the position column grows toward the rig's +x; −1: the other way.
    pub x_sign: f64,
    /// Added to the position after the sign, m (positions are then taken
    /// relative to the first sample, so it matters only for the report).
    pub x_offset_m: f64,
    pub theta_sign: f64,
    /// Added to θ after the sign: the project's θ (0 upright, π hanging).
    pub theta_offset_rad: f64,
    /// `,` unless told (`;`, tab, whitespace: " ").
    pub delimiter: char,
    pub latency_s: f64,
}

impl CsvMapping {
    /// The defaults for a rig with this pulley radius and these encoders.
    pub fn new(columns: Vec<Column>, pulley_radius_m: f64, cart_cpr: f64, pendulum_cpr: f64) -> CsvMapping {
        CsvMapping {
            columns,
            duty: None,
            step_start: StepStart::FirstSample,
            pulley_radius_m,
            cart_counts_per_rev: cart_cpr,
            pendulum_counts_per_rev: pendulum_cpr,
            x_sign: 1.0,
            x_offset_m: 0.0,
            theta_sign: 1.0,
            theta_offset_rad: 0.0,
            delimiter: ',',
            latency_s: 0.0,
        }
    }

    /// Applies a mapping file's keys.
    pub fn apply_file(&mut self, f: &MappingFile) -> Result<(), ReplayError> {
        if let Some(c) = &f.columns {
            self.columns = c.iter().map(|n| Column::parse(n)).collect::<Result<_, _>>()?;
        }
        if f.duty.is_some() {
            self.duty = f.duty;
        }
        if let Some(s) = &f.step_start {
            self.step_start = StepStart::parse(s)?;
        }
        macro_rules! set {
            ($($k:ident),*) => { $( if let Some(v) = f.$k { self.$k = v; } )* };
        }
        set!(pulley_radius_m, cart_counts_per_rev, pendulum_counts_per_rev, x_sign, x_offset_m, theta_sign, theta_offset_rad, latency_s);
        if let Some(d) = &f.delimiter {
            self.delimiter = match d.as_str() {
                "tab" | "\t" => '\t',
                " " | "whitespace" => ' ',
                s if s.chars().count() == 1 => s.chars().next().unwrap_or(','),
                s => return Err(ReplayError::Input(format!("delimiter '{s}': expected one character, 'tab' or 'whitespace'"))),
            };
        }
        Ok(())
    }

    /// Refuses mappings that cannot give a trace.
    pub fn validate(&self) -> Result<(), ReplayError> {
        let count = |p: fn(Column) -> bool| self.columns.iter().filter(|c| p(**c)).count();
        if count(Column::is_time) != 1 {
            return Err(ReplayError::Input("--columns: expected exactly one time column (time_us, time_ms or time_s)".into()));
        }
        if count(Column::is_x) != 1 {
            return Err(ReplayError::Input("--columns: expected exactly one cart position column (pulley_angle_rad, pulley_angle_deg, cart_counts, x_m or x_mm)".into()));
        }
        if count(Column::is_theta) > 1 {
            return Err(ReplayError::Input("--columns: at most one pendulum angle column".into()));
        }
        match (count(Column::is_duty), self.duty) {
            (0, None) => return Err(ReplayError::Input("no command: give a duty column (duty, duty_fraction) or a constant --duty N".into())),
            (n, Some(_)) if n > 0 => return Err(ReplayError::Input("both a duty column and --duty: give one command source".into())),
            (n, _) if n > 1 => return Err(ReplayError::Input("--columns: at most one duty column".into())),
            _ => {}
        }
        if let Some(d) = self.duty
            && !(d.is_finite() && d.abs() <= 255.0)
        {
            return Err(ReplayError::Input(format!("--duty {d}: expected a signed duty within ±255")));
        }
        for (name, v) in [("x sign", self.x_sign), ("theta sign", self.theta_sign)] {
            if v != 1.0 && v != -1.0 {
                return Err(ReplayError::Input(format!("{name} {v}: expected 1 or -1")));
            }
        }
        if !(self.pulley_radius_m.is_finite() && self.pulley_radius_m > 0.0) {
            return Err(ReplayError::Input(format!("pulley radius {} m: expected > 0", self.pulley_radius_m)));
        }
        Ok(())
    }
}

struct Row {
    t_s: f64,
    x_m: f64,
    theta_rad: Option<f64>,
    duty: Option<f64>,
}

fn parse_row(m: &CsvMapping, text: &str) -> Result<Row, String> {
    let fields: Vec<&str> = if m.delimiter == ' ' { text.split_whitespace().collect() } else { text.split(m.delimiter).map(str::trim).collect() };
    if fields.len() != m.columns.len() {
        return Err(format!("{} fields: expected {}", fields.len(), m.columns.len()));
    }
    let mut row = Row { t_s: f64::NAN, x_m: f64::NAN, theta_rad: None, duty: None };
    for (c, f) in m.columns.iter().zip(&fields) {
        if matches!(c, Column::Skip | Column::Index) {
            continue;
        }
        let v: f64 = f.parse().map_err(|_| format!("'{f}': expected a number"))?;
        if !v.is_finite() {
            return Err(format!("'{f}': expected a finite number"));
        }
        let tau = std::f64::consts::TAU;
        match c {
            Column::TimeUs => row.t_s = v * 1e-6,
            Column::TimeMs => row.t_s = v * 1e-3,
            Column::TimeS => row.t_s = v,
            Column::PulleyAngleRad => row.x_m = v * m.pulley_radius_m,
            Column::PulleyAngleDeg => row.x_m = v.to_radians() * m.pulley_radius_m,
            Column::CartCounts => row.x_m = v * tau / m.cart_counts_per_rev * m.pulley_radius_m,
            Column::XM => row.x_m = v,
            Column::XMm => row.x_m = v * 1e-3,
            Column::ThetaRad => row.theta_rad = Some(v),
            Column::ThetaDeg => row.theta_rad = Some(v.to_radians()),
            Column::PendulumCounts => row.theta_rad = Some(v * tau / m.pendulum_counts_per_rev),
            Column::Duty => row.duty = Some(v),
            Column::DutyFraction => row.duty = Some(v * 255.0),
            Column::Skip | Column::Index => {}
        }
    }
    Ok(row)
}

fn looks_like_header(text: &str) -> bool {
    text.bytes().any(|b| b.is_ascii_alphabetic() && b != b'e' && b != b'E')
}

/// Reads a CSV log into a trace. `source` names it in the report.
pub fn read_csv<R: Read>(mut input: R, mapping: &CsvMapping, source: &str, first_lines_limit: usize) -> Result<Trace, ReplayError> {
    mapping.validate()?;
    let mut damage = DamageReport::new(first_lines_limit);
    let mut splitter = LineSplitter::new();
    let (mut t, mut x, mut th, mut duty): (Vec<f64>, Vec<f64>, Vec<f64>, Vec<i16>) = Default::default();
    let has_theta = mapping.columns.iter().any(|c| c.is_theta());
    let mut lines = 0u64;
    let mut first_data_seen = false;
    let mut t_first = None;
    let mut x_first = None;
    let mut handle = |no: u64, raw: RawLine<'_>| {
        lines += 1;
        let bytes = match raw {
            RawLine::TooLong { .. } => {
                damage.note(DamageKind::TooLong, no, 1);
                return;
            }
            RawLine::Complete(b) | RawLine::Unterminated(b) => b,
        };
        let bytes = bytes.strip_suffix(b"\r").unwrap_or(bytes);
        if bytes.iter().any(|b| !(0x20..0x7f).contains(b) && *b != b'\t') {
            damage.note(DamageKind::Garbage, no, 1);
            return;
        }
        let text = String::from_utf8_lossy(bytes);
        let text = text.trim();
        if text.is_empty() {
            return;
        }
        if text.starts_with('#') {
            return;
        }
        if !first_data_seen && looks_like_header(text) {
            first_data_seen = true;
            return;
        }
        first_data_seen = true;
        match parse_row(mapping, text) {
            Ok(row) => {
                let t0 = *t_first.get_or_insert(row.t_s);
                let ts = row.t_s - t0;
                if let Some(&last) = t.last()
                    && ts <= last
                {
                    damage.note(DamageKind::BadRow, no, 1);
                    return;
                }
                let xs = mapping.x_sign * row.x_m + mapping.x_offset_m;
                let x0 = *x_first.get_or_insert(xs);
                t.push(ts);
                x.push(xs - x0);
                if has_theta {
                    th.push(mapping.theta_sign * row.theta_rad.unwrap_or(0.0) + mapping.theta_offset_rad);
                }
                let d = row.duty.or(mapping.duty).unwrap_or(0.0) * mapping.x_sign;
                duty.push(d.round().clamp(-255.0, 255.0) as i16);
            }
            Err(_) => damage.note(DamageKind::BadRow, no, 1),
        }
    };
    let mut chunk = vec![0u8; 64 * 1024];
    loop {
        let n = match input.read(&mut chunk) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(ReplayError::Log(format!("{source}: {e}"))),
        };
        splitter.push(&chunk[..n], &mut handle);
    }
    splitter.finish(&mut handle);
    if t.len() < 2 {
        return Err(ReplayError::Log(format!("{source}: {} usable rows: expected at least 2 (check --columns and --format)", t.len())));
    }
    let mut notes = Vec::new();
    let mut step_start_s = None;
    if mapping.duty.is_some() {
        // A constant-duty step test: 0 before the step, the duty from it on.
        let start = match mapping.step_start {
            StepStart::FirstSample => 0.0,
            StepStart::At(s) => s,
            StepStart::Motion => {
                let first_move = x.iter().position(|v| *v != 0.0).unwrap_or(0);
                t[first_move.saturating_sub(1)]
            }
        };
        for (i, ts) in t.iter().enumerate() {
            if *ts < start - 1e-12 {
                duty[i] = 0;
            }
        }
        step_start_s = Some(start);
        notes.push(format!("constant duty {} from t = {:.4} s ({:?})", mapping.duty.unwrap_or(0.0), start, mapping.step_start));
    }
    Ok(Trace {
        source: source.to_string(),
        format: "csv",
        t_s: t,
        x_m: x,
        theta_rad: has_theta.then_some(th),
        duty,
        duty_recorded: mapping.duty.is_none(),
        modes: None,
        step_start_s,
        latency_s: mapping.latency_s,
        firmware: None,
        damage,
        lines,
        notes,
    })
}
