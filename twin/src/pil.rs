//! Processor in the loop: the firmware ELF, running in simavr, is the board.
//!
//! The twin drives the chip's pins as the rig's world would — quadrature
//! edges on both encoders' A/B pins at the AVR cycle where the motion
//! crosses them, the limit switch level — and reads the motor driver's pins
//! back: the direction pin and the PWM pin (OC1A) at the cycle each changes.
//! The plant's motor then sees the pulse train itself (full supply voltage
//! while the PWM pin is high, the driver's brake while it is low), so the
//! averaging the software-in-the-loop board assumes is not assumed here.
//! The firmware's UART is parsed as it is sent, with the same parser the
//! replay of a captured log uses.
//!
//! Time: AVR cycle `c` is twin time `(c − c0) / f_cpu`; `c0` is the cycle at
//! which the twin's t = 0 falls (after the boot, see [`FirmwareBoard::start`]).
//! Within a physics step the pins are driven from the state extrapolated
//! from the step's start (the same second-order prediction the SIL loop
//! samples with), at 1 µs resolution — an edge lands at most 16 cycles late,
//! far below an encoder count's duration at any speed the rig reaches.

use std::path::Path;
use std::time::Instant;

use avrsim::{Avr, Pin, PinChange, PinEdge, RunState};
use controllers::telemetry::{EventLine, Record};
use controllers::{Event, Mode};
use model::{Rig, State};
use serde::Serialize;
use serial_log::stream::{LineSplitter, RawLine};
use serial_log::{HeaderLine, Line, parse_line};

use crate::sensors::LimitSwitch;

/// The seed wiring (docs/firmware.md, "Pins"): what the firmware reads and drives.
pub mod pins {
    use avrsim::Pin;
    pub const CART_A: Pin = Pin::new('D', 2);
    pub const CART_B: Pin = Pin::new('D', 4);
    pub const PENDULUM_A: Pin = Pin::new('D', 3);
    pub const PENDULUM_B: Pin = Pin::new('D', 5);
    /// HIGH = pressed.
    pub const LIMIT: Pin = Pin::new('D', 6);
    pub const DIRECTION: Pin = Pin::new('B', 0);
    /// OC1A.
    pub const PWM: Pin = Pin::new('B', 1);
}

pub const F_CPU_HZ: u32 = 16_000_000;
/// Pin-drive resolution inside a physics step, cycles (1 µs).
const DRIVE_STEP_CYCLES: u64 = 16;
/// The limit switch is queried every this many drive steps (20 µs).
const SWITCH_EVERY: u64 = 20;

/// Nanoseconds of AVR time from a cycle count at 16 MHz (62.5 ns per cycle).
fn cycles_to_ns(c: u64) -> u64 {
    c * 125 / 2
}

fn ns_to_cycles(ns: u64) -> u64 {
    ns * 2 / 125
}

/// One encoder's two channels generated from its shaft angle.
///
/// The quadrature state index q = ⌊φ · 2·cpr / 2π⌋ (cpr: the x2 counts per
/// revolution), so channel A changes exactly at the angles where the twin's
/// counting encoder ([`crate::sensors::Encoder`]) counts: the firmware's
/// x2 decoding of these edges gives the SIL board's counts. A leads B in
/// the direction the counter increases (`controllers::encoder::quadrature_x2_step`).
#[derive(Debug, Clone)]
pub struct QuadratureEdges {
    states_per_rad: f64,
    counts_increase_with_angle: bool,
    q: i64,
    a: Pin,
    b: Pin,
}

impl QuadratureEdges {
    pub fn new(counts_per_rev: u32, counts_increase_with_angle: bool, angle_rad: f64, a: Pin, b: Pin) -> QuadratureEdges {
        let states_per_rad = 2.0 * counts_per_rev as f64 / std::f64::consts::TAU;
        QuadratureEdges { states_per_rad, counts_increase_with_angle, q: (angle_rad * states_per_rad).floor() as i64, a, b }
    }

    /// (A, B) for a state index.
    pub fn levels_of(&self, q: i64) -> (bool, bool) {
        let a = (q >> 1) & 1 == 1;
        let b = ((q - 1) >> 1) & 1 == 1;
        (a, if self.counts_increase_with_angle { b } else { !b })
    }

    pub fn levels(&self) -> (bool, bool) {
        self.levels_of(self.q)
    }

    /// Move the shaft to `angle_rad` at `cycle`: one edge per state passed
    /// (a jump of several states — never at the rig's speeds and 1 µs steps
    /// — is spread one cycle apart so the decoder sees a legal sequence).
    pub fn follow(&mut self, angle_rad: f64, cycle: u64, out: &mut Vec<PinEdge>) {
        let target = (angle_rad * self.states_per_rad).floor() as i64;
        let mut c = cycle;
        while self.q != target {
            let (a0, b0) = self.levels();
            self.q += (target - self.q).signum();
            let (a1, b1) = self.levels();
            if a1 != a0 {
                out.push(PinEdge { cycle: c, pin: self.a, high: a1 });
            }
            if b1 != b0 {
                out.push(PinEdge { cycle: c, pin: self.b, high: b1 });
            }
            c += 1;
        }
    }
}

