//! Processor in the loop: the firmware ELF, running in simavr, is the board.
//!
//! The twin drives the chip's pins as the rig's world would — quadrature
//! edges on both encoders' A/B pins at the AVR cycle where the motion
//! crosses them, from the world's own encoder models (noise included), and
//! the limit switch level — and reads the motor driver's pins back: the
//! direction pin and the PWM pin (OC1A) at the cycle each changes. The
//! driver then turns those pin levels into the pulse train the motor sees
//! (`crate::driver`). The firmware's UART is parsed as it is sent, with the
//! same parser the replay of a captured log uses. The wiring and the clock
//! are the firmware contract's (`controllers::firmware`).
//!
//! Time: AVR cycle `c` is twin time `(c − c0) / f_cpu`; `c0` is the cycle at
//! which the twin's t = 0 falls (after the boot, see [`FirmwareBoard::start`]).
//! Within a physics step the pins are driven from the state extrapolated
//! from the step's start (the same second-order prediction a native board
//! samples), at 1 µs resolution — an edge lands at most 16 cycles late,
//! far below an encoder count's duration at any speed the rig reaches.
//!
//! Encoder noise: a native board draws each encoder's jitter once per
//! reading; here the same draws (the same streams, in the same order) are
//! put on the pins once per control period, each ramped in over the half
//! period that ends [`NOISE_LEAD_NS`] before the firmware's sample, so the
//! firmware samples the angle plus the jitter a native board adds at that
//! sample, and the edges a jump of the jitter makes are spread over the
//! ramp (a jump of several counts at once would put edges inside one
//! interrupt's latency, counts the firmware loses). The first sample, at
//! t = 0, has no time before it for a ramp: it sees no jitter.

use avrsim::{Avr, Pin, PinChange, PinEdge, RunState};
use controllers::Mode;
use controllers::firmware::{F_CPU_HZ, PortPin, pins as wiring};
use model::State;

use super::{Board, BoardOutput, ControlReport, World};
use crate::driver::{DriveCommand, cycles_to_ns, ns_to_cycles};
use crate::error::TwinError;
use crate::sensors::{Channel, ChannelEdge, LimitSwitch, QuadratureEdges, SensorReadings, Sensors};
use crate::time::secs;

mod audit;
mod boot;
mod uart;

pub use audit::PilReport;

/// The ATmega328P's first SRAM address (below it: registers and I/O).
const SRAM_START: u32 = 0x100;
pub use boot::read_header;

/// The contract's pin as simavr names it.
pub const fn pin(p: PortPin) -> Pin {
    Pin::new(p.port as char, p.bit)
}

/// Pin-drive resolution inside a physics step, cycles (1 µs).
const DRIVE_STEP_CYCLES: u64 = 16;
/// The limit switch is queried every this many drive steps (20 µs).
const SWITCH_EVERY: u64 = 20;
/// Encoder jitter on the pins: each draw ramped in over half a control
/// period, ending this long before the firmware's sample, ns.
pub const NOISE_LEAD_NS: u64 = 20_000;

/// The encoders' jitter on the pins, one draw per control period.
#[derive(Debug, Clone, Default)]
struct PinNoise {
    period_ns: u64,
    ramp_ns: u64,
    /// The next sample whose jitter is not drawn yet.
    next: u64,
    /// The jitter (cart, pendulum, rad) before and after the ramp in progress.
    from: (f64, f64),
    to: (f64, f64),
    /// Where that ramp ends, ns.
    to_at_ns: u64,
    on: bool,
}

impl PinNoise {
    /// The offsets on the shafts at twin time `t_ns`, drawing the jitter of
    /// every sample whose ramp has begun.
    fn at(&mut self, t_ns: u64, cart: &mut crate::sensors::Encoder, pendulum: &mut crate::sensors::Encoder) -> (f64, f64) {
        if !self.on {
            return (0.0, 0.0);
        }
        loop {
            let sample = self.next * self.period_ns;
            let ramp_end = sample.saturating_sub(NOISE_LEAD_NS);
            let ramp_start = ramp_end.saturating_sub(self.ramp_ns);
            if t_ns < ramp_start {
                break;
            }
            self.from = self.to;
            let draw = (cart.draw_jitter_rad().unwrap_or(0.0), pendulum.draw_jitter_rad().unwrap_or(0.0));
            // The sample at t = 0 has no time before it to ramp its jitter
            // in: drawn (the streams stay aligned with a native board's) but
            // not put on the pins.
            self.to = if self.next == 0 { (0.0, 0.0) } else { draw };
            self.to_at_ns = ramp_end;
            self.next += 1;
        }
        if t_ns >= self.to_at_ns {
            return self.to;
        }
        let w = 1.0 - (self.to_at_ns - t_ns) as f64 / self.ramp_ns.max(1) as f64;
        (self.from.0 + (self.to.0 - self.from.0) * w, self.from.1 + (self.to.1 - self.from.1) * w)
    }
}

