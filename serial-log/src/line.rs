//! One line of the telemetry serial log → a typed header, record or event.
//!
//! The inverse of `controllers::telemetry` (format: `docs/serial-log.md`).
//! The parser is strict: it accepts exactly what the encoder writes (canonical
//! lower-case hex, no leading zeros, no `-0`), so a damaged line that still
//! happens to pass the CRC is most likely refused on its fields. It looks at
//! one line at a time and keeps no state, so a streaming reader or a damage
//! count can be built on top of [`parse_line`].

use core::fmt;

use controllers::telemetry::{
    self, EVENT_KILLED, EVENT_TRANSITION, EventLine, PROTOCOL_VERSION, Record, TAG_EVENT, TAG_HEADER, TAG_RECORD,
};
use controllers::firmware::GainsHash;
use controllers::{Event, Mode};

/// Longest line the parser looks at (the header is the longest, ≈ 230 bytes).
pub const MAX_LINE_LEN: usize = 512;

/// The header line, owned.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct HeaderLine {
    /// `proto=`: the line format's version.
    pub protocol: u32,
    /// `fw=`: firmware name/version.
    pub firmware: String,
    /// `rig=`: the rig id.
    pub rig_id: String,
    /// `rig_fp=`: the rig model's fingerprint.
    pub rig_fingerprint: String,
    /// `gains=`: the hash of the flashed K (`controllers::firmware::GainsHash`).
    pub gains_hash: GainsHash,
    /// `period_us=`: the control period.
    pub period_us: u32,
    /// `latency_us=`: from the input sample to the new duty on the pin.
    pub latency_us: u32,
    /// `baud=`: the UART baud rate.
    pub baud: u32,
    /// `start=`: the mode after reset.
    pub start_mode: Mode,
    /// `lift=swing_up`: the firmware swings the pendulum up after the
    /// start-up sequence (absent or `lift=hand`: a hand lifts it).
    pub swing_up: bool,
    /// `reset=`: MCUSR at start-up (bit 0 power-on, 1 external, 2 brown-out,
    /// 3 watchdog).
    pub reset_flags: u8,
    /// `fields=`: the record's field names, in order.
    pub fields: Vec<String>,
    /// Keys this parser does not know, in order (later protocol additions).
    pub extra: Vec<(String, String)>,
}

/// What one line holds.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Line {
    Header(HeaderLine),
    Record(Record),
    Event(EventLine),
}

/// Why a line was refused.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LineError {
    /// Nothing but the line end.
    Empty,
    /// Longer than [`MAX_LINE_LEN`].
    TooLong { len: usize },
    /// A byte that is not printable ASCII (before the line end).
    BadByte { offset: usize, byte: u8 },
    /// No `*` before the line end.
    MissingChecksum,
    /// `*` not followed by exactly two upper-case hex digits.
    MalformedChecksum,
    /// The CRC-8 of the line does not match its `*XX`.
    BadChecksum { stated: u8, computed: u8 },
    /// The first field is not `H`, `D` or `E`.
    UnknownTag(String),
    /// Wrong number of comma-separated fields for the tag.
    FieldCount { tag: char, expected: usize, found: usize },
    /// A field that does not parse as what it must be.
    Field { field: &'static str, value: String, expected: &'static str },
    /// A header entry without `=`, or a key given twice.
    HeaderEntry { entry: String, problem: &'static str },
    /// A required header key is absent.
    MissingKey(&'static str),
    /// A header for a line format this parser does not read.
    UnsupportedProtocol(u32),
}

impl fmt::Display for LineError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Empty => write!(f, "empty line"),
            Self::TooLong { len } => write!(f, "line of {len} bytes: expected at most {MAX_LINE_LEN}"),
            Self::BadByte { offset, byte } => {
                write!(f, "byte 0x{byte:02x} at offset {offset}: expected printable ASCII")
            }
            Self::MissingChecksum => write!(f, "no '*XX' checksum at the end of the line"),
            Self::MalformedChecksum => write!(f, "checksum: expected '*' and two upper-case hex digits at the end"),
            Self::BadChecksum { stated, computed } => {
                write!(f, "checksum mismatch: the line says {stated:02X}, its bytes give {computed:02X}")
            }
            Self::UnknownTag(tag) => write!(f, "unknown line tag '{tag}': expected H, D or E"),
            Self::FieldCount { tag, expected, found } => {
                write!(f, "'{tag}' line with {found} fields: expected {expected}")
            }
            Self::Field { field, value, expected } => write!(f, "field {field} = '{value}': expected {expected}"),
            Self::HeaderEntry { entry, problem } => write!(f, "header entry '{entry}': {problem}"),
            Self::MissingKey(key) => write!(f, "header without the required key '{key}'"),
            Self::UnsupportedProtocol(p) => {
                write!(f, "header for protocol {p}: this parser reads protocol {PROTOCOL_VERSION}")
            }
        }
    }
}

impl std::error::Error for LineError {}