/// What the simulator measured about the firmware during a run.
#[derive(Debug, Clone, Default, Serialize)]
pub struct PilReport {
    pub elf: String,
    pub firmware: String,
    pub start_mode: String,
    pub gains_hash: String,
    pub period_us: u32,
    pub latency_us: u32,
    /// AVR cycles simulated before the twin's t = 0 (boot, and for a
    /// firmware that starts running, the hand moving the rig into place).
    pub boot_cycles: u64,
    pub records: u64,
    pub damaged_lines: u64,
    /// Records the firmware reports as not sent (its `dropped` counter), and seq gaps seen.
    pub dropped_records: u32,
    pub missing_records: u64,
    /// The control step's cycles (the record's step_cycles), in RUNNING.
    pub step_cycles_running_mean: f64,
    pub step_cycles_running_max: u32,
    pub step_cycles_max: u32,
    /// The lead the step must finish within (latency_us in cycles), and
    /// how many steps overran it (their duty reached the pin a period late).
    pub deadline_cycles: u64,
    pub missed_deadlines: u64,
    /// Sample-instant jitter: largest |Δt_us − period_us| between records, µs.
    pub sample_jitter_max_us: u32,
    /// Encoder interrupt latency (edge → vector), cycles, and edges lost.
    pub int0_latency_max_cycles: u64,
    pub int0_latency_mean_cycles: f64,
    pub int1_latency_max_cycles: u64,
    pub int1_latency_mean_cycles: f64,
    pub missed_encoder_edges: u64,
    /// Of those, on the cart (INT0) and the pendulum (INT1).
    pub missed_cart_edges: u64,
    pub missed_pendulum_edges: u64,
    pub input_edges: u64,
    /// The PWM pin's high time in each period against the duty the record
    /// of that period's step commanded (compare value + 1 cycles, the
    /// whole period at full duty, none at 0): periods checked, periods off
    /// by more than one cycle, and the largest difference in cycles.
    pub pwm_periods_checked: u64,
    pub pwm_periods_off: u64,
    pub pwm_high_error_max_cycles: u64,
    pub pwm_pulses: u64,
    pub avr_cycles: u64,
    /// Simulated AVR cycles per wall second of the simulator alone.
    pub avr_cycles_per_s: f64,
    pub ended: Option<String>,
}

/// What one physics step of the firmware produced.
#[derive(Debug, Default)]
pub struct PilStep {
    /// (twin ns, signed duty at the driver): the PWM pulse train's level changes.
    pub commands: Vec<(u64, i16)>,
    pub records: Vec<Record>,
    pub events: Vec<EventLine>,
}

/// The ELF in a new ATmega328P at 16 MHz.
fn load(elf: &Path) -> Result<Avr, String> {
    Avr::load(elf, "atmega328p", F_CPU_HZ).map_err(|e| match e {
        avrsim::AvrError::NoSimavr => format!(
            "--firmware {}: this twin was built without processor-in-the-loop support: install libsimavr-dev and libelf-dev, then `cargo build --release -p twin --features pil` (docs/pil.md)",
            elf.display()
        ),
        e => format!("--firmware: {e}"),
    })
}

/// The telemetry header of a firmware ELF: it is booted in simavr until it
/// has sent its header (at most 50 ms of AVR time), with every input low.
pub fn read_header(elf: &Path) -> Result<HeaderLine, String> {
    let mut avr = load(elf)?;
    let mut splitter = LineSplitter::new();
    let mut bytes = Vec::new();
    let mut header = None;
    while header.is_none() && avr.cycle() < ns_to_cycles(50_000_000) {
        let to = avr.cycle() + 16_000;
        if avr.run_until(to, &[]) == RunState::Crashed {
            return Err(format!("--firmware {}: crashed in simavr at cycle {} (pc 0x{:04x})", elf.display(), avr.cycle(), avr.pc()));
        }
        bytes.clear();
        avr.drain_uart(&mut bytes);
        splitter.push(&bytes, |_, raw| {
            if let RawLine::Complete(l) = raw
                && let Ok(Line::Header(h)) = parse_line(l)
            {
                header.get_or_insert(h);
            }
        });
    }
    header.ok_or_else(|| format!("--firmware {}: no telemetry header within 50 ms of reset: is this the cart-pole firmware (docs/serial-log.md)?", elf.display()))
}

pub struct FirmwareBoard {
    avr: Avr,
    cart: QuadratureEdges,
    pendulum: QuadratureEdges,
    switch: LimitSwitch,
    switch_high: bool,
    pulley_radius_m: f64,
    direction_low_is_positive_x: bool,
    full_duty: i16,
    c0: u64,
    pwm_high: bool,
    direction_high: bool,
    splitter: LineSplitter,
    header: Option<HeaderLine>,
    last_seq: Option<u32>,
    last_t_us: Option<u32>,
    running_sum: f64,
    running_n: u64,
    last_rise: Option<u64>,
    /// The PWM pin's high intervals (rise, fall) and each record's (sample
    /// time in µs since reset, unwrapped; duty; cycle it was parsed at),
    /// matched in [`FirmwareBoard::finish`].
    pwm_high_intervals: Vec<(u64, u64)>,
    record_duties: Vec<(u64, i16, u64)>,
    t_us_unwrapped: u64,
    /// The PWM timer's period start modulo its period, and the period.
    pwm_phase_cycles: u64,
    pwm_period_cycles: u64,
    /// The pins' position at the end of the last step (x, θ), as predicted.
    carried: Option<(f64, f64)>,
    /// Every UART byte since reset goes here too (`--uart-log`).
    uart_log: Option<(std::path::PathBuf, std::io::BufWriter<std::fs::File>)>,
    /// Every UART byte since reset, until a log file takes them over.
    uart_since_reset: Vec<u8>,
    /// The smallest (cycle a record was parsed at − its t_us in cycles): the
    /// timer started at or before it (see [`FirmwareBoard::timer_start_cycle`]).
    t0_bound: Option<i128>,
    edges: Vec<PinEdge>,
    changes: Vec<PinChange>,
    uart: Vec<u8>,
    avr_wall_s: f64,
    pub report: PilReport,
}

