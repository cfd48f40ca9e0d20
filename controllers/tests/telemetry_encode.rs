//! The telemetry encoder on its own: exact bytes, the CRC, the longest
//! lines, and a too-small buffer. The parser side is in replay/tests.

use controllers::telemetry::{
    self, EventLine, Header, MAX_EVENT_LEN, MAX_RECORD_LEN, Record, crc8, encode_event, encode_header, encode_record,
};
use controllers::firmware::GainsHash;
use controllers::{Event, KillReason, Mode};

fn record() -> Record {
    Record {
        seq: 0x1f4,
        t_us: 0x3e8,
        mode: Mode::Homing,
        cart_counts: 0,
        pendulum_counts: -26,
        duty: 10,
        limit_switch: false,
        dropped: 0,
        step_cycles: 0x7b2,
    }
}

fn text(buf: &[u8], len: usize) -> &str {
    core::str::from_utf8(&buf[..len]).unwrap()
}

#[test]
fn crc8_is_crc8_smbus() {
    // The catalogue check value of CRC-8/SMBUS (poly 0x07, init 0, no reflection).
    assert_eq!(crc8(b"123456789"), 0xf4);
    assert_eq!(crc8(b""), 0);
}

#[test]
fn a_record_is_lower_case_hex_with_a_crc() {
    let mut buf = [0u8; 80];
    let n = encode_record(&record(), &mut buf).unwrap();
    let line = text(&buf, n);
    let body = "D,1f4,3e8,H,0,-1a,a,0,0,7b2";
    assert_eq!(line, format!("{body}*{:02X}\n", crc8(body.as_bytes())));
}

#[test]
fn events_name_modes_and_reasons() {
    let mut buf = [0u8; 80];
    let e = EventLine { seq: 2, t_us: 0xffff_ffff, event: Event::Transition { from: Mode::WaitingStill, to: Mode::WaitingLift } };
    let n = encode_event(&e, &mut buf).unwrap();
    assert!(text(&buf, n).starts_with("E,2,ffffffff,T,waiting_still,waiting_lift*"), "{}", text(&buf, n));
    let k = EventLine { seq: 3, t_us: 0, event: Event::Killed { from: Mode::Running, reason: KillReason::TrackEnd } };
    let n = encode_event(&k, &mut buf).unwrap();
    assert!(text(&buf, n).starts_with("E,3,0,K,running,track_end*"), "{}", text(&buf, n));
}

#[test]
fn the_longest_lines_fit_the_published_maxima() {
    let mut buf = [0u8; 128];
    let widest = Record {
        seq: u32::MAX,
        t_us: u32::MAX,
        mode: Mode::Killed(KillReason::LimitSwitch),
        cart_counts: i32::MIN,
        pendulum_counts: i32::MIN,
        duty: i16::MIN,
        limit_switch: true,
        dropped: u32::MAX,
        step_cycles: u16::MAX,
    };
    assert_eq!(encode_record(&widest, &mut buf), Some(MAX_RECORD_LEN));
    assert_eq!(
        text(&buf, MAX_RECORD_LEN).split('*').next().unwrap(),
        "D,ffffffff,ffffffff,l,-80000000,-80000000,-8000,1,ffffffff,ffff"
    );
    let modes = [Mode::Homing, Mode::BackingOff, Mode::Centring, Mode::WaitingStill, Mode::WaitingLift, Mode::Running];
    let mut longest = 0;
    for from in modes {
        for to in modes {
            let e = EventLine { seq: u32::MAX, t_us: u32::MAX, event: Event::Transition { from, to } };
            longest = longest.max(encode_event(&e, &mut buf).unwrap());
        }
        for reason in [KillReason::LimitSwitch, KillReason::TrackEnd, KillReason::Angle] {
            let e = EventLine { seq: u32::MAX, t_us: u32::MAX, event: Event::Killed { from, reason } };
            longest = longest.max(encode_event(&e, &mut buf).unwrap());
        }
    }
    assert_eq!(longest, MAX_EVENT_LEN);
}

