//! A whole capture at once: which lines parsed, whether the records form an
//! unbroken sequence, and the step-cycle figures per mode.
//!
//! Bytes before the first header (a bootloader's noise, a capture started
//! mid-line) are skipped and counted, not judged. After the header every
//! line must parse.

use controllers::Mode;
use controllers::telemetry::{Record, mode_code};

use crate::line::{HeaderLine, Line, LineError, parse_line};

/// Step-cycle statistics of the records in one mode.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CycleStats {
    pub records: u64,
    pub min: u16,
    pub max: u16,
    pub sum: u64,
}

impl CycleStats {
    fn add(&mut self, cycles: u16) {
        if self.records == 0 || cycles < self.min {
            self.min = cycles;
        }
        if cycles > self.max {
            self.max = cycles;
        }
        self.records += 1;
        self.sum += cycles as u64;
    }

    pub fn mean(&self) -> f64 {
        if self.records == 0 { 0.0 } else { self.sum as f64 / self.records as f64 }
    }
}

/// What [`summarize`] found.
#[derive(Clone, Debug, Default)]
pub struct CaptureSummary {
    /// The first header, if any.
    pub header: Option<HeaderLine>,
    /// Lines before the first header.
    pub skipped_before_header: usize,
    pub records: usize,
    pub events: Vec<controllers::telemetry::EventLine>,
    /// Lines after the header that did not parse: (1-based line number, error).
    pub errors: Vec<(usize, LineError)>,
    /// Records whose seq did not follow the previous one, or whose missing
    /// seqs the dropped counter does not account for: (line, message).
    pub sequence_problems: Vec<(usize, String)>,
    /// Records lost according to the seq gaps.
    pub seq_gaps: u64,
    /// The dropped counter of the last record.
    pub dropped_last: u32,
    /// Smallest and largest t_us step between consecutive records (wrapping).
    pub dt_us_min: Option<u32>,
    pub dt_us_max: Option<u32>,
    /// Step cycles per record mode code (H, B, C, S, L, R, l, t, a).
    pub cycles: Vec<(char, CycleStats)>,
    pub last_record: Option<Record>,
}

impl CaptureSummary {
    pub fn cycles_in(&self, mode: Mode) -> Option<&CycleStats> {
        let code = mode_code(mode) as char;
        self.cycles.iter().find(|(c, _)| *c == code).map(|(_, s)| s)
    }
}

/// Reads a capture: lines split at `\n`.
pub fn summarize(capture: &[u8]) -> CaptureSummary {
    let mut s = CaptureSummary::default();
    let mut previous: Option<Record> = None;
    for (i, raw) in capture.split(|&b| b == b'\n').enumerate() {
        let number = i + 1;
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        if s.header.is_none() {
            match parse_line(raw) {
                Ok(Line::Header(h)) => s.header = Some(h),
                _ => {
                    if !raw.is_empty() {
                        s.skipped_before_header += 1;
                    }
                }
            }
            continue;
        }
        if raw.is_empty() {
            continue;
        }
        match parse_line(raw) {
            Ok(Line::Record(r)) => {
                s.records += 1;
                if let Some(p) = previous {
                    let gap = r.seq.wrapping_sub(p.seq);
                    let dropped = r.dropped.wrapping_sub(p.dropped);
                    if gap == 0 || gap > 1 << 30 {
                        s.sequence_problems.push((number, format!("seq {:x} after {:x}", r.seq, p.seq)));
                    } else {
                        s.seq_gaps += (gap - 1) as u64;
                        // Missing records must be counted as dropped (events
                        // dropped in between may add to the counter too).
                        if dropped < gap - 1 {
                            s.sequence_problems.push((number, format!(
                                "{} records missing before seq {:x} but the dropped counter rose by {dropped}",
                                gap - 1, r.seq)));
                        }
                        let dt = r.t_us.wrapping_sub(p.t_us) / gap;
                        s.dt_us_min = Some(s.dt_us_min.map_or(dt, |m| m.min(dt)));
                        s.dt_us_max = Some(s.dt_us_max.map_or(dt, |m| m.max(dt)));
                    }
                }
                let code = mode_code(r.mode) as char;
                match s.cycles.iter_mut().find(|(c, _)| *c == code) {
                    Some((_, stats)) => stats.add(r.step_cycles),
                    None => {
                        let mut stats = CycleStats::default();
                        stats.add(r.step_cycles);
                        s.cycles.push((code, stats));
                    }
                }
                s.dropped_last = r.dropped;
                previous = Some(r);
                s.last_record = Some(r);
            }
            Ok(Line::Event(e)) => s.events.push(e),
            // A repeated header (a reset) starts the sequence again.
            Ok(Line::Header(_)) => previous = None,
            Err(e) => s.errors.push((number, e)),
        }
    }
    s
}