/// Parses one line, with or without its `\n` (or `\r\n`).
pub fn parse_line(line: &[u8]) -> Result<Line, LineError> {
    let body = checked_body(line)?;
    let text = core::str::from_utf8(body).map_err(|_| LineError::BadByte { offset: 0, byte: 0 })?;
    let mut fields = text.split(',');
    let tag = fields.next().unwrap_or("");
    match tag.as_bytes() {
        [TAG_RECORD] => parse_record(text).map(Line::Record),
        [TAG_EVENT] => parse_event(text).map(Line::Event),
        [TAG_HEADER] => parse_header(text).map(Line::Header),
        _ => Err(LineError::UnknownTag(tag.to_string())),
    }
}

/// Strips the line end, checks the bytes and the CRC; returns what the CRC
/// covers.
fn checked_body(line: &[u8]) -> Result<&[u8], LineError> {
    let line = line.strip_suffix(b"\n").unwrap_or(line);
    let line = line.strip_suffix(b"\r").unwrap_or(line);
    if line.is_empty() {
        return Err(LineError::Empty);
    }
    if line.len() > MAX_LINE_LEN {
        return Err(LineError::TooLong { len: line.len() });
    }
    if let Some((offset, &byte)) = line.iter().enumerate().find(|(_, b)| !(0x20..0x7f).contains(*b)) {
        return Err(LineError::BadByte { offset, byte });
    }
    let star = line.iter().rposition(|&b| b == b'*').ok_or(LineError::MissingChecksum)?;
    let (body, tail) = line.split_at(star);
    let stated = match tail {
        [b'*', hi, lo] => match (upper_hex_digit(*hi), upper_hex_digit(*lo)) {
            (Some(hi), Some(lo)) => hi << 4 | lo,
            _ => return Err(LineError::MalformedChecksum),
        },
        _ => return Err(LineError::MalformedChecksum),
    };
    let computed = telemetry::crc8(body);
    if computed != stated {
        return Err(LineError::BadChecksum { stated, computed });
    }
    Ok(body)
}

fn upper_hex_digit(b: u8) -> Option<u8> {
    match b {
        b'0'..=b'9' => Some(b - b'0'),
        b'A'..=b'F' => Some(b - b'A' + 10),
        _ => None,
    }
}

fn field_error(field: &'static str, value: &str, expected: &'static str) -> LineError {
    LineError::Field { field, value: value.to_string(), expected }
}

/// Canonical lower-case hex, 1..=8 digits, no leading zero unless "0".
fn hex_u32(field: &'static str, s: &str) -> Result<u32, LineError> {
    let canonical = !s.is_empty()
        && s.len() <= 8
        && s.bytes().all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
        && (s == "0" || !s.starts_with('0'));
    if !canonical {
        return Err(field_error(field, s, "lower-case hex without leading zeros, at most 8 digits"));
    }
    u32::from_str_radix(s, 16).map_err(|_| field_error(field, s, "hex"))
}

/// Optional `-` then canonical hex; `-0` refused.
fn hex_i64(field: &'static str, s: &str) -> Result<i64, LineError> {
    match s.strip_prefix('-') {
        Some(magnitude) => {
            let m = hex_u32(field, magnitude)?;
            if m == 0 {
                return Err(field_error(field, s, "no '-0'"));
            }
            Ok(-(m as i64))
        }
        None => Ok(hex_u32(field, s)? as i64),
    }
}

fn hex_i32(field: &'static str, s: &str) -> Result<i32, LineError> {
    i32::try_from(hex_i64(field, s)?).map_err(|_| field_error(field, s, "a signed 32-bit value"))
}

fn split_exact<'a, const N: usize>(text: &'a str, tag: char) -> Result<[&'a str; N], LineError> {
    let mut out = [""; N];
    let mut found = 0;
    for (i, part) in text.split(',').enumerate() {
        if let Some(slot) = out.get_mut(i) {
            *slot = part;
        }
        found = i + 1;
    }
    if found != N {
        return Err(LineError::FieldCount { tag, expected: N, found });
    }
    Ok(out)
}

fn parse_record(text: &str) -> Result<Record, LineError> {
    let [_, seq, t_us, mode, cart, pend, duty, limit, dropped, cycles] = split_exact::<10>(text, 'D')?;
    let mode = match mode.as_bytes() {
        [code] => telemetry::mode_from_code(*code),
        _ => None,
    }
    .ok_or_else(|| field_error("mode", mode, "one of H B C S L R l t a"))?;
    let duty_wide = hex_i32("duty_pwm", duty)?;
    let duty = i16::try_from(duty_wide).map_err(|_| field_error("duty_pwm", duty, "a signed 16-bit duty"))?;
    let limit_switch = match limit {
        "0" => false,
        "1" => true,
        _ => return Err(field_error("limit", limit, "0 or 1")),
    };
    let step_cycles = u16::try_from(hex_u32("step_cycles", cycles)?)
        .map_err(|_| field_error("step_cycles", cycles, "at most ffff"))?;
    Ok(Record {
        seq: hex_u32("seq", seq)?,
        t_us: hex_u32("t_us", t_us)?,
        mode,
        cart_counts: hex_i32("cart_counts", cart)?,
        pendulum_counts: hex_i32("pendulum_counts", pend)?,
        duty,
        limit_switch,
        dropped: hex_u32("dropped_lines", dropped)?,
        step_cycles,
    })
}

