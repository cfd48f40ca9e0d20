//! A firmware telemetry log → a [`Trace`] of one segment (one boot).

use std::io::Read;

use controllers::Mode;
use controllers::telemetry::Record;
use model::Rig;

use crate::error::ReplayError;
use crate::line::HeaderLine;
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

#[derive(Default)]
struct Seg {
    index: usize,
    header: Option<HeaderLine>,
    records: Vec<Record>,
    lines: Vec<u64>,
    t_us: Vec<u64>,
}

/// Reads the log (streaming, damage counted) and keeps the chosen segment.
pub fn read_firmware_log<R: Read>(input: R, rig: &Rig, source: &str, choice: SegmentChoice, first_lines_limit: usize) -> Result<(Trace, LogAnalyzer), ReplayError> {
    let mut best: Option<Seg> = None;
    let mut current: Option<Seg> = None;
    let keep = |s: Seg, best: &mut Option<Seg>| match choice {
        SegmentChoice::Index(i) => {
            if s.index == i {
                *best = Some(s);
            }
        }
        SegmentChoice::Longest => {
            if best.as_ref().is_none_or(|b| s.records.len() > b.records.len()) {
                *best = Some(s);
            }
        }
    };
    let analyzer = read_log(input, first_lines_limit, |item| match item {
        Item::Header { segment, header, .. } => {
            if let Some(s) = current.take() {
                keep(s, &mut best);
            }
            let wanted = match choice {
                SegmentChoice::Index(i) => i == segment,
                SegmentChoice::Longest => true,
            };
            current = wanted.then(|| Seg { index: segment, header: Some(*header), ..Seg::default() });
        }
        Item::Record(r) => {
            if let Some(s) = current.as_mut() {
                s.records.push(r.record);
                s.lines.push(r.line);
                s.t_us.push(r.t_us);
            }
        }
        Item::Event { .. } => {}
    })
    .map_err(|e| ReplayError::Log(format!("{source}: {e}")))?;
    if let Some(s) = current.take() {
        keep(s, &mut best);
    }
    let Some(seg) = best else {
        return Err(ReplayError::Log(match choice {
            SegmentChoice::Index(i) => format!("{source}: no segment {i} (the log has {} headers)", analyzer.segments.len()),
            SegmentChoice::Longest => format!("{source}: no header line: not a firmware telemetry log (use --format csv for other logs)"),
        }));
    };
    if seg.records.len() < 2 {
        return Err(ReplayError::Log(format!("{source}: segment {} has {} records: expected at least 2", seg.index, seg.records.len())));
    }
    let header = seg.header.clone().ok_or_else(|| ReplayError::Log(format!("{source}: segment {} without a header", seg.index)))?;
    let h = rig.hardware.as_ref().ok_or_else(|| ReplayError::Input(format!("rig '{}' has no hardware profile: the log's counts need its encoders", rig.id)))?;
    let tau = std::f64::consts::TAU;
    let m_per_count = tau / h.cart_encoder.counts_per_rev.value * h.transmission.pulley_radius_m.value
        * if h.cart_encoder.counts_increase_toward_positive_x { 1.0 } else { -1.0 };
    let rad_per_count = tau / h.pendulum_encoder.counts_per_rev.value * if h.pendulum_encoder.counts_increase_with_theta { 1.0 } else { -1.0 };
    let first = seg.records[0];
    // Power-up hangs the pendulum (homing build); a bench build starts
    // upright (its controller zeros θ at counts 0).
    let theta0 = if header.start_mode == Mode::Running { 0.0 } else { std::f64::consts::PI };
    let t0 = seg.t_us[0];
    let t_s = seg.t_us.iter().map(|t| (t - t0) as f64 * 1e-6).collect();
    let x_m = seg.records.iter().map(|r| r.cart_counts.wrapping_sub(first.cart_counts) as f64 * m_per_count).collect();
    // θ from the absolute counts: the power-up angle is the encoder's zero.
    let theta = seg.records.iter().map(|r| theta0 + r.pendulum_counts as f64 * rad_per_count).collect();
    let mut notes = vec![format!("segment {} (header at line {}), {} records", seg.index, analyzer.segments.get(seg.index).map_or(0, |s| s.header_line), seg.records.len())];
    if header.rig_id != rig.id {
        notes.push(format!("the log is from rig '{}', replayed against rig '{}'", header.rig_id, rig.id));
    }
    if header.rig_fingerprint != rig.fingerprint() {
        notes.push(format!("the log's rig fingerprint {} differs from this rig's {}", header.rig_fingerprint, rig.fingerprint()));
    }
    let duty = seg.records.iter().map(|r| r.duty).collect();
    let trace = Trace {
        x_start_m: None,
        theta_rad: Some(theta),
        modes: Some(seg.records.iter().map(|r| r.mode).collect()),
        latency_s: header.latency_us as f64 * 1e-6,
        firmware: Some(FirmwareTrace { header, segment: seg.index, records: seg.records, lines: seg.lines }),
        damage: analyzer.damage.clone(),
        lines: analyzer.lines,
        notes,
        ..Trace::new(source, "firmware", t_s, x_m, duty)
    };
    Ok((trace, analyzer))
}