fn mode_str(m: Mode) -> String {
    m.as_str().to_string()
}

impl FirmwareBoard {
    /// Loads `elf`, boots it and returns it with the twin's t = 0 at the cycle
    /// where the scenario starts.
    ///
    /// A firmware that starts in HOMING (the one that is flashed) is switched
    /// on with the rig at the scenario's initial state: t = 0 is the reset.
    /// One that starts in RUNNING (`start-running`) takes x = 0 and θ = 0
    /// at its power-up counts, as the SIL board's `new_running` does: it is
    /// switched on with the pendulum upright and the cart centred, and while
    /// it runs the twin moves the encoders to the scenario's initial state
    /// (a hand placing the rig, 50 ms) and holds them for 100 ms, so its
    /// velocity estimates have settled at 0 when the twin lets go at t = 0.
    /// The plant does not move during the boot; the duties then are ignored.
    pub fn start(elf: &Path, rig: &Rig, initial: &State, expect_running: bool) -> Result<FirmwareBoard, String> {
        let h = rig.hardware.as_ref().ok_or("processor-in-the-loop needs the rig's hardware profile")?;
        let mut avr = load(elf)?;
        let pulley_radius_m = h.transmission.pulley_radius_m.value;
        let cart_cpr = h.cart_encoder.counts_per_rev.value as u32;
        let pend_cpr = h.pendulum_encoder.counts_per_rev.value as u32;
        let power_on = if expect_running { State::default() } else { *initial };
        let cart = QuadratureEdges::new(cart_cpr, h.cart_encoder.counts_increase_toward_positive_x, power_on.x_m / pulley_radius_m, pins::CART_A, pins::CART_B);
        let pendulum = QuadratureEdges::new(pend_cpr, h.pendulum_encoder.counts_increase_with_theta, power_on.theta_rad, pins::PENDULUM_A, pins::PENDULUM_B);
        let mut switch = LimitSwitch::from_rig(rig)?;
        switch.reset(power_on.x_m);
        let switch_high = switch.is_pressed();
        let set = |avr: &mut Avr, pin: Pin, high: bool| avr.set_input(pin, high).map_err(|e| format!("--firmware: {e}"));
        let (ca, cb) = cart.levels();
        let (pa, pb) = pendulum.levels();
        set(&mut avr, pins::CART_A, ca)?;
        set(&mut avr, pins::CART_B, cb)?;
        set(&mut avr, pins::PENDULUM_A, pa)?;
        set(&mut avr, pins::PENDULUM_B, pb)?;
        set(&mut avr, pins::LIMIT, switch_high)?;
        avr.watch_output(pins::DIRECTION).map_err(|e| format!("--firmware: {e}"))?;
        avr.watch_output(pins::PWM).map_err(|e| format!("--firmware: {e}"))?;
        let full_duty = h.pwm.resolution_counts.value as i16;
        let mut board = FirmwareBoard {
            avr,
            cart,
            pendulum,
            switch,
            switch_high,
            pulley_radius_m,
            direction_low_is_positive_x: h.driver.direction_low_is_positive_x,
            full_duty,
            c0: 0,
            pwm_high: false,
            direction_high: false,
            splitter: LineSplitter::new(),
            header: None,
            last_seq: None,
            last_t_us: None,
            running_sum: 0.0,
            running_n: 0,
            last_rise: None,
            pwm_high_intervals: Vec::new(),
            record_duties: Vec::new(),
            t_us_unwrapped: 0,
            pwm_phase_cycles: 0,
            pwm_period_cycles: 0,
            carried: None,
            uart_log: None,
            uart_since_reset: Vec::new(),
            t0_bound: None,
            edges: Vec::new(),
            changes: Vec::new(),
            uart: Vec::new(),
            avr_wall_s: 0.0,
            report: PilReport { elf: elf.display().to_string(), ..PilReport::default() },
        };
        // Boot until the header has been sent (≈ 2.5 ms at 1 Mbaud).
        let mut scratch = PilStep::default();
        let boot_limit = ns_to_cycles(50_000_000);
        while board.header.is_none() && board.avr.cycle() < boot_limit {
            let to = board.avr.cycle() + 16_000;
            board.run_avr(to, &[])?;
            board.take_uart(&mut scratch);
        }
        let Some(header) = board.header.clone() else {
            return Err(format!("--firmware {}: no telemetry header within 50 ms of reset: is this the cart-pole firmware (docs/serial-log.md)?", elf.display()));
        };
        let starts_running = header.start_mode == Mode::Running;
        if starts_running != expect_running {
            return Err(if expect_running {
                format!("--firmware {}: the scenario balances from t = 0 (controller.kind = \"lqr\"), which needs a firmware that starts in RUNNING (cargo feature start-running, firmware-avr/build-pil.sh → balance.elf); this one starts in {}", elf.display(), header.start_mode.as_str())
            } else {
                format!("--firmware {}: the scenario runs the start-up sequence (controller.kind = \"supervisor\"), which needs the firmware as flashed (starts in HOMING); this one starts in {}", elf.display(), header.start_mode.as_str())
            });
        }
        if expect_running {
            // The hand: 50 ms to the initial state, then 100 ms still.
            let from = board.avr.cycle();
            let sweep = ns_to_cycles(50_000_000);
            let hold = ns_to_cycles(100_000_000);
            let mut c = from;
            while c < from + sweep {
                let to = (c + 16_000).min(from + sweep);
                board.edges.clear();
                let mut k = c;
                while k < to {
                    let f = (k - from) as f64 / sweep as f64;
                    let s = State { theta_rad: initial.theta_rad * f, x_m: initial.x_m * f, ..State::default() };
                    board.drive_edges(&s, k, (k - from) / DRIVE_STEP_CYCLES);
                    k += DRIVE_STEP_CYCLES;
                }
                let edges = std::mem::take(&mut board.edges);
                board.run_avr(to, &edges)?;
                board.edges = edges;
                board.take_uart(&mut scratch);
                c = to;
            }
            board.edges.clear();
            board.drive_edges(initial, c, 0);
            let edges = std::mem::take(&mut board.edges);
            board.run_avr(c + 1, &edges)?;
            board.edges = edges;
            let end = c + hold;
            while board.avr.cycle() < end {
                let to = (board.avr.cycle() + 16_000).min(end);
                board.run_avr(to, &[])?;
                board.take_uart(&mut scratch);
            }
            if let Some(r) = scratch.records.last()
                && let Mode::Killed(k) = r.mode
            {
                return Err(format!("--firmware {}: the firmware killed itself ({}) while the rig was moved into the initial state", elf.display(), k.as_str()));
            }
        }
        if expect_running {
            // t = 0 on one of the firmware's sample instants (the control
            // tick, latency before a PWM period starts), where the SIL
            // loop's first tick is: the two boards then sample the same
            // motion at the same times.
            let latency_cycles = header.latency_us as u64 * (F_CPU_HZ as u64 / 1_000_000);
            let Some(tp) = board.avr.timer_period(pins::PWM).filter(|t| t.period_cycles > latency_cycles) else {
                return Err(format!("--firmware {}: no timer drives the PWM pin ({}) after boot: is this the cart-pole firmware?", elf.display(), pins::PWM));
            };
            let now = board.avr.cycle();
            let mut tick = tp.start_cycle + tp.period_cycles - latency_cycles;
            while tick < now {
                tick += tp.period_cycles;
            }
            while board.avr.cycle() < tick {
                let to = (board.avr.cycle() + 16_000).min(tick);
                board.run_avr(to, &[])?;
                board.take_uart(&mut scratch);
            }
        }
        if let Some(tp) = board.avr.timer_period(pins::PWM) {
            board.pwm_phase_cycles = tp.start_cycle % tp.period_cycles.max(1);
            board.pwm_period_cycles = tp.period_cycles;
        }
        board.c0 = board.avr.cycle();
        board.report.boot_cycles = board.c0;
        // The figures are the run's, from t = 0 (the boot and the hand's
        // sweep are not the scenario).
        let r = &mut board.report;
        (r.records, r.step_cycles_max, r.step_cycles_running_max, r.step_cycles_running_mean, r.missed_deadlines, r.sample_jitter_max_us) = (0, 0, 0, 0.0, 0, 0);
        (board.running_sum, board.running_n) = (0.0, 0);
        board.changes.clear();
        board.avr.drain_pin_changes(&mut board.changes);
        board.pwm_high = board.avr.output_level(pins::PWM).unwrap_or(false);
        board.direction_high = board.avr.output_level(pins::DIRECTION).unwrap_or(false);
        board.report.firmware = header.firmware.clone();
        board.report.start_mode = header.start_mode.as_str().to_string();
        board.report.gains_hash = format!("{:08x}", header.gains_hash);
        board.report.period_us = header.period_us;
        board.report.latency_us = header.latency_us;
        board.report.deadline_cycles = header.latency_us as u64 * (F_CPU_HZ as u64 / 1_000_000);
        Ok(board)
    }

