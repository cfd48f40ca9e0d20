//! The telemetry serial log: the line encoder the firmware runs.
//!
//! `no_std`, no allocation: every encoder writes one complete line into a
//! caller's byte buffer and returns its length, or `None` when the buffer is
//! too small (nothing useful is left in it then). The format is specified in
//! `docs/serial-log.md`; the parser is `replay::parse_line`. In short:
//!
//! ```text
//! H,proto=1,fw=firmware-avr/0.1.0,rig=seed,...,fields=seq;t_us;...*3A
//! D,1f4,3e8,H,0,0,a,0,0,0,7b2*C1
//! E,1f5,3ea,T,homing,backing_off*5D
//! ```
//!
//! Every line is ASCII, ends in `\n` and carries `*XX`: the CRC-8 (polynomial
//! 0x07, initial value 0, no reflection) of every byte before the `*`, as two
//! upper-case hex digits. Numbers in records and events are lower-case hex
//! without leading zeros (an 8-bit CPU formats hex with shifts; decimal would
//! need 32-bit divisions), signed ones with a leading `-`. Header numbers are
//! decimal: the header is written once.

pub mod crc_table;
mod record_line;

use crate::firmware::GainsHash;
use crate::in_flash;
use crate::progmem::{self, FlashBytes};
use crate::supervisor::{Event, KillReason, Mode};

/// Version of the line format; the header's `proto=` key.
pub const PROTOCOL_VERSION: u32 = 1;

/// The record's fields, in order, with their units in the names; the
/// header's `fields=` key.
pub const RECORD_FIELDS: &str =
    "seq;t_us;mode;cart_counts;pendulum_counts;duty_pwm;limit;dropped_lines;step_cycles";

/// Longest possible data record, `\n` included (every field at its widest).
pub const MAX_RECORD_LEN: usize = 67;
/// Longest possible event line, `\n` included.
pub const MAX_EVENT_LEN: usize = 53;

/// Tag bytes: the first byte of every line.
pub const TAG_HEADER: u8 = b'H';
pub const TAG_RECORD: u8 = b'D';
pub const TAG_EVENT: u8 = b'E';
/// Event kinds (the event line's fourth field).
pub const EVENT_TRANSITION: u8 = b'T';
pub const EVENT_KILLED: u8 = b'K';

/// One data record: what the firmware saw and did in one control cycle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Record {
    /// Control-cycle counter since reset; counts every cycle, sent or not.
    pub seq: u32,
    /// The sample's time stamp in µs, the `now_us` its step was given (wraps
    /// after 71.6 min).
    pub t_us: u32,
    /// The supervisor's mode after the step.
    pub mode: Mode,
    /// Cart encoder counter (x2 decoding) as sampled.
    pub cart_counts: i32,
    /// Pendulum encoder counter (x2 decoding) as sampled.
    pub pendulum_counts: i32,
    /// Signed duty written to the PWM, counts of 255; + drives toward +x.
    pub duty: i16,
    /// The limit switch as sampled (true: pressed).
    pub limit_switch: bool,
    /// Lines (records and events) not sent since reset because the
    /// transmit buffer was full; wraps.
    pub dropped: u32,
    /// CPU cycles from the sample to the PWM write (inputs, estimator,
    /// supervisor, LQR, force → duty), interrupts included.
    pub step_cycles: u16,
}

/// An event line: a transition or a kill, stamped like the record of the
/// same control cycle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EventLine {
    pub seq: u32,
    pub t_us: u32,
    pub event: Event,
}

/// The header line's contents.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Header<'a> {
    /// Firmware name and version, e.g. `firmware-avr/0.1.0`.
    pub firmware: &'a str,
    /// The rig id from rig.toml.
    pub rig_id: &'a str,
    /// The rig model's fingerprint (`model::Rig::fingerprint`).
    pub rig_fingerprint: &'a str,
    /// The hash of the K that was flashed.
    pub gains_hash: GainsHash,
    /// The control period in µs.
    pub period_us: u32,
    /// From the input sample to the instant the new duty reaches the motor
    /// pin, in µs (the firmware's fixed sample-to-PWM delay).
    pub latency_us: u32,
    /// The UART baud rate.
    pub baud: u32,
    /// The first mode after reset (`homing`, or `running` in a bench build).
    pub start_mode: Mode,
    /// The firmware swings the pendulum up after the start-up sequence
    /// (written `lift=swing_up`; absent: the lift is by hand).
    pub swing_up: bool,
    /// The reset cause register (MCUSR) read at start-up.
    pub reset_flags: u8,
}

