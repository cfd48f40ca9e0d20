//! How a CSV log's columns map onto a trace: the fixed column vocabulary,
//! the mapping file (TOML) and the resolved [`CsvMapping`].

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::ReplayError;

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
    XCm,
    XMm,
    ThetaRad,
    ThetaDeg,
    PendulumCounts,
    /// Signed duty, counts (+ toward +x before the sign mapping).
    Duty,
    /// Signed duty as a fraction of full scale (−1 … 1).
    DutyFraction,
    /// The commanded motor voltage, V: a duty of V / supply × resolution.
    VoltageV,
    /// A key whose change starts a new segment (a packet number).
    Segment,
    /// Non-zero: the logger flagged an error at this sample.
    ErrorFlag,
    /// A logged velocity (cart or pendulum, any unit). Never used for
    /// prediction: starts take velocities from central differences of the
    /// logged positions, which a filtered velocity column may not match.
    Velocity,
    /// A column to ignore.
    Skip,
}

impl Column {
    pub const VOCABULARY: [(&'static str, Column); 22] = [
        ("index", Column::Index),
        ("time_us", Column::TimeUs),
        ("time_ms", Column::TimeMs),
        ("time_s", Column::TimeS),
        ("pulley_angle_rad", Column::PulleyAngleRad),
        ("pulley_angle_deg", Column::PulleyAngleDeg),
        ("cart_counts", Column::CartCounts),
        ("x_m", Column::XM),
        ("x_cm", Column::XCm),
        ("x_mm", Column::XMm),
        ("theta_rad", Column::ThetaRad),
        ("theta_deg", Column::ThetaDeg),
        ("pendulum_counts", Column::PendulumCounts),
        ("duty", Column::Duty),
        ("duty_fraction", Column::DutyFraction),
        ("voltage_v", Column::VoltageV),
        ("packet", Column::Segment),
        ("error_flag", Column::ErrorFlag),
        ("x_dot", Column::Velocity),
        ("theta_dot", Column::Velocity),
        ("velocity", Column::Velocity),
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

    pub(super) fn is_time(self) -> bool {
        matches!(self, Column::TimeUs | Column::TimeMs | Column::TimeS)
    }
    pub(super) fn is_x(self) -> bool {
        matches!(self, Column::PulleyAngleRad | Column::PulleyAngleDeg | Column::CartCounts | Column::XM | Column::XCm | Column::XMm)
    }
    pub(super) fn is_theta(self) -> bool {
        matches!(self, Column::ThetaRad | Column::ThetaDeg | Column::PendulumCounts)
    }
    pub(super) fn is_command(self) -> bool {
        matches!(self, Column::Duty | Column::DutyFraction | Column::VoltageV)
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

/// Whether a recording had the pendulum on the cart.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PendulumMount {
    Attached,
    Detached,
}

/// The mapping file (TOML); every key optional, the command line wins.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MappingFile {
    /// The rig folder the log belongs to, relative to the mapping file
    /// (`--rig` wins).
    pub rig: Option<String>,
    pub description: Option<String>,
    pub columns: Option<Vec<String>>,
    pub duty: Option<f64>,
    pub step_start: Option<String>,
    /// A constant-duty step that ends this long after it starts, s (0 after).
    pub step_duration_s: Option<f64>,
    pub pulley_radius_m: Option<f64>,
    pub cart_counts_per_rev: Option<f64>,
    pub pendulum_counts_per_rev: Option<f64>,
    pub x_sign: Option<f64>,
    pub x_offset_m: Option<f64>,
    /// The position column is absolute (from the track centre after the
    /// sign and offset): segments and windows start where the log says.
    pub x_absolute: Option<bool>,
    pub theta_sign: Option<f64>,
    pub theta_offset_rad: Option<f64>,
    pub theta_offset_deg: Option<f64>,
    /// The angle column wraps (e.g. 0…360°): unwrap it.
    pub theta_unwrap: Option<bool>,
    pub delimiter: Option<String>,
    pub latency_s: Option<f64>,
    /// Whether the rig's driver offsets were active during the recording
    /// (default: yes).
    pub driver_offsets: Option<bool>,
    /// The cart was held still (free swings): no position column needed.
    pub cart_held: Option<bool>,
    /// Whether the pendulum was on the cart (default: detached when the log
    /// has no angle column; `--pendulum` wins).
    pub pendulum: Option<PendulumMount>,
    /// Split into segments (a segment-key or command change, or a gap).
    pub segments: Option<bool>,
    /// A command change starts a segment (constant-command protocols).
    pub segment_on_command: Option<bool>,
    /// Short-horizon prediction windows of this length, s.
    pub horizon_s: Option<f64>,
}

impl MappingFile {
    /// Reads a mapping file's text; an error names `file`, the line and
    /// the column.
    pub fn parse(text: &str, file: &Path) -> Result<MappingFile, ReplayError> {
        toml::from_str(text).map_err(|e| {
            let place = e.span().map_or(String::new(), |s| format!(":{}", model::error::TextPos::of_offset(text, s.start)));
            ReplayError::Input(format!("{}{place}: {}", file.display(), e.message().trim()))
        })
    }

    /// Reads a mapping file.
    pub fn read(file: &Path) -> Result<MappingFile, ReplayError> {
        let text = model::text_file::read_bounded(file, model::text_file::MAX_TEXT_FILE_BYTES).map_err(|e| ReplayError::Input(format!("{}: cannot read: {e}", file.display())))?;
        MappingFile::parse(&text, file)
    }

    /// The rig folder it names, resolved against the mapping file's folder.
    pub fn rig_dir(&self, file: &Path) -> Option<PathBuf> {
        self.rig.as_ref().map(|r| file.parent().unwrap_or(Path::new(".")).join(r))
    }
}

/// Everything needed to read one CSV log.
#[derive(Debug, Clone)]
pub struct CsvMapping {
    pub columns: Vec<Column>,
    /// A constant signed duty (positive = the direction that increases the
    /// position column), when no command column is given.
    pub duty: Option<f64>,
    pub step_start: StepStart,
    pub step_duration_s: Option<f64>,
    pub pulley_radius_m: f64,
    pub cart_counts_per_rev: f64,
    pub pendulum_counts_per_rev: f64,
    /// +1: the position column grows toward the rig's +x; −1: the other way.
    pub x_sign: f64,
    /// Added to the position after the sign, m.
    pub x_offset_m: f64,
    pub x_absolute: bool,
    pub theta_sign: f64,
    /// Added to θ after the sign: the project's θ (0 upright, π hanging).
    pub theta_offset_rad: f64,
    pub theta_unwrap: bool,
    /// `,` unless told (`;`, tab, whitespace: " ").
    pub delimiter: char,
    pub latency_s: f64,
    /// Duty counts per volt of a `voltage_v` column: the rig's PWM
    /// resolution over its supply.
    pub counts_per_volt: f64,
    /// The rig's full-scale duty, counts.
    pub full_duty: f64,
    pub driver_offsets: bool,
    pub cart_held: bool,
    pub segments: bool,
    pub segment_on_command: bool,
    pub horizon_s: Option<f64>,
}

impl CsvMapping {
    /// The defaults for a rig with this pulley radius and these encoders.
    pub fn new(columns: Vec<Column>, pulley_radius_m: f64, cart_cpr: f64, pendulum_cpr: f64) -> CsvMapping {
        CsvMapping {
            columns,
            duty: None,
            step_start: StepStart::FirstSample,
            step_duration_s: None,
            pulley_radius_m,
            cart_counts_per_rev: cart_cpr,
            pendulum_counts_per_rev: pendulum_cpr,
            x_sign: 1.0,
            x_offset_m: 0.0,
            x_absolute: false,
            theta_sign: 1.0,
            theta_offset_rad: 0.0,
            theta_unwrap: false,
            delimiter: ',',
            latency_s: 0.0,
            counts_per_volt: 255.0 / 24.0,
            full_duty: 255.0,
            driver_offsets: true,
            cart_held: false,
            segments: false,
            segment_on_command: false,
            horizon_s: None,
        }
    }

    /// The defaults for `rig`: its pulley, encoders, PWM and supply.
    pub fn for_rig(rig: &model::Rig) -> CsvMapping {
        let h = rig.hardware.as_ref();
        let mut m = CsvMapping::new(
            Vec::new(),
            h.map_or(0.0, |h| h.transmission.pulley_radius_m.value),
            h.map_or(1024.0, |h| h.cart_encoder.counts_per_rev.value),
            h.map_or(1024.0, |h| h.pendulum_encoder.counts_per_rev.value),
        );
        if let Some(h) = h {
            m.full_duty = h.pwm.resolution_counts.value;
            m.counts_per_volt = h.pwm.resolution_counts.value / h.supply.voltage_v.value;
        }
        m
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
        if f.step_duration_s.is_some() {
            self.step_duration_s = f.step_duration_s;
        }
        if f.horizon_s.is_some() {
            self.horizon_s = f.horizon_s;
        }
        if let Some(d) = f.theta_offset_deg {
            self.theta_offset_rad = d.to_radians();
        }
        macro_rules! set {
            ($($k:ident),*) => { $( if let Some(v) = f.$k { self.$k = v; } )* };
        }
        set!(pulley_radius_m, cart_counts_per_rev, pendulum_counts_per_rev, x_sign, x_offset_m, theta_sign, theta_offset_rad, latency_s);
        set!(x_absolute, theta_unwrap, driver_offsets, cart_held, segments, segment_on_command);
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
        match (count(Column::is_x), self.cart_held) {
            (1, _) | (0, true) => {}
            (0, false) => {
                return Err(ReplayError::Input(
                    "--columns: expected one cart position column (pulley_angle_rad, pulley_angle_deg, cart_counts, x_m, x_cm or x_mm), or cart_held = true for free swings".into(),
                ))
            }
            _ => return Err(ReplayError::Input("--columns: at most one cart position column".into())),
        }
        if count(Column::is_theta) > 1 {
            return Err(ReplayError::Input("--columns: at most one pendulum angle column".into()));
        }
        if count(|c| c == Column::Segment) > 1 || count(|c| c == Column::ErrorFlag) > 1 {
            return Err(ReplayError::Input("--columns: at most one packet and one error_flag column".into()));
        }
        match (count(Column::is_command), self.duty) {
            (0, None) if self.cart_held => {}
            (0, None) => return Err(ReplayError::Input("no command: give a command column (duty, duty_fraction, voltage_v) or a constant --duty N".into())),
            (n, Some(_)) if n > 0 => return Err(ReplayError::Input("both a command column and --duty: give one command source".into())),
            (n, _) if n > 1 => return Err(ReplayError::Input("--columns: at most one command column".into())),
            _ => {}
        }
        if let Some(d) = self.duty
            && !(d.is_finite() && d.abs() <= self.full_duty)
        {
            return Err(ReplayError::Input(format!("--duty {d}: expected a signed duty within ±{}", self.full_duty)));
        }
        if let Some(d) = self.step_duration_s
            && !(d.is_finite() && d > 0.0)
        {
            return Err(ReplayError::Input(format!("step_duration_s = {d}: expected a duration > 0 s")));
        }
        if let Some(h) = self.horizon_s
            && !(h.is_finite() && h > 0.0)
        {
            return Err(ReplayError::Input(format!("horizon {h} s: expected a duration > 0 s")));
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
