//! Timer1 does all the timing. It counts CPU cycles in fast PWM mode 14
//! with TOP = one control period (2 ms = 32 000 cycles): its output OC1A
//! (D9) is the motor PWM at the control rate; its compare B interrupt,
//! LATENCY_US before the period ends, is the control tick (it stamps the
//! tick's instant and raises a flag); its overflow interrupt advances the
//! period's start and applies the direction at the same period boundary at
//! which the hardware loads the new duty; TCNT1 itself gives the step's
//! cycles.

use avr_device::atmega328p::{PORTB, TC1};
use avr_device::interrupt;
use controllers::firmware::{pins, pwm_compare};

use crate::shared::Shared;
use crate::{CONFIG, DIRECTION_LOW_IS_POSITIVE_X, PERIOD_CYCLES, PERIOD_US, SAMPLE_COMPARE};

// The driver's pins are PB0 (direction) and PB1 (OC1A, the PWM), as the
// contract wires them; the writes below name them.
const _: () = assert!(pins::DIRECTION.port == b'B' && pins::DIRECTION.bit == 0 && pins::PWM.port == b'B' && pins::PWM.bit == 1);

pub const TIMER1_TOP: u16 = (PERIOD_CYCLES - 1) as u16;

/// |duty| (counts of pwm_max) → OCR1A, in 16.16 fixed point: the same
/// fraction of the 32 000-cycle period as of pwm_max, rounded to the nearest
/// cycle; every one of the 256 duties maps to its own compare value.
const OCR_SCALE: u32 = (((PERIOD_CYCLES as u64) << 17) / CONFIG.pwm_max as u64).div_ceil(2) as u32;
const fn duty_to_ocr(magnitude: u16) -> u16 {
    ((magnitude as u32 * OCR_SCALE + (1 << 15)) >> 16) as u16
}
const _: () = {
    // The fast fixed-point form is the contract's compare formula, checked
    // at compile time for every duty the controller can command.
    assert!(CONFIG.pwm_max > 0 && CONFIG.pwm_max <= 255);
    let max = CONFIG.pwm_max as u32;
    let mut d = 0;
    while d <= max {
        assert!(duty_to_ocr(d as u16) as u32 == pwm_compare(d, max, PERIOD_CYCLES));
        d += 1;
    }
};
const _: () = assert!(SAMPLE_COMPARE < TIMER1_TOP);

/// Raised by TIMER1_COMPB, cleared by the main loop.
static TICK: Shared<bool> = Shared::new(false);
/// The last tick's instant in µs since Timer1 started (wrapping), written
/// by TIMER1_COMPB: the time stamp of the sample taken at that tick.
static TICK_US: Shared<u32> = Shared::new(0);
/// The tick's offset into its period, µs (TCNT1/16 at TCNT1 = SAMPLE_COMPARE,
/// rounded down as an Arduino micros() would read it).
const SAMPLE_US: u32 = (SAMPLE_COMPARE >> 4) as u32;
/// µs since Timer1 started, at the start of the current period (TIMER1_OVF).
static PERIOD_START_US: Shared<u32> = Shared::new(0);
/// Direction level the overflow handler puts on D8 at the period boundary.
static PENDING_DIR_HIGH: Shared<bool> = Shared::new(false);
/// Whether OC1A drives D9 from the next period (off for duty 0: fast PWM
/// with OCR1A = 0 would still give a one-cycle pulse per period).
static PENDING_PWM_ON: Shared<bool> = Shared::new(false);
/// Whether the last period OC1A drove had full duty: no compare match
/// cleared the OC1A latch, so it is still high.
static LAST_ON_WAS_FULL: Shared<bool> = Shared::new(false);

fn tc1() -> TC1 {
    // SAFETY: Timer1 is this module's; the main loop and the two handlers
    // write disjoint registers or do so inside `interrupt::free`.
    unsafe { TC1::steal() }
}

fn portb() -> PORTB {
    // SAFETY: PORTB carries only the driver's two pins, written here.
    unsafe { PORTB::steal() }
}

/// TCCR1A with OC1A connected (clear on compare match) or not, mode 14's
/// low bits.
fn connect_oc1a(tc1: &TC1, on: bool) {
    tc1.tccr1a().write(|w| {
        let w = w.wgm1().set(0b10);
        if on { w.com1a().match_clear() } else { w.com1a().disconnected() }
    });
}

