//! The firmware's encoder (controllers::telemetry) and the parser agree on
//! every field, at the extremes and for random values; damaged lines are
//! refused with the right error.

use controllers::telemetry::{EventLine, Header, Record, crc8, encode_event, encode_header, encode_record};
use controllers::{Event, KillReason, Mode};
use proptest::prelude::*;
use replay::{Line, LineError, parse_line};

const MODES: [Mode; 9] = [
    Mode::Homing, Mode::BackingOff, Mode::Centring, Mode::WaitingStill, Mode::WaitingLift, Mode::Running,
    Mode::Killed(KillReason::LimitSwitch), Mode::Killed(KillReason::TrackEnd), Mode::Killed(KillReason::Angle),
];
const LIVE: [Mode; 6] = [Mode::Homing, Mode::BackingOff, Mode::Centring, Mode::WaitingStill, Mode::WaitingLift, Mode::Running];
const REASONS: [KillReason; 3] = [KillReason::LimitSwitch, KillReason::TrackEnd, KillReason::Angle];

fn encode(r: &Record) -> Vec<u8> {
    let mut buf = [0u8; 128];
    let n = encode_record(r, &mut buf).unwrap();
    buf[..n].to_vec()
}

fn round_trip(r: Record) {
    let line = encode(&r);
    assert_eq!(parse_line(&line), Ok(Line::Record(r)), "{}", String::from_utf8_lossy(&line));
}

fn base() -> Record {
    Record {
        seq: 7, t_us: 14_000, mode: Mode::Running, cart_counts: 12, pendulum_counts: -3, duty: -42,
        limit_switch: false, dropped: 0, step_cycles: 2100,
    }
}

#[test]
fn extremes_round_trip() {
    for mode in MODES {
        round_trip(Record { mode, ..base() });
    }
    for counts in [i32::MIN, i32::MIN + 1, -1, 0, 1, i32::MAX] {
        round_trip(Record { cart_counts: counts, pendulum_counts: counts.wrapping_neg(), ..base() });
    }
    for duty in [i16::MIN, -255, -100, -1, 0, 1, 100, 255, i16::MAX] {
        round_trip(Record { duty, ..base() });
    }
    for t in [0, 1, u32::MAX - 1999, u32::MAX] {
        round_trip(Record { t_us: t, seq: t, dropped: t, ..base() });
    }
    round_trip(Record { limit_switch: true, step_cycles: u16::MAX, ..base() });
    round_trip(Record { step_cycles: 0, ..base() });
}

#[test]
fn time_wraps_like_micros() {
    // Two records across the u32 wrap of micros(): the wrapping difference
    // is one period.
    let a = Record { t_us: u32::MAX - 999, ..base() };
    let b = Record { t_us: a.t_us.wrapping_add(2000), seq: a.seq + 1, ..base() };
    let pa = match parse_line(&encode(&a)).unwrap() { Line::Record(r) => r, l => panic!("{l:?}") };
    let pb = match parse_line(&encode(&b)).unwrap() { Line::Record(r) => r, l => panic!("{l:?}") };
    assert_eq!(pb.t_us, 1000);
    assert_eq!(pb.t_us.wrapping_sub(pa.t_us), 2000);
}

#[test]
fn every_event_round_trips() {
    let mut buf = [0u8; 80];
    for from in LIVE {
        for to in LIVE {
            let e = EventLine { seq: u32::MAX, t_us: 0, event: Event::Transition { from, to } };
            let n = encode_event(&e, &mut buf).unwrap();
            assert_eq!(parse_line(&buf[..n]), Ok(Line::Event(e)));
        }
        for reason in REASONS {
            let e = EventLine { seq: 1, t_us: u32::MAX, event: Event::Killed { from, reason } };
            let n = encode_event(&e, &mut buf).unwrap();
            assert_eq!(parse_line(&buf[..n]), Ok(Line::Event(e)));
        }
    }
}

#[test]
fn the_header_round_trips() {
    let mut buf = [0u8; 300];
    let h = Header {
        firmware: "firmware-avr/0.1.0", rig_id: "seed", rig_fingerprint: "4f7db08e4ac81fde",
        gains_hash: controllers::firmware::GainsHash(0xdead_beef), period_us: 2000, latency_us: 500, baud: 1_000_000, start_mode: Mode::Running, swing_up: false, reset_flags: 5,
    };
    let n = encode_header(&h, &mut buf).unwrap();
    let Ok(Line::Header(p)) = parse_line(&buf[..n]) else { panic!("{}", String::from_utf8_lossy(&buf[..n])) };
    assert_eq!(p.protocol, 1);
    assert_eq!(p.firmware, h.firmware);
    assert_eq!(p.rig_id, h.rig_id);
    assert_eq!(p.rig_fingerprint, h.rig_fingerprint);
    assert_eq!(p.gains_hash, h.gains_hash);
    assert_eq!(p.period_us, h.period_us);
    assert_eq!(p.baud, h.baud);
    assert_eq!(p.latency_us, h.latency_us);
    assert_eq!(p.start_mode, h.start_mode);
    assert_eq!(p.reset_flags, h.reset_flags);
    assert_eq!(p.fields.len(), 9);
    assert_eq!(p.fields[0], "seq");
    assert!(p.extra.is_empty());
}

