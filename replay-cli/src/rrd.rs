//! The replay's Rerun recordings (timeline `sim_time`, as in the twin's):
//! the compared traces of `replay run` ([`RrdRows`], streamed in batches or
//! from the kept traces), the pieces of a piecewise replay, and an
//! identification's before and after.

use std::path::{Path, PathBuf};

use replay::ReplayError;
use replay::output::kept;
use replay::rows::{Columns, Row, RowSink};
use replay::run::Replay;
use replay::trace::Trace;
use recording::TIMELINE;
use recording::rr::TimeColumn;
use recording::rr::blueprint::{Blueprint, TextLogView, TimeSeriesView, Vertical};

/// Rows per batch of columns sent to the recording: a bounded buffer
/// (≈ 0.6 MB) and few enough chunks for the viewer.
const RRD_BATCH: usize = 8192;

/// A Rerun recording with the recorded, twin and fit traces overlaid:
/// `replay/x/{recorded,twin,fit}`, `replay/theta/{recorded,twin}`,
/// `replay/duty/{recorded,twin}`, `replay/error/{x_twin,x_fit}` and the
/// notes under `replay/notes`, sent in batches of rows as they come.
pub struct RrdRows {
    path: PathBuf,
    rec: recording::rr::RecordingStream,
    batch: Columns,
}

impl RrdRows {
    pub fn create(path: &Path, source: &str) -> Result<RrdRows, ReplayError> {
        let rec = recording::rr::RecordingStreamBuilder::new("cartpole-replay")
            .recording_name(format!("replay {source}"))
            .save(path)
            .map_err(|e| ReplayError::io(path, format!("cannot write the recording: {e}")))?;
        let blueprint = Blueprint::new(Vertical::new([
            TimeSeriesView::new("cart position x [m]").with_origin("/replay/x").into(),
            TimeSeriesView::new("pendulum angle θ [rad]").with_origin("/replay/theta").into(),
            TimeSeriesView::new("duty [counts]").with_origin("/replay/duty").into(),
            TimeSeriesView::new("x error [m]").with_origin("/replay/error").into(),
            TextLogView::new("notes").with_origin("/replay/notes").into(),
        ]));
        blueprint.send(&rec, recording::rr::blueprint::BlueprintActivation { make_active: true, make_default: true }).map_err(|e| ReplayError::io(path, err(e)))?;
        Ok(RrdRows { path: path.to_path_buf(), rec, batch: Columns::default() })
    }

    fn send_batch(&mut self) -> Result<(), String> {
        let b = std::mem::take(&mut self.batch);
        if b.is_empty() {
            return Ok(());
        }
        let rec = &self.rec;
        let send = |entity: &str, values: Vec<f64>| -> Result<(), String> {
            let time = TimeColumn::new_duration_secs(TIMELINE, b.t_s.iter().copied());
            rec.send_columns(entity, [time], recording::rr::Scalars::new(values).columns_of_unit_batches().map_err(err)?).map_err(err)
        };
        send("replay/x/recorded", b.x_recorded.clone())?;
        send("replay/x/twin", b.x_twin.clone())?;
        send("replay/x/fit", b.x_fit.clone())?;
        send("replay/error/x_twin", b.x_twin.iter().zip(&b.x_recorded).map(|(p, q)| p - q).collect())?;
        send("replay/error/x_fit", b.x_fit.iter().zip(&b.x_recorded).map(|(p, q)| p - q).collect())?;
        if let (Some(a), Some(t)) = (&b.theta_recorded, &b.theta_twin) {
            send("replay/theta/recorded", a.clone())?;
            send("replay/theta/twin", t.clone())?;
        }
        send("replay/duty/recorded", b.duty_recorded.iter().map(|d| *d as f64).collect())?;
        send("replay/duty/twin", b.duty_twin.iter().map(|d| *d as f64).collect())
    }
}

impl RowSink for RrdRows {
    fn row(&mut self, r: &Row) -> Result<(), ReplayError> {
        self.batch.row(r)?;
        if self.batch.len() >= RRD_BATCH {
            self.send_batch().map_err(|e| ReplayError::io(&self.path, e))?;
        }
        Ok(())
    }

