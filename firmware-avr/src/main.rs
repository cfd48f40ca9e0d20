//! Cart-pole firmware for the Arduino Uno (ATmega328P at 16 MHz).
//!
//! Hardware edges only: pins, timers, interrupts, UART. Everything that
//! decides anything (supervisor, estimators, LQR, force → duty, the telemetry
//! line format) comes from the shared `controllers` crate, with constants that
//! build.rs computed from the rig files, so the twin runs the logic and the
//! numbers that are flashed. docs/firmware.md describes pins, timers and the
//! loop; docs/serial-log.md the serial log.
//!
//! One timer does the timing: Timer1 counts CPU cycles in fast PWM mode 14
//! with TOP = one control period (2 ms = 32 000 cycles). Its output OC1A (D9)
//! is the motor PWM at 500 Hz; its compare B interrupt, LATENCY_US before
//! the period ends, is the control tick (it only raises a flag); its overflow
//! interrupt advances micros() and applies the direction at the same period
//! boundary at which the hardware loads the new duty; TCNT1 itself gives
//! micros() to 1/16 µs and the step's cycle count.
#![no_std]
#![no_main]
#![feature(abi_avr_interrupt)]

use core::cell::UnsafeCell;
use core::panic::PanicInfo;

use avr_device::atmega328p::{CPU, PORTB, PORTD, TC1, USART0};
use avr_device::interrupt;
use controllers::encoder::quadrature_x2_step;
use controllers::telemetry::{self, EventLine, Header, MAX_EVENT_LEN, MAX_RECORD_LEN, Record};
use controllers::{BoardInputs, Controller};

include!(concat!(env!("OUT_DIR"), "/rig_config.rs"));

// avr-libc's float routines (≈5× faster than compiler_builtins' soft
// float): an empty block naming libm puts -lm where the linker takes its
// __addsf3, __mulsf3, ... before compiler_builtins'.
#[link(name = "m")]
unsafe extern "C" {}

const F_CPU_HZ: u32 = 16_000_000;
/// 1 Mbaud: exact at 16 MHz with U2X0 (UBRR0 = 1); see docs/serial-log.md
/// for the byte budget.
const BAUD: u32 = 1_000_000;
const UBRR: u16 = (F_CPU_HZ / (8 * BAUD) - 1) as u16;
const _: () = assert!(F_CPU_HZ % (8 * BAUD) == 0, "the baud rate must be exact at 16 MHz with U2X0");

// Pins (seed rig). Port D: D2 = PD2 cart A (INT0), D4 = PD4 cart B,
// D3 = PD3 pendulum A (INT1), D5 = PD5 pendulum B, D6 = PD6 limit switch.
const CART_A: u8 = 1 << 2;
const CART_B: u8 = 1 << 4;
const PEND_A: u8 = 1 << 3;
const PEND_B: u8 = 1 << 5;
#[cfg_attr(feature = "bench-running", allow(dead_code))]
const LIMIT: u8 = 1 << 6;
// Port B: D8 = PB0 motor direction, D9 = PB1 PWM (OC1A).
const DIR_PIN: u8 = 1 << 0;
const PWM_PIN: u8 = 1 << 1;

// Register bits.
const TCCR1A_COM1A1: u8 = 1 << 7;
const TCCR1A_WGM11: u8 = 1 << 1;
const TCCR1B_WGM13: u8 = 1 << 4;
const TCCR1B_WGM12: u8 = 1 << 3;
const TCCR1B_CS10: u8 = 1 << 0;
const TIMSK1_TOIE1: u8 = 1 << 0;
const TIMSK1_OCIE1B: u8 = 1 << 2;
const TIFR1_TOV1: u8 = 1 << 0;
const UCSR0A_U2X0: u8 = 1 << 1;
const UCSR0A_UDRE0: u8 = 1 << 5;
const UCSR0B_UDRIE0: u8 = 1 << 5;
const UCSR0B_TXEN0: u8 = 1 << 3;
const UCSR0C_8N1: u8 = (1 << 2) | (1 << 1);
const EICRA_ANY_CHANGE_INT0_INT1: u8 = (1 << 0) | (1 << 2);
const EIMSK_INT0_INT1: u8 = (1 << 0) | (1 << 1);
const SMCR_SLEEP_ENABLE: u8 = 1 << 0;