#[test]
fn a_buffer_one_byte_short_gives_none() {
    let mut buf = [0u8; 128];
    let n = encode_record(&record(), &mut buf).unwrap();
    for short in 0..n {
        assert_eq!(encode_record(&record(), &mut buf[..short]), None, "{short}");
    }
    assert_eq!(encode_record(&record(), &mut buf[..n]), Some(n));
}

#[test]
fn the_header_carries_every_key_in_decimal() {
    let mut buf = [0u8; 300];
    let h = Header {
        firmware: "firmware-avr/0.1.0",
        rig_id: "seed",
        rig_fingerprint: "4f7db08e4ac81fde",
        gains_hash: GainsHash(0x0012_abcd),
        period_us: 2000,
        latency_us: 1000,
        baud: 1_000_000,
        start_mode: Mode::Homing,
        swing_up: false,
        reset_flags: 1,
    };
    let n = encode_header(&h, &mut buf).unwrap();
    let body = "H,proto=1,fw=firmware-avr/0.1.0,rig=seed,rig_fp=4f7db08e4ac81fde,gains=0012abcd,period_us=2000,latency_us=1000,baud=1000000,start=homing,reset=1,radix=16,fields=seq;t_us;mode;cart_counts;pendulum_counts;duty_pwm;limit;dropped_lines;step_cycles";
    assert_eq!(text(&buf, n), format!("{body}*{:02X}\n", crc8(body.as_bytes())));
    assert_eq!(telemetry::RECORD_FIELDS.split(';').count(), 9);
    // Streamed byte by byte (the firmware's way, no buffer): the same line.
    struct Bytes(Vec<u8>);
    impl telemetry::ByteSink for Bytes {
        fn put(&mut self, byte: u8) {
            self.0.push(byte);
        }
    }
    let mut streamed = Bytes(Vec::new());
    assert_eq!(telemetry::stream_header(&h, &mut streamed), n);
    assert_eq!(streamed.0, buf[..n]);
    // One byte short: refused, and nothing written past the buffer.
    let mut short = vec![0u8; n - 1];
    assert_eq!(encode_header(&h, &mut short), None);
}

#[test]
fn the_gains_hash_is_fnv1a_of_the_f32_bytes() {
    // FNV-1a 32 of no bytes is the offset basis; one changed bit changes it.
    let k = [9.35777f32, 2.05238, -0.968795, -1.56884];
    let mut bytes = Vec::new();
    for g in k {
        bytes.extend_from_slice(&g.to_bits().to_le_bytes());
    }
    let mut h: u32 = 0x811c9dc5;
    for b in bytes {
        h = (h ^ b as u32).wrapping_mul(16777619);
    }
    assert_eq!(GainsHash::of(&k), GainsHash(h));
    assert_eq!(GainsHash::of(&k).to_string(), format!("{h:08x}"));
    let mut k2 = k;
    k2[3] = f32::from_bits(k2[3].to_bits() ^ 1);
    assert_ne!(GainsHash::of(&k2), GainsHash(h));
}

#[test]
fn mode_codes_round_trip() {
    let all = [
        Mode::Homing, Mode::BackingOff, Mode::Centring, Mode::WaitingStill, Mode::WaitingLift, Mode::Running,
        Mode::Killed(KillReason::LimitSwitch), Mode::Killed(KillReason::TrackEnd), Mode::Killed(KillReason::Angle),
    ];
    for m in all {
        assert_eq!(telemetry::mode_from_code(telemetry::mode_code(m)), Some(m));
    }
    for code in 0..=255u8 {
        if let Some(m) = telemetry::mode_from_code(code) {
            assert_eq!(telemetry::mode_code(m), code);
        }
    }
}

/// CRC-8/SMBUS by its definition, eight conditional shifts a byte: the
/// tests' own reference, independent of the crate's.
fn bitwise(bytes: &[u8]) -> u8 {
    let mut crc = 0u8;
    for &b in bytes {
        crc ^= b;
        for _ in 0..8 {
            crc = if crc & 0x80 != 0 { (crc << 1) ^ 0x07 } else { crc << 1 };
        }
    }
    crc
}

