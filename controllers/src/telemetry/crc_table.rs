//! The CRC-8 register after one byte, x·z⁸ mod P for x = crc ^ byte
//! (P = z⁸ + z² + z + 1), as the firmware looks it up: a 256-byte table in
//! the AVR's flash, read with `lpm`.
//!
//! Why: the record is ≈ 45 bytes, each with its CRC step. The linear form
//! ([`register_after`] on the host) is ≈ 19 single-cycle instructions; the
//! table costs the index arithmetic and one 3-cycle `lpm`, ≈ 9. In RAM the
//! table would take an eighth of the 2 KB, and Rust has no other way to
//! read flash than assembly (`asm_experimental_arch`, a nightly feature the
//! firmware's build already enables with RUSTC_BOOTSTRAP, like build-std).
//! Both forms are the same function: the table is built from the bitwise
//! definition at compile time and checked against the linear form for all
//! 256 entries (controllers/tests/telemetry_encode.rs), and every line a
//! simavr run writes is checked against the host's CRC by replay-check.

/// The register after shifting the byte `x` through it eight times, bit by
/// bit: the definition.
pub const fn register_after_bitwise(x: u8) -> u8 {
    let mut r = x;
    let mut i = 0;
    while i < 8 {
        r = if r & 0x80 != 0 { (r << 1) ^ 0x07 } else { r << 1 };
        i += 1;
    }
    r
}

/// The table of [`register_after_bitwise`].
pub const fn table() -> [u8; 256] {
    let mut t = [0u8; 256];
    let mut x = 0;
    while x < 256 {
        t[x] = register_after_bitwise(x as u8);
        x += 1;
    }
    t
}

/// The table in flash (`.progmem.data`: the linker puts it in `.text`, and
/// nothing copies it to RAM). Read only through [`register_after`].
#[cfg(target_arch = "avr")]
#[unsafe(link_section = ".progmem.data")]
static TABLE: [u8; 256] = table();

/// The register after the byte `x`, from the table in flash.
#[cfg(target_arch = "avr")]
#[inline(always)]
pub fn register_after(x: u8) -> u8 {
    // A flash byte address (the ATmega328P's 32 KB fit in 16 bits).
    let addr = (core::ptr::addr_of!(TABLE) as u16).wrapping_add(x as u16);
    let out: u8;
    // SAFETY: `lpm` reads the program memory at Z, inside TABLE; it writes
    // only `out` and touches neither RAM, the stack nor the flags.
    unsafe {
        core::arch::asm!("lpm {0}, Z", out(reg) out, in("Z") addr, options(pure, nomem, nostack, preserves_flags));
    }
    out
}

/// The register after the byte `x`, by the linear form: with
/// v = x ^ x>>6 ^ x>>7, it is v ^ v<<1 ^ v<<2 in eight bits (x·z⁸ mod P is
/// linear in x). A few instructions on the host, no memory access.
#[cfg(not(target_arch = "avr"))]
#[inline(always)]
pub fn register_after(x: u8) -> u8 {
    let v = x ^ (x >> 6) ^ (x >> 7);
    v ^ (v << 1) ^ (v << 2)
}
