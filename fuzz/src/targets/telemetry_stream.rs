//! A whole serial stream, any bytes, cut into reads of any sizes: the
//! damage-counting reader gives the same items, counts and damage report
//! however the bytes arrive (a UART hands them over in arbitrary pieces),
//! the pull reader (`LogItems`) gives the same items, and the replay-side
//! readers — the whole-trace one (`read_firmware_log`) and the streamed
//! replay's first pass (`scan_log`) — refuse it alike or agree on the
//! segment.
//!
//! Input: two bytes that seed the read sizes, then the stream.

use crate::{check_trace, exercise_message, seed_gains, seed_rig};
use replay::fwlog::{SegmentChoice, read_firmware_log};
use replay::scan::scan_log;
use serial_log::items::LogItems;
use serial_log::stream::{Item, LineSplitter, LogAnalyzer, RawLine};

/// Runs the analyser over `pieces`, in order, as one stream.
fn analyse<'a>(pieces: impl Iterator<Item = &'a [u8]>) -> (Vec<Item>, LogAnalyzer) {
    let mut analyzer = LogAnalyzer::new(4);
    let mut items = Vec::new();
    let mut splitter = LineSplitter::new();
    let mut on_line = |no: u64, raw: RawLine<'_>| {
        if let Some(item) = analyzer.line(no, raw) {
            items.push(item);
        }
    };
    for p in pieces {
        splitter.push(p, &mut on_line);
    }
    splitter.finish(&mut on_line);
    (items, analyzer)
}

/// Cuts `stream` into reads of 1 to 64 bytes drawn from a small LCG.
fn pieces(stream: &[u8], seed: u16) -> Vec<&[u8]> {
    let mut state = u32::from(seed) | 1;
    let mut out = Vec::new();
    let mut rest = stream;
    while !rest.is_empty() {
        state = state.wrapping_mul(1_103_515_245).wrapping_add(12_345);
        let n = (1 + (state >> 16) as usize % 64).min(rest.len());
        out.push(&rest[..n]);
        rest = &rest[n..];
    }
    out
}

/// The target's property on one input.
pub fn telemetry_stream(data: &[u8]) {
    if data.len() < 2 {
        return;
    }
    let seed = u16::from_le_bytes([data[0], data[1]]);
    let stream = &data[2..];

    let (whole_items, whole) = analyse(std::iter::once(stream));
    let (cut_items, cut) = analyse(pieces(stream, seed).into_iter());
    assert_eq!(whole_items, cut_items, "the items depend on how the bytes arrived");
    assert_eq!(whole.lines, cut.lines);
    assert_eq!(whole.records, cut.records);
    assert_eq!(whole.events, cut.events);
    assert_eq!(whole.segments, cut.segments);
    assert_eq!(whole.damage, cut.damage);
    let good = whole_items.iter().filter(|i| matches!(i, Item::Record(_))).count() as u64;
    assert_eq!(good, whole.records, "records handed out vs counted");
    // A line is damaged in one way, except a kept record, which can open a
    // seq gap, leave part of it unaccounted, raise the dropped counter and
    // jump in time: four kinds at one line.
    assert!(whole.damage.total_damage() <= whole.lines + 3 * whole.records, "more damage than lines");

    let pulled: Vec<Item> = LogItems::new(stream, 4).map(|i| i.expect("a slice cannot fail to read")).collect();
    assert_eq!(pulled, whole_items, "the pull reader's items differ from the callback reader's");

    // The streamed replay's first pass and the whole-trace reader choose
    // the same segment and see the same records in it.
    for choice in [SegmentChoice::Longest, SegmentChoice::Index(1)] {
        match (read_firmware_log(stream, seed_rig(), "fuzz.log", choice, 4), scan_log(stream, seed_rig(), seed_gains(), "fuzz.log", choice, 4)) {
            (Ok((trace, _)), Ok((scan, _))) => {
                check_trace(&trace);
                assert_eq!(scan.records, trace.len(), "records of the segment");
                assert_eq!(scan.x_range_m, trace.x_range(), "x range of the segment");
                let running = trace.modes.as_ref().is_some_and(|m| m.contains(&controllers::Mode::Running));
                assert_eq!(scan.running.is_some(), running, "RUNNING in the segment");
            }
            (Err(a), Err(b)) => {
                exercise_message(&a);
                assert_eq!(a.to_string(), b.to_string(), "the two readers refuse the log differently");
            }
            (a, b) => panic!("one reader takes the log, the other refuses it: {:?} / {:?}", a.map(|t| t.0.len()), b.map(|s| s.0.records)),
        }
    }
}