/// CRC-8, polynomial 0x07, initial value 0 (CRC-8/SMBUS): detects every
/// single and double bit error and every burst up to 8 bits in a line,
/// which NMEA's XOR does not.
pub fn crc8(bytes: &[u8]) -> u8 {
    let mut crc: u8 = 0;
    for &b in bytes {
        crc = crc8_update(crc, b);
    }
    crc
}

/// One byte into the CRC: the register after x = crc ^ byte
/// ([`crc_table::register_after`]: a table in flash on the AVR, the linear
/// form on the host; the same function, checked for every register and
/// byte in controllers/tests/telemetry_encode.rs).
#[inline(always)]
pub fn crc8_update(crc: u8, byte: u8) -> u8 {
    crc_table::register_after(crc ^ byte)
}

/// One-character mode code of a record. Lower case: killed, with the reason.
pub const fn mode_code(mode: Mode) -> u8 {
    match mode {
        Mode::Homing => b'H',
        Mode::BackingOff => b'B',
        Mode::Centring => b'C',
        Mode::WaitingStill => b'S',
        Mode::WaitingLift => b'L',
        Mode::SwingingUp => b'U',
        Mode::Running => b'R',
        Mode::Killed(KillReason::LimitSwitch) => b'l',
        Mode::Killed(KillReason::TrackEnd) => b't',
        Mode::Killed(KillReason::Angle) => b'a',
    }
}

/// The inverse of [`mode_code`].
pub const fn mode_from_code(code: u8) -> Option<Mode> {
    Some(match code {
        b'H' => Mode::Homing,
        b'B' => Mode::BackingOff,
        b'C' => Mode::Centring,
        b'S' => Mode::WaitingStill,
        b'L' => Mode::WaitingLift,
        b'U' => Mode::SwingingUp,
        b'R' => Mode::Running,
        b'l' => Mode::Killed(KillReason::LimitSwitch),
        b't' => Mode::Killed(KillReason::TrackEnd),
        b'a' => Mode::Killed(KillReason::Angle),
        _ => return None,
    })
}

/// The inverse of `Mode::as_str` for every mode but Killed (which an event
/// never names as `from` or `to`).
pub fn mode_from_name(name: &[u8]) -> Option<Mode> {
    const MODES: [Mode; 7] =
        [Mode::Homing, Mode::BackingOff, Mode::Centring, Mode::WaitingStill, Mode::WaitingLift, Mode::SwingingUp, Mode::Running];
    MODES.into_iter().find(|m| m.as_str().as_bytes() == name)
}

/// The inverse of `KillReason::as_str`.
pub fn kill_reason_from_name(name: &[u8]) -> Option<KillReason> {
    const REASONS: [KillReason; 3] = [KillReason::LimitSwitch, KillReason::TrackEnd, KillReason::Angle];
    REASONS.into_iter().find(|r| r.as_str().as_bytes() == name)
}

/// Hex digits by arithmetic, not a 16-byte table: on the AVR a table is a
/// copy in RAM (`progmem`).
#[inline(always)]
const fn hex_upper(nibble: u8) -> u8 {
    if nibble < 10 { b'0' + nibble } else { b'A' - 10 + nibble }
}

#[inline(always)]
const fn hex_lower(nibble: u8) -> u8 {
    if nibble < 10 { b'0' + nibble } else { b'a' - 10 + nibble }
}

/// Row width of the name tables: the longest name ("waiting_still") and
/// its length byte.
const NAME_ROW: usize = 14;

/// A mode's telemetry name (`Mode::as_str`), from a table in flash.
fn mode_name(mode: Mode) -> FlashBytes {
    const MODES: [Mode; 8] = [
        Mode::Homing,
        Mode::BackingOff,
        Mode::Centring,
        Mode::WaitingStill,
        Mode::WaitingLift,
        Mode::SwingingUp,
        Mode::Running,
        Mode::Killed(KillReason::Angle),
    ];
    const NAMES: [&str; 8] = {
        let mut names = [""; 8];
        let mut i = 0;
        while i < 8 {
            names[i] = MODES[i].as_str();
            i += 1;
        }
        names
    };
    let row = match mode {
        Mode::Homing => 0,
        Mode::BackingOff => 1,
        Mode::Centring => 2,
        Mode::WaitingStill => 3,
        Mode::WaitingLift => 4,
        Mode::SwingingUp => 5,
        Mode::Running => 6,
        Mode::Killed(_) => 7,
    };
    progmem::name_row(in_flash!(&progmem::name_rows::<NAME_ROW, 8, { NAME_ROW * 8 }>(NAMES)), NAME_ROW, row)
}

