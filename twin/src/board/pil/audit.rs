//! What the simulator measures about the firmware during a run: the
//! control step's cycles against the deadline, sample jitter, encoder
//! interrupt latency and lost edges, and the PWM pin checked period by
//! period against the duty each record reports.

use controllers::firmware::{F_CPU_HZ, GainsHash, pwm_high_cycles};
use controllers::telemetry::Record;
use controllers::Mode;
use serde::{Serialize, Serializer};

fn hex<S: Serializer>(h: &GainsHash, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(&h.to_string())
}

/// What the simulator measured about the firmware during a run.
#[derive(Debug, Clone, Default, Serialize)]
pub struct PilReport {
    pub elf: String,
    pub firmware: String,
    pub start_mode: String,
    #[serde(serialize_with = "hex")]
    pub gains_hash: GainsHash,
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
    /// The same in SWINGING_UP (0 when the run never swung up).
    pub step_cycles_swinging_mean: f64,
    pub step_cycles_swinging_max: u32,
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
    /// RAM: `.data` + `.bss`, the stack's high-water mark since reset (the
    /// RAM above the static data is painted at load), and the bytes between
    /// the two that were never touched; all in bytes of the 2048.
    pub static_ram_bytes: u32,
    pub stack_peak_bytes: u32,
    pub ram_free_bytes: u32,
    pub avr_cycles: u64,
    /// Simulated AVR cycles per wall second of the simulator alone.
    pub avr_cycles_per_s: f64,
    pub ended: Option<String>,
}

/// The running figures behind a [`PilReport`], and the record timeline
/// that places each record's sample instant on the AVR's cycles.
#[derive(Debug, Default)]
pub(super) struct Audit {
    pub report: PilReport,
    last_seq: Option<u32>,
    /// The previous record's t_us.
    pub last_t_us: Option<u32>,
    /// The last record's t_us since reset, unwrapped.
    pub t_us_unwrapped: u64,
    running_sum: f64,
    running_n: u64,
    swinging_sum: f64,
    swinging_n: u64,
    last_rise: Option<u64>,
    /// The PWM pin's high intervals (rise, fall) and each record's (sample
    /// time in µs since reset, unwrapped; duty), matched in [`Audit::check_pwm`].
    pwm_high_intervals: Vec<(u64, u64)>,
    record_duties: Vec<(u64, i16)>,
    /// The PWM timer's period start modulo its period, and the period.
    pub pwm_phase_cycles: u64,
    pub pwm_period_cycles: u64,
    /// The smallest (cycle a record was parsed at − its t_us in cycles): the
    /// timer started at or before it (see [`Audit::timer_start_cycle`]).
    t0_bound: Option<i128>,
    pub full_duty: i16,
}

const CYCLES_PER_US: u64 = F_CPU_HZ as u64 / 1_000_000;

impl Audit {
    /// The audit of a run on `elf`, with the PWM's full-scale duty.
    pub fn new(elf: &std::path::Path, full_duty: i16) -> Audit {
        Audit { full_duty, report: PilReport { elf: elf.display().to_string(), ..PilReport::default() }, ..Audit::default() }
    }

    /// The figures are the run's, from t = 0: what the boot counted goes.
    pub fn start_run(&mut self) {
        let r = &mut self.report;
        (r.records, r.step_cycles_max, r.step_cycles_running_max, r.step_cycles_running_mean, r.missed_deadlines, r.sample_jitter_max_us) = (0, 0, 0, 0.0, 0, 0);
        (self.running_sum, self.running_n) = (0.0, 0);
        (r.step_cycles_swinging_max, r.step_cycles_swinging_mean, self.swinging_sum, self.swinging_n) = (0, 0.0, 0.0, 0);
    }