const TIMER1_TOP: u16 = (PERIOD_CYCLES - 1) as u16;

/// |duty| (counts of pwm_max) → OCR1A, in 16.16 fixed point: the same
/// fraction of the 32 000-cycle period as of pwm_max, rounded to the nearest
/// cycle; every one of the 256 duties maps to its own compare value.
const OCR_SCALE: u32 =
    (((PERIOD_CYCLES as u64) << 17) / CONFIG.pwm_max as u64).div_ceil(2) as u32;
const fn duty_to_ocr(magnitude: u16) -> u16 {
    ((magnitude as u32 * OCR_SCALE + (1 << 15)) >> 16) as u16
}
const _: () = {
    // Checked at compile time for every duty the controller can command.
    assert!(CONFIG.pwm_max > 0 && CONFIG.pwm_max <= 255);
    let max = CONFIG.pwm_max as u32;
    let mut d = 0;
    while d <= max {
        let exact = (d * PERIOD_CYCLES * 2 + max) / (2 * max);
        assert!(duty_to_ocr(d as u16) as u32 == exact);
        d += 1;
    }
};
const _: () = assert!(SAMPLE_COMPARE < TIMER1_TOP);

/// A value shared between the main loop and interrupt handlers. Reads and
/// writes are volatile; multi-byte values are read by the main loop inside
/// `interrupt::free`, and written by one side only.
struct Shared<T>(UnsafeCell<T>);
// SAFETY: single core; every access is volatile and the protocol above
// (one writer, critical sections for multi-byte reads) avoids torn values.
unsafe impl<T> Sync for Shared<T> {}
impl<T: Copy> Shared<T> {
    const fn new(v: T) -> Self {
        Self(UnsafeCell::new(v))
    }
    #[inline(always)]
    fn get(&self) -> T {
        // SAFETY: the pointer is valid for the program's life.
        unsafe { core::ptr::read_volatile(self.0.get()) }
    }
    #[inline(always)]
    fn set(&self, v: T) {
        // SAFETY: as above.
        unsafe { core::ptr::write_volatile(self.0.get(), v) }
    }
}

/// Encoder counters, written only by INT0 / INT1.
static CART_COUNTS: Shared<i32> = Shared::new(0);
static PENDULUM_COUNTS: Shared<i32> = Shared::new(0);
/// Raised by TIMER1_COMPB, cleared by the main loop.
static TICK: Shared<bool> = Shared::new(false);
/// micros() at the start of the current Timer1 period (TIMER1_OVF).
static PERIOD_START_US: Shared<u32> = Shared::new(0);
/// Direction level the overflow handler puts on D8 at the period boundary.
static PENDING_DIR_HIGH: Shared<bool> = Shared::new(false);
/// Whether OC1A drives D9 from the next period (off for duty 0: fast PWM
/// with OCR1A = 0 would still give a one-cycle pulse per period).
static PENDING_PWM_ON: Shared<bool> = Shared::new(false);
/// Whether the last period OC1A drove had full duty: no compare match
/// cleared the OC1A latch, so it is still high.
static LAST_ON_WAS_FULL: Shared<bool> = Shared::new(false);

// The UART transmit ring: `TX_HEAD` written by the main loop only, `TX_TAIL`
// by USART_UDRE only; one slot stays empty, so 255 bytes fit.
const TX_SIZE: usize = 256;
static TX_BUF: Shared<[u8; TX_SIZE]> = Shared::new([0; TX_SIZE]);
static TX_HEAD: Shared<u8> = Shared::new(0);
static TX_TAIL: Shared<u8> = Shared::new(0);