/// A kill reason's telemetry name (`KillReason::as_str`), from flash.
fn reason_name(reason: KillReason) -> FlashBytes {
    const NAMES: [&str; 3] = [KillReason::LimitSwitch.as_str(), KillReason::TrackEnd.as_str(), KillReason::Angle.as_str()];
    let row = match reason {
        KillReason::LimitSwitch => 0,
        KillReason::TrackEnd => 1,
        KillReason::Angle => 2,
    };
    progmem::name_row(in_flash!(&progmem::name_rows::<NAME_ROW, 3, { NAME_ROW * 3 }>(NAMES)), NAME_ROW, row)
}

/// Bounds-checked appends into the caller's buffer, the CRC kept as the
/// bytes go (no second pass over the line); after the first overflow every
/// append is ignored and `finish` returns `None`. For the rare lines (events)
/// and buffers of any size; the record has its own faster encoder
/// (`record_line`).
struct Writer<'a> {
    buf: &'a mut [u8],
    len: usize,
    crc: u8,
    overflow: bool,
}

impl<'a> Writer<'a> {
    #[inline]
    fn new(buf: &'a mut [u8]) -> Self {
        Self { buf, len: 0, crc: 0, overflow: false }
    }

    #[inline]
    fn byte(&mut self, b: u8) {
        match self.buf.get_mut(self.len) {
            Some(slot) => {
                *slot = b;
                self.len += 1;
                self.crc = crc8_update(self.crc, b);
            }
            None => self.overflow = true,
        }
    }

    fn flash(&mut self, s: FlashBytes) {
        for b in s.iter() {
            self.byte(b);
        }
    }

    /// `,` then the field.
    #[inline]
    fn sep(&mut self) {
        self.byte(b',');
    }

    /// Lower-case hex, no leading zeros ("0" for zero). Works on bytes with
    /// constant shifts: the AVR has no barrel shifter, and a variable 32-bit
    /// shift is a loop.
    fn hex_u32(&mut self, v: u32) {
        let mut started = false;
        for (i, byte) in v.to_be_bytes().into_iter().enumerate() {
            let last = i == 3;
            for nibble in [byte >> 4, byte & 0xf] {
                started |= nibble != 0;
                if started {
                    self.byte(hex_lower(nibble));
                }
            }
            if last && !started {
                self.byte(b'0');
            }
        }
    }

    /// Appends `*XX\n` with the CRC of everything written so far.
    #[inline]
    fn finish(mut self) -> Option<usize> {
        let crc = self.crc;
        self.byte(b'*');
        self.byte(hex_upper(crc >> 4));
        self.byte(hex_upper(crc & 0xf));
        self.byte(b'\n');
        if self.overflow { None } else { Some(self.len) }
    }
}

/// Writes one data record; returns its length (at most [`MAX_RECORD_LEN`]),
/// or `None` when `buf` is shorter than the line.
pub fn encode_record(record: &Record, buf: &mut [u8]) -> Option<usize> {
    match buf.get_mut(..MAX_RECORD_LEN).and_then(|b| <&mut record_line::RecordBuf>::try_from(b).ok()) {
        Some(whole) => Some(record_line::encode(record, whole)),
        None => {
            let mut line = [0u8; MAX_RECORD_LEN];
            let n = record_line::encode(record, &mut line);
            let out = buf.get_mut(..n)?;
            out.copy_from_slice(line.get(..n)?);
            Some(n)
        }
    }
}

/// Writes one event line; returns its length (at most [`MAX_EVENT_LEN`]).
pub fn encode_event(event: &EventLine, buf: &mut [u8]) -> Option<usize> {
    let mut w = Writer::new(buf);
    w.byte(TAG_EVENT);
    w.sep();
    w.hex_u32(event.seq);
    w.sep();
    w.hex_u32(event.t_us);
    w.sep();
    match event.event {
        Event::Transition { from, to } => {
            w.byte(EVENT_TRANSITION);
            w.sep();
            w.flash(mode_name(from));
            w.sep();
            w.flash(mode_name(to));
        }
        Event::Killed { from, reason } => {
            w.byte(EVENT_KILLED);
            w.sep();
            w.flash(mode_name(from));
            w.sep();
            w.flash(reason_name(reason));
        }
    }
    w.finish()
}

/// Where [`stream_header`] puts the header line, byte by byte.
pub trait ByteSink {
    fn put(&mut self, byte: u8);
}