    /// Also write the firmware's UART output, from its reset on, to `path`.
    pub fn log_uart_to(&mut self, path: &Path) -> Result<(), String> {
        let f = std::fs::File::create(path).map_err(|e| format!("{}: cannot create the UART log: {e}", path.display()))?;
        let mut w = std::io::BufWriter::new(f);
        std::io::Write::write_all(&mut w, &self.uart_since_reset).map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
        self.uart_since_reset = Vec::new();
        self.uart_log = Some((path.to_path_buf(), w));
        Ok(())
    }

    /// A record's sample instant in twin seconds (its t_us is micros() since
    /// the firmware's timer started; [`FirmwareBoard::timer_start_cycle`]
    /// places that start). `r` is one of the records parsed in the last step. Before the placement is known: the
    /// instant it arrived.
    pub fn record_time_s(&self, r: &Record) -> f64 {
        let arrived = cycles_to_ns(self.avr.cycle().saturating_sub(self.c0)) as f64 * 1e-9;
        let Some(t0) = self.timer_start_cycle() else { return arrived };
        let t_us = self.t_us_unwrapped as i128 - self.last_t_us.map_or(0, |p| p.wrapping_sub(r.t_us) as i128);
        let sample = t0 + t_us * (F_CPU_HZ / 1_000_000) as i128;
        (sample - self.c0 as i128) as f64 / F_CPU_HZ as f64
    }

