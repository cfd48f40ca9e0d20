//! The first of a streamed replay's two passes over a firmware log: which
//! segment to replay and what the replay needs to know before the twin
//! starts — its length and last instant, its x range, where RUNNING begins
//! and the controller as it was there (the shared controller followed on
//! the recorded inputs, with its disagreements counted). O(1) memory per
//! segment: no records are kept.

use controllers::Arithmetic;
use controllers::design::{GainsChoice, RealiseError, ResolvedGains, apply_arithmetic, design_config, resolve_gains};
use controllers::firmware::GainsHash;
use controllers::telemetry::Record;
use controllers::{BoardInputs, Controller, Mode, StateEstimate};
use model::Rig;
use twin::TwinError;

use crate::error::ReplayError;
use crate::fwlog::{SegmentChoice, SegmentPick, SegmentState, counts_scale};
use crate::line::HeaderLine;
use crate::stream::{Item, LogAnalyzer, RecordItem, read_log};

/// The controller the firmware ran for a segment with this header: the
/// rig's gains file (its stamp checked as everywhere), the log's period.
pub fn firmware_controller(header: &HeaderLine, rig: &Rig, gains: &ResolvedGains, notes: &mut Vec<String>) -> Result<Controller, ReplayError> {
    notes.extend(gains.warning());
    let period_s = header.period_us as f64 * 1e-6;
    let mut config = design_config(rig, gains.k, period_s, &gains.balance, Arithmetic::Float).map_err(|e| match e {
        RealiseError::Rig(e) => ReplayError::from(TwinError::from(e)),
        RealiseError::Design(e) => ReplayError::Input(format!("{}: {e}", gains.source)),
    })?;
    // The arithmetic is the build's choice, not the gains file's: the one
    // whose law hashes to the header's is the one flashed (a design that
    // does not fold has only the float law).
    let float_hash = GainsHash::of_config(&config);
    if float_hash != header.gains_hash {
        let mut integer = config;
        let integer_hash = apply_arithmetic(Arithmetic::Integer, &mut integer).ok().map(|()| GainsHash::of_config(&integer));
        if integer_hash == Some(header.gains_hash) {
            notes.push(format!("the log's gains hash {} is {}'s on the integer law: replayed so", header.gains_hash, gains.source));
            config = integer;
        } else {
            notes.push(format!("the log's gains hash {} differs from {float_hash} of {} (either arithmetic): the twin's controller is not the one flashed", header.gains_hash, gains.source));
        }
    }
    Ok(if header.start_mode == Mode::Running { Controller::new_running(config, 0, 0) } else { Controller::new(config) })
}

/// The flashed gains, as closed-loop replay needs them.
pub fn flashed_gains(rig: &Rig) -> Result<ResolvedGains, ReplayError> {
    resolve_gains(rig, &[GainsChoice::RigDefault]).map_err(|e| ReplayError::Input(format!("closed-loop replay needs the flashed gains: {e}")))
}

/// The shared controller fed a segment's recorded inputs, record by record.
#[derive(Debug, Clone)]
pub struct Follow {
    controller: Controller,
    index: usize,
    /// At the first RUNNING record: the controller before its step, the
    /// estimate after it, and the record's index.
    pub start: Option<(Controller, StateEstimate, usize)>,
    /// Records whose duty or mode the controller did not reproduce.
    pub mismatches: u64,
}

impl Follow {
    pub fn new(controller: Controller) -> Follow {
        Follow { controller, index: 0, start: None, mismatches: 0 }
    }

    pub fn step(&mut self, r: &Record) {
        let inputs = BoardInputs { cart_counts: r.cart_counts, pendulum_counts: r.pendulum_counts, limit_switch_pressed: r.limit_switch };
        let before = self.controller;
        let out = self.controller.step(inputs, r.t_us);
        if out.duty != r.duty || out.mode != r.mode {
            self.mismatches += 1;
        }
        if self.start.is_none() && r.mode == Mode::Running {
            self.start = Some((before, out.estimate, self.index));
        }
        self.index += 1;
    }
}

/// One segment as the first pass saw it.
#[derive(Debug)]
pub struct SegmentScan {
    pub index: usize,
    pub header: HeaderLine,
    pub records: usize,
    pub first: Option<RecordItem>,
    pub last_t_us: u64,
    /// The first RUNNING record.
    pub running: Option<RecordItem>,
    /// Smallest and largest x from the first record (0 included), m.
    pub x_range_m: (f64, f64),
    /// The controller followed (Err: it could not be built, why).
    pub follow: Result<Follow, String>,
    /// What building it noticed.
    pub follow_notes: Vec<String>,
}

impl SegmentState for SegmentScan {
    fn records(&self) -> usize {
        self.records
    }
}

/// Reads the log once and keeps the chosen segment's scan. `gains` are the
/// flashed gains the controller is followed with, resolved once by the
/// caller (a file read and a design); Err says why it is not followed (no
/// gains, or an open-loop replay that does not need it).
pub fn scan_log<R: std::io::Read>(input: R, rig: &Rig, gains: Result<&ResolvedGains, &str>, source: &str, choice: SegmentChoice, first_lines_limit: usize) -> Result<(SegmentScan, LogAnalyzer), ReplayError> {
    let m_per_count = counts_scale(rig)?.m_per_count;
    let mut pick = SegmentPick::new(choice);
    let analyzer = read_log(input, first_lines_limit, |item| match item {
        Item::Header { segment, header, .. } => pick.header(segment, || {
            let mut notes = Vec::new();
            let follow = match &gains {
                Ok(g) => firmware_controller(&header, rig, g, &mut notes).map(Follow::new).map_err(|e| e.to_string()),
                Err(why) => Err(why.to_string()),
            };
            SegmentScan { index: segment, header: *header, records: 0, first: None, last_t_us: 0, running: None, x_range_m: (0.0, 0.0), follow, follow_notes: notes }
        }),
        Item::Record(r) => {
            if let Some(s) = pick.current() {
                let first = *s.first.get_or_insert(r);
                let x = r.record.cart_counts.wrapping_sub(first.record.cart_counts) as f64 * m_per_count;
                s.x_range_m = (s.x_range_m.0.min(x), s.x_range_m.1.max(x));
                if s.running.is_none() && r.record.mode == Mode::Running {
                    s.running = Some(r);
                }
                if let Ok(f) = s.follow.as_mut() {
                    f.step(&r.record);
                }
                s.records += 1;
                s.last_t_us = r.t_us;
            }
        }
        Item::Event { .. } => {}
    })
    .map_err(|e| ReplayError::Log(format!("{source}: {e}")))?;
    let (_, seg) = pick.finish(source, &analyzer)?;
    Ok((seg, analyzer))
}