fn tx_buf_ptr() -> *mut u8 {
    TX_BUF.0.get().cast::<u8>()
}

/// Free bytes in the ring.
fn tx_free() -> u8 {
    255 - TX_HEAD.get().wrapping_sub(TX_TAIL.get())
}

/// Queues a whole line or nothing; false when it does not fit.
fn tx_queue(line: &[u8]) -> bool {
    if line.len() > tx_free() as usize {
        return false;
    }
    let mut head = TX_HEAD.get();
    for &b in line {
        // SAFETY: `head` is a u8 and the buffer has 256 bytes; the ISR only
        // reads slots between tail and head, which this loop does not touch.
        unsafe { core::ptr::write_volatile(tx_buf_ptr().add(head as usize), b) };
        head = head.wrapping_add(1);
    }
    // Publish the bytes, then let the data-register-empty interrupt send.
    TX_HEAD.set(head);
    // SAFETY: UCSR0B holds only TXEN0 and UDRIE0 here; the ISR writes the same.
    unsafe { USART0::steal() }.ucsr0b().write(|w| unsafe { w.bits(UCSR0B_TXEN0 | UCSR0B_UDRIE0) });
    true
}

fn tx_idle() -> bool {
    TX_HEAD.get() == TX_TAIL.get()
}

#[avr_device::interrupt(atmega328p)]
fn USART_UDRE() {
    let usart = unsafe { USART0::steal() };
    let tail = TX_TAIL.get();
    if tail == TX_HEAD.get() {
        usart.ucsr0b().write(|w| unsafe { w.bits(UCSR0B_TXEN0) });
        return;
    }
    // SAFETY: u8 index into the 256-byte ring.
    let b = unsafe { core::ptr::read_volatile(tx_buf_ptr().add(tail as usize)) };
    usart.udr0().write(|w| unsafe { w.bits(b) });
    TX_TAIL.set(tail.wrapping_add(1));
}

// Cart encoder: every change of A (D2), B (D4) for the direction.
#[avr_device::interrupt(atmega328p)]
fn INT0() {
    let pins = unsafe { PORTD::steal() }.pind().read().bits();
    let step = quadrature_x2_step(pins & CART_A != 0, pins & CART_B != 0);
    CART_COUNTS.set(CART_COUNTS.get().wrapping_add(step as i32));
}

// Pendulum encoder: every change of A (D3), B (D5) for the direction.
#[avr_device::interrupt(atmega328p)]
fn INT1() {
    let pins = unsafe { PORTD::steal() }.pind().read().bits();
    let step = quadrature_x2_step(pins & PEND_A != 0, pins & PEND_B != 0);
    PENDULUM_COUNTS.set(PENDULUM_COUNTS.get().wrapping_add(step as i32));
}

// The control tick: raises the flag, nothing else.
#[avr_device::interrupt(atmega328p)]
fn TIMER1_COMPB() {
    TICK.set(true);
}

// At TOP: the next period starts, and the hardware loads the new OCR1A at
// BOTTOM; put the direction and the PWM connection that belong to it.
#[avr_device::interrupt(atmega328p)]
fn TIMER1_OVF() {
    PERIOD_START_US.set(PERIOD_START_US.get().wrapping_add(PERIOD_US));
    let portb = unsafe { PORTB::steal() };
    let dir = if PENDING_DIR_HIGH.get() { DIR_PIN } else { 0 };
    portb.portb().write(|w| unsafe { w.bits(dir) });
    let com = if PENDING_PWM_ON.get() { TCCR1A_COM1A1 } else { 0 };
    unsafe { TC1::steal() }.tccr1a().write(|w| unsafe { w.bits(com | TCCR1A_WGM11) });
}