pub struct FirmwareBoard {
    avr: Avr,
    cart: QuadratureEdges,
    pendulum: QuadratureEdges,
    switch_high: bool,
    c0: u64,
    pwm_high: bool,
    direction_high: bool,
    uart: uart::Uart,
    audit: audit::Audit,
    noise: PinNoise,
    /// The pins' position at the end of the last step (x, θ), as predicted.
    carried: Option<(f64, f64)>,
    duty_cap: i16,
    latency_ns: u64,
    edges: Vec<PinEdge>,
    channel_edges: Vec<ChannelEdge>,
    changes: Vec<PinChange>,
    avr_wall_s: f64,
}

impl FirmwareBoard {
    /// Also write the firmware's UART output, from its reset on, to `path`.
    pub fn log_uart_to(&mut self, path: &std::path::Path) -> Result<(), TwinError> {
        self.uart.log_to(path)
    }

    /// The firmware's header as it was read at boot.
    pub fn report(&self) -> &PilReport {
        &self.audit.report
    }

    /// Encoder and switch edges for the state `s` at `cycle` (the k-th
    /// drive step of the span), with the jitter of twin time `t_ns`.
    fn drive_edges(&mut self, s: &State, cycle: u64, k: u64, t_ns: u64, sensors: &mut Sensors) {
        let cart_shaft = sensors.cart_shaft_rad(s.x_m);
        let (cart_enc, pend_enc, switch) = sensors.parts_mut();
        let (jc, jp) = self.noise.at(t_ns, cart_enc, pend_enc);
        self.channel_edges.clear();
        self.cart.follow(if self.noise.on { cart_shaft + jc } else { cart_shaft }, cycle, &mut self.channel_edges);
        let cart_edges = self.channel_edges.len();
        self.pendulum.follow(if self.noise.on { s.theta_rad + jp } else { s.theta_rad }, cycle, &mut self.channel_edges);
        for (i, e) in self.channel_edges.iter().enumerate() {
            let p = match (i < cart_edges, e.channel) {
                (true, Channel::A) => wiring::CART_A,
                (true, Channel::B) => wiring::CART_B,
                (false, Channel::A) => wiring::PENDULUM_A,
                (false, Channel::B) => wiring::PENDULUM_B,
            };
            self.edges.push(PinEdge { cycle: e.at, pin: pin(p), high: e.high });
        }
        if k % SWITCH_EVERY == 0 {
            self.drive_switch(switch, s.x_m, cycle);
        }
    }

    fn drive_switch(&mut self, switch: &mut LimitSwitch, x_m: f64, cycle: u64) {
        let pressed = switch.update(x_m);
        if pressed != self.switch_high {
            self.switch_high = pressed;
            self.edges.push(PinEdge { cycle, pin: pin(wiring::LIMIT), high: pressed });
        }
    }

    fn run_avr(&mut self, to: u64, edges: &[PinEdge]) -> Result<(), TwinError> {
        let wall = std::time::Instant::now();
        let state = self.avr.run_until(to, edges);
        self.avr_wall_s += wall.elapsed().as_secs_f64();
        self.audit.report.input_edges += edges.len() as u64;
        match state {
            RunState::Running => Ok(()),
            RunState::Done => {
                self.audit.report.ended.get_or_insert_with(|| format!("the firmware halted (slept with interrupts off) at cycle {}", self.avr.cycle()));
                Ok(())
            }
            RunState::Crashed => Err(TwinError::Firmware(format!("the firmware crashed in simavr at cycle {} (pc 0x{:04x})", self.avr.cycle(), self.avr.pc()))),
        }
    }

    /// The UART since the last call: records into the audit, the rest out.
    fn take_uart(&mut self) -> uart::Lines {
        let lines = self.uart.take(&mut self.avr);
        self.audit.report.damaged_lines += lines.damaged;
        if let Some(h) = &lines.header {
            self.audit.report.period_us = h.period_us;
            self.audit.report.latency_us = h.latency_us;
        }
        let cycle = self.avr.cycle();
        for r in &lines.records {
            self.audit.record(r, cycle);
        }
        lines
    }

    /// Twin seconds of a sample whose micros() was `t_us` (one of the last
    /// batch's records or events); before the timer's start is placed, the
    /// instant the batch arrived.
    fn sample_time_s(&self, t_us: u32) -> f64 {
        match self.audit.sample_cycle(t_us) {
            Some(c) => (c - self.c0 as i128) as f64 / F_CPU_HZ as f64,
            None => secs(cycles_to_ns(self.avr.cycle().saturating_sub(self.c0))),
        }
    }

    fn sample_ns(&self, t_us: u32) -> u64 {
        match self.audit.sample_cycle(t_us) {
            Some(c) => u64::try_from(c - self.c0 as i128).map_or(0, cycles_to_ns),
            None => cycles_to_ns(self.avr.cycle().saturating_sub(self.c0)),
        }
    }
}

