//! The replay's outputs: JSON summary, CSV traces, Rerun recording.

use std::io::Write;
use std::path::Path;

use rerun::blueprint::{Blueprint, TextLogView, TimeSeriesView, Vertical};
use rerun::TimeColumn;
use serde_json::{Value, json};

use crate::error::ReplayError;
use crate::run::Replay;
use crate::stream::SegmentInfo;
use crate::trace::Trace;

/// The timeline of the recording (as in the twin's recordings).
pub const TIMELINE: &str = "sim_time";

/// The JSON summary.
pub fn json_summary(trace: &Trace, replay: &Replay, rig: &model::Rig, segments: &[SegmentInfo], thresholds: &Value, pass: bool, failures: &[String]) -> Value {
    json!({
        "source": trace.source,
        "format": trace.format,
        "mode": replay.mode,
        "rig": { "id": rig.id, "fingerprint": rig.fingerprint() },
        "samples": replay.t_s.len(),
        "first_sample": replay.first,
        "duration_s": replay.t_s.last().copied().unwrap_or(0.0),
        "lines": trace.lines,
        "step_start_s": trace.step_start_s,
        "latency_s": replay.latency_s,
        "initial_state": {
            "theta_rad": replay.initial.theta_rad, "theta_dot_rad_s": replay.initial.theta_dot_rad_s,
            "x_m": replay.initial.x_m, "x_dot_m_s": replay.initial.x_dot_m_s,
        },
        "twin": replay.twin,
        "fit": replay.fit,
        "twin_beats_fit": replay.twin_beats_fit(),
        "controller_mismatches": replay.controller_mismatches,
        "damage": trace.damage,
        "damage_total": trace.damage.total_damage(),
        "segments": segments,
        "thresholds": thresholds,
        "pass": pass,
        "failures": failures,
        "notes": replay.notes,
    })
}

/// `t,x_recorded,x_twin,x_fit[,theta_recorded,theta_twin],duty_recorded,duty_twin`.
pub fn write_csv(path: &Path, r: &Replay) -> Result<(), ReplayError> {
    let f = std::fs::File::create(path).map_err(|e| ReplayError::io(path, e))?;
    let mut w = std::io::BufWriter::new(f);
    let has_theta = r.theta_recorded.is_some() && r.theta_twin.is_some();
    let io = |e: std::io::Error| ReplayError::io(path, e);
    write!(w, "t,x_recorded,x_twin,x_fit").map_err(io)?;
    if has_theta {
        write!(w, ",theta_recorded,theta_twin").map_err(io)?;
    }
    writeln!(w, ",duty_recorded,duty_twin").map_err(io)?;
    for i in 0..r.t_s.len() {
        write!(w, "{},{},{},{}", r.t_s[i], r.x_recorded[i], r.x_twin[i], r.x_fit[i]).map_err(io)?;
        if let (Some(a), Some(b)) = (&r.theta_recorded, &r.theta_twin) {
            write!(w, ",{},{}", a[i], b[i]).map_err(io)?;
        }
        writeln!(w, ",{},{}", r.duty_recorded[i], r.duty_twin[i]).map_err(io)?;
    }
    w.flush().map_err(io)
}

fn err(e: impl std::fmt::Display) -> String {
    format!("recording: {e}")
}

/// A Rerun recording with the recorded, twin and fit traces overlaid:
/// `replay/x/{recorded,twin,fit}`, `replay/theta/{recorded,twin}`,
/// `replay/duty/{recorded,twin}`, `replay/error/{x_twin,x_fit}` and the
/// notes under `replay/notes`.
pub fn write_rrd(path: &Path, trace: &Trace, r: &Replay) -> Result<(), ReplayError> {
    rrd(path, trace, r).map_err(|e| ReplayError::io(path, e))
}

fn rrd(path: &Path, trace: &Trace, r: &Replay) -> Result<(), String> {
    let rec = rerun::RecordingStreamBuilder::new("cartpole-replay")
        .recording_name(format!("replay {}", trace.source))
        .save(path)
        .map_err(|e| format!("cannot write the recording: {e}"))?;
    let blueprint = Blueprint::new(Vertical::new([
        TimeSeriesView::new("cart position x [m]").with_origin("/replay/x").into(),
        TimeSeriesView::new("pendulum angle θ [rad]").with_origin("/replay/theta").into(),
        TimeSeriesView::new("duty [counts]").with_origin("/replay/duty").into(),
        TimeSeriesView::new("x error [m]").with_origin("/replay/error").into(),
        TextLogView::new("notes").with_origin("/replay/notes").into(),
    ]));
    blueprint.send(&rec, rerun::blueprint::BlueprintActivation { make_active: true, make_default: true }).map_err(err)?;
    let time = || TimeColumn::new_duration_secs(TIMELINE, r.t_s.iter().copied());
    let send = |entity: &str, values: Vec<f64>| -> Result<(), String> {
        rec.send_columns(entity, [time()], rerun::Scalars::new(values).columns_of_unit_batches().map_err(err)?).map_err(err)
    };
    send("replay/x/recorded", r.x_recorded.clone())?;
    send("replay/x/twin", r.x_twin.clone())?;
    send("replay/x/fit", r.x_fit.clone())?;
    send("replay/error/x_twin", r.x_twin.iter().zip(&r.x_recorded).map(|(p, q)| p - q).collect())?;
    send("replay/error/x_fit", r.x_fit.iter().zip(&r.x_recorded).map(|(p, q)| p - q).collect())?;
    if let (Some(a), Some(b)) = (&r.theta_recorded, &r.theta_twin) {
        send("replay/theta/recorded", a.clone())?;
        send("replay/theta/twin", b.clone())?;
    }
    send("replay/duty/recorded", r.duty_recorded.iter().map(|d| *d as f64).collect())?;
    send("replay/duty/twin", r.duty_twin.iter().map(|d| *d as f64).collect())?;
    for (name, color) in [("replay/x/recorded", [30, 30, 30]), ("replay/x/twin", [220, 90, 20]), ("replay/x/fit", [40, 110, 220])] {
        rec.log_static(name, &rerun::SeriesLines::new().with_colors([rerun::Color::from_rgb(color[0], color[1], color[2])])).map_err(err)?;
    }
    for note in &r.notes {
        rec.log_static("replay/notes", &rerun::TextLog::new(note.as_str())).map_err(err)?;
    }
    rec.flush_blocking().map_err(err)?;
    Ok(())
}