    /// One record, parsed at AVR cycle `cycle`.
    pub fn record(&mut self, r: &Record, cycle: u64) {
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
        if r.mode == Mode::SwingingUp {
            self.swinging_sum += sc as f64;
            self.swinging_n += 1;
            rep.step_cycles_swinging_max = rep.step_cycles_swinging_max.max(sc);
            rep.step_cycles_swinging_mean = self.swinging_sum / self.swinging_n as f64;
        }
        if rep.deadline_cycles > 0 && sc as u64 > rep.deadline_cycles {
            rep.missed_deadlines += 1;
        }
        self.t_us_unwrapped = match dt_us {
            Some(dt) => self.t_us_unwrapped + dt as u64,
            None => r.t_us as u64,
        };
        self.record_duties.push((self.t_us_unwrapped, r.duty));
        let bound = cycle as i128 - (self.t_us_unwrapped * CYCLES_PER_US) as i128;
        self.t0_bound = Some(self.t0_bound.map_or(bound, |b| b.min(bound)));
    }

    pub fn pwm_rise(&mut self, cycle: u64) {
        self.last_rise = Some(cycle);
    }

    pub fn pwm_fall(&mut self, cycle: u64) {
        if let Some(rise) = self.last_rise.take() {
            self.pwm_high_intervals.push((rise, cycle));
            self.report.pwm_pulses += 1;
        }
    }

    /// The cycle Timer1 started counting (micros() = 0): on the PWM
    /// timer's grid of periods, and before every record's sample by less
    /// than that record took to be parsed — the latest grid point at or
    /// before the smallest (parse cycle − t_us) seen. Exact once a record
    /// has arrived within a period of its sample (all do: ≈ 1 ms).
    pub fn timer_start_cycle(&self) -> Option<i128> {
        let p = self.pwm_period_cycles as i128;
        let bound = self.t0_bound?;
        if p == 0 {
            return None;
        }
        let phase = self.pwm_phase_cycles as i128;
        Some(phase + (bound - phase).div_euclid(p) * p)
    }

    /// The AVR cycle of a sample whose micros() was `t_us`, given as its
    /// signed distance from the last record's (`t_us` may be the last
    /// record's, an earlier one's, or an event's of the same step).
    pub fn sample_cycle(&self, t_us: u32) -> Option<i128> {
        let t0 = self.timer_start_cycle()?;
        let back = self.last_t_us.map_or(0, |p| p.wrapping_sub(t_us) as i32 as i128);
        Some(t0 + (self.t_us_unwrapped as i128 - back) * CYCLES_PER_US as i128)
    }

    /// Each recorded duty against the PWM pin's high time in the period it
    /// was meant for. A record's t_us is micros() at its sample: cycle
    /// T0 + 16·t_us, T0 the timer's start, which is the timer's phase plus a
    /// whole number of periods, and before every record's sample by less than
    /// the record took to arrive; its duty is on the pin from the next period
    /// start. `run_start` is the twin's t = 0, `end` the last cycle simulated.
    pub fn check_pwm(&mut self, run_start: u64, end: u64) {
        let p = self.pwm_period_cycles;
        if p == 0 || self.record_duties.is_empty() {
            return;
        }
        if let Some(rise) = self.last_rise {
            self.pwm_high_intervals.push((rise, end));
        }
        let Some(t0) = self.timer_start_cycle() else { return };
        let full = self.full_duty.max(1) as u32;
        let mut iv = 0usize;
        for &(t_us, duty) in &self.record_duties {
            let sample = t0 + (t_us * CYCLES_PER_US) as i128;
            let Ok(b) = u64::try_from(t0 + ((sample - t0).div_euclid(p as i128) + 1) * p as i128) else { continue };
            if b + p > end {
                break;
            }
            // Before t = 0 the pin's changes are not kept (the boot).
            if b < run_start {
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
            let expected = pwm_high_cycles(duty.unsigned_abs() as u32, full, p as u32) as u64;
            let err = high.abs_diff(expected);
            self.report.pwm_periods_checked += 1;
            if err > 1 {
                self.report.pwm_periods_off += 1;
            }
            self.report.pwm_high_error_max_cycles = self.report.pwm_high_error_max_cycles.max(err);
        }
    }
}