impl Board for FirmwareBoard {
    fn advance(&mut self, world: World<'_>, out: &mut BoardOutput) -> Result<(), TwinError> {
        let motion = world.motion;
        let sensors = world.sensors.ok_or_else(|| TwinError::Input("processor-in-the-loop needs the rig's sensors (rig.toml)".into()))?;
        let (t0_ns, t1_ns) = (motion.t0_ns, motion.t1_ns);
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
        let span_s = motion.span_s();
        let start = motion.after(0.0);
        let (dx, dth) = self.carried.map_or((0.0, 0.0), |(x, th)| (x - start.x_m, th - start.theta_rad));
        let mut c = c_start;
        let mut k = 0u64;
        while c < c_end {
            let lead_ns = cycles_to_ns(c - c_start);
            let lead = secs(lead_ns);
            let mut s = motion.after(lead);
            let w = if span_s > 0.0 { 1.0 - lead / span_s } else { 0.0 };
            s.x_m += dx * w;
            s.theta_rad += dth * w;
            self.drive_edges(&s, c, k, t0_ns + lead_ns, sensors);
            c += DRIVE_STEP_CYCLES;
            k += 1;
        }
        let end = motion.after(span_s);
        self.carried = Some((end.x_m, end.theta_rad));
        let edges = std::mem::take(&mut self.edges);
        self.run_avr(c_end, &edges)?;
        self.edges = edges;

        // The driver's pins: its output changes when the PWM pin does, or
        // the direction while the PWM pin is high.
        self.changes.clear();
        self.avr.drain_pin_changes(&mut self.changes);
        let changes = std::mem::take(&mut self.changes);
        for ch in &changes {
            let (before_pwm, before_dir) = (self.pwm_high, self.direction_high);
            if ch.pin == pin(wiring::PWM) {
                if ch.high && !self.pwm_high {
                    self.audit.pwm_rise(ch.cycle);
                }
                if !ch.high && self.pwm_high {
                    self.audit.pwm_fall(ch.cycle);
                }
                self.pwm_high = ch.high;
            } else if ch.pin == pin(wiring::DIRECTION) {
                self.direction_high = ch.high;
            }
            let changed = self.pwm_high != before_pwm || (self.pwm_high && self.direction_high != before_dir);
            if changed {
                let at = cycles_to_ns(ch.cycle.saturating_sub(self.c0)).max(t0_ns);
                out.drive.push((at, DriveCommand::Pins { pwm_high: self.pwm_high, direction_high: self.direction_high }));
            }
        }
        self.changes = changes;

        let lines = self.take_uart();
        let latency_ns = self.latency_ns;
        for r in &lines.records {
            let sampled_ns = self.sample_ns(r.t_us);
            out.telemetry.push((self.sample_time_s(r.t_us), *r));
            out.reports.push(ControlReport {
                sampled_ns,
                effective_ns: sampled_ns + latency_ns,
                mode: Some(r.mode),
                duty: r.duty,
                force_n: 0.0,
                saturated: matches!(r.mode, Mode::Running | Mode::SwingingUp) && r.duty.abs() >= self.duty_cap,
                estimate: None,
                readings: Some(SensorReadings { cart_counts: r.cart_counts, pendulum_counts: r.pendulum_counts, limit_switch_pressed: r.limit_switch }),
                state: None,
            });
        }
        for e in &lines.events {
            out.events.push((self.sample_ns(e.t_us), e.event));
        }
        Ok(())
    }

    /// Final figures: the PWM check, interrupt latency and simulator speed.
    fn finish(&mut self) -> Result<Option<PilReport>, TwinError> {
        self.audit.check_pwm(self.c0, self.avr.cycle());
        self.uart.finish()?;
        let rep = &mut self.audit.report;
        for l in self.avr.irq_latency() {
            if l.pin == pin(wiring::CART_A) {
                rep.int0_latency_max_cycles = l.max_cycles;
                rep.int0_latency_mean_cycles = l.mean_cycles;
                rep.missed_cart_edges = l.missed;
            } else if l.pin == pin(wiring::PENDULUM_A) {
                rep.int1_latency_max_cycles = l.max_cycles;
                rep.int1_latency_mean_cycles = l.mean_cycles;
                rep.missed_pendulum_edges = l.missed;
            }
            rep.missed_encoder_edges += l.missed;
        }
        let ram = self.avr.stack_usage();
        rep.static_ram_bytes = ram.static_end.saturating_sub(SRAM_START);
        rep.stack_peak_bytes = ram.peak_bytes();
        rep.ram_free_bytes = ram.free_bytes();
        rep.avr_cycles = self.avr.cycle();
        rep.avr_cycles_per_s = if self.avr_wall_s > 0.0 { self.avr.cycle() as f64 / self.avr_wall_s } else { 0.0 };
        Ok(Some(rep.clone()))
    }
}