fn parse_event(text: &str) -> Result<EventLine, LineError> {
    let [_, seq, t_us, kind, from, what] = split_exact::<6>(text, 'E')?;
    let seq = hex_u32("seq", seq)?;
    let t_us = hex_u32("t_us", t_us)?;
    let from_mode = telemetry::mode_from_name(from.as_bytes())
        .ok_or_else(|| field_error("from", from, "a mode name (homing, backing_off, ...)"))?;
    let event = match kind.as_bytes() {
        [EVENT_TRANSITION] => Event::Transition {
            from: from_mode,
            to: telemetry::mode_from_name(what.as_bytes())
                .ok_or_else(|| field_error("to", what, "a mode name (homing, backing_off, ...)"))?,
        },
        [EVENT_KILLED] => Event::Killed {
            from: from_mode,
            reason: telemetry::kill_reason_from_name(what.as_bytes())
                .ok_or_else(|| field_error("reason", what, "limit_switch, track_end or angle"))?,
        },
        _ => return Err(field_error("kind", kind, "T (transition) or K (killed)")),
    };
    Ok(EventLine { seq, t_us, event })
}

fn dec_u32(field: &'static str, s: &str) -> Result<u32, LineError> {
    let canonical = !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit()) && (s == "0" || !s.starts_with('0'));
    if !canonical {
        return Err(field_error(field, s, "a decimal number without leading zeros"));
    }
    s.parse().map_err(|_| field_error(field, s, "a decimal number below 2^32"))
}

fn parse_header(text: &str) -> Result<HeaderLine, LineError> {
    let mut entries: Vec<(&str, &str)> = Vec::new();
    for entry in text.split(',').skip(1) {
        let (key, value) = entry
            .split_once('=')
            .ok_or_else(|| LineError::HeaderEntry { entry: entry.to_string(), problem: "expected key=value" })?;
        if key.is_empty() {
            return Err(LineError::HeaderEntry { entry: entry.to_string(), problem: "empty key" });
        }
        if entries.iter().any(|(k, _)| *k == key) {
            return Err(LineError::HeaderEntry { entry: entry.to_string(), problem: "key given twice" });
        }
        entries.push((key, value));
    }
    let swing_up = match entries.iter().position(|(k, _)| *k == "lift") {
        None => false,
        Some(i) => match entries.remove(i).1 {
            "swing_up" => true,
            "hand" => false,
            other => return Err(field_error("lift", other, "swing_up or hand")),
        },
    };
    let mut take = |key: &'static str| -> Result<&str, LineError> {
        let i = entries.iter().position(|(k, _)| *k == key).ok_or(LineError::MissingKey(key))?;
        Ok(entries.remove(i).1)
    };

    let protocol = dec_u32("proto", take("proto")?)?;
    if protocol != PROTOCOL_VERSION {
        return Err(LineError::UnsupportedProtocol(protocol));
    }
    let firmware = take("fw")?.to_string();
    let rig_id = take("rig")?.to_string();
    let rig_fingerprint = take("rig_fp")?.to_string();
    let gains = take("gains")?;
    if gains.len() != 8 || !gains.bytes().all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b)) {
        return Err(field_error("gains", gains, "8 lower-case hex digits"));
    }
    let gains_hash = GainsHash(u32::from_str_radix(gains, 16).map_err(|_| field_error("gains", gains, "hex"))?);
    let period_us = dec_u32("period_us", take("period_us")?)?;
    let latency_us = dec_u32("latency_us", take("latency_us")?)?;
    let baud = dec_u32("baud", take("baud")?)?;
    let start = take("start")?;
    let start_mode = telemetry::mode_from_name(start.as_bytes())
        .ok_or_else(|| field_error("start", start, "a mode name (homing, running, ...)"))?;
    let reset = take("reset")?;
    let reset_flags =
        u8::try_from(dec_u32("reset", reset)?).map_err(|_| field_error("reset", reset, "a byte (0..=255)"))?;
    let radix = take("radix")?;
    if radix != "16" {
        return Err(field_error("radix", radix, "16"));
    }
    let fields_text = take("fields")?;
    let fields: Vec<String> = fields_text.split(';').map(str::to_string).collect();
    if fields_text != telemetry::RECORD_FIELDS {
        return Err(field_error("fields", fields_text, "the protocol's record fields"));
    }
    let extra = entries.into_iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
    Ok(HeaderLine {
        protocol,
        firmware,
        rig_id,
        rig_fingerprint,
        gains_hash,
        period_us,
        latency_us,
        baud,
        start_mode,
        swing_up,
        reset_flags,
        fields,
        extra,
    })
}
