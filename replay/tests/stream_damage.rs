//! The streaming reader on logs built with the firmware's own encoder, then
//! truncated, corrupted and concatenated: every kind of damage is counted
//! at the right line; random bytes and random mutations never panic.

use controllers::telemetry::{EventLine, Header, Record, encode_event, encode_header, encode_record};
use controllers::{Event, Mode};
use proptest::prelude::*;
use replay::stream::{DamageKind, Item, LineSplitter, RawLine, read_log};

fn header(start: Mode) -> Vec<u8> {
    let mut buf = [0u8; 300];
    let h = Header {
        firmware: "firmware-avr/0.1.0", rig_id: "seed", rig_fingerprint: "4f7db08e4ac81fde",
        gains_hash: controllers::firmware::GainsHash(0x327a_0021), period_us: 2000, latency_us: 1000, baud: 1_000_000, start_mode: start, swing_up: false, reset_flags: 1,
    };
    let n = encode_header(&h, &mut buf).unwrap();
    buf[..n].to_vec()
}

fn record(seq: u32, t_us: u32, dropped: u32) -> Vec<u8> {
    let r = Record {
        seq, t_us, mode: Mode::Running, cart_counts: seq as i32 % 50, pendulum_counts: -3, duty: 12,
        limit_switch: false, dropped, step_cycles: 2100,
    };
    let mut buf = [0u8; 128];
    let n = encode_record(&r, &mut buf).unwrap();
    buf[..n].to_vec()
}

fn event(seq: u32, t_us: u32) -> Vec<u8> {
    let e = EventLine { seq, t_us, event: Event::Transition { from: Mode::WaitingLift, to: Mode::Running } };
    let mut buf = [0u8; 80];
    let n = encode_event(&e, &mut buf).unwrap();
    buf[..n].to_vec()
}

/// A clean log: header, then `n` records from `seq0`/`t0`, 2 ms apart.
fn clean(n: u32, seq0: u32, t0: u32) -> Vec<Vec<u8>> {
    let mut lines = vec![header(Mode::Running)];
    for i in 0..n {
        lines.push(record(seq0.wrapping_add(i), t0.wrapping_add(2000 * i), 0));
    }
    lines
}

fn join(lines: &[Vec<u8>]) -> Vec<u8> {
    lines.concat()
}

struct Read {
    analyzer: replay::stream::LogAnalyzer,
    records: Vec<replay::stream::RecordItem>,
}

fn read(bytes: &[u8]) -> Read {
    let mut records = Vec::new();
    let analyzer = read_log(bytes, 10, |item| {
        if let Item::Record(r) = item {
            records.push(r);
        }
    })
    .unwrap();
    Read { analyzer, records }
}

fn lines_of(r: &Read, kind: DamageKind) -> Vec<u64> {
    r.analyzer.damage.get(kind).first_lines.clone()
}

#[test]
fn a_clean_log_has_no_damage() {
    let log = join(&clean(500, 0, 1000));
    let r = read(&log);
    assert_eq!(r.records.len(), 500);
    assert_eq!(r.analyzer.damage.total_damage(), 0, "{:?}", r.analyzer.damage.lines());
    assert_eq!(r.analyzer.segments.len(), 1);
    assert_eq!(r.analyzer.segments[0].running_records, 500);
}

