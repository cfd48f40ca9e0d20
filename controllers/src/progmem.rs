//! Constant bytes the firmware keeps in flash instead of RAM.
//!
//! Why: on the AVR every `static` and every literal the code reads with an
//! ordinary load is copied from flash into RAM at reset (`.data`), because
//! the data and program address spaces are separate. The telemetry's
//! constant text — the header's keys, the record's field list, the mode and
//! kill-reason names, the header's powers of ten — took ≈ 330 of the
//! 2 048 bytes that way (`avr-nm -S` on every PIL build, docs/firmware.md
//! "RAM, measured"). Placed in `.progmem.data` they stay in flash and are
//! read one byte at a time with `lpm`, like the CRC table
//! (`telemetry::crc_table`); on the host the same values are ordinary
//! slices, so the host and the firmware write the same lines.
//!
//! The only way to put bytes there is [`in_flash!`](crate::in_flash), which
//! declares the static itself: a [`FlashBytes`] never points at RAM.

/// Bytes in program memory on the AVR (an ordinary slice on the host),
/// read only through [`FlashBytes::get`] and [`FlashBytes::iter`].
#[derive(Clone, Copy, Debug)]
pub struct FlashBytes {
    #[cfg(target_arch = "avr")]
    addr: u16,
    #[cfg(target_arch = "avr")]
    len: u16,
    #[cfg(not(target_arch = "avr"))]
    bytes: &'static [u8],
}

impl FlashBytes {
    /// Wraps a static that [`in_flash!`](crate::in_flash) placed in
    /// `.progmem.data`.
    ///
    /// # Safety
    /// On the AVR, `bytes` must be such a static: its address is read as a
    /// flash address and the RAM it would name is never read. (An `lpm` at
    /// a wrong address reads the wrong bytes, not memory Rust owns, so
    /// misuse garbles text; the function is unsafe to keep it to the macro.)
    #[doc(hidden)]
    pub unsafe fn from_flash_static(bytes: &'static [u8]) -> Self {
        #[cfg(target_arch = "avr")]
        {
            // The ATmega328P's 32 KB of flash have 16-bit byte addresses.
            Self { addr: bytes.as_ptr() as u16, len: bytes.len() as u16 }
        }
        #[cfg(not(target_arch = "avr"))]
        {
            Self { bytes }
        }
    }

    pub const fn len(self) -> usize {
        #[cfg(target_arch = "avr")]
        {
            self.len as usize
        }
        #[cfg(not(target_arch = "avr"))]
        {
            self.bytes.len()
        }
    }

    pub const fn is_empty(self) -> bool {
        self.len() == 0
    }

    /// The byte at `i`, or `None` past the end.
    #[inline]
    pub fn get(self, i: usize) -> Option<u8> {
        if i >= self.len() {
            return None;
        }
        #[cfg(target_arch = "avr")]
        {
            Some(read_flash_byte(self.addr.wrapping_add(i as u16)))
        }
        #[cfg(not(target_arch = "avr"))]
        {
            self.bytes.get(i).copied()
        }
    }

    /// The bytes `start..start + len` (clipped to the end) as their own
    /// `FlashBytes`: a row of a table of fixed-width entries.
    pub const fn slice(self, start: usize, len: usize) -> Self {
        let total = self.len();
        let start = if start < total { start } else { total };
        let len = if len < total - start { len } else { total - start };
        #[cfg(target_arch = "avr")]
        {
            Self { addr: self.addr.wrapping_add(start as u16), len: len as u16 }
        }
        #[cfg(not(target_arch = "avr"))]
        {
            let (_, tail) = self.bytes.split_at(start);
            let (row, _) = tail.split_at(len);
            Self { bytes: row }
        }
    }

    pub fn iter(self) -> impl Iterator<Item = u8> {
        (0..self.len()).filter_map(move |i| self.get(i))
    }

    /// A little-endian `u32` at byte `i` (zero past the end).
    pub fn u32_le(self, i: usize) -> u32 {
        let b = |k: usize| self.get(i + k).unwrap_or(0);
        u32::from_le_bytes([b(0), b(1), b(2), b(3)])
    }
}

