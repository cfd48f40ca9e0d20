//! `replay run` on a firmware log file in constant memory: a first pass
//! chooses the segment and learns what the twin needs before it starts
//! ([`crate::scan`]); a second reads the segment twice in step — the
//! board's instants and duties, and the values to compare — while the twin
//! runs ([`crate::engine`]), the scores accumulate and the rows go to the
//! sinks. Nothing grows with the log but the file's own size on disk: the
//! same numbers as a replay of the whole trace in memory (the
//! `a_streamed_replay_is_the_whole_trace_replay` test holds them equal bit
//! for bit).

use std::fs::File;
use std::path::{Path, PathBuf};

use model::Rig;
use twin::time::to_ns;

use crate::engine::{Drive, RecordedSample, Tick};
use crate::error::ReplayError;
use crate::fwlog::{SegmentChoice, power_up_theta, segment_notes};
use crate::items::LogItems;
use crate::predict::Scale;
use crate::rows::RowSink;
use crate::run::{ClosedStart, LoopMode, Replay, ReplayOptions, closed_start, detached_without_angle, loop_mode, measured_note, open_start, outcome, plan};
use crate::scan::{SegmentScan, flashed_gains, scan_log};
use crate::stream::{Item, LogAnalyzer, RecordItem};

fn open(path: &Path) -> Result<File, ReplayError> {
    File::open(path).map_err(|e| ReplayError::io(path, e))
}

/// The records of segment `segment` from its `skip`-th on, read afresh.
fn segment_records(path: &Path, segment: usize, skip: usize, count: usize, first_lines: usize) -> Result<impl Iterator<Item = Result<RecordItem, ReplayError>> + use<>, ReplayError> {
    let source = path.display().to_string();
    let items = LogItems::new(open(path)?, first_lines);
    Ok(items
        .filter_map(move |item| match item {
            Ok(Item::Record(r)) if r.segment == segment => Some(Ok(r)),
            Ok(_) => None,
            Err(e) => Some(Err(ReplayError::Log(format!("{source}: {e}")))),
        })
        .skip(skip)
        .take(count))
}

/// A firmware log file after the first pass: everything that can refuse it
/// has been checked, so outputs made after this are not left empty by a
/// refusal.
#[derive(Debug)]
pub struct ScannedLog {
    path: PathBuf,
    source: String,
    first_lines: usize,
    seg: SegmentScan,
    first: RecordItem,
    analyzer: LogAnalyzer,
    notes: Vec<String>,
    /// Closed loop: where the replay starts and the record there; `None`:
    /// open loop.
    closed: Option<(ClosedStart, RecordItem)>,
}

/// The first pass over the firmware log at `path`: the segment chosen, the
/// mode decided and, in closed loop, the controller's start found.
pub fn scan_log_file(path: &Path, rig: &Rig, opts: &ReplayOptions, choice: SegmentChoice, first_lines: usize) -> Result<ScannedLog, ReplayError> {
    let source = path.display().to_string();
    // A forced open-loop replay has no use for the controller.
    let gains = match opts.mode {
        Some(LoopMode::OpenLoop) => Err("an open-loop replay does not follow the controller".to_string()),
        _ => flashed_gains(rig).map_err(|e| e.to_string()),
    };
    let (seg, analyzer) = scan_log(open(path)?, rig, gains.as_ref().map_err(String::as_str), &source, choice, first_lines)?;
    let first = seg.first.ok_or_else(|| ReplayError::Log(format!("{source}: segment {} has no records", seg.index)))?;
    let mut notes = segment_notes(&analyzer, seg.index, seg.records, &seg.header, rig);
    let mode = loop_mode(opts, seg.running.is_some());
    let closed = match mode {
        LoopMode::OpenLoop => None,
        LoopMode::ClosedLoop => {
            let follow = seg.follow.as_ref().map_err(|e| ReplayError::Input(e.clone()))?;
            notes.extend(seg.follow_notes.iter().cloned());
            let start = closed_start(follow, &source, &mut notes)?;
            let at = seg.running.ok_or_else(|| ReplayError::Input(format!("{source}: no RUNNING record")))?;
            Some((start, at))
        }
    };
    Ok(ScannedLog { path: path.to_path_buf(), source, first_lines, seg, first, analyzer, notes, closed })
}