#[test]
fn each_kind_of_line_damage_is_counted_at_its_line() {
    let mut lines = vec![b"bootloader noise\n".to_vec(), b"\x00\xff\x13\n".to_vec()];
    lines.extend(clean(40, 0, 0));
    // Line numbers: 1, 2 noise; 3 header; records 0..40 at lines 4..44.
    let at = |line: usize| line - 1;
    // Bad checksum on line 10: change a digit of the t_us field, keep the CRC.
    let l = &mut lines[at(10)];
    let p = l.iter().position(|&b| b == b',').unwrap() + 1;
    let p = p + l[p..].iter().position(|&b| b == b',').unwrap() + 1;
    l[p] = if l[p] == b'1' { b'2' } else { b'1' };
    // Partial line on 15 (cut in the middle, newline kept).
    let cut = lines[at(15)][..12].to_vec();
    lines[at(15)] = [cut, b"\n".to_vec()].concat();
    // Garbage on 20: a control byte inside.
    lines[at(20)][5] = 0x07;
    // Over-long on 25: the newline lost, three records run together and more.
    let long: Vec<u8> = std::iter::repeat_n(b'x', 700).chain(std::iter::once(b'\n')).collect();
    lines[at(25)] = long;
    // Bad fields on 30: a good CRC over a wrong field count.
    let body = "D,1,2";
    lines[at(30)] = format!("{body}*{:02X}\n", controllers::telemetry::crc8(body.as_bytes())).into_bytes();
    let r = read(&join(&lines));
    assert_eq!(lines_of(&r, DamageKind::BeforeHeader), vec![1, 2]);
    assert_eq!(lines_of(&r, DamageKind::BadChecksum), vec![10]);
    assert_eq!(lines_of(&r, DamageKind::Partial), vec![15]);
    assert_eq!(lines_of(&r, DamageKind::Garbage), vec![20]);
    assert_eq!(lines_of(&r, DamageKind::TooLong), vec![25]);
    assert_eq!(lines_of(&r, DamageKind::BadFields), vec![30]);
    // The records after each damaged line see a seq gap of one, which the
    // firmware's counter (0) does not explain: lost on the way.
    assert_eq!(lines_of(&r, DamageKind::SeqGap), vec![11, 16, 21, 26, 31]);
    assert_eq!(r.analyzer.damage.get(DamageKind::SeqGap).amount, 5);
    assert_eq!(lines_of(&r, DamageKind::UnaccountedGap), vec![11, 16, 21, 26, 31]);
    assert_eq!(r.records.len(), 35);
}

#[test]
fn a_truncated_log_ends_in_a_partial_line() {
    let mut log = join(&clean(10, 0, 0));
    log.truncate(log.len() - 7);
    let r = read(&log);
    assert_eq!(lines_of(&r, DamageKind::Partial), vec![11]);
    assert_eq!(r.records.len(), 9);
    // Only the newline lost: the last record still counts.
    let mut log = join(&clean(10, 0, 0));
    log.pop();
    let r = read(&log);
    assert_eq!(r.records.len(), 10);
    assert_eq!(r.analyzer.damage.total_damage(), 0);
}

#[test]
fn a_reboot_starts_a_new_segment() {
    let mut lines = clean(20, 0, 5_000_000);
    lines.extend(clean(30, 0, 1000)); // the second header is at line 22
    let r = read(&join(&lines));
    assert_eq!(r.analyzer.segments.len(), 2);
    assert_eq!(lines_of(&r, DamageKind::Reboot), vec![22]);
    assert_eq!(r.analyzer.segments[0].records, 20);
    assert_eq!(r.analyzer.segments[1].records, 30);
    assert_eq!(r.analyzer.segments[1].header_line, 22);
    // seq going back to 0 after a header is no damage.
    assert_eq!(r.analyzer.damage.total_damage(), 0, "{:?}", r.analyzer.damage.lines());
    assert_eq!(r.records[20].segment, 1);
}

#[test]
fn counters_wrap_without_damage_and_time_is_unwrapped() {
    // seq and t_us both wrap within the log.
    let lines = clean(100, u32::MAX - 49, u32::MAX - 2000 * 30);
    let r = read(&join(&lines));
    assert_eq!(r.analyzer.damage.total_damage(), 0, "{:?}", r.analyzer.damage.lines());
    assert_eq!(lines_of(&r, DamageKind::SeqWrap), vec![2 + 50]);
    assert_eq!(r.analyzer.damage.count(DamageKind::TimeWrap), 1);
    // Unwrapped: strictly increasing, 2000 µs apart, seq continuing past 2³².
    for w in r.records.windows(2) {
        assert_eq!(w[1].t_us - w[0].t_us, 2000);
        assert_eq!(w[1].seq - w[0].seq, 1);
    }
    assert!(r.records.last().unwrap().seq > u32::MAX as u64);
}

