//! Bringing the firmware up: load the ELF into a new ATmega328P, boot it
//! until it has sent its header, check it can do the run, and place the
//! twin's t = 0.

use std::path::Path;

use avrsim::{Avr, RunState};
use controllers::Mode;
use controllers::firmware::{F_CPU_HZ, FirmwareNeeds, StartMode, pins as wiring};
use model::State;
use serial_log::HeaderLine;

use super::{DRIVE_STEP_CYCLES, FirmwareBoard, PinNoise, audit, pin, uart};
use crate::driver::ns_to_cycles;
use crate::error::TwinError;
use crate::sensors::{QuadratureEdges, Sensors};

/// How long a firmware may take to send its header after reset, ns.
const HEADER_WITHIN_NS: u64 = 50_000_000;
/// The AVR runs in chunks of this many cycles while nothing is driven.
const CHUNK_CYCLES: u64 = 16_000;

/// The ELF in a new ATmega328P at the contract's clock.
fn load(elf: &Path) -> Result<Avr, TwinError> {
    Avr::load(elf, "atmega328p", F_CPU_HZ).map_err(|e| match e {
        avrsim::AvrError::NoSimavr => TwinError::Input(format!(
            "{}: this twin was built without processor-in-the-loop support: install libsimavr-dev and libelf-dev, then `cargo build --release -p twin --features pil` (docs/pil.md)",
            elf.display()
        )),
        e => TwinError::Input(format!("{}: {e}", elf.display())),
    })
}

fn no_header(elf: &Path) -> TwinError {
    TwinError::Input(format!("{}: no telemetry header within 50 ms of reset: is this the cart-pole firmware (docs/serial-log.md)?", elf.display()))
}

/// The telemetry header of a firmware ELF: it is booted in simavr until it
/// has sent its header (at most 50 ms of AVR time), with every input low.
pub fn read_header(elf: &Path) -> Result<HeaderLine, TwinError> {
    let mut avr = load(elf)?;
    let mut uart = uart::Uart::new();
    uart.boot_done();
    while avr.cycle() < ns_to_cycles(HEADER_WITHIN_NS) {
        let to = avr.cycle() + CHUNK_CYCLES;
        if avr.run_until(to, &[]) == RunState::Crashed {
            return Err(TwinError::Firmware(format!("{}: crashed in simavr at cycle {} (pc 0x{:04x})", elf.display(), avr.cycle(), avr.pc())));
        }
        if let Some(h) = uart.take(&mut avr).header {
            return Ok(h);
        }
    }
    Err(no_header(elf))
}

