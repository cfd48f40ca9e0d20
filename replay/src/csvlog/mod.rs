//! CSV logs of other rigs (and of the seed's step tests): a column mapping
//! from a fixed vocabulary ([`mapping`]), units, signs and offsets, and a
//! command source (a command column or a constant duty).
//!
//! Read line by line through the same bounded splitter as firmware logs
//! (`serial_log::stream::split_lines`). A first row that is not numbers is a column header; it must have
//! as many fields as the mapping has columns. After it, every row must be
//! well formed and later than the one before: a row that is not (another
//! field count, a field that is not a number, time running backwards) is an
//! error naming the file and the line, because a mapping that does not fit
//! its file would otherwise compare the twin with the wrong columns. Lines
//! that are not text at all, or too long, are counted as damage (`garbage`,
//! `too_long`), as in firmware logs.

use std::io::Read;

use crate::error::ReplayError;
use crate::stream::{DamageKind, DamageReport, RawLine, split_lines};
use crate::trace::Trace;

pub mod mapping;

pub use mapping::{Column, CsvMapping, MappingFile, PendulumMount, StepStart};

struct Row {
    t_s: f64,
    x_m: f64,
    theta_rad: Option<f64>,
    command: Option<f64>,
    duty: Option<f64>,
    segment: Option<i64>,
    error: bool,
}

fn split<'a>(m: &CsvMapping, text: &'a str) -> Vec<&'a str> {
    if m.delimiter == ' ' { text.split_whitespace().collect() } else { text.split(m.delimiter).map(str::trim).collect() }
}

fn parse_row(m: &CsvMapping, text: &str) -> Result<Row, String> {
    let fields = split(m, text);
    if fields.len() != m.columns.len() {
        return Err(format!("{} fields: expected {} (the mapping's columns)", fields.len(), m.columns.len()));
    }
    let mut row = Row { t_s: f64::NAN, x_m: 0.0, theta_rad: None, command: None, duty: None, segment: None, error: false };
    for (i, (c, f)) in m.columns.iter().zip(&fields).enumerate() {
        if matches!(c, Column::Skip | Column::Index) {
            continue;
        }
        let v: f64 = f.parse().map_err(|_| format!("field {} '{f}': expected a number", i + 1))?;
        if !v.is_finite() {
            return Err(format!("field {} '{f}': expected a finite number", i + 1));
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
            Column::XCm => row.x_m = v * 1e-2,
            Column::XMm => row.x_m = v * 1e-3,
            Column::ThetaRad => row.theta_rad = Some(v),
            Column::ThetaDeg => row.theta_rad = Some(v.to_radians()),
            Column::PendulumCounts => row.theta_rad = Some(v * tau / m.pendulum_counts_per_rev),
            Column::Duty => (row.command, row.duty) = (Some(v), Some(v)),
            Column::DutyFraction => (row.command, row.duty) = (Some(v), Some(v * m.full_duty)),
            Column::VoltageV => (row.command, row.duty) = (Some(v), Some(v * m.counts_per_volt)),
            Column::Segment => row.segment = Some(v.round() as i64),
            Column::ErrorFlag => row.error = v != 0.0,
            Column::Skip | Column::Index | Column::Velocity => {}
        }
    }
    Ok(row)
}

fn looks_like_header(text: &str) -> bool {
    text.bytes().any(|b| b.is_ascii_alphabetic() && b != b'e' && b != b'E')
}

/// The columns read so far.
#[derive(Default)]
struct Columns {
    t: Vec<f64>,
    x: Vec<f64>,
    theta: Vec<f64>,
    duty: Vec<i16>,
    command: Vec<f64>,
    segment: Vec<i64>,
    error: Vec<bool>,
}