#[test]
fn gaps_with_the_dropped_counter_are_accounted_for() {
    let mut lines = vec![header(Mode::Running)];
    let mut dropped = 0;
    for seq in 0..60u32 {
        if (20..23).contains(&seq) {
            dropped += 1; // the firmware could not send these three
            continue;
        }
        if seq == 40 {
            continue; // lost on the wire: the counter does not know
        }
        lines.push(record(seq, seq * 2000, dropped));
    }
    let r = read(&join(&lines));
    // Line of seq 23: header + 20 records before it, so line 22.
    assert_eq!(lines_of(&r, DamageKind::SeqGap), vec![22, 39]);
    assert_eq!(r.analyzer.damage.get(DamageKind::SeqGap).amount, 4);
    assert_eq!(lines_of(&r, DamageKind::DroppedLines), vec![22]);
    assert_eq!(r.analyzer.damage.get(DamageKind::DroppedLines).amount, 3);
    assert_eq!(lines_of(&r, DamageKind::UnaccountedGap), vec![39]);
    assert_eq!(r.analyzer.damage.get(DamageKind::UnaccountedGap).amount, 1);
    assert_eq!(r.analyzer.segments[0].missing_records, 4);
}

#[test]
fn repeats_time_jumps_and_events() {
    let mut lines = clean(10, 0, 0);
    lines.insert(5, record(3, 6000, 0)); // line 6 repeats seq 3
    lines.insert(8, event(6, 12000)); // an event is fine
    lines.push(record(10, 10 * 2000 + 50_000, 0)); // 50 ms late
    let r = read(&join(&lines));
    assert_eq!(lines_of(&r, DamageKind::SeqBackwards), vec![6]);
    assert_eq!(lines_of(&r, DamageKind::TimeJump), vec![14]);
    assert_eq!(r.analyzer.events, 1);
    assert_eq!(r.records.len(), 11);
}

#[test]
fn a_record_at_the_previous_instant_is_skipped_so_time_always_increases() {
    // Found by the telemetry_stream fuzz target: a line whose seq was
    // damaged while its CRC still held (a 1-in-256 collision) arrived with a
    // later seq and the previous record's t_us. Kept, the trace had two
    // samples at one instant and the replay's times stopped increasing.
    let mut lines = clean(10, 0, 0);
    lines.insert(6, record(40, 8000, 0)); // line 7: seq 40 at record 4's instant (line 6)
    let r = read(&join(&lines));
    assert_eq!(lines_of(&r, DamageKind::TimeJump), vec![7]);
    assert_eq!(r.records.len(), 10, "the record at a repeated instant was kept");
    assert!(r.records.windows(2).all(|w| w[1].t_us > w[0].t_us), "times do not increase");
    // Nothing is counted missing for it: the next record follows record 4.
    assert_eq!(r.analyzer.damage.get(DamageKind::SeqGap).count, 0);
    // The whole-trace reader (the fuzz target's check) agrees.
    let (trace, _) = replay::fwlog::read_firmware_log(&join(&lines)[..], &model::Rig::seed(), "t.log", replay::fwlog::SegmentChoice::Longest, 10).unwrap();
    assert_eq!(trace.len(), 10);
    assert!(trace.t_s.windows(2).all(|w| w[1] > w[0]), "trace times do not increase");
}

#[test]
fn one_record_can_carry_four_kinds_of_damage() {
    // Ten records missing, two of them explained by the dropped counter,
    // and the time off by more than the gap: the one line counts as a seq
    // gap, an unaccounted gap, dropped lines and a time jump (the stream
    // fuzz target's bound on the damage per line was one too strict).
    let mut lines = clean(6, 0, 0);
    lines.push(record(16, 90_000, 2)); // line 8: seq 6..=15 missing, 2 dropped
    let r = read(&join(&lines));
    for kind in [DamageKind::SeqGap, DamageKind::UnaccountedGap, DamageKind::DroppedLines, DamageKind::TimeJump] {
        assert_eq!(lines_of(&r, kind), vec![8], "{kind:?}");
    }
    assert_eq!(r.analyzer.damage.get(DamageKind::SeqGap).amount, 10);
    assert_eq!(r.analyzer.damage.get(DamageKind::UnaccountedGap).amount, 8);
    assert_eq!(r.analyzer.damage.total_damage(), 4);
    assert_eq!(r.records.len(), 7);
}

#[test]
fn empty_lines_and_crlf() {
    let mut log = Vec::new();
    for l in clean(5, 0, 0) {
        let mut l = l;
        l.pop();
        l.extend_from_slice(b"\r\n");
        log.extend(l);
    }
    log.extend_from_slice(b"\n");
    let r = read(&log);
    assert_eq!(r.records.len(), 5);
    assert_eq!(lines_of(&r, DamageKind::Empty), vec![7]);
}