/// micros(): wraps after 2^32 µs like Arduino's.
fn micros() -> u32 {
    interrupt::free(|_| {
        let tc1 = unsafe { TC1::steal() };
        let mut start = PERIOD_START_US.get();
        let count = tc1.tcnt1().read().bits();
        // The counter wrapped but the overflow handler has not run yet.
        if tc1.tifr1().read().bits() & TIFR1_TOV1 != 0 && count < TIMER1_TOP / 2 {
            start = start.wrapping_add(PERIOD_US);
        }
        start.wrapping_add((count >> 4) as u32)
    })
}

/// Timer1 cycles since `start` (valid below one period).
fn cycles_since(start: u16) -> u16 {
    let now = unsafe { TC1::steal() }.tcnt1().read().bits();
    if now >= start { now - start } else { now + (TIMER1_TOP - start) + 1 }
}

/// Motor off at once: OC1A disconnected, Timer1 stopped, D8 and D9 low.
fn motor_off_now() {
    let tc1 = unsafe { TC1::steal() };
    tc1.timsk1().write(|w| unsafe { w.bits(0) });
    tc1.tccr1a().write(|w| unsafe { w.bits(0) });
    tc1.tccr1b().write(|w| unsafe { w.bits(0) });
    unsafe { PORTB::steal() }.portb().write(|w| unsafe { w.bits(0) });
}

/// Interrupts off, sleep for good (ends a simavr run).
fn halt() -> ! {
    interrupt::disable();
    unsafe { CPU::steal() }.smcr().write(|w| unsafe { w.bits(SMCR_SLEEP_ENABLE) });
    loop {
        avr_device::asm::sleep();
    }
}

#[panic_handler]
fn panic(_info: &PanicInfo) -> ! {
    interrupt::disable();
    motor_off_now();
    halt();
}

/// Sets the signed duty: the compare value now (the hardware loads it at
/// the next period start), direction and PWM connection through the
/// overflow handler at that same instant.
fn set_duty(duty: i16) {
    let magnitude = duty.unsigned_abs();
    let toward_positive_x = duty > 0;
    // LOW on the direction pin is +x on the seed rig (from rig.toml).
    let dir_high = if toward_positive_x { !DIRECTION_LOW_IS_POSITIVE_X } else { DIRECTION_LOW_IS_POSITIVE_X };
    let ocr = duty_to_ocr(magnitude);
    unsafe { TC1::steal() }.ocr1a().write(|w| unsafe { w.bits(ocr) });
    PENDING_DIR_HIGH.set(duty != 0 && dir_high);
    PENDING_PWM_ON.set(magnitude != 0);
    if magnitude == 0 {
        return;
    }
    // From a period with OC1A off, connect it now, before the coming period
    // starts: with COM1A = 0 the timer does not set the OC1A latch at BOTTOM,
    // so connected by the overflow handler (after BOTTOM) the first pulse
    // would be lost — a period of no drive each time the motor starts from
    // zero duty (found by the processor-in-the-loop run, docs/pil.md). The
    // latch is low unless the last driven period was at full duty (no
    // compare match cleared it); then the handler connects it as before.
    interrupt::free(|_| {
        let tc1 = unsafe { TC1::steal() };
        if tc1.tccr1a().read().bits() & TCCR1A_COM1A1 == 0 && !LAST_ON_WAS_FULL.get() {
            let dir = if dir_high { DIR_PIN } else { 0 };
            unsafe { PORTB::steal() }.portb().write(|w| unsafe { w.bits(dir) });
            tc1.tccr1a().write(|w| unsafe { w.bits(TCCR1A_COM1A1 | TCCR1A_WGM11) });
        }
    });
    LAST_ON_WAS_FULL.set(ocr > TIMER1_TOP);
}