    /// The cycle Timer1 started counting (micros() = 0): on the PWM
    /// timer's grid of periods, and before every record's sample by less
    /// than that record took to be parsed — the latest grid point at or
    /// before the smallest (parse cycle − t_us) seen. Exact once a record
    /// has arrived within a period of its sample (all do: ≈ 1 ms).
    fn timer_start_cycle(&self) -> Option<i128> {
        let p = self.pwm_period_cycles as i128;
        let bound = self.t0_bound?;
        if p == 0 {
            return None;
        }
        let phase = self.pwm_phase_cycles as i128;
        Some(phase + (bound - phase).div_euclid(p) * p)
    }

    /// The firmware's header line.
    pub fn header(&self) -> Option<&HeaderLine> {
        self.header.as_ref()
    }

    /// The driver's signed duty for the present pin levels: full scale
    /// while the PWM pin is high, in the direction the direction pin gives.
    fn driver_duty(&self) -> i16 {
        if !self.pwm_high {
            return 0;
        }
        let positive = self.direction_high != self.direction_low_is_positive_x;
        if positive { self.full_duty } else { -self.full_duty }
    }

    /// Encoder and switch edges for the state `s` at `cycle`.
    fn drive_edges(&mut self, s: &State, cycle: u64, k: u64) {
        self.cart.follow(s.x_m / self.pulley_radius_m, cycle, &mut self.edges);
        self.pendulum.follow(s.theta_rad, cycle, &mut self.edges);
        if k % SWITCH_EVERY == 0 {
            let pressed = self.switch.update(s.x_m);
            if pressed != self.switch_high {
                self.switch_high = pressed;
                self.edges.push(PinEdge { cycle, pin: pins::LIMIT, high: pressed });
            }
        }
    }

    fn run_avr(&mut self, to: u64, edges: &[PinEdge]) -> Result<(), String> {
        let wall = Instant::now();
        let state = self.avr.run_until(to, edges);
        self.avr_wall_s += wall.elapsed().as_secs_f64();
        self.report.input_edges += edges.len() as u64;
        match state {
            RunState::Running => Ok(()),
            RunState::Done => {
                self.report.ended.get_or_insert_with(|| format!("the firmware halted (slept with interrupts off) at cycle {}", self.avr.cycle()));
                Ok(())
            }
            RunState::Crashed => Err(format!("the firmware crashed in simavr at cycle {} (pc 0x{:04x})", self.avr.cycle(), self.avr.pc())),
        }
    }

    fn take_uart(&mut self, out: &mut PilStep) {
        self.uart.clear();
        self.avr.drain_uart(&mut self.uart);
        let bytes = std::mem::take(&mut self.uart);
        match &mut self.uart_log {
            Some((path, w)) => {
                if let Err(e) = std::io::Write::write_all(w, &bytes) {
                    self.report.ended.get_or_insert_with(|| format!("{}: cannot write the UART log: {e}", path.display()));
                }
            }
            // Kept for a log file opened after the boot (only the boot's few kB).
            None if self.report.boot_cycles == 0 => self.uart_since_reset.extend_from_slice(&bytes),
            None => {}
        }
        let mut lines: Vec<Result<Line, ()>> = Vec::new();
        self.splitter.push(&bytes, |_, raw| match raw {
            RawLine::Complete(l) => lines.push(parse_line(l).map_err(|_| ())),
            _ => lines.push(Err(())),
        });
        self.uart = bytes;
        for l in lines {
            match l {
                Ok(Line::Header(h)) => {
                    self.report.period_us = h.period_us;
                    self.report.latency_us = h.latency_us;
                    self.header = Some(h);
                }
                Ok(Line::Record(r)) => {
                    self.note_record(&r);
                    out.records.push(r);
                }
                Ok(Line::Event(e)) => out.events.push(e),
                Err(()) => self.report.damaged_lines += 1,
            }
        }
    }

    fn note_record(&mut self, r: &Record) {
        let rep = &mut self.report;
        rep.records += 1;
        rep.dropped_records = r.dropped;
        if let Some(s) = self.last_seq {
            rep.missing_records += r.seq.wrapping_sub(s).saturating_sub(1) as u64;
        }
        self.last_seq = Some(r.seq);
        let dt_us = self.last_t_us.map(|t| r.t_us.wrapping_sub(t));
        if let Some(dt) = dt_us {
            rep.sample_jitter_max_us = rep.sample_jitter_max_us.max(dt.abs_diff(rep.period_us));
        }
        self.last_t_us = Some(r.t_us);
        let sc = r.step_cycles as u32;
        rep.step_cycles_max = rep.step_cycles_max.max(sc);
        if r.mode == Mode::Running {
            self.running_sum += sc as f64;
            self.running_n += 1;
            rep.step_cycles_running_max = rep.step_cycles_running_max.max(sc);
            rep.step_cycles_running_mean = self.running_sum / self.running_n as f64;
        }
        if rep.deadline_cycles > 0 && sc as u64 > rep.deadline_cycles {
            rep.missed_deadlines += 1;
        }
        self.t_us_unwrapped = match dt_us {
            Some(dt) => self.t_us_unwrapped + dt as u64,
            None => r.t_us as u64,
        };
        self.record_duties.push((self.t_us_unwrapped, r.duty, self.avr.cycle()));
        let bound = self.avr.cycle() as i128 - (self.t_us_unwrapped * (F_CPU_HZ as u64 / 1_000_000)) as i128;
        self.t0_bound = Some(self.t0_bound.map_or(bound, |b| b.min(bound)));
    }