#[test]
fn the_first_lines_are_bounded_and_the_totals_are_not() {
    let mut log = join(&clean(2, 0, 0));
    for _ in 0..1000 {
        log.extend_from_slice(b"junk line\n");
    }
    let r = read(&log);
    let k = r.analyzer.damage.get(DamageKind::Partial);
    assert_eq!(k.count, 1000);
    assert_eq!(k.first_lines, (4..14).collect::<Vec<u64>>());
}

#[test]
fn the_splitter_keeps_a_bounded_buffer() {
    // 10 MB without a newline, fed in pieces: one over-long line, reported
    // with its length.
    let mut s = LineSplitter::new();
    let piece = vec![b'a'; 1 << 20];
    let mut seen = Vec::new();
    for _ in 0..10 {
        s.push(&piece, |no, l| seen.push((no, format!("{l:?}"))));
    }
    s.push(b"\n", |no, l| seen.push((no, format!("{l:?}"))));
    assert_eq!(seen, vec![(1, format!("{:?}", RawLine::TooLong { len: 10 << 20 }))]);
    // Any chunking gives the same lines.
    let log = join(&clean(30, 0, 0));
    let whole = read(&log).records;
    for chunk in [1usize, 2, 7, 64] {
        let mut s = LineSplitter::new();
        let mut a = replay::stream::LogAnalyzer::new(10);
        let mut n = 0;
        for c in log.chunks(chunk) {
            s.push(c, |no, raw| {
                if let Some(Item::Record(_)) = a.line(no, raw) {
                    n += 1;
                }
            });
        }
        assert_eq!(n, whole.len(), "chunk {chunk}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..4000)) {
        let r = read(&bytes);
        prop_assert!(r.analyzer.lines <= bytes.iter().filter(|b| **b == b'\n').count() as u64 + 1);
    }

    #[test]
    fn random_mutations_of_a_valid_log_never_panic_and_keep_good_records_in_order(
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>(), 0u8..4), 0..40),
    ) {
        let mut log = join(&clean(200, u32::MAX - 100, u32::MAX - 150_000));
        for (at, byte, op) in edits {
            if log.is_empty() {
                break;
            }
            let i = at.index(log.len());
            match op {
                0 => log[i] = byte,                    // overwrite
                1 => { log.remove(i); }                // drop a byte
                2 => log.insert(i, byte),              // insert noise
                _ => log.truncate(i),                  // cut the capture
            }
        }
        let r = read(&log);
        // Records that come out are in unwrapped order within a segment.
        for w in r.records.windows(2) {
            if w[0].segment == w[1].segment {
                prop_assert!(w[1].seq > w[0].seq);
                prop_assert!(w[1].t_us >= w[0].t_us);
            }
        }
    }
}

#[test]
fn a_reset_mid_line_loses_the_cut_line_not_the_segment_after_it() {
    // The firmware resets while sending record 100: the half line it sent
    // runs straight into the new header (no line end between them).
    let first = clean(100, 0, 1000);
    let cut = record(100, 201_000, 0);
    let after = clean(50, 0, 5000);
    let mut log = join(&first);
    log.extend_from_slice(&cut[..cut.len() / 2]);
    log.extend_from_slice(&join(&after));
    let r = read(&log);
    assert_eq!(r.analyzer.segments.len(), 2, "{:?}", r.analyzer.damage.lines());
    assert_eq!(r.records.len(), 150, "{:?}", r.analyzer.damage.lines());
    assert_eq!(r.records.iter().filter(|x| x.segment == 1).count(), 50);
    assert_eq!(lines_of(&r, DamageKind::Reboot), vec![102]);
    assert_eq!(lines_of(&r, DamageKind::BadChecksum), vec![102]);
    assert_eq!(r.analyzer.damage.total_damage(), 1, "the cut line alone: {:?}", r.analyzer.damage.lines());
    // A header that is damaged too is not taken: its CRC decides.
    let mut bad = join(&first);
    bad.extend_from_slice(&cut[..cut.len() / 2]);
    let mut h = after[0].clone();
    h[20] ^= 0x01;
    bad.extend_from_slice(&h);
    let r = read(&bad);
    assert_eq!(r.analyzer.segments.len(), 1);
}
