//! The firmware's encoder against the parser, on values drawn by the
//! fuzzer: every record, event and header the firmware can send parses back
//! to exactly what was sent, fits the documented longest line, and survives
//! the streaming reader whole.

use controllers::firmware::GainsHash;
use controllers::telemetry::{
    EventLine, Header, MAX_EVENT_LEN, MAX_RECORD_LEN, Record, encode_event, encode_header, encode_record,
};
use controllers::{Event, KillReason, Mode};
use arbitrary::{Result, Unstructured};
use serial_log::stream::{Item, read_log};
use serial_log::{Line, parse_line};

const REASONS: [KillReason; 3] = [KillReason::LimitSwitch, KillReason::TrackEnd, KillReason::Angle];
const LIVE: [Mode; 7] =
    [Mode::Homing, Mode::BackingOff, Mode::Centring, Mode::WaitingStill, Mode::WaitingLift, Mode::SwingingUp, Mode::Running];

fn mode(u: &mut Unstructured) -> Result<Mode> {
    Ok(match u.int_in_range(0..=9u8)? {
        i @ 0..=6 => LIVE[usize::from(i)],
        i => Mode::Killed(REASONS[usize::from(i - 7)]),
    })
}

fn record(u: &mut Unstructured) -> Result<Record> {
    Ok(Record {
        seq: u.arbitrary()?,
        t_us: u.arbitrary()?,
        mode: mode(u)?,
        cart_counts: u.arbitrary()?,
        pendulum_counts: u.arbitrary()?,
        duty: u.arbitrary()?,
        limit_switch: u.arbitrary()?,
        dropped: u.arbitrary()?,
        step_cycles: u.arbitrary()?,
    })
}

fn event(u: &mut Unstructured) -> Result<EventLine> {
    let from = *u.choose(&LIVE)?;
    let event = if u.arbitrary()? {
        Event::Transition { from, to: *u.choose(&LIVE)? }
    } else {
        Event::Killed { from, reason: *u.choose(&REASONS)? }
    };
    Ok(EventLine { seq: u.arbitrary()?, t_us: u.arbitrary()?, event })
}

/// A header string the firmware could carry: printable ASCII without the
/// separators the format reserves (`encode_header`'s contract).
fn name(u: &mut Unstructured, buf: &mut String) -> Result<()> {
    buf.clear();
    let len = u.int_in_range(1..=24usize)?;
    for _ in 0..len {
        let c = u.int_in_range(0x21..=0x7eu8)?;
        buf.push(if matches!(c, b',' | b'*' | b'=' | b';') { '_' } else { char::from(c) });
    }
    Ok(())
}

/// Encodes a drawn header, checks it parses back, and returns its bytes.
fn check_header(u: &mut Unstructured) -> Result<Vec<u8>> {
    let (mut fw, mut rig, mut fp) = (String::new(), String::new(), String::new());
    name(u, &mut fw)?;
    name(u, &mut rig)?;
    name(u, &mut fp)?;
    let h = Header {
        firmware: &fw,
        rig_id: &rig,
        rig_fingerprint: &fp,
        gains_hash: GainsHash(u.arbitrary()?),
        period_us: u.arbitrary()?,
        latency_us: u.arbitrary()?,
        baud: u.arbitrary()?,
        start_mode: *u.choose(&LIVE)?,
        swing_up: u.arbitrary()?,
        reset_flags: u.arbitrary()?,
    };
    let mut buf = [0u8; 400];
    let n = encode_header(&h, &mut buf).expect("a header of short strings fits 400 bytes");
    let Ok(Line::Header(p)) = parse_line(&buf[..n]) else {
        panic!("the header does not parse: {}", String::from_utf8_lossy(&buf[..n]));
    };
    assert_eq!((p.firmware.as_str(), p.rig_id.as_str(), p.rig_fingerprint.as_str()), (h.firmware, h.rig_id, h.rig_fingerprint));
    assert_eq!((p.gains_hash, p.period_us, p.latency_us, p.baud), (h.gains_hash, h.period_us, h.latency_us, h.baud));
    assert_eq!((p.start_mode, p.swing_up, p.reset_flags), (h.start_mode, h.swing_up, h.reset_flags));
    Ok(buf[..n].to_vec())
}

fn run(u: &mut Unstructured) -> Result<()> {
    let mut stream = check_header(u)?;
    let mut sent: Vec<Record> = Vec::new();
    let mut buf = [0u8; 128];
    for _ in 0..u.int_in_range(1..=16u8)? {
        if u.ratio(1, 5)? {
            let e = event(u)?;
            let n = encode_event(&e, &mut buf).expect("an event fits 128 bytes");
            assert!(n <= MAX_EVENT_LEN, "event of {n} bytes > MAX_EVENT_LEN");
            assert_eq!(parse_line(&buf[..n]), Ok(Line::Event(e)));
            stream.extend_from_slice(&buf[..n]);
        } else {
            let mut r = record(u)?;
            // The sequence and the time move on (gaps and jumps allowed): a
            // step back in seq, or a record at the previous one's instant
            // (a damaged line whose CRC held), is skipped by the reader, by
            // design (serial-log's stream.rs).
            if let Some(p) = sent.last() {
                r.seq = p.seq.wrapping_add(1 + u32::from(u.arbitrary::<u8>()?));
                r.t_us = p.t_us.wrapping_add(1 + u32::from(u.arbitrary::<u16>()?));
            }
            let n = encode_record(&r, &mut buf).expect("a record fits 128 bytes");
            assert!(n <= MAX_RECORD_LEN, "record of {n} bytes > MAX_RECORD_LEN");
            assert_eq!(parse_line(&buf[..n]), Ok(Line::Record(r)));
            // One byte short of the line must be refused, not truncated.
            assert_eq!(encode_record(&r, &mut buf[..n - 1]), None);
            stream.extend_from_slice(&buf[..n]);
            sent.push(r);
        }
    }
    // The reader hands out every record, whatever its damage counts say.
    let mut got = Vec::new();
    read_log(stream.as_slice(), 4, |item| {
        if let Item::Record(r) = item {
            got.push(r.record);
        }
    })
    .expect("reading from memory cannot fail");
    assert_eq!(got, sent, "the stream reader lost or changed records");
    Ok(())
}

/// The target's property on one input.
pub fn telemetry_roundtrip(data: &[u8]) {
    let _ = run(&mut Unstructured::new(data));
}