impl FirmwareBoard {
    /// Loads `elf`, boots it and returns it with the twin's t = 0 at the
    /// cycle where the run starts; `needs` says what the run needs of it.
    ///
    /// A firmware that starts in HOMING (the one that is flashed) is switched
    /// on with the rig at the run's initial state: t = 0 is the reset.
    /// One that starts in RUNNING (`start-running`) takes x = 0 and θ = 0
    /// at its power-up counts, as a native board started running does: it is
    /// switched on with the pendulum upright and the cart centred, and while
    /// it runs the twin moves the encoders to the initial state (a hand
    /// placing the rig, 50 ms) and holds them for 100 ms, so its velocity
    /// estimates have settled at 0 when the twin lets go at t = 0. The plant
    /// does not move during the boot; the duties then are ignored.
    pub fn start(elf: &Path, initial: &State, needs: &FirmwareNeeds, sensors: &mut Sensors, duty_cap: i16, full_duty: i16) -> Result<FirmwareBoard, TwinError> {
        let mut avr = load(elf)?;
        let expect_running = needs.start == StartMode::Running;
        let power_on = if expect_running { State::default() } else { *initial };
        let cart = QuadratureEdges::of(sensors.cart_encoder(), sensors.cart_shaft_rad(power_on.x_m));
        let pendulum = QuadratureEdges::of(sensors.pendulum_encoder(), power_on.theta_rad);
        let switch = sensors.parts_mut().2;
        switch.reset(power_on.x_m);
        let switch_high = switch.is_pressed();
        let input = |avr: &mut Avr, p, high| avr.set_input(pin(p), high).map_err(|e| TwinError::Firmware(format!("{}: {e}", elf.display())));
        let (ca, cb) = cart.levels();
        let (pa, pb) = pendulum.levels();
        input(&mut avr, wiring::CART_A, ca)?;
        input(&mut avr, wiring::CART_B, cb)?;
        input(&mut avr, wiring::PENDULUM_A, pa)?;
        input(&mut avr, wiring::PENDULUM_B, pb)?;
        input(&mut avr, wiring::LIMIT, switch_high)?;
        for p in [wiring::DIRECTION, wiring::PWM] {
            avr.watch_output(pin(p)).map_err(|e| TwinError::Firmware(format!("{}: {e}", elf.display())))?;
        }
        let mut board = FirmwareBoard {
            avr,
            cart,
            pendulum,
            switch_high,
            c0: 0,
            pwm_high: false,
            direction_high: false,
            uart: uart::Uart::new(),
            audit: audit::Audit::new(elf, full_duty),
            noise: PinNoise::default(),
            carried: None,
            duty_cap,
            latency_ns: 0,
            edges: Vec::new(),
            channel_edges: Vec::new(),
            changes: Vec::new(),
            avr_wall_s: 0.0,
        };
        // Boot until the header has been sent (≈ 2.5 ms at 1 Mbaud).
        let mut header = None;
        let mut last_mode = None;
        while header.is_none() && board.avr.cycle() < ns_to_cycles(HEADER_WITHIN_NS) {
            let to = board.avr.cycle() + CHUNK_CYCLES;
            board.run_avr(to, &[])?;
            header = board.take_uart().header;
        }
        let header = header.ok_or_else(|| no_header(elf))?;
        needs.check(header.start_mode, header.swing_up, header.gains_hash).map_err(|why| TwinError::Input(format!("{}: {why}", elf.display())))?;
        if expect_running {
            // The hand: 50 ms to the initial state, then 100 ms still.
            let from = board.avr.cycle();
            let sweep = ns_to_cycles(50_000_000);
            let hold = ns_to_cycles(100_000_000);
            let mut c = from;
            while c < from + sweep {
                let to = (c + CHUNK_CYCLES).min(from + sweep);
                board.edges.clear();
                let mut k = c;
                while k < to {
                    let f = (k - from) as f64 / sweep as f64;
                    let s = State { theta_rad: initial.theta_rad * f, x_m: initial.x_m * f, ..State::default() };
                    board.drive_edges(&s, k, (k - from) / DRIVE_STEP_CYCLES, 0, sensors);
                    k += DRIVE_STEP_CYCLES;
                }
                let edges = std::mem::take(&mut board.edges);
                board.run_avr(to, &edges)?;
                board.edges = edges;
                last_mode = board.take_uart().records.last().map(|r| r.mode).or(last_mode);
                c = to;
            }
            board.edges.clear();
            board.drive_edges(initial, c, 0, 0, sensors);
            let edges = std::mem::take(&mut board.edges);
            board.run_avr(c + 1, &edges)?;
            board.edges = edges;
            let end = c + hold;
            while board.avr.cycle() < end {
                let to = (board.avr.cycle() + CHUNK_CYCLES).min(end);
                board.run_avr(to, &[])?;
                last_mode = board.take_uart().records.last().map(|r| r.mode).or(last_mode);
            }
            if let Some(Mode::Killed(k)) = last_mode {
                return Err(TwinError::Firmware(format!("{}: the firmware killed itself ({}) while the rig was moved into the initial state", elf.display(), k.as_str())));
            }
            // t = 0 on one of the firmware's sample instants (the control
            // tick, latency before a PWM period starts), where a native
            // board's first tick is: the two boards then sample the same
            // motion at the same times.
            let latency_cycles = header.latency_us as u64 * (F_CPU_HZ as u64 / 1_000_000);
            let Some(tp) = board.avr.timer_period(pin(wiring::PWM)).filter(|t| t.period_cycles > latency_cycles) else {
                return Err(TwinError::Input(format!("{}: no timer drives the PWM pin ({}) after boot: is this the cart-pole firmware?", elf.display(), pin(wiring::PWM))));
            };
            let now = board.avr.cycle();
            let mut tick = tp.start_cycle + tp.period_cycles - latency_cycles;
            while tick < now {
                tick += tp.period_cycles;
            }
            while board.avr.cycle() < tick {
                let to = (board.avr.cycle() + CHUNK_CYCLES).min(tick);
                board.run_avr(to, &[])?;
                board.take_uart();
            }
        }
        if let Some(tp) = board.avr.timer_period(pin(wiring::PWM)) {
            board.audit.pwm_phase_cycles = tp.start_cycle % tp.period_cycles.max(1);
            board.audit.pwm_period_cycles = tp.period_cycles;
        }
        board.c0 = board.avr.cycle();
        board.uart.boot_done();
        board.audit.start_run();
        board.changes.clear();
        board.avr.drain_pin_changes(&mut board.changes);
        board.pwm_high = board.avr.output_level(pin(wiring::PWM)).unwrap_or(false);
        board.direction_high = board.avr.output_level(pin(wiring::DIRECTION)).unwrap_or(false);
        board.latency_ns = header.latency_us as u64 * 1000;
        let period_ns = header.period_us as u64 * 1000;
        board.noise = PinNoise { period_ns, ramp_ns: period_ns / 2, on: sensors.has_jitter(), ..PinNoise::default() };
        let r = &mut board.audit.report;
        r.boot_cycles = board.c0;
        r.firmware = header.firmware.clone();
        r.start_mode = StartMode::of(header.start_mode, header.swing_up).map_or(header.start_mode.as_str(), StartMode::as_str).to_string();
        r.gains_hash = header.gains_hash;
        r.period_us = header.period_us;
        r.latency_us = header.latency_us;
        r.deadline_cycles = header.latency_us as u64 * (F_CPU_HZ as u64 / 1_000_000);
        Ok(board)
    }
}
