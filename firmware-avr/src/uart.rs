//! USART0 at the contract's 1 Mbaud: the header sent polled at start-up,
//! then every line through a 128-byte ring that the data-register-empty
//! interrupt drains, so the control loop never waits on the UART.

use avr_device::atmega328p::USART0;
use controllers::firmware::{BAUD, F_CPU_HZ};

use crate::shared::Shared;

/// 1 Mbaud: exact at 16 MHz with U2X0 (UBRR0 = 1); see docs/serial-log.md
/// for the byte budget.
const UBRR: u16 = (F_CPU_HZ / (8 * BAUD) - 1) as u16;
const _: () = assert!(F_CPU_HZ % (8 * BAUD) == 0, "the baud rate must be exact at 16 MHz with U2X0");

// The transmit ring: `TX_HEAD` written by the main loop only, `TX_TAIL`
// by USART_UDRE only; one slot stays empty, so 127 bytes fit: a period's
// worst case, a record and an event line (67 + 53 bytes), with the ring
// empty again within 1.2 ms at 1 Mbaud. 256 bytes cost the RAM the stack
// needs (docs/firmware.md, "RAM").
const TX_SIZE: usize = 128;
const TX_MASK: u8 = (TX_SIZE - 1) as u8;
const _: () = assert!(TX_SIZE.is_power_of_two() && TX_SIZE <= 256);
const _: () = assert!(controllers::telemetry::MAX_RECORD_LEN + controllers::telemetry::MAX_EVENT_LEN < TX_SIZE);
static TX_BUF: Shared<[u8; TX_SIZE]> = Shared::new([0; TX_SIZE]);
static TX_HEAD: Shared<u8> = Shared::new(0);
static TX_TAIL: Shared<u8> = Shared::new(0);

fn usart() -> USART0 {
    // SAFETY: USART0 is written by this module only (init, then the ring
    // and its ISR, which never run a write at the same time: the ISR only
    // stops its own interrupt).
    unsafe { USART0::steal() }
}

fn tx_buf_ptr() -> *mut u8 {
    TX_BUF.as_ptr().cast::<u8>()
}

/// 8N1 at 1 Mbaud, transmit only. U2X0 first: simavr computes the baud
/// when UBRR0 is written.
pub fn init(usart: &USART0) {
    usart.ucsr0a().write(|w| w.u2x0().set_bit());
    usart.ubrr0().write(|w| w.set(UBRR));
    usart.ucsr0c().write(|w| w.ucsz0().chr8());
    usart.ucsr0b().write(|w| w.txen0().set_bit());
}

/// Free bytes in the ring.
fn tx_free() -> u8 {
    TX_MASK - (TX_HEAD.get().wrapping_sub(TX_TAIL.get()) & TX_MASK)
}

/// Queues a whole line or nothing; false when it does not fit.
pub fn queue(line: &[u8]) -> bool {
    if line.len() > tx_free() as usize {
        return false;
    }
    let mut head = TX_HEAD.get();
    for &b in line {
        // SAFETY: `head` ≤ TX_MASK indexes the ring; the ISR only reads
        // slots between tail and head, which this loop does not touch.
        unsafe { core::ptr::write_volatile(tx_buf_ptr().add(head as usize), b) };
        head = head.wrapping_add(1) & TX_MASK;
    }
    // Publish the bytes, then let the data-register-empty interrupt send.
    TX_HEAD.set(head);
    usart().ucsr0b().write(|w| w.txen0().set_bit().udrie0().set_bit());
    true
}

/// Queues the first `encoded` bytes of `line` (an encoder's result: `None`
/// when the line did not fit); a line that did not fit or found the ring
/// full is counted in `dropped`, which the next record reports.
pub fn queue_encoded(line: &[u8], encoded: Option<usize>, dropped: &mut u32) {
    let sent = encoded.and_then(|n| line.get(..n)).is_some_and(queue);
    if !sent {
        *dropped = dropped.wrapping_add(1);
    }
}

/// Every queued byte has gone to the shift register.
pub fn idle() -> bool {
    TX_HEAD.get() == TX_TAIL.get()
}

#[avr_device::interrupt(atmega328p)]
fn USART_UDRE() {
    let usart = usart();
    let tail = TX_TAIL.get();
    if tail == TX_HEAD.get() {
        usart.ucsr0b().write(|w| w.txen0().set_bit());
        return;
    }
    // SAFETY: `tail` ≤ TX_MASK indexes the ring.
    let b = unsafe { core::ptr::read_volatile(tx_buf_ptr().add(tail as usize)) };
    usart.udr0().write(|w| w.set(b));
    TX_TAIL.set(tail.wrapping_add(1) & TX_MASK);
}

/// Polled transmit, as a byte sink: the header's way out at start-up,
/// before the ring is in use.
pub struct Polled;

impl controllers::telemetry::ByteSink for Polled {
    fn put(&mut self, byte: u8) {
        let usart = usart();
        while usart.ucsr0a().read().udre0().bit_is_clear() {}
        usart.udr0().write(|w| w.set(byte));
    }
}