/// A buffer as a [`ByteSink`]: what does not fit is counted, not written.
struct SliceSink<'a> {
    buf: &'a mut [u8],
    len: usize,
}

impl ByteSink for SliceSink<'_> {
    fn put(&mut self, byte: u8) {
        if let Some(slot) = self.buf.get_mut(self.len) {
            *slot = byte;
        }
        self.len += 1;
    }
}

/// The header line on its way out: its CRC and length run along, so it
/// needs no buffer.
struct HeaderOut<'s, S: ByteSink> {
    sink: &'s mut S,
    crc: u8,
    len: usize,
}

impl<S: ByteSink> HeaderOut<'_, S> {
    fn byte(&mut self, b: u8) {
        self.crc = crc8_update(self.crc, b);
        self.len += 1;
        self.sink.put(b);
    }

    fn bytes(&mut self, s: &[u8]) {
        for &b in s {
            self.byte(b);
        }
    }

    fn flash(&mut self, s: FlashBytes) {
        for b in s.iter() {
            self.byte(b);
        }
    }

    /// Decimal without leading zeros, by subtracting powers of ten (no
    /// division routine is linked for it).
    fn dec_u32(&mut self, mut v: u32) {
        const POWERS: [u32; 10] =
            [1_000_000_000, 100_000_000, 10_000_000, 1_000_000, 100_000, 10_000, 1_000, 100, 10, 1];
        const POWERS_LE: [u8; 40] = {
            let mut out = [0u8; 40];
            let mut i = 0;
            while i < 40 {
                out[i] = POWERS[i / 4].to_le_bytes()[i % 4];
                i += 1;
            }
            out
        };
        let powers = in_flash!(&POWERS_LE);
        let mut started = false;
        for i in 0..POWERS.len() {
            let p = powers.u32_le(4 * i);
            let mut digit = 0u8;
            while v >= p {
                v -= p;
                digit += 1;
            }
            if digit != 0 || started || p == 1 {
                self.byte(b'0' + digit);
                started = true;
            }
        }
    }

    /// `*XX\n` with the CRC of everything before; the line's length.
    fn finish(mut self) -> usize {
        let crc = self.crc;
        self.byte(b'*');
        self.byte(hex_upper(crc >> 4));
        self.byte(hex_upper(crc & 0xf));
        self.byte(b'\n');
        self.len
    }
}

/// Writes the header line; returns its length, or `None` when `buf` is too
/// short. Strings must not contain `,`, `*`, `=` or control characters (the
/// parser would refuse the line).
pub fn encode_header(header: &Header<'_>, buf: &mut [u8]) -> Option<usize> {
    let mut sink = SliceSink { buf, len: 0 };
    let n = stream_header(header, &mut sink);
    (n <= sink.buf.len()).then_some(n)
}

/// Sends the header line into `sink` byte by byte; returns its length. The
/// firmware sends it this way: a buffer for the whole line was the deepest
/// point of its stack (measured in simavr, docs/firmware.md).
pub fn stream_header<S: ByteSink>(header: &Header<'_>, sink: &mut S) -> usize {
    let mut w = HeaderOut { sink, crc: 0, len: 0 };
    w.byte(TAG_HEADER);
    w.flash(in_flash!(b",proto="));
    w.dec_u32(PROTOCOL_VERSION);
    w.flash(in_flash!(b",fw="));
    w.bytes(header.firmware.as_bytes());
    w.flash(in_flash!(b",rig="));
    w.bytes(header.rig_id.as_bytes());
    w.flash(in_flash!(b",rig_fp="));
    w.bytes(header.rig_fingerprint.as_bytes());
    w.flash(in_flash!(b",gains="));
    // Fixed width: a hash, not a quantity.
    for byte in header.gains_hash.0.to_be_bytes() {
        w.byte(hex_lower(byte >> 4));
        w.byte(hex_lower(byte & 0xf));
    }
    w.flash(in_flash!(b",period_us="));
    w.dec_u32(header.period_us);
    w.flash(in_flash!(b",latency_us="));
    w.dec_u32(header.latency_us);
    w.flash(in_flash!(b",baud="));
    w.dec_u32(header.baud);
    w.flash(in_flash!(b",start="));
    w.flash(mode_name(header.start_mode));
    if header.swing_up {
        w.flash(in_flash!(b",lift=swing_up"));
    }
    w.flash(in_flash!(b",reset="));
    w.dec_u32(header.reset_flags as u32);
    w.flash(in_flash!(b",radix=16,fields="));
    w.flash(in_flash!(RECORD_FIELDS.as_bytes()));
    w.finish()
}
