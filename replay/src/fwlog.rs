//! A firmware telemetry log → a [`Trace`] of one segment (one boot).

use std::io::Read;

use controllers::Mode;
use controllers::telemetry::Record;
use model::Rig;

use crate::error::ReplayError;
use crate::line::HeaderLine;
use crate::predict::Scale;
use crate::stream::{Item, LogAnalyzer, read_log};
use crate::trace::{FirmwareTrace, Trace};

/// Which segment to replay.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SegmentChoice {
    /// The one with the most records (the first of equals).
    Longest,
    /// By 0-based index.
    Index(usize),
}

/// What a reader builds for each segment it may keep.
pub(crate) trait SegmentState {
    fn records(&self) -> usize;
}

/// The chosen segment's state while a log is read: the reader hands every
/// header and record item on, the pick keeps the one `choice` names.
pub(crate) struct SegmentPick<S> {
    choice: SegmentChoice,
    best: Option<(usize, S)>,
    current: Option<(usize, S)>,
}

impl<S: SegmentState> SegmentPick<S> {
    pub(crate) fn new(choice: SegmentChoice) -> SegmentPick<S> {
        SegmentPick { choice, best: None, current: None }
    }

    fn close(&mut self) {
        if let Some((index, s)) = self.current.take() {
            let better = match self.choice {
                SegmentChoice::Index(i) => index == i,
                SegmentChoice::Longest => self.best.as_ref().is_none_or(|(_, b)| s.records() > b.records()),
            };
            if better {
                self.best = Some((index, s));
            }
        }
    }

    /// A header: segment `index` begins; `start` builds its state if it may
    /// be the one.
    pub(crate) fn header(&mut self, index: usize, start: impl FnOnce() -> S) {
        self.close();
        let wanted = match self.choice {
            SegmentChoice::Index(i) => i == index,
            SegmentChoice::Longest => true,
        };
        self.current = wanted.then(|| (index, start()));
    }

    /// The state of the segment being read, if it may be the one.
    pub(crate) fn current(&mut self) -> Option<&mut S> {
        self.current.as_mut().map(|(_, s)| s)
    }

    /// The chosen segment and its index, with at least two records.
    pub(crate) fn finish(mut self, source: &str, analyzer: &LogAnalyzer) -> Result<(usize, S), ReplayError> {
        self.close();
        let Some((index, seg)) = self.best else {
            return Err(ReplayError::Log(match self.choice {
                SegmentChoice::Index(i) => format!("{source}: no segment {i} (the log has {} headers)", analyzer.segments.len()),
                SegmentChoice::Longest => format!("{source}: no header line: not a firmware telemetry log (use --format csv for other logs)"),
            }));
        };
        if seg.records() < 2 {
            return Err(ReplayError::Log(format!("{source}: segment {index} has {} records: expected at least 2", seg.records())));
        }
        Ok((index, seg))
    }
}

struct Seg {
    header: HeaderLine,
    records: Vec<Record>,
    lines: Vec<u64>,
    t_us: Vec<u64>,
}

impl SegmentState for Seg {
    fn records(&self) -> usize {
        self.records.len()
    }
}

/// Reads the log (streaming, damage counted) and keeps the chosen segment.
pub fn read_firmware_log<R: Read>(input: R, rig: &Rig, source: &str, choice: SegmentChoice, first_lines_limit: usize) -> Result<(Trace, LogAnalyzer), ReplayError> {
    let mut pick = SegmentPick::new(choice);
    let analyzer = read_log(input, first_lines_limit, |item| match item {
        Item::Header { segment, header, .. } => pick.header(segment, || Seg { header: *header, records: Vec::new(), lines: Vec::new(), t_us: Vec::new() }),
        Item::Record(r) => {
            if let Some(s) = pick.current() {
                s.records.push(r.record);
                s.lines.push(r.line);
                s.t_us.push(r.t_us);
            }
        }
        Item::Event { .. } => {}
    })
    .map_err(|e| ReplayError::Log(format!("{source}: {e}")))?;
    let (index, seg) = pick.finish(source, &analyzer)?;
    let header = seg.header;
    let Scale { m_per_count, rad_per_count, .. } = counts_scale(rig)?;
    let first = seg.records[0];
    let theta0 = power_up_theta(&header);
    let t0 = seg.t_us[0];
    let t_s = seg.t_us.iter().map(|t| (t - t0) as f64 * 1e-6).collect();
    let x_m = seg.records.iter().map(|r| r.cart_counts.wrapping_sub(first.cart_counts) as f64 * m_per_count).collect();
    // θ from the absolute counts: the power-up angle is the encoder's zero.
    let theta = seg.records.iter().map(|r| theta0 + r.pendulum_counts as f64 * rad_per_count).collect();
    let notes = segment_notes(&analyzer, index, seg.records.len(), &header, rig);
    let duty = seg.records.iter().map(|r| r.duty).collect();
    let trace = Trace {
        x_start_m: None,
        theta_rad: Some(theta),
        modes: Some(seg.records.iter().map(|r| r.mode).collect()),
        latency_s: header.latency_us as f64 * 1e-6,
        firmware: Some(FirmwareTrace { header, segment: index, records: seg.records, lines: seg.lines }),
        damage: analyzer.damage.clone(),
        lines: analyzer.lines,
        notes,
        ..Trace::new(source, "firmware", t_s, x_m, duty)
    };
    Ok((trace, analyzer))
}

/// Metres and radians per count of the rig's encoders.
pub(crate) fn counts_scale(rig: &Rig) -> Result<Scale, ReplayError> {
    if rig.hardware.is_none() {
        return Err(ReplayError::Input(format!("rig '{}' has no hardware profile: the log's counts need its encoders", rig.id)));
    }
    Ok(Scale::of(rig, 0.0))
}

/// The pendulum's angle at the encoder's zero: power-up hangs it (homing
/// build); a bench build starts upright (its controller zeros θ at counts 0).
pub fn power_up_theta(header: &HeaderLine) -> f64 {
    if header.start_mode == Mode::Running { 0.0 } else { std::f64::consts::PI }
}

/// What the report says of the segment replayed.
pub fn segment_notes(analyzer: &LogAnalyzer, index: usize, records: usize, header: &HeaderLine, rig: &Rig) -> Vec<String> {
    let mut notes = vec![format!("segment {} (header at line {}), {} records", index, analyzer.segments.get(index).map_or(0, |s| s.header_line), records)];
    if header.rig_id != rig.id {
        notes.push(format!("the log is from rig '{}', replayed against rig '{}'", header.rig_id, rig.id));
    }
    if header.rig_fingerprint != rig.fingerprint() {
        notes.push(format!("the log's rig fingerprint {} differs from this rig's {}", header.rig_fingerprint, rig.fingerprint()));
    }
    notes
}
