//! The replay's one loop, whatever holds the recording: the twin runs on
//! its own loop with the recording as its board (open-loop: the recorded
//! duties; closed-loop: the shared controller at the recorded instants),
//! and as each control report comes out it is matched with the next
//! recorded sample, scored online and handed to the row sinks. The
//! recording is read twice, in step: once by the board (the instants and
//! duties, pulled as the twin's time reaches them) and once here (the
//! values to compare). A whole trace in memory and a log file being read
//! are the same to it, so a 10-hour log costs a bounded amount of memory.

use controllers::Controller;
use twin::board::{Board, ControlReport, LogBoard, SilBoard, TickSchedule};
use twin::sim::{Observer, Sample, Sim};
use twin::time::to_ns;

use crate::error::ReplayError;
use crate::fit::{FirstOrderFit, FitTracker};
use crate::metrics::ChannelAccumulator;
use crate::predict::{ReplayTwin, Scale};
use crate::rows::{Row, RowSink};
use crate::run::PredictorReport;

/// One recorded sample as the comparison needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordedSample {
    /// From the first compared sample, s.
    pub t_s: f64,
    /// Cart position from the first compared sample, m.
    pub x_m: f64,
    pub theta_rad: Option<f64>,
    /// The recorded command from this sample on.
    pub duty: i16,
}

/// What drives the twin.
#[derive(Debug, Clone, Copy)]
pub enum Drive {
    /// The recorded duties.
    Open,
    /// The controller as it was at the first compared sample, reading the
    /// twin's counters shifted to continue the recording's.
    Closed { controller: Controller, counts_at_start: (i32, i32) },
}

/// One replay's fixed facts.
pub struct Plan<'a> {
    pub twin: ReplayTwin<'a>,
    pub drive: Drive,
    pub latency_s: f64,
    /// Samples to compare, and the last one's time (s from the first).
    pub samples: usize,
    pub last_s: f64,
    pub fit: FirstOrderFit,
    pub threshold_x_m: f64,
    /// Some: compare the angle with this threshold.
    pub threshold_theta_rad: Option<f64>,
    /// Some: compare the duty (closed loop).
    pub threshold_duty: Option<f64>,
}

/// The scores of a run.
#[derive(Debug, Clone)]
pub struct Scores {
    pub twin: PredictorReport,
    pub fit: PredictorReport,
}

/// The board's view of a sample: (instant ns, micros(), duty).
pub type Tick = (u64, u32, i16);

/// Runs the plan: `ticks` drive the board, `recorded` (the same samples)
/// is compared with the twin's reports, every row goes to `sink`.
pub fn run(plan: &Plan, ticks: Box<dyn Iterator<Item = Tick>>, recorded: &mut dyn Iterator<Item = Result<RecordedSample, ReplayError>>, sink: &mut dyn RowSink) -> Result<Scores, ReplayError> {
    let setup = plan.twin.setup(plan.last_s)?;
    let latency_ns = to_ns(plan.latency_s.max(0.0));
    let (board, base): (Box<dyn Board>, (i32, i32)) = match plan.drive {
        Drive::Open => (Box::new(LogBoard::new(ticks.map(|(ns, _, duty)| (ns, duty)), latency_ns)), (0, 0)),
        Drive::Closed { controller, counts_at_start } => {
            let schedule = TickSchedule::at(ticks.map(|(ns, us, _)| (ns, us)));
            (Box::new(SilBoard::new(controller, schedule, latency_ns).with_count_offset(counts_at_start)), counts_at_start)
        }
    };
    let mut compare = Compare {
        plan,
        recorded,
        sink,
        scale: Scale::of(&setup.rig, plan.twin.initial.theta_rad),
        base,
        fit: FitTracker::new(plan.fit, plan.latency_s),
        x_twin: ChannelAccumulator::new(plan.threshold_x_m),
        x_fit: ChannelAccumulator::new(plan.threshold_x_m),
        theta: plan.threshold_theta_rad.map(ChannelAccumulator::new),
        duty: plan.threshold_duty.map(ChannelAccumulator::new),
        seen: 0,
        error: None,
    };
    Sim::with_board(&setup, board)?.run(&mut [&mut compare])?;
    if let Some(e) = compare.error {
        return Err(e);
    }
    if compare.seen < plan.samples {
        return Err(ReplayError::Input(format!("the twin reported {} of the {} recorded samples", compare.seen, plan.samples)));
    }
    let report = |x: ChannelAccumulator, theta: Option<ChannelAccumulator>, duty: Option<ChannelAccumulator>| PredictorReport::new(x.finish(), theta.map(|a| a.finish()), duty.map(|a| a.finish()));
    Ok(Scores { twin: report(compare.x_twin, compare.theta, compare.duty), fit: report(compare.x_fit, None, None) })
}

/// The observer that scores the twin's reports against the recording.
struct Compare<'p, 'r> {
    plan: &'p Plan<'p>,
    recorded: &'r mut dyn Iterator<Item = Result<RecordedSample, ReplayError>>,
    sink: &'r mut dyn RowSink,
    scale: Scale,
    base: (i32, i32),
    fit: FitTracker,
    x_twin: ChannelAccumulator,
    x_fit: ChannelAccumulator,
    theta: Option<ChannelAccumulator>,
    duty: Option<ChannelAccumulator>,
    seen: usize,
    /// The first error (reading the recording, writing a row); the rest of
    /// the run is then ignored.
    error: Option<ReplayError>,
}

impl Compare<'_, '_> {
    fn score(&mut self, report: &ControlReport) -> Result<(), ReplayError> {
        let rec = match self.recorded.next() {
            Some(r) => r?,
            None => return Err(ReplayError::Input(format!("the recording ended after {} of its {} samples while the twin ran on (was the log changed during the replay?)", self.seen, self.plan.samples))),
        };
        let (x_twin, theta_twin) = self.scale.position(report, self.base);
        let x_fit = self.fit.sample(rec.t_s, rec.duty);
        self.x_twin.push(rec.t_s, rec.x_m, x_twin);
        self.x_fit.push(rec.t_s, rec.x_m, x_fit);
        let theta = match (&mut self.theta, rec.theta_rad) {
            (Some(acc), Some(th)) => {
                acc.push(rec.t_s, th, theta_twin);
                Some((th, theta_twin))
            }
            _ => None,
        };
        if let Some(acc) = &mut self.duty {
            acc.push(rec.t_s, rec.duty as f64, report.duty as f64);
        }
        self.sink.row(&Row { t_s: rec.t_s, x_recorded: rec.x_m, x_twin, x_fit, theta, duty_recorded: rec.duty, duty_twin: report.duty })
    }
}

impl Observer for Compare<'_, '_> {
    fn sample(&mut self, _s: &Sample) {}

    fn control(&mut self, report: &ControlReport) {
        if self.error.is_some() || self.seen >= self.plan.samples {
            return;
        }
        match self.score(report) {
            Ok(()) => self.seen += 1,
            Err(e) => self.error = Some(e),
        }
    }
}