fn oc1a_connected(tc1: &TC1) -> bool {
    tc1.tccr1a().read().com1a().is_match_clear()
}

/// Motor pins low and outputs, before anything else runs (reset leaves
/// every pin an input: the driver sees "off" first).
pub fn motor_pins_init(portb: &PORTB) {
    portb.portb().reset();
    portb.ddrb().write(|w| w.pb0().set_bit().pb1().set_bit());
}

/// Fast PWM mode 14 (TOP = ICR1), prescaler 1, OC1A disconnected until the
/// first non-zero duty; tick at SAMPLE_COMPARE, overflow at TOP.
pub fn start(tc1: &TC1) {
    connect_oc1a(tc1, false);
    tc1.icr1().write(|w| w.set(TIMER1_TOP));
    tc1.ocr1a().write(|w| w.set(0));
    tc1.ocr1b().write(|w| w.set(SAMPLE_COMPARE));
    tc1.tcnt1().write(|w| w.set(0));
    tc1.tifr1().write(|w| w.tov1().set_bit().ocf1a().set_bit().ocf1b().set_bit().icf1().set_bit());
    tc1.timsk1().write(|w| w.toie1().set_bit().ocie1b().set_bit());
    tc1.tccr1b().write(|w| w.wgm1().set(0b11).cs1().direct());
}

// The control tick: its instant and the flag. The instant is the
// period's start plus the compare's offset, a whole number of periods from
// the last one: reading micros() in the loop instead put the encoders'
// and the UART's interrupts into the stamp (±8 µs), which made the
// backward difference's span change from step to step, and each change
// cost the step a division (docs/firmware.md, "Where the step's cycles go").
#[avr_device::interrupt(atmega328p)]
fn TIMER1_COMPB() {
    TICK_US.set(PERIOD_START_US.get().wrapping_add(SAMPLE_US));
    TICK.set(true);
}

// At TOP: the next period starts, and the hardware loads the new OCR1A at
// BOTTOM; put the direction and the PWM connection that belong to it.
#[avr_device::interrupt(atmega328p)]
fn TIMER1_OVF() {
    PERIOD_START_US.set(PERIOD_START_US.get().wrapping_add(PERIOD_US));
    portb().portb().write(|w| w.pb0().bit(PENDING_DIR_HIGH.get()));
    connect_oc1a(&tc1(), PENDING_PWM_ON.get());
}

/// Waits for the next control tick, takes it and returns its instant in µs
/// since Timer1 started (wrapping after 2³² µs like Arduino's micros()).
pub fn wait_tick() -> u32 {
    while !TICK.get() {}
    TICK.set(false);
    // The handler writes the stamp once a period, so it is not changing
    // now; the critical section is the Shared protocol for multi-byte reads.
    interrupt::free(|_| TICK_US.get())
}

/// Timer1's count now.
pub fn count() -> u16 {
    tc1().tcnt1().read().bits()
}

/// Timer1 cycles since `start` (valid below one period).
pub fn cycles_since(start: u16) -> u16 {
    let now = count();
    if now >= start { now - start } else { now + (TIMER1_TOP - start) + 1 }
}

/// Motor off at once: OC1A disconnected, Timer1 stopped, D8 and D9 low.
pub fn motor_off_now() {
    let tc1 = tc1();
    tc1.timsk1().reset();
    tc1.tccr1a().reset();
    tc1.tccr1b().reset();
    portb().portb().reset();
}

/// Sets the signed duty: the compare value now (the hardware loads it at
/// the next period start), direction and PWM connection through the
/// overflow handler at that same instant.
pub fn set_duty(duty: i16) {
    let magnitude = duty.unsigned_abs();
    let toward_positive_x = duty > 0;
    // The wiring says which level of the direction pin is +x (rig.toml).
    let dir_high = if toward_positive_x { !DIRECTION_LOW_IS_POSITIVE_X } else { DIRECTION_LOW_IS_POSITIVE_X };
    let ocr = duty_to_ocr(magnitude);
    tc1().ocr1a().write(|w| w.set(ocr));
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
        let tc1 = tc1();
        if !oc1a_connected(&tc1) && !LAST_ON_WAS_FULL.get() {
            portb().portb().write(|w| w.pb0().bit(dir_high));
            connect_oc1a(&tc1, true);
        }
    });
    LAST_ON_WAS_FULL.set(ocr > TIMER1_TOP);
}