    /// Runs the firmware over the physics step [t0_ns, t1_ns), driving the
    /// pins from `predict(lead_s)` (the plant's state `lead_s` after t0).
    pub fn advance(&mut self, t0_ns: u64, t1_ns: u64, predict: impl Fn(f64) -> State) -> Result<PilStep, String> {
        let mut step = PilStep::default();
        let c_start = self.c0 + ns_to_cycles(t0_ns);
        let c_end = self.c0 + ns_to_cycles(t1_ns);
        self.edges.clear();
        // The pins follow one continuous motion: the previous step's
        // prediction of this instant and the state the plant reached differ
        // slightly (the force changed within the step), and that offset is
        // blended out over this step. A jump instead would make an angle that
        // sits on a count boundary cross it and back within a microsecond —
        // two edges inside one interrupt's latency, a count the firmware loses
        // that no real encoder would have produced.
        let span_s = (t1_ns - t0_ns) as f64 * 1e-9;
        let start = predict(0.0);
        let (dx, dth) = self.carried.map_or((0.0, 0.0), |(x, th)| (x - start.x_m, th - start.theta_rad));
        let mut c = c_start;
        let mut k = 0u64;
        while c < c_end {
            let lead = cycles_to_ns(c - c_start) as f64 * 1e-9;
            let mut s = predict(lead);
            let w = if span_s > 0.0 { 1.0 - lead / span_s } else { 0.0 };
            s.x_m += dx * w;
            s.theta_rad += dth * w;
            self.drive_edges(&s, c, k);
            c += DRIVE_STEP_CYCLES;
            k += 1;
        }
        let end = predict(span_s);
        self.carried = Some((end.x_m, end.theta_rad));
        let edges = std::mem::take(&mut self.edges);
        self.run_avr(c_end, &edges)?;
        self.edges = edges;
        self.changes.clear();
        self.avr.drain_pin_changes(&mut self.changes);
        let changes = std::mem::take(&mut self.changes);
        for ch in &changes {
            let before = self.driver_duty();
            if ch.pin == pins::PWM {
                if ch.high && !self.pwm_high {
                    self.note_pwm_period(ch.cycle);
                }
                if !ch.high && self.pwm_high {
                    self.note_pwm_width(ch.cycle);
                }
                self.pwm_high = ch.high;
            } else if ch.pin == pins::DIRECTION {
                self.direction_high = ch.high;
            }
            let after = self.driver_duty();
            if after != before {
                let at = cycles_to_ns(ch.cycle.saturating_sub(self.c0)).max(t0_ns);
                step.commands.push((at, after));
            }
        }
        self.changes = changes;
        self.take_uart(&mut step);
        Ok(step)
    }

    fn note_pwm_period(&mut self, cycle: u64) {
        self.last_rise = Some(cycle);
    }

    fn note_pwm_width(&mut self, cycle: u64) {
        if let Some(rise) = self.last_rise.take() {
            self.pwm_high_intervals.push((rise, cycle));
            self.report.pwm_pulses += 1;
        }
    }

    /// Each recorded duty against the PWM pin's high time in the period it
    /// was meant for. A record's t_us is micros() at its sample: cycle
    /// T0 + 16·t_us, T0 the timer's start, which is the timer's phase plus a
    /// whole number of periods, and before every record's sample by less than
    /// the record took to arrive; its duty is on the pin from the next period
    /// start.
    fn check_pwm(&mut self) {
        let p = self.pwm_period_cycles;
        let end = self.avr.cycle();
        if p == 0 || self.record_duties.is_empty() {
            return;
        }
        if let Some(rise) = self.last_rise {
            self.pwm_high_intervals.push((rise, end));
        }
        let per_us = F_CPU_HZ as u64 / 1_000_000;
        let Some(t0) = self.timer_start_cycle() else { return };
        let full = self.full_duty.max(1) as u64;
        let mut iv = 0usize;
        for &(t_us, duty, _) in &self.record_duties {
            let sample = t0 + (t_us * per_us) as i128;
            let Ok(b) = u64::try_from(t0 + ((sample - t0).div_euclid(p as i128) + 1) * p as i128) else { continue };
            if b + p > end {
                break;
            }
            // Before t = 0 the pin's changes are not kept (the boot).
            if b < self.c0 {
                continue;
            }
            while iv < self.pwm_high_intervals.len() && self.pwm_high_intervals[iv].1 <= b {
                iv += 1;
            }
            let mut high = 0u64;
            let mut k = iv;
            while k < self.pwm_high_intervals.len() && self.pwm_high_intervals[k].0 < b + p {
                let (r, f) = self.pwm_high_intervals[k];
                high += f.min(b + p).saturating_sub(r.max(b));
                k += 1;
            }
            let m = (duty.unsigned_abs() as u64).min(full);
            let expected = if m == 0 {
                0
            } else if m == full {
                p
            } else {
                ((2 * m * p + full) / (2 * full) + 1).min(p)
            };
            let err = high.abs_diff(expected);
            self.report.pwm_periods_checked += 1;
            if err > 1 {
                self.report.pwm_periods_off += 1;
            }
            self.report.pwm_high_error_max_cycles = self.report.pwm_high_error_max_cycles.max(err);
        }
    }

