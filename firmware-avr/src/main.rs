//! Cart-pole firmware for the Arduino Uno (ATmega328P at 16 MHz).
//!
//! Hardware edges only, one module per peripheral: [`timer`] (Timer1: the
//! PWM, the control tick and its time stamp), [`encoders`] (INT0/INT1 and the limit
//! switch), [`uart`] (the telemetry ring). Everything that decides
//! anything (supervisor, estimators, LQR, force → duty, the telemetry line
//! format) comes from the shared `controllers` crate, the wiring and clock
//! from its firmware contract (`controllers::firmware`), and the constants
//! from build.rs, computed from the rig files, so the twin runs the logic
//! and the numbers that are flashed. docs/firmware.md describes pins,
//! timers and the loop; docs/serial-log.md the serial log.
#![no_std]
#![no_main]
#![feature(abi_avr_interrupt)]

use core::panic::PanicInfo;

use avr_device::atmega328p::{CPU, Peripherals};
use avr_device::interrupt;
use controllers::Controller;
use controllers::firmware::BAUD;
use controllers::telemetry::{self, EventLine, Header, MAX_EVENT_LEN, MAX_RECORD_LEN, Record};

mod encoders;
mod shared;
mod timer;
mod uart;
mod variant;

use variant::{START_MODE, STEP_CYCLES, StepCycles};

include!(concat!(env!("OUT_DIR"), "/rig_config.rs"));

// avr-libc's float routines (≈5× faster than compiler_builtins' soft
// float): an empty block naming libm puts -lm where the linker takes its
// __addsf3, __mulsf3, ... before compiler_builtins'.
#[link(name = "m")]
unsafe extern "C" {}

/// Interrupts off, sleep for good (ends a simavr run).
fn halt() -> ! {
    interrupt::disable();
    // SAFETY: nothing else touches SMCR.
    unsafe { CPU::steal() }.smcr().write(|w| w.se().set_bit());
    loop {
        avr_device::asm::sleep();
    }
}

#[panic_handler]
fn panic(_info: &PanicInfo) -> ! {
    interrupt::disable();
    timer::motor_off_now();
    halt();
}

/// The controller as the build starts it (`variant::START_MODE`).
const fn new_controller() -> Controller {
    if variant::START_RUNNING { Controller::new_running(CONFIG, 0, 0) } else { Controller::new(CONFIG) }
}

/// The law's arithmetic, chosen when the firmware is built
/// (`FIRMWARE_ARITHMETIC`, resolved by build.rs): the step keeps that law's
/// code only (`Controller::step_board`).
const INTEGER_LAW: bool = matches!(CONFIG.balance.arithmetic, controllers::Arithmetic::Integer);

/// The controller, built at compile time into `.data`. On the loop's stack
/// it cost its own 576 bytes plus the configuration's image in `.data` and
/// the temporaries of building it: the RAM never touched was 201 B of 2048
/// (measured in simavr, docs/firmware.md "RAM, measured").
static mut CONTROLLER: Controller = new_controller();

/// The header, sent once at start-up with polled transmit, byte by byte as
/// it is encoded: no line buffer on the stack.
#[inline(never)]
fn send_header(reset_flags: u8, start: controllers::Mode) {
    let header = Header {
        firmware: concat!("firmware-avr/", env!("CARGO_PKG_VERSION")),
        rig_id: RIG_ID,
        rig_fingerprint: RIG_FINGERPRINT,
        gains_hash: GAINS_HASH,
        period_us: PERIOD_US,
        latency_us: LATENCY_US,
        baud: BAUD,
        start_mode: start,
        swing_up: CONFIG.swing_up.is_some(),
        reset_flags,
    };
    telemetry::stream_header(&header, &mut uart::Polled);
}

#[avr_device::entry]
fn main() -> ! {
    // SAFETY: the one place the peripherals are taken; the modules' ISRs
    // and helpers steal only the registers they own.
    let dp = unsafe { Peripherals::steal() };
    timer::motor_pins_init(&dp.PORTB);
    let reset_flags = dp.CPU.mcusr().read().bits();
    dp.CPU.mcusr().reset();
    encoders::init_pins(&dp.PORTD);
    uart::init(&dp.USART0);
    encoders::init_interrupts(&dp.EXINT);

    // The header first, from a frame of its own, then the loop's frame.
    send_header(reset_flags, START_MODE);
    control_loop(&dp.TC1)
}

/// The control loop, in its own frame (see `main`).
#[inline(never)]
fn control_loop(tc1: &avr_device::atmega328p::TC1) -> ! {
    // SAFETY: the one reference to CONTROLLER, taken once here in a loop
    // that never returns; no interrupt handler touches it.
    let controller = unsafe { &mut *core::ptr::addr_of_mut!(CONTROLLER) };
    if controller.mode() != START_MODE {
        // The header said otherwise: never run a firmware that lies.
        panic!();
    }
    // SAFETY: every shared value is initialised; handlers are in place.
    unsafe { interrupt::enable() };
    timer::start(tc1);

    let mut seq: u32 = 0;
    let mut dropped: u32 = 0;
    // The previous cycle's loop body or record encoding, for the bench
    // builds that report it in step_cycles (`variant::STEP_CYCLES`).
    let mut loop_cycles: u16 = 0;
    let mut encode_cycles: u16 = 0;
    let mut line = [0u8; if MAX_RECORD_LEN > MAX_EVENT_LEN { MAX_RECORD_LEN } else { MAX_EVENT_LEN }];
    loop {
        // The sample's time stamp is its tick's instant (timer::wait_tick).
        let now_us = timer::wait_tick();

        let start = timer::count();
        let inputs = if variant::BENCH_INPUTS { encoders::read_bench(seq) } else { encoders::read() };
        let out = controller.step_board::<INTEGER_LAW>(inputs, now_us);
        timer::set_duty(out.duty);
        let step_cycles = match STEP_CYCLES {
            StepCycles::Step => timer::cycles_since(start),
            StepCycles::Loop => loop_cycles,
            StepCycles::Encode => encode_cycles,
        };
        // The duty is out: the rest of the step (the balancing filter's
        // prior, the integer law's integral sum) costs no latency.
        if INTEGER_LAW {
            controller.finish_integer_step();
        } else {
            controller.finish_step();
        }

        if let Some(event) = out.event {
            let e = EventLine { seq, t_us: now_us, event };
            let encoded = telemetry::encode_event(&e, &mut line);
            uart::queue_encoded(&line, encoded, &mut dropped);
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
        if STEP_CYCLES == StepCycles::Encode {
            let encode_start = timer::count();
            let encoded = telemetry::encode_record(&record, &mut line);
            encode_cycles = timer::cycles_since(encode_start);
            uart::queue_encoded(&line, encoded, &mut dropped);
        } else {
            let encoded = telemetry::encode_record(&record, &mut line);
            uart::queue_encoded(&line, encoded, &mut dropped);
        }
        seq = seq.wrapping_add(1);
        if STEP_CYCLES == StepCycles::Loop {
            loop_cycles = timer::cycles_since(start);
        }

        if let Some(cycles) = variant::HALT_AFTER_CYCLES
            && seq >= cycles
        {
            timer::set_duty(0);
            while !uart::idle() {}
            timer::motor_off_now();
            halt();
        }
    }
}