    fn finish(&mut self, notes: &[String]) -> Result<(), ReplayError> {
        let mut end = || -> Result<(), String> {
            self.send_batch()?;
            for (name, color) in [("replay/x/recorded", [30, 30, 30]), ("replay/x/twin", [220, 90, 20]), ("replay/x/fit", [40, 110, 220])] {
                self.rec.log_static(name, &recording::rr::SeriesLines::new().with_colors([recording::rr::Color::from_rgb(color[0], color[1], color[2])])).map_err(err)?;
            }
            for note in notes {
                self.rec.log_static("replay/notes", &recording::rr::TextLog::new(note.as_str())).map_err(err)?;
            }
            self.rec.flush_blocking().map_err(err)
        };
        end().map_err(|e| ReplayError::io(&self.path, e))
    }
}

/// The compared traces as a Rerun recording ([`RrdRows`]).
pub fn write_rrd(path: &Path, trace: &Trace, r: &Replay) -> Result<(), ReplayError> {
    let c = kept(r)?;
    let mut rows = RrdRows::create(path, &trace.source)?;
    c.feed(&mut rows, &r.notes)
}

fn err(e: impl std::fmt::Display) -> String {
    format!("recording: {e}")
}

/// A Rerun recording of a piecewise replay: the log, the twin's and the
/// builder's predictions (gaps between pieces), their errors, the duty.
pub fn write_pieces_rrd(path: &Path, trace: &Trace, r: &replay::piecewise::PiecewiseReplay) -> Result<(), ReplayError> {
    pieces_rrd(path, trace, r).map_err(|e| ReplayError::io(path, e))
}

fn pieces_rrd(path: &Path, trace: &Trace, r: &replay::piecewise::PiecewiseReplay) -> Result<(), String> {
    let rec = recording::rr::RecordingStreamBuilder::new("cartpole-replay")
        .recording_name(format!("replay {} (pieces)", trace.source))
        .save(path)
        .map_err(|e| format!("cannot write the recording: {e}"))?;
    let blueprint = Blueprint::new(Vertical::new([
        TimeSeriesView::new("cart position x [m]").with_origin("/replay/x").into(),
        TimeSeriesView::new("pendulum angle θ [rad]").with_origin("/replay/theta").into(),
        TimeSeriesView::new("errors").with_origin("/replay/error").into(),
        TimeSeriesView::new("duty [counts]").with_origin("/replay/duty").into(),
        TextLogView::new("notes").with_origin("/replay/notes").into(),
    ]));
    blueprint.send(&rec, recording::rr::blueprint::BlueprintActivation { make_active: true, make_default: true }).map_err(err)?;
    // Only the samples a piece predicted, so the viewer draws each piece
    // from its own start and leaves the gaps empty.
    let s = &r.series;
    let scored: Vec<usize> = (0..trace.len()).filter(|&i| s.x_twin[i].is_finite()).collect();
    let send = |entity: &str, at: &[usize], values: Vec<f64>| -> Result<(), String> {
        let time = TimeColumn::new_duration_secs(TIMELINE, at.iter().map(|&i| trace.t_s[i]));
        rec.send_columns(entity, [time], recording::rr::Scalars::new(values).columns_of_unit_batches().map_err(err)?).map_err(err)
    };
    let all: Vec<usize> = (0..trace.len()).collect();
    let pick = |v: &[f64]| scored.iter().map(|&i| v[i]).collect::<Vec<f64>>();
    if trace.x_recorded {
        send("replay/x/recorded", &all, s.x_logged.clone())?;
        send("replay/x/twin", &scored, pick(&s.x_twin))?;
        send("replay/error/x_twin", &scored, scored.iter().map(|&i| s.x_twin[i] - s.x_logged[i]).collect())?;
        if r.builder.is_some() {
            send("replay/x/builder", &scored, pick(&s.x_builder))?;
        }
    }
    if let Some(th) = &trace.theta_rad {
        send("replay/theta/recorded", &all, th.clone())?;
        send("replay/theta/twin", &scored, pick(&s.theta_twin))?;
        send("replay/error/theta_twin", &scored, scored.iter().map(|&i| s.theta_twin[i] - th[i]).collect())?;
        if r.builder.is_some() {
            send("replay/theta/builder", &scored, pick(&s.theta_builder))?;
        }
    }
    send("replay/duty/recorded", &all, trace.duty.iter().map(|d| *d as f64).collect())?;
    for (name, color) in [("replay/x/recorded", [30, 30, 30]), ("replay/x/twin", [220, 90, 20]), ("replay/x/builder", [40, 110, 220]), ("replay/theta/recorded", [30, 30, 30]), ("replay/theta/twin", [220, 90, 20]), ("replay/theta/builder", [40, 110, 220])] {
        rec.log_static(name, &recording::rr::SeriesLines::new().with_colors([recording::rr::Color::from_rgb(color[0], color[1], color[2])])).map_err(err)?;
    }
    for note in &r.notes {
        rec.log_static("replay/notes", &recording::rr::TextLog::new(note.as_str())).map_err(err)?;
    }
    rec.flush_blocking().map_err(err)?;
    Ok(())
}