/// One byte of program memory.
#[cfg(target_arch = "avr")]
#[inline(always)]
fn read_flash_byte(addr: u16) -> u8 {
    let out: u8;
    // SAFETY: `lpm` reads program memory at Z (every 16-bit address is
    // flash on the ATmega328P); it writes only `out` and touches neither
    // RAM, the stack nor the flags.
    unsafe {
        core::arch::asm!("lpm {0}, Z", out(reg) out, in("Z") addr, options(pure, nomem, nostack, preserves_flags));
    }
    out
}

/// A constant byte array for a `static`: the bytes of `s` (a const-context
/// copy, because a `static` in flash needs its own storage).
#[doc(hidden)]
pub const fn array_of<const N: usize>(s: &[u8]) -> [u8; N] {
    let mut out = [0u8; N];
    let mut i = 0;
    while i < N && i < s.len() {
        out[i] = s[i];
        i += 1;
    }
    out
}

/// Names of different lengths as rows of one table: row `i` is the length
/// of `names[i]` then its bytes, padded with zeros to `W` bytes. A table,
/// not one static per name, so that choosing a name is arithmetic on its
/// index: a `match` returning per-name constants becomes a lookup table in
/// RAM.
#[doc(hidden)]
pub const fn name_rows<const W: usize, const N: usize, const T: usize>(names: [&str; N]) -> [u8; T] {
    let mut out = [0u8; T];
    let mut n = 0;
    while n < N {
        let bytes = names[n].as_bytes();
        // A name that does not fit fails the build (const evaluation).
        assert!(bytes.len() < W && bytes.len() < 256 && T == W * N);
        out[n * W] = bytes.len() as u8;
        let mut i = 0;
        while i < bytes.len() {
            out[n * W + 1 + i] = bytes[i];
            i += 1;
        }
        n += 1;
    }
    out
}

/// Row `i` of a [`name_rows`] table in flash: the name's bytes.
pub fn name_row(table: FlashBytes, width: usize, i: usize) -> FlashBytes {
    let len = table.get(i * width).unwrap_or(0) as usize;
    table.slice(i * width + 1, len)
}

/// A [`FlashBytes`] over a constant `&[u8]` expression, placed in flash on
/// the AVR: `in_flash!(b",proto=")`.
#[macro_export]
macro_rules! in_flash {
    ($bytes:expr) => {{
        const BYTES: &[u8] = $bytes;
        #[cfg_attr(target_arch = "avr", unsafe(link_section = ".progmem.data"))]
        static IN_FLASH: [u8; BYTES.len()] = $crate::progmem::array_of(BYTES);
        // SAFETY: IN_FLASH is the static just declared in `.progmem.data`.
        unsafe { $crate::progmem::FlashBytes::from_flash_static(&IN_FLASH) }
    }};
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_give_back_each_name_and_slices_clip_at_the_end() {
        const NAMES: [&str; 3] = ["homing", "", "waiting_still"];
        let table = crate::in_flash!(&name_rows::<14, 3, 42>(NAMES));
        for (i, name) in NAMES.iter().enumerate() {
            let row = name_row(table, 14, i);
            assert!(row.iter().eq(name.bytes()), "row {i}");
        }
        // A row past the table is empty, not a read past it.
        assert!(name_row(table, 14, 3).is_empty());
        let text = crate::in_flash!(b"0123456789");
        assert!(text.slice(8, 5).iter().eq(*b"89"));
        assert!(text.slice(12, 1).is_empty());
        assert_eq!(text.get(10), None);
    }

    #[test]
    fn little_endian_words_read_back() {
        let words = crate::in_flash!(&[0x78, 0x56, 0x34, 0x12, 0xff]);
        assert_eq!(words.u32_le(0), 0x1234_5678);
        // Past the end the missing bytes read as zero.
        assert_eq!(words.u32_le(4), 0xff);
    }
}
