//! Both encoders through INT0 and INT1: every change of channel A is an
//! interrupt, channel B gives the direction (x2 decoding), one counter each.
//! The limit switch is a plain input read at each sample.

use avr_device::atmega328p::{EXINT, PORTD};
use avr_device::interrupt;
use controllers::BoardInputs;
use controllers::encoder::quadrature_x2_step;
use controllers::firmware::pins;

use crate::shared::Shared;

// Every input is on port D (the contract's wiring); INT0 and INT1 are D2
// and D3 on the ATmega328P.
const _: () = assert!(
    pins::CART_A.port == b'D' && pins::CART_B.port == b'D' && pins::PENDULUM_A.port == b'D' && pins::PENDULUM_B.port == b'D' && pins::LIMIT.port == b'D'
);
const _: () = assert!(pins::CART_A.bit == 2 && pins::PENDULUM_A.bit == 3, "channel A of each encoder must be on INT0 (PD2) and INT1 (PD3)");
// The pull-ups below name PD2..PD5: the contract must put the channels there.
const _: () = assert!(pins::CART_B.bit == 4 && pins::PENDULUM_B.bit == 5);
const CART_A: u8 = pins::CART_A.mask();
const CART_B: u8 = pins::CART_B.mask();
const PEND_A: u8 = pins::PENDULUM_A.mask();
const PEND_B: u8 = pins::PENDULUM_B.mask();
const LIMIT: u8 = pins::LIMIT.mask();

/// Encoder counters, written only by INT0 / INT1.
static CART_COUNTS: Shared<i32> = Shared::new(0);
static PENDULUM_COUNTS: Shared<i32> = Shared::new(0);

fn pind() -> u8 {
    // SAFETY: reading PIND has no side effect; PORTD's writes are init's.
    unsafe { PORTD::steal() }.pind().read().bits()
}

/// Inputs with pull-ups on the encoder lines (open-collector encoders need
/// them, push-pull ones do not mind) and none on the switch, which reads
/// HIGH when pressed.
pub fn init_pins(portd: &PORTD) {
    portd.ddrd().reset();
    portd.portd().write(|w| w.pd2().set_bit().pd3().set_bit().pd4().set_bit().pd5().set_bit());
}

/// INT0 and INT1 on any change (taken once interrupts are enabled).
pub fn init_interrupts(exint: &EXINT) {
    exint.eicra().write(|w| w.isc0().val_0x01().isc1().val_0x01());
    exint.eifr().write(|w| w.intf().set(0b11));
    exint.eimsk().write(|w| w.int0().set_bit().int1().set_bit());
}

// Cart encoder: every change of A (D2), B (D4) for the direction.
#[avr_device::interrupt(atmega328p)]
fn INT0() {
    let pins = pind();
    let step = quadrature_x2_step(pins & CART_A != 0, pins & CART_B != 0);
    CART_COUNTS.set(CART_COUNTS.get().wrapping_add(step as i32));
}

// Pendulum encoder: every change of A (D3), B (D5) for the direction.
#[avr_device::interrupt(atmega328p)]
fn INT1() {
    let pins = pind();
    let step = quadrature_x2_step(pins & PEND_A != 0, pins & PEND_B != 0);
    PENDULUM_COUNTS.set(PENDULUM_COUNTS.get().wrapping_add(step as i32));
}

/// The counters and the switch now.
pub fn read() -> BoardInputs {
    let (cart_counts, pendulum_counts) = interrupt::free(|_| (CART_COUNTS.get(), PENDULUM_COUNTS.get()));
    BoardInputs { cart_counts, pendulum_counts, limit_switch_pressed: pind() & LIMIT != 0 }
}

/// Bench build: synthetic counts, a slow triangle of ±8 pendulum counts
/// (±0.05 rad) and ±64 cart counts (±3.8 mm), inside every kill limit.
pub fn read_bench(seq: u32) -> BoardInputs {
    let phase = (seq & 63) as i32;
    let tri = if phase < 32 { phase - 16 } else { 48 - phase };
    BoardInputs { cart_counts: tri * 4, pendulum_counts: tri / 2, limit_switch_pressed: false }
}