#[test]
fn the_crc_matches_the_bitwise_definition() {
    for b in 0..=255u8 {
        assert_eq!(crc8(&[b]), bitwise(&[b]));
        assert_eq!(crc8(&[b, 0x5a, b ^ 0xff]), bitwise(&[b, 0x5a, b ^ 0xff]));
    }
    let line = b"D,ffffffff,ffffffff,l,-80000000,-80000000,-8000,1,ffffffff,ffff";
    assert_eq!(crc8(line), bitwise(line));
}

#[test]
fn the_crc_update_is_the_bitwise_step_for_every_register_and_byte() {
    // The host's update (a linear map of crc ^ byte) against eight
    // conditional shifts, over all 65 536 pairs.
    // (From register 0 the one byte crc ^ byte leaves the same register.)
    for crc in 0..=255u8 {
        for byte in 0..=255u8 {
            let r = bitwise(&[crc ^ byte]);
            assert_eq!(telemetry::crc8_update(crc, byte), r, "crc {crc:#04x}, byte {byte:#04x}");
        }
    }
}

#[test]
fn the_firmware_s_crc_table_is_the_bitwise_step() {
    // The table the AVR reads from flash, built at compile time, entry by
    // entry against the test's own eight conditional shifts and the host's
    // linear form.
    let table = telemetry::crc_table::table();
    for x in 0..=255u8 {
        let r = bitwise(&[x]);
        assert_eq!(table[x as usize], r, "entry {x:#04x}");
        assert_eq!(telemetry::crc_table::register_after(x), r, "the linear form at {x:#04x}");
    }
    // CRC-8/SMBUS's published check value: "123456789" → 0xF4.
    assert_eq!(telemetry::crc8(b"123456789"), 0xf4);
}

/// The record line as docs/serial-log.md defines it, written with the
/// standard formatter: the reference the firmware's encoder is held to.
fn reference_line(r: &Record) -> String {
    let signed = |v: i32| if v < 0 { format!("-{:x}", v.unsigned_abs()) } else { format!("{v:x}") };
    let body = format!(
        "D,{:x},{:x},{},{},{},{},{},{:x},{:x}",
        r.seq,
        r.t_us,
        telemetry::mode_code(r.mode) as char,
        signed(r.cart_counts),
        signed(r.pendulum_counts),
        signed(r.duty as i32),
        if r.limit_switch { 1 } else { 0 },
        r.dropped,
        r.step_cycles
    );
    format!("{body}*{:02X}\n", crc8(body.as_bytes()))
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(4096))]
    #[test]
    fn every_record_encodes_as_the_reference(
        seq in proptest::prelude::any::<u32>(), t_us in proptest::prelude::any::<u32>(), mode in 0usize..10,
        cart in proptest::prelude::any::<i32>(), pend in -70_000i32..70_000, duty in proptest::prelude::any::<i16>(),
        limit in proptest::prelude::any::<bool>(), dropped in proptest::prelude::any::<u32>(), cycles in proptest::prelude::any::<u16>(),
        small in 0u8..4,
    ) {
        const MODES: [Mode; 10] = [
            Mode::Homing, Mode::BackingOff, Mode::Centring, Mode::WaitingStill, Mode::WaitingLift, Mode::SwingingUp, Mode::Running,
            Mode::Killed(KillReason::LimitSwitch), Mode::Killed(KillReason::TrackEnd), Mode::Killed(KillReason::Angle),
        ];
        // Small values too (the leading-zero logic), not only wide ones.
        let shrink = |v: u32| if small > 0 { v >> (8 * small) } else { v };
        let r = Record {
            seq: shrink(seq), t_us: shrink(t_us), mode: MODES[mode], cart_counts: (cart >> (8 * small as u32)), pendulum_counts: pend,
            duty, limit_switch: limit, dropped: shrink(dropped), step_cycles: cycles >> (4 * small as u32),
        };
        let want = reference_line(&r);
        let mut buf = [0u8; MAX_RECORD_LEN];
        let n = encode_record(&r, &mut buf).unwrap();
        proptest::prop_assert_eq!(text(&buf, n), want.as_str());
        // A buffer of exactly the line's length is enough; one byte less is not.
        let mut exact = vec![0u8; n];
        proptest::prop_assert_eq!(encode_record(&r, &mut exact), Some(n));
        proptest::prop_assert_eq!(encode_record(&r, &mut exact[..n - 1]), None);
    }
}