/// A Rerun recording of a piecewise replay: the log, the twin's and the
/// builder's predictions (gaps between pieces), their errors, the duty.
pub fn write_pieces_rrd(path: &Path, trace: &Trace, r: &crate::piecewise::PiecewiseReplay) -> Result<(), ReplayError> {
    pieces_rrd(path, trace, r).map_err(|e| ReplayError::io(path, e))
}

fn pieces_rrd(path: &Path, trace: &Trace, r: &crate::piecewise::PiecewiseReplay) -> Result<(), String> {
    let rec = rerun::RecordingStreamBuilder::new("cartpole-replay")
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
    blueprint.send(&rec, rerun::blueprint::BlueprintActivation { make_active: true, make_default: true }).map_err(err)?;
    // Only the samples a piece predicted, so the viewer draws each piece
    // from its own start and leaves the gaps empty.
    let s = &r.series;
    let scored: Vec<usize> = (0..trace.len()).filter(|&i| s.x_twin[i].is_finite()).collect();
    let send = |entity: &str, at: &[usize], values: Vec<f64>| -> Result<(), String> {
        let time = TimeColumn::new_duration_secs(TIMELINE, at.iter().map(|&i| trace.t_s[i]));
        rec.send_columns(entity, [time], rerun::Scalars::new(values).columns_of_unit_batches().map_err(err)?).map_err(err)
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
        rec.log_static(name, &rerun::SeriesLines::new().with_colors([rerun::Color::from_rgb(color[0], color[1], color[2])])).map_err(err)?;
    }
    for note in &r.notes {
        rec.log_static("replay/notes", &rerun::TextLog::new(note.as_str())).map_err(err)?;
    }
    rec.flush_blocking().map_err(err)?;
    Ok(())
}

/// `replay identify --rrd`: every log with the twin's predictions before
/// and after identification (rapier plant, each piece from its logged
/// start), the builder's model beside them, and the errors; one tab per log.
pub fn write_identify_rrd(path: &Path, cases: &[crate::identify::Case], r: &crate::identify::Identification) -> Result<(), ReplayError> {
    identify_rrd(path, cases, r).map_err(|e| ReplayError::io(path, e))
}

fn identify_rrd(path: &Path, cases: &[crate::identify::Case], r: &crate::identify::Identification) -> Result<(), String> {
    let rec = rerun::RecordingStreamBuilder::new("cartpole-identify").recording_name("replay identify").save(path).map_err(|e| format!("cannot write the recording: {e}"))?;
    // Entity paths by position, so odd file names cannot clash or nest.
    let entity = |k: usize| format!("identify/log{k}");
    let mut tabs = Vec::new();
    for (k, (c, f)) in cases.iter().zip(&r.files).enumerate() {
        let e = entity(k);
        let mut views: Vec<rerun::blueprint::ContainerLike> = Vec::new();
        if c.trace.x_recorded {
            views.push(TimeSeriesView::new("x [m]: log, before, after, builder").with_origin(format!("/{e}/x")).into());
        }
        if c.trace.theta_rad.is_some() {
            views.push(TimeSeriesView::new("θ [rad]: log, before, after, builder").with_origin(format!("/{e}/theta")).into());
        }
        views.push(TimeSeriesView::new("prediction errors").with_origin(format!("/{e}/error")).into());
        tabs.push(Vertical::new(views).with_name(f.name.clone()).into());
    }
    let blueprint = Blueprint::new(rerun::blueprint::Tabs::new(tabs));
    blueprint.send(&rec, rerun::blueprint::BlueprintActivation { make_active: true, make_default: true }).map_err(err)?;
    for (k, (c, f)) in cases.iter().zip(&r.files).enumerate() {
        let e = entity(k);
        let t = &c.trace;
        let send = |name: &str, values: &[f64], logged: Option<&[f64]>| -> Result<(), String> {
            // Only the samples a piece predicted (NaN elsewhere).
            let at: Vec<usize> = (0..t.len()).filter(|&i| values[i].is_finite() && logged.is_none_or(|l| l[i].is_finite())).collect();
            let v: Vec<f64> = at.iter().map(|&i| values[i] - logged.map_or(0.0, |l| l[i])).collect();
            let time = TimeColumn::new_duration_secs(TIMELINE, at.iter().map(|&i| t.t_s[i]));
            rec.send_columns(format!("{e}/{name}"), [time], rerun::Scalars::new(v).columns_of_unit_batches().map_err(err)?).map_err(err)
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
                rec.log_static(format!("{e}/{ch}/{name}"), &rerun::SeriesLines::new().with_colors([rerun::Color::from_rgb(color[0], color[1], color[2])]).with_names([name])).map_err(err)?;
            }
        }
    }
    rec.flush_blocking().map_err(err)?;
    Ok(())
}
