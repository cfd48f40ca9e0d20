//! Cart-pole firmware for the Arduino Uno (ATmega328P at 16 MHz).
//!
//! Hardware edges only: pins, timers, interrupts, UART. Everything that
//! decides anything (supervisor, estimator, LQR, force → duty) comes from the
//! shared `controllers` crate, so the twin runs the logic that is flashed.
//!
//! This is the skeleton: it puts the motor driver in a safe state at reset
//! and links the shared controller so its code size is real. The control loop,
//! encoders, PWM and telemetry arrive with the firmware issue.
#![no_std]
#![no_main]

use panic_halt as _;

use avr_device::atmega328p::Peripherals;
use controllers::{BoardInputs, Controller, ControllerConfig};

/// Motor direction on D8 (PB0) and PWM on D9 (PB1), as on the seed rig.
const DIR_PIN: u8 = 1 << 0;
const PWM_PIN: u8 = 1 << 1;

#[avr_device::entry]
fn main() -> ! {
    // Reset leaves every pin an input; drive the motor pins low at once so
    // the driver sees "off" before anything else runs.
    let dp = Peripherals::take().unwrap_or_else(|| loop {});
    dp.PORTB.portb().write(|w| unsafe { w.bits(0) });
    dp.PORTB.ddrb().write(|w| unsafe { w.bits(DIR_PIN | PWM_PIN) });

    let mut controller = Controller::new(ControllerConfig::seed());
    // With no inputs wired yet the supervisor would start homing; the skeleton
    // only runs one step so the controller's code is linked and measured, and
    // keeps the motor off regardless of what it asks for.
    let out = controller.step(BoardInputs { cart_counts: 0, pendulum_counts: 0, limit_switch_pressed: false }, 0);
    core::hint::black_box(out.duty);
    loop {
        avr_device::asm::sleep();
    }
}