#[cfg(not(feature = "bench-running"))]
fn read_inputs() -> BoardInputs {
    let (cart_counts, pendulum_counts) = interrupt::free(|_| (CART_COUNTS.get(), PENDULUM_COUNTS.get()));
    let pins = unsafe { PORTD::steal() }.pind().read().bits();
    BoardInputs { cart_counts, pendulum_counts, limit_switch_pressed: pins & LIMIT != 0 }
}

/// Bench build: synthetic counts, a slow triangle of ±8 pendulum counts
/// (±0.05 rad) and ±64 cart counts (±3.8 mm), inside every kill limit.
#[cfg(feature = "bench-running")]
fn read_inputs_bench(seq: u32) -> BoardInputs {
    let phase = (seq & 63) as i32;
    let tri = if phase < 32 { phase - 16 } else { 48 - phase };
    BoardInputs { cart_counts: tri * 4, pendulum_counts: tri / 2, limit_switch_pressed: false }
}

#[cfg(not(any(feature = "bench-running", feature = "start-running")))]
fn new_controller() -> Controller {
    Controller::new(CONFIG)
}

#[cfg(any(feature = "bench-running", feature = "start-running"))]
fn new_controller() -> Controller {
    Controller::new_running(CONFIG, 0, 0)
}

/// Polled transmit, for the header at start-up (before the ring is in use).
fn tx_blocking(line: &[u8]) {
    let usart = unsafe { USART0::steal() };
    for &b in line {
        while usart.ucsr0a().read().bits() & UCSR0A_UDRE0 == 0 {}
        usart.udr0().write(|w| unsafe { w.bits(b) });
    }
}

/// The header, sent once at start-up with polled transmit. Not inlined, so
/// its buffer lives on the stack only while it runs.
#[inline(never)]
fn send_header(reset_flags: u8, start: controllers::Mode) {
    let mut buf = [0u8; 320];
    let header = Header {
        firmware: concat!("firmware-avr/", env!("CARGO_PKG_VERSION")),
        rig_id: RIG_ID,
        rig_fingerprint: RIG_FINGERPRINT,
        gains_hash: GAINS_HASH,
        period_us: PERIOD_US,
        latency_us: LATENCY_US,
        baud: BAUD,
        start_mode: start,
        reset_flags,
    };
    if let Some(n) = telemetry::encode_header(&header, &mut buf) {
        if let Some(line) = buf.get(..n) {
            tx_blocking(line);
        }
    }
}

