//! The data record's encoder, the one line the firmware writes every
//! control cycle. Its state — bytes written and their CRC — is two bytes
//! passed and returned by value, so on the AVR it stays in registers across
//! the field writers: a record took 6 185 cycles through the general
//! [`Writer`](super) (state behind a pointer, a second pass for the CRC)
//! and takes ≈ 1 600 here (docs/firmware.md, "The record's encoding").
//! The digits' writer is out of line: inlined into every field, its
//! unrolled digits cost 7 KB of flash for a few hundred cycles.

use super::{MAX_RECORD_LEN, hex_lower, hex_upper, Record, TAG_RECORD, crc8_update, mode_code};

/// A buffer that holds any record.
pub(super) type RecordBuf = [u8; MAX_RECORD_LEN];

/// How far the line has got: its length and the CRC of its bytes.
#[derive(Clone, Copy)]
struct Cursor {
    len: u8,
    crc: u8,
}

impl Cursor {
    const START: Cursor = Cursor { len: 0, crc: 0 };

    /// One byte. The widest record is [`MAX_RECORD_LEN`] long, so the
    /// buffer cannot run out; the check only keeps the store in bounds.
    #[inline(always)]
    fn put(self, buf: &mut RecordBuf, b: u8) -> Cursor {
        if let Some(slot) = buf.get_mut(self.len as usize) {
            *slot = b;
        }
        Cursor { len: self.len.wrapping_add(1), crc: crc8_update(self.crc, b) }
    }

    /// One lower-case hex digit.
    #[inline(always)]
    fn digit(self, buf: &mut RecordBuf, nibble: u8) -> Cursor {
        self.put(buf, hex_lower(nibble))
    }

    /// A byte of a number as two digits, leading zeros skipped until a
    /// digit has been written (`started`).
    #[inline(always)]
    fn hex_byte(self, buf: &mut RecordBuf, byte: u8, started: bool) -> (Cursor, bool) {
        let mut c = self;
        let hi = byte >> 4;
        let started = started || hi != 0;
        if started {
            c = c.digit(buf, hi);
        }
        let lo = byte & 0xf;
        let started = started || lo != 0;
        if started {
            c = c.digit(buf, lo);
        }
        (c, started)
    }

    /// `v` in lower-case hex without leading zeros ("0" for zero), byte
    /// by byte with constant shifts (the AVR has no barrel shifter). The one
    /// out-of-line writer: every number goes through it.
    #[inline(never)]
    fn hex(self, buf: &mut RecordBuf, v: u32) -> Cursor {
        let [b3, b2, b1, b0] = v.to_be_bytes();
        let (c, started) = self.hex_byte(buf, b3, false);
        let (c, started) = c.hex_byte(buf, b2, started);
        let (c, started) = c.hex_byte(buf, b1, started);
        let (c, started) = c.hex_byte(buf, b0, started);
        if started { c } else { c.put(buf, b'0') }
    }

    /// `,` and an unsigned field.
    #[inline(always)]
    fn hex_field(self, buf: &mut RecordBuf, v: u32) -> Cursor {
        self.put(buf, b',').hex(buf, v)
    }

    /// `,`, `-` for a negative value, and the magnitude.
    #[inline(always)]
    fn signed_field(self, buf: &mut RecordBuf, v: i32) -> Cursor {
        let c = self.put(buf, b',');
        let c = if v < 0 { c.put(buf, b'-') } else { c };
        c.hex(buf, v.unsigned_abs())
    }

    /// `,` and one character.
    #[inline(always)]
    fn char_field(self, buf: &mut RecordBuf, ch: u8) -> Cursor {
        self.put(buf, b',').put(buf, ch)
    }
}

/// Writes `record` into `buf`; the line's length.
pub(super) fn encode(record: &Record, buf: &mut RecordBuf) -> usize {
    let c = Cursor::START.put(buf, TAG_RECORD);
    let c = c.hex_field(buf, record.seq);
    let c = c.hex_field(buf, record.t_us);
    let c = c.char_field(buf, mode_code(record.mode));
    let c = c.signed_field(buf, record.cart_counts);
    let c = c.signed_field(buf, record.pendulum_counts);
    let c = c.signed_field(buf, record.duty as i32);
    let c = c.char_field(buf, if record.limit_switch { b'1' } else { b'0' });
    let c = c.hex_field(buf, record.dropped);
    let c = c.hex_field(buf, record.step_cycles as u32);
    let crc = c.crc;
    let c = c.put(buf, b'*').put(buf, hex_upper(crc >> 4)).put(buf, hex_upper(crc & 0xf)).put(buf, b'\n');
    c.len as usize
}