/// Reads a CSV log into a trace. `source` names it in errors and the report.
pub fn read_csv<R: Read>(input: R, mapping: &CsvMapping, source: &str, first_lines_limit: usize) -> Result<Trace, ReplayError> {
    mapping.validate()?;
    let mut damage = DamageReport::new(first_lines_limit);
    let mut c = Columns::default();
    let has = |p: fn(Column) -> bool| mapping.columns.iter().any(|c| p(*c));
    let (has_x, has_theta, has_command) = (has(Column::is_x), has(Column::is_theta), has(Column::is_command));
    let has_segment = has(|c| c == Column::Segment);
    let has_error = has(|c| c == Column::ErrorFlag);
    let mut lines = 0u64;
    let mut first_data_seen = false;
    let mut t_first = None;
    let mut x_first = None;
    let mut fault: Option<ReplayError> = None;
    let full = mapping.full_duty;
    let mut handle = |no: u64, raw: RawLine<'_>| {
        lines += 1;
        if fault.is_some() {
            return;
        }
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
        if text.is_empty() || text.starts_with('#') {
            return;
        }
        let at = |message: String| ReplayError::Log(format!("{source}:{no}: {message}"));
        if !first_data_seen && looks_like_header(text) {
            first_data_seen = true;
            let n = split(mapping, text).len();
            if n != mapping.columns.len() {
                fault = Some(at(format!("the header has {n} columns, the mapping {}: expected one mapping name per column", mapping.columns.len())));
            }
            return;
        }
        first_data_seen = true;
        let row = match parse_row(mapping, text) {
            Ok(row) => row,
            Err(e) => {
                fault = Some(at(e));
                return;
            }
        };
        let t0 = *t_first.get_or_insert(row.t_s);
        let ts = row.t_s - t0;
        if let Some(&last) = c.t.last()
            && ts <= last
        {
            fault = Some(at(format!("time {:.6} s is not after the previous row's {:.6} s: expected strictly increasing time", ts, last)));
            return;
        }
        let xs = mapping.x_sign * row.x_m + mapping.x_offset_m;
        let x0 = *x_first.get_or_insert(xs);
        c.t.push(ts);
        c.x.push(xs - x0);
        if has_theta {
            c.theta.push(mapping.theta_sign * row.theta_rad.unwrap_or(0.0) + mapping.theta_offset_rad);
        }
        let d = row.duty.or(mapping.duty).unwrap_or(0.0) * mapping.x_sign;
        c.duty.push(d.round().clamp(-full, full) as i16);
        c.command.push(row.command.or(mapping.duty).unwrap_or(0.0));
        c.segment.push(row.segment.unwrap_or(0));
        c.error.push(row.error);
    };
    split_lines(input, &mut handle).map_err(|e| ReplayError::Log(format!("{source}: {e}")))?;
    if let Some(e) = fault {
        return Err(e);
    }
    let Columns { t, x, mut theta, mut duty, command, segment, error } = c;
    if t.len() < 2 {
        return Err(ReplayError::Log(format!("{source}: {} usable rows: expected at least 2 (check --columns and --format)", t.len())));
    }
    if mapping.theta_unwrap {
        unwrap(&mut theta);
    }
    let mut notes = Vec::new();
    let mut step_start_s = None;
    if mapping.duty.is_some() {
        // A constant-duty step test: 0 before the step (and after it, when
        // it has a duration), the duty during it.
        let start = match mapping.step_start {
            StepStart::FirstSample => 0.0,
            StepStart::At(s) => s,
            StepStart::Motion => {
                let first_move = x.iter().position(|v| *v != 0.0).unwrap_or(0);
                t[first_move.saturating_sub(1)]
            }
        };
        let end = mapping.step_duration_s.map_or(f64::INFINITY, |d| start + d);
        for (i, ts) in t.iter().enumerate() {
            if *ts < start - 1e-12 || *ts >= end - 1e-12 {
                duty[i] = 0;
            }
        }
        step_start_s = Some(start);
        let span = mapping.step_duration_s.map_or(String::new(), |d| format!(" for {d} s"));
        notes.push(format!("constant duty {} from t = {:.4} s{span} ({:?})", mapping.duty.unwrap_or(0.0), start, mapping.step_start));
    }
    if !has_x {
        notes.push("no cart position in the log: the cart was held still; x is not compared".into());
    }
    Ok(Trace {
        source: source.to_string(),
        format: "csv",
        t_s: t,
        x_m: x,
        x_start_m: (has_x && mapping.x_absolute).then(|| x_first.unwrap_or(0.0)),
        x_recorded: has_x,
        theta_rad: has_theta.then_some(theta),
        duty,
        duty_recorded: mapping.duty.is_none() && has_command,
        command_raw: has_command.then_some(command),
        segment_key: has_segment.then_some(segment),
        error_flag: has_error.then_some(error),
        driver_offsets: mapping.driver_offsets,
        cart_held: mapping.cart_held,
        modes: None,
        step_start_s,
        latency_s: mapping.latency_s,
        firmware: None,
        damage,
        lines,
        notes,
    })
}