#[avr_device::entry]
fn main() -> ! {
    // Reset leaves every pin an input: drive the motor pins low first, so
    // the driver sees "off" before anything else runs.
    let dp = unsafe { avr_device::atmega328p::Peripherals::steal() };
    dp.PORTB.portb().write(|w| unsafe { w.bits(0) });
    dp.PORTB.ddrb().write(|w| unsafe { w.bits(DIR_PIN | PWM_PIN) });

    let reset_flags = dp.CPU.mcusr().read().bits();
    dp.CPU.mcusr().write(|w| unsafe { w.bits(0) });

    // Inputs: pull-ups on the encoder lines (open-collector encoders need
    // them, push-pull ones do not mind); none on the switch, which reads
    // HIGH when pressed.
    dp.PORTD.ddrd().write(|w| unsafe { w.bits(0) });
    dp.PORTD.portd().write(|w| unsafe { w.bits(CART_A | CART_B | PEND_A | PEND_B) });

    // UART: U2X0 before UBRR0 (simavr computes the baud when UBRR0 is written).
    dp.USART0.ucsr0a().write(|w| unsafe { w.bits(UCSR0A_U2X0) });
    dp.USART0.ubrr0().write(|w| unsafe { w.bits(UBRR) });
    dp.USART0.ucsr0c().write(|w| unsafe { w.bits(UCSR0C_8N1) });
    dp.USART0.ucsr0b().write(|w| unsafe { w.bits(UCSR0B_TXEN0) });

    // Encoders: INT0 and INT1 on any change.
    dp.EXINT.eicra().write(|w| unsafe { w.bits(EICRA_ANY_CHANGE_INT0_INT1) });
    dp.EXINT.eifr().write(|w| unsafe { w.bits(EIMSK_INT0_INT1) });
    dp.EXINT.eimsk().write(|w| unsafe { w.bits(EIMSK_INT0_INT1) });

    let mut controller = new_controller();
    send_header(reset_flags, controller.mode());
    // SAFETY: every shared value is initialised; handlers are above.
    unsafe { interrupt::enable() };

    // Timer1: fast PWM mode 14 (TOP = ICR1), prescaler 1, OC1A disconnected
    // until the first non-zero duty; tick at SAMPLE_COMPARE, overflow at TOP.
    dp.TC1.tccr1a().write(|w| unsafe { w.bits(TCCR1A_WGM11) });
    dp.TC1.icr1().write(|w| unsafe { w.bits(TIMER1_TOP) });
    dp.TC1.ocr1a().write(|w| unsafe { w.bits(0) });
    dp.TC1.ocr1b().write(|w| unsafe { w.bits(SAMPLE_COMPARE) });
    dp.TC1.tcnt1().write(|w| unsafe { w.bits(0) });
    dp.TC1.tifr1().write(|w| unsafe { w.bits(0xff) });
    dp.TC1.timsk1().write(|w| unsafe { w.bits(TIMSK1_TOIE1 | TIMSK1_OCIE1B) });
    dp.TC1.tccr1b().write(|w| unsafe { w.bits(TCCR1B_WGM13 | TCCR1B_WGM12 | TCCR1B_CS10) });

    let mut seq: u32 = 0;
    let mut dropped: u32 = 0;
    // `bench-loop-cycles`: the previous cycle's whole loop body (step and
    // telemetry) goes into step_cycles instead of the step alone.
    #[cfg(feature = "bench-loop-cycles")]
    let mut loop_cycles: u16 = 0;
    let mut line = [0u8; if MAX_RECORD_LEN > MAX_EVENT_LEN { MAX_RECORD_LEN } else { MAX_EVENT_LEN }];
    loop {
        while !TICK.get() {}
        TICK.set(false);

        let start = unsafe { TC1::steal() }.tcnt1().read().bits();
        #[cfg(not(feature = "bench-running"))]
        let inputs = read_inputs();
        #[cfg(feature = "bench-running")]
        let inputs = read_inputs_bench(seq);
        let now_us = micros();
        let out = controller.step(inputs, now_us);
        set_duty(out.duty);
        #[cfg(not(feature = "bench-loop-cycles"))]
        let step_cycles = cycles_since(start);
        #[cfg(feature = "bench-loop-cycles")]
        let step_cycles = loop_cycles;

        if let Some(event) = out.event {
            let e = EventLine { seq, t_us: now_us, event };
            let sent = match telemetry::encode_event(&e, &mut line) {
                Some(n) => line.get(..n).is_some_and(tx_queue),
                None => false,
            };
            if !sent {
                dropped = dropped.wrapping_add(1);
            }
        }
        let record = Record {
            seq,
            t_us: now_us,
            mode: out.mode,
            cart_counts: inputs.cart_counts,
            pendulum_counts: inputs.pendulum_counts,
            duty: out.duty,
            limit_switch: inputs.limit_switch_pressed,
            dropped,
            step_cycles,
        };
        let sent = match telemetry::encode_record(&record, &mut line) {
            Some(n) => line.get(..n).is_some_and(tx_queue),
            None => false,
        };
        if !sent {
            dropped = dropped.wrapping_add(1);
        }
        seq = seq.wrapping_add(1);
        #[cfg(feature = "bench-loop-cycles")]
        {
            loop_cycles = cycles_since(start);
        }

        #[cfg(feature = "sim")]
        if seq >= SIM_CYCLES {
            set_duty(0);
            while !tx_idle() {}
            motor_off_now();
            halt();
        }
    }
}