    /// Final figures: interrupt latency and simulator speed.
    pub fn finish(&mut self) -> Result<PilReport, String> {
        self.check_pwm();
        if let Some((path, w)) = &mut self.uart_log {
            std::io::Write::flush(w).map_err(|e| format!("{}: cannot write the UART log: {e}", path.display()))?;
        }
        if let Some(e) = self.report.ended.as_ref().filter(|e| e.contains("cannot write the UART log")) {
            return Err(e.clone());
        }
        for l in self.avr.irq_latency() {
            if l.pin == pins::CART_A {
                self.report.int0_latency_max_cycles = l.max_cycles;
                self.report.int0_latency_mean_cycles = l.mean_cycles;
                self.report.missed_cart_edges = l.missed;
            } else if l.pin == pins::PENDULUM_A {
                self.report.int1_latency_max_cycles = l.max_cycles;
                self.report.int1_latency_mean_cycles = l.mean_cycles;
                self.report.missed_pendulum_edges = l.missed;
            }
            self.report.missed_encoder_edges += l.missed;
        }
        self.report.avr_cycles = self.avr.cycle();
        self.report.avr_cycles_per_s = if self.avr_wall_s > 0.0 { self.avr.cycle() as f64 / self.avr_wall_s } else { 0.0 };
        Ok(self.report.clone())
    }
}

/// The text of a firmware event, as the SIL loop writes its transitions.
pub fn event_text(e: &Event) -> (String, Option<controllers::KillReason>) {
    match *e {
        Event::Transition { from, to } => (format!("mode {} → {}", mode_str(from), mode_str(to)), None),
        Event::Killed { from, reason } => (format!("KILLED ({}) from {}", reason.as_str(), mode_str(from)), Some(reason)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The generated channels, decoded as the firmware's ISR does, give the
    /// counting encoder's counts, in both directions and both polarities.
    #[test]
    fn generated_edges_decode_to_the_counting_encoders_counts() {
        for increases in [true, false] {
            let cpr = 1024;
            let start = 0.0123;
            let mut edges_gen = QuadratureEdges::new(cpr, increases, start, pins::CART_A, pins::CART_B);
            let mut reference = crate::sensors::Encoder::new(start, cpr, increases);
            let mut b = edges_gen.levels().1;
            let mut counts: i32 = 0;
            let mut edges = Vec::new();
            for i in 0..4000 {
                let angle = start + 0.3 * (i as f64 * 0.01).sin() + 1e-4 * i as f64;
                edges.clear();
                edges_gen.follow(angle, i, &mut edges);
                for e in &edges {
                    if e.pin == pins::CART_A {
                        counts = counts.wrapping_add(controllers::encoder::quadrature_x2_step(e.high, b) as i32);
                    } else {
                        b = e.high;
                    }
                }
                assert_eq!(counts, reference.counts(angle), "increases {increases}, step {i}, angle {angle}");
            }
        }
    }

    #[test]
    fn channels_follow_the_gray_sequence() {
        let g = QuadratureEdges::new(1024, true, 0.0, pins::CART_A, pins::CART_B);
        let seq: Vec<(bool, bool)> = (-2..6).map(|q| g.levels_of(q)).collect();
        for w in seq.windows(2) {
            let changed = (w[0].0 != w[1].0) as u8 + (w[0].1 != w[1].1) as u8;
            assert_eq!(changed, 1, "{seq:?}");
        }
    }

    #[test]
    fn cycles_and_nanoseconds_convert_exactly_at_16_mhz() {
        assert_eq!(cycles_to_ns(16_000_000), 1_000_000_000);
        assert_eq!(ns_to_cycles(1_000_000), 16_000);
        assert_eq!(ns_to_cycles(cycles_to_ns(32_000)), 32_000);
    }
}

/// The true trajectory of a run, for comparing two boards on one scenario.
#[derive(Debug, Default, Clone)]
pub struct TrajectoryTrace {
    pub t_s: Vec<f64>,
    pub theta_rad: Vec<f64>,
    pub x_m: Vec<f64>,
    pub duty: Vec<i16>,
    pub balancing: Vec<bool>,
}

impl crate::sim::Observer for TrajectoryTrace {
    fn sample(&mut self, s: &crate::sim::Sample) {
        self.t_s.push(s.t_s);
        self.theta_rad.push(s.state.theta_rad);
        self.x_m.push(s.state.x_m);
        self.duty.push(s.duty);
        self.balancing.push(s.balancing);
    }
}

/// Pointwise differences of two trajectories over a time window.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Difference {
    pub from_s: f64,
    pub to_s: f64,
    pub steps: usize,
    pub max_abs_dtheta_rad: f64,
    pub rms_dtheta_rad: f64,
    pub max_abs_dx_m: f64,
    pub rms_dx_m: f64,
    /// Reported duties, counts.
    pub max_abs_dduty: i32,
    pub rms_dduty: f64,
}

/// One run's size of motion over a window: what a limit cycle's phase
/// does not change.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Motion {
    pub rms_theta_rad: f64,
    pub max_abs_theta_rad: f64,
    pub rms_x_m: f64,
    pub max_abs_x_m: f64,
    pub rms_duty: f64,
}