/// `replay identify --rrd`: every log with the twin's predictions before
/// and after identification (rapier plant, each piece from its logged
/// start), the builder's model beside them, and the errors; one tab per log.
pub fn write_identify_rrd(path: &Path, cases: &[replay::identify::Case], r: &replay::identify::Identification) -> Result<(), ReplayError> {
    identify_rrd(path, cases, r).map_err(|e| ReplayError::io(path, e))
}

fn identify_rrd(path: &Path, cases: &[replay::identify::Case], r: &replay::identify::Identification) -> Result<(), String> {
    let rec = recording::rr::RecordingStreamBuilder::new("cartpole-identify").recording_name("replay identify").save(path).map_err(|e| format!("cannot write the recording: {e}"))?;
    // Entity paths by position, so odd file names cannot clash or nest.
    let entity = |k: usize| format!("identify/log{k}");
    let mut tabs = Vec::new();
    for (k, (c, f)) in cases.iter().zip(&r.files).enumerate() {
        let e = entity(k);
        let mut views: Vec<recording::rr::blueprint::ContainerLike> = Vec::new();
        if c.trace.x_recorded {
            views.push(TimeSeriesView::new("x [m]: log, before, after, builder").with_origin(format!("/{e}/x")).into());
        }
        if c.trace.theta_rad.is_some() {
            views.push(TimeSeriesView::new("θ [rad]: log, before, after, builder").with_origin(format!("/{e}/theta")).into());
        }
        views.push(TimeSeriesView::new("prediction errors").with_origin(format!("/{e}/error")).into());
        tabs.push(Vertical::new(views).with_name(f.name.clone()).into());
    }
    let blueprint = Blueprint::new(recording::rr::blueprint::Tabs::new(tabs));
    blueprint.send(&rec, recording::rr::blueprint::BlueprintActivation { make_active: true, make_default: true }).map_err(err)?;
    for (k, (c, f)) in cases.iter().zip(&r.files).enumerate() {
        let e = entity(k);
        let t = &c.trace;
        let send = |name: &str, values: &[f64], logged: Option<&[f64]>| -> Result<(), String> {
            // Only the samples a piece predicted (NaN elsewhere).
            let at: Vec<usize> = (0..t.len()).filter(|&i| values[i].is_finite() && logged.is_none_or(|l| l[i].is_finite())).collect();
            let v: Vec<f64> = at.iter().map(|&i| values[i] - logged.map_or(0.0, |l| l[i])).collect();
            let time = TimeColumn::new_duration_secs(TIMELINE, at.iter().map(|&i| t.t_s[i]));
            rec.send_columns(format!("{e}/{name}"), [time], recording::rr::Scalars::new(v).columns_of_unit_batches().map_err(err)?).map_err(err)
        };
        let (b, a) = (&f.series_before, &f.series_after);
        let has_builder = f.builder.is_some();
        if t.x_recorded {
            send("x/log", &a.x_logged, None)?;
            send("x/before", &b.x_true, None)?;
            send("x/after", &a.x_true, None)?;
            send("error/x_before", &b.x_true, Some(&a.x_logged))?;
            send("error/x_after", &a.x_true, Some(&a.x_logged))?;
            if has_builder {
                send("x/builder", &b.x_builder, None)?;
            }
        }
        if let Some(th) = &t.theta_rad {
            send("theta/log", th, None)?;
            send("theta/before", &b.theta_true, None)?;
            send("theta/after", &a.theta_true, None)?;
            send("error/theta_before", &b.theta_true, Some(th))?;
            send("error/theta_after", &a.theta_true, Some(th))?;
            if has_builder {
                send("theta/builder", &b.theta_builder, None)?;
            }
        }
        for (name, color) in [("log", [30, 30, 30]), ("before", [150, 150, 150]), ("after", [220, 90, 20]), ("builder", [40, 110, 220])] {
            for ch in ["x", "theta"] {
                rec.log_static(format!("{e}/{ch}/{name}"), &recording::rr::SeriesLines::new().with_colors([recording::rr::Color::from_rgb(color[0], color[1], color[2])]).with_names([name])).map_err(err)?;
            }
        }
    }
    rec.flush_blocking().map_err(err)?;
    Ok(())
}