impl ScannedLog {
    /// The second pass: replays the segment with the rows going to `sink`;
    /// the outcome (without traces) and the reader's account of the log.
    pub fn replay(self, rig: &Rig, opts: &ReplayOptions, sink: &mut dyn RowSink) -> Result<(Replay, LogAnalyzer), ReplayError> {
        let ScannedLog { path, source, first_lines, seg, first, analyzer, mut notes, closed } = self;
        let path = path.as_path();
        let latency_s = opts.latency_s.unwrap_or(seg.header.latency_us as f64 * 1e-6);
        let scale = Scale::of(rig, 0.0);
        // Sample times as the whole-trace reader makes them: from the
        // segment's first record, then (closed loop) from the first
        // compared one.
        let t_abs = move |r: &RecordItem| (r.t_us - first.t_us) as f64 * 1e-6;
        let mut replay = match closed {
            Some((start, at)) => {
                let t_at = t_abs(&at);
                let theta_start = start.initial.theta_rad;
                let sample = move |r: &RecordItem| RecordedSample {
                    t_s: t_abs(r) - t_at,
                    x_m: r.record.cart_counts.wrapping_sub(at.record.cart_counts) as f64 * scale.m_per_count,
                    theta_rad: Some(theta_start + r.record.pendulum_counts.wrapping_sub(at.record.pendulum_counts) as f64 * scale.rad_per_count),
                    duty: r.record.duty,
                };
                let n = seg.records - start.at;
                let last_s = (seg.last_t_us - first.t_us) as f64 * 1e-6 - t_at;
                let drive = Drive::Closed { controller: start.controller, counts_at_start: (at.record.cart_counts, at.record.pendulum_counts) };
                let p = plan(rig, opts, &source, start.initial, Vec::new(), drive, latency_s, n, last_s, true);
                let ticks = segment_records(path, seg.index, start.at, n, first_lines)?.map_while(Result::ok).map(move |r| -> Tick { (to_ns(t_abs(&r) - t_at), r.record.t_us, r.record.duty) });
                let mut recorded = segment_records(path, seg.index, start.at, n, first_lines)?.map(|r| r.map(|r| sample(&r)));
                let scores = crate::engine::run(&p, Box::new(ticks), &mut recorded, sink)?;
                notes.push(format!("closed loop from record {} (line {}), the first in RUNNING; initial state from the controller's estimate", start.at, at.line));
                outcome(LoopMode::ClosedLoop, start.at, n, last_s, start.initial, latency_s, scores, notes, Some(start.mismatches))
            }
            None => {
                let theta0 = power_up_theta(&seg.header);
                let start = open_start(rig, opts, seg.x_range_m, Some(theta0 + first.record.pendulum_counts as f64 * scale.rad_per_count), detached_without_angle(opts.pendulum, false), &mut notes);
                let sample = move |r: &RecordItem| RecordedSample {
                    t_s: t_abs(r),
                    x_m: r.record.cart_counts.wrapping_sub(first.record.cart_counts) as f64 * scale.m_per_count,
                    theta_rad: Some(theta0 + r.record.pendulum_counts as f64 * scale.rad_per_count),
                    duty: r.record.duty,
                };
                let last_s = (seg.last_t_us - first.t_us) as f64 * 1e-6;
                let p = plan(rig, opts, &source, start.initial, start.overrides, Drive::Open, latency_s, seg.records, last_s, true);
                let ticks = segment_records(path, seg.index, 0, seg.records, first_lines)?.map_while(Result::ok).map(move |r| -> Tick { (to_ns(t_abs(&r)), r.record.t_us, r.record.duty) });
                let mut recorded = segment_records(path, seg.index, 0, seg.records, first_lines)?.map(|r| r.map(|r| sample(&r)));
                let scores = crate::engine::run(&p, Box::new(ticks), &mut recorded, sink)?;
                outcome(LoopMode::OpenLoop, 0, seg.records, last_s, start.initial, latency_s, scores, notes, None)
            }
        };
        measured_note(rig, &mut replay.notes);
        sink.finish(&replay.notes)?;
        Ok((replay, analyzer))
    }
}

/// Both passes: replays the firmware log at `path` with the rows going to
/// `sink`; the outcome (without traces) and the reader's account of the log.
pub fn replay_log_file(path: &Path, rig: &Rig, opts: &ReplayOptions, choice: SegmentChoice, first_lines: usize, sink: &mut dyn RowSink) -> Result<(Replay, LogAnalyzer), ReplayError> {
    scan_log_file(path, rig, opts, choice, first_lines)?.replay(rig, opts, sink)
}