/// How closely the firmware in simavr (PIL) followed the controllers crate
/// run natively (SIL) on the same scenario.
#[derive(Debug, Clone, Serialize)]
pub struct Agreement {
    /// The SIL run compared with: `sil-pulses` (the same PWM pulse train on
    /// the motor) or `sil-average` (the averaged duty the SIL default uses).
    pub reference: String,
    /// Over the first [`CATCH_WINDOW_S`] (the response to the initial state).
    pub catch: Difference,
    /// Over the whole run.
    pub whole: Difference,
    /// Both runs' motion after the catch window.
    pub pil_after_catch: Motion,
    pub sil_after_catch: Motion,
    /// The tolerance on the catch window, and its verdict.
    pub tolerance_theta_rad: f64,
    pub tolerance_x_m: f64,
    pub within_tolerance: bool,
}

/// The catch window: from t = 0 until the initial error has been taken out.
pub const CATCH_WINDOW_S: f64 = 1.0;
/// Tolerances of the PIL-vs-SIL comparison over the catch window
/// (docs/pil.md, "Agreement", has the measurements). Both boards run the
/// same code on the same counts, and without noise they give the same duty
/// until an encoder edge falls between their sample instants (the firmware
/// samples ≈ 5 µs after the tick: interrupt entry and the loop waking): one
/// count apart, ≈ 21 duty counts for a step. Over the suite the worst catch
/// window differed by 6.4 mrad (one pendulum count is 6.1 mrad) and 7.1 mm:
/// the tolerance is two pendulum counts and 10 mm.
pub const AGREEMENT_THETA_RAD: f64 = 2.0 * std::f64::consts::TAU / 1024.0;
pub const AGREEMENT_X_M: f64 = 0.010;

fn difference(pil: &TrajectoryTrace, sil: &TrajectoryTrace, from_s: f64, to_s: f64) -> Difference {
    let n = pil.t_s.len().min(sil.t_s.len());
    let mut d = Difference { from_s, to_s, ..Difference::default() };
    let (mut sth, mut sx, mut sd) = (0.0, 0.0, 0.0);
    for i in (0..n).filter(|&i| pil.t_s[i] >= from_s && pil.t_s[i] <= to_s) {
        let dth = (pil.theta_rad[i] - sil.theta_rad[i]).abs();
        let dx = (pil.x_m[i] - sil.x_m[i]).abs();
        let dd = (pil.duty[i] as i32 - sil.duty[i] as i32).abs();
        d.max_abs_dtheta_rad = d.max_abs_dtheta_rad.max(dth);
        d.max_abs_dx_m = d.max_abs_dx_m.max(dx);
        d.max_abs_dduty = d.max_abs_dduty.max(dd);
        sth += dth * dth;
        sx += dx * dx;
        sd += (dd * dd) as f64;
        d.steps += 1;
    }
    if d.steps > 0 {
        let n = d.steps as f64;
        d.rms_dtheta_rad = (sth / n).sqrt();
        d.rms_dx_m = (sx / n).sqrt();
        d.rms_dduty = (sd / n).sqrt();
    }
    d
}

fn motion(t: &TrajectoryTrace, from_s: f64) -> Motion {
    let mut m = Motion::default();
    let (mut sth, mut sx, mut sd, mut n) = (0.0, 0.0, 0.0, 0usize);
    for i in (0..t.t_s.len()).filter(|&i| t.t_s[i] > from_s) {
        m.max_abs_theta_rad = m.max_abs_theta_rad.max(t.theta_rad[i].abs());
        m.max_abs_x_m = m.max_abs_x_m.max(t.x_m[i].abs());
        sth += t.theta_rad[i] * t.theta_rad[i];
        sx += t.x_m[i] * t.x_m[i];
        sd += (t.duty[i] as f64).powi(2);
        n += 1;
    }
    if n > 0 {
        m.rms_theta_rad = (sth / n as f64).sqrt();
        m.rms_x_m = (sx / n as f64).sqrt();
        m.rms_duty = (sd / n as f64).sqrt();
    }
    m
}

pub fn agreement(pil: &TrajectoryTrace, sil: &TrajectoryTrace, reference: &str) -> Agreement {
    let end = pil.t_s.last().copied().unwrap_or(0.0).min(sil.t_s.last().copied().unwrap_or(0.0));
    let catch = difference(pil, sil, 0.0, CATCH_WINDOW_S.min(end));
    let whole = difference(pil, sil, 0.0, end);
    let within_tolerance = catch.max_abs_dtheta_rad <= AGREEMENT_THETA_RAD && catch.max_abs_dx_m <= AGREEMENT_X_M;
    Agreement {
        reference: reference.to_string(),
        pil_after_catch: motion(pil, CATCH_WINDOW_S),
        sil_after_catch: motion(sil, CATCH_WINDOW_S),
        catch,
        whole,
        tolerance_theta_rad: AGREEMENT_THETA_RAD,
        tolerance_x_m: AGREEMENT_X_M,
        within_tolerance,
    }
}