/// A line with a correct CRC over whatever body we give it.
fn with_crc(body: &str) -> Vec<u8> {
    format!("{body}*{:02X}\n", crc8(body.as_bytes())).into_bytes()
}

#[test]
fn damage_is_refused_with_a_reason() {
    let good = encode(&base());
    // Every single-bit flip in the line is caught (CRC or a field check).
    for i in 0..good.len() - 1 {
        for bit in 0..8 {
            let mut bad = good.clone();
            bad[i] ^= 1 << bit;
            assert!(parse_line(&bad).is_err(), "flip byte {i} bit {bit}: {}", String::from_utf8_lossy(&bad));
        }
    }
    // A truncated line has no checksum.
    assert_eq!(parse_line(&good[..10]), Err(LineError::MissingChecksum));
    assert_eq!(parse_line(b"\n"), Err(LineError::Empty));
    assert_eq!(parse_line(b"D,1*4"), Err(LineError::MalformedChecksum));
    assert_eq!(parse_line(b"D,1*4a"), Err(LineError::MalformedChecksum));
    assert!(matches!(parse_line(b"D,1,2*00"), Err(LineError::BadChecksum { stated: 0, .. })));
    assert!(matches!(parse_line(b"D,1\x01*00"), Err(LineError::BadByte { offset: 3, byte: 1 })));
    // Well-checksummed but malformed.
    assert_eq!(parse_line(&with_crc("X,1")), Err(LineError::UnknownTag("X".into())));
    assert_eq!(parse_line(&with_crc("D,1,2")), Err(LineError::FieldCount { tag: 'D', expected: 10, found: 3 }));
    let field = |body: &str| match parse_line(&with_crc(body)) {
        Err(LineError::Field { field, .. }) => field,
        other => panic!("{body}: {other:?}"),
    };
    assert_eq!(field("D,01,0,H,0,0,0,0,0,0"), "seq");
    assert_eq!(field("D,1,A,H,0,0,0,0,0,0"), "t_us");
    assert_eq!(field("D,1,0,Z,0,0,0,0,0,0"), "mode");
    assert_eq!(field("D,1,0,H,-0,0,0,0,0,0"), "cart_counts");
    assert_eq!(field("D,1,0,H,0,-80000001,0,0,0,0"), "pendulum_counts");
    assert_eq!(field("D,1,0,H,0,80000000,0,0,0,0"), "pendulum_counts");
    assert_eq!(field("D,1,0,H,0,0,8000,0,0,0"), "duty_pwm");
    assert_eq!(field("D,1,0,H,0,0,0,2,0,0"), "limit");
    assert_eq!(field("D,1,0,H,0,0,0,0,100000000,0"), "dropped_lines");
    assert_eq!(field("D,1,0,H,0,0,0,0,0,10000"), "step_cycles");
    assert_eq!(field("E,1,0,T,homing,flying"), "to");
    assert_eq!(field("E,1,0,K,running,boredom"), "reason");
    assert_eq!(field("E,1,0,Q,running,angle"), "kind");
    assert_eq!(parse_line(&with_crc("H,proto=2")), Err(LineError::UnsupportedProtocol(2)));
    assert_eq!(parse_line(&with_crc("H,proto=1")), Err(LineError::MissingKey("fw")));
    assert!(matches!(parse_line(&with_crc("H,proto=1,proto=1")), Err(LineError::HeaderEntry { .. })));
    // The parser accepts CRLF as well as LF.
    let mut crlf = good.clone();
    crlf.pop();
    crlf.extend_from_slice(b"\r\n");
    assert_eq!(parse_line(&crlf), Ok(Line::Record(base())));
}

fn any_mode() -> impl Strategy<Value = Mode> {
    (0..MODES.len()).prop_map(|i| MODES[i])
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4000))]

    #[test]
    fn random_records_round_trip(
        seq in any::<u32>(), t_us in any::<u32>(), mode in any_mode(), cart in any::<i32>(), pend in any::<i32>(),
        duty in any::<i16>(), limit in any::<bool>(), dropped in any::<u32>(), cycles in any::<u16>(),
    ) {
        let r = Record { seq, t_us, mode, cart_counts: cart, pendulum_counts: pend, duty, limit_switch: limit, dropped, step_cycles: cycles };
        let line = encode(&r);
        prop_assert!(line.len() <= controllers::telemetry::MAX_RECORD_LEN);
        prop_assert_eq!(parse_line(&line), Ok(Line::Record(r)));
    }

    #[test]
    fn random_events_round_trip(seq in any::<u32>(), t_us in any::<u32>(), from in 0..6usize, to in 0..6usize, reason in 0..3usize, kill in any::<bool>()) {
        let event = if kill { Event::Killed { from: LIVE[from], reason: REASONS[reason] } } else { Event::Transition { from: LIVE[from], to: LIVE[to] } };
        let e = EventLine { seq, t_us, event };
        let mut buf = [0u8; 80];
        let n = encode_event(&e, &mut buf).unwrap();
        prop_assert_eq!(parse_line(&buf[..n]), Ok(Line::Event(e)));
    }

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..120)) {
        let _ = parse_line(&bytes);
    }
}