/// Removes jumps of more than π between consecutive angles (a column that
/// wraps at 0/360°).
fn unwrap(theta: &mut [f64]) {
    let tau = std::f64::consts::TAU;
    let mut shift = 0.0;
    let mut prev = match theta.first() {
        Some(v) => *v,
        None => return,
    };
    for v in theta.iter_mut().skip(1) {
        let raw = *v;
        let d = raw - prev;
        if d > std::f64::consts::PI {
            shift -= tau;
        } else if d < -std::f64::consts::PI {
            shift += tau;
        }
        prev = raw;
        *v = raw + shift;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mapping(cols: &str) -> CsvMapping {
        let mut m = CsvMapping::new(Column::parse_list(cols).unwrap(), 0.01, 1024.0, 1024.0);
        m.counts_per_volt = 255.0 / 12.0;
        m
    }

    #[test]
    fn volts_centimetres_packets_and_flags_are_read() {
        let m = mapping("time_ms,theta_deg,theta_dot,x_cm,x_dot,voltage_v,packet,error_flag");
        let text = "t,th,thd,x,xd,u,p,e\n0,180,0,1.5,0,6,0,0\n10,179,-2,1.6,1,-12,1,1\n";
        let t = read_csv(text.as_bytes(), &m, "log.csv", 5).unwrap();
        assert_eq!(t.t_s, vec![0.0, 0.01]);
        assert!((t.x_m[1] - 0.001).abs() < 1e-12);
        assert_eq!(t.duty, vec![128, -255]);
        assert_eq!(t.command_raw, Some(vec![6.0, -12.0]));
        assert_eq!(t.segment_key, Some(vec![0, 1]));
        assert_eq!(t.error_flag, Some(vec![false, true]));
    }

    #[test]
    fn a_wrapping_angle_is_unwrapped() {
        let mut m = mapping("time_ms,theta_deg,x_cm,voltage_v");
        m.theta_unwrap = true;
        let t = read_csv("0,358,0,0\n10,2,0,0\n20,355,0,0\n".as_bytes(), &m, "w.csv", 5).unwrap();
        let th: Vec<f64> = t.theta_rad.unwrap().iter().map(|v| v.to_degrees()).collect();
        assert!((th[1] - 362.0).abs() < 1e-9 && (th[2] - 355.0).abs() < 1e-9, "{th:?}");
    }

    #[test]
    fn malformed_rows_are_errors_with_the_line() {
        let m = mapping("time_ms,x_cm,voltage_v");
        let e = read_csv("t,x,u\n0,0,0\n10,1\n".as_bytes(), &m, "f.csv", 5).unwrap_err().to_string();
        assert!(e.contains("f.csv:3:") && e.contains("2 fields: expected 3"), "{e}");
        let e = read_csv("0,0,0\n10,1,0\n5,2,0\n".as_bytes(), &m, "f.csv", 5).unwrap_err().to_string();
        assert!(e.contains("f.csv:3:") && e.contains("strictly increasing"), "{e}");
        let e = read_csv("a,b\n0,0,0\n".as_bytes(), &m, "f.csv", 5).unwrap_err().to_string();
        assert!(e.contains("f.csv:1:") && e.contains("header has 2 columns"), "{e}");
        let e = read_csv("0,0,0\n10,x,0\n".as_bytes(), &m, "f.csv", 5).unwrap_err().to_string();
        assert!(e.contains("f.csv:2:") && e.contains("field 2 'x'"), "{e}");
    }

    #[test]
    fn a_step_with_a_duration_ends() {
        let mut m = mapping("time_ms,x_cm");
        m.duty = Some(-200.0);
        m.step_duration_s = Some(0.02);
        let t = read_csv("0,0\n10,0\n20,0\n30,0\n40,0\n".as_bytes(), &m, "s.csv", 5).unwrap();
        assert_eq!(t.duty, vec![-200, -200, 0, 0, 0]);
    }
}
