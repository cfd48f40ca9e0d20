//! `replay run` piece by piece: `--segments` (open-loop protocols) or
//! `--horizon H` (closed-loop logs), the twin against the rig builder's
//! model and the hold predictor.

use std::io::Write;
use std::path::Path;
use std::process::ExitCode;

use model::Rig;
use replay::ReplayError;
use replay::baseline::BuilderModel;
use replay::piecewise::{Cut, PieceOptions, PiecewiseReplay, Score, replay_pieces};
use replay::run::{PendulumChoice, detached};
use replay::trace::Trace;
use serde_json::{Value, json};

use crate::args::RunArgs;
use crate::write_json;

fn score_json(s: &Score) -> Value {
    json!({
        "samples": s.samples,
        "rmse_x": s.rmse_x,
        "max_err_x": s.max_err_x,
        "rmse_theta": s.rmse_theta,
        "max_err_theta": s.max_err_theta,
    })
}

fn mm(v: Option<f64>) -> String {
    v.map_or("-".into(), |v| format!("{:.2} mm", v * 1e3))
}

fn mrad(v: Option<f64>) -> String {
    v.map_or("-".into(), |v| format!("{:.2} mrad", v * 1e3))
}

fn print_table(trace: &Trace, r: &PiecewiseReplay) {
    let what = match r.cut {
        Cut::Segments { .. } => format!("{} segments", r.pieces.len()),
        Cut::Windows { horizon_s } => format!("{} windows of {horizon_s} s", r.pieces.len()),
    };
    println!("source: {} ({} samples, period {:.4} s, latency {:.4} s): {what}", trace.source, trace.len(), r.period_s, r.latency_s);
    for n in &r.notes {
        println!("note: {n}");
    }
    for (k, v) in &r.skipped {
        println!("skipped: {v} {k}");
    }
    if let Cut::Segments { .. } = r.cut {
        println!("{:>4} {:>9} {:>7} {:>12} {:>12} {:>14} {:>14}", "seg", "t0 s", "dur s", "twin x", "builder x", "twin θ", "builder θ");
        for (i, p) in r.pieces.iter().enumerate() {
            let b = p.builder.unwrap_or_default();
            println!(
                "{i:>4} {:>9.3} {:>7.3} {:>12} {:>12} {:>14} {:>14}",
                p.t_start_s, p.duration_s, mm(p.twin.rmse_x), mm(b.rmse_x), mrad(p.twin.rmse_theta), mrad(b.rmse_theta)
            );
        }
    }
    println!("{:<8} {:>12} {:>12} {:>14} {:>14}", "who", "rmse x", "max err x", "rmse θ", "max err θ");
    let row = |who: &str, s: &Score| println!("{who:<8} {:>12} {:>12} {:>14} {:>14}", mm(s.rmse_x), mm(s.max_err_x), mrad(s.rmse_theta), mrad(s.max_err_theta));
    row("twin", &r.twin);
    if let Some(b) = &r.builder {
        row("builder", b);
    }
    if let Cut::Windows { .. } = r.cut {
        row("hold", &r.hold);
    }
}

fn write_series(path: &Path, trace: &Trace, r: &PiecewiseReplay) -> Result<(), ReplayError> {
    let f = std::fs::File::create(path).map_err(|e| ReplayError::io(path, e))?;
    let mut w = std::io::BufWriter::new(f);
    let io = |e| ReplayError::io(path, e);
    writeln!(w, "t_s,x_logged_m,x_twin_m,x_builder_m,theta_logged_rad,theta_twin_rad,theta_builder_rad,duty").map_err(io)?;
    let s = &r.series;
    for i in 0..trace.len() {
        let th = trace.theta_rad.as_ref().map_or(f64::NAN, |t| t[i]);
        let x = if trace.x_recorded { s.x_logged[i] } else { f64::NAN };
        writeln!(w, "{},{},{},{},{},{},{},{}", trace.t_s[i], x, s.x_twin[i], s.x_builder[i], th, s.theta_twin[i], s.theta_builder[i], trace.duty[i]).map_err(io)?;
    }
    w.flush().map_err(io)
}

pub fn run(a: &RunArgs, trace: &Trace, rig: &Rig, rig_dir: Option<&Path>, cut: Cut, pendulum: PendulumChoice) -> Result<ExitCode, ReplayError> {
    let builder = match rig_dir {
        Some(dir) => BuilderModel::of_rig_dir(dir)?,
        None => None,
    };
    let measured = rig.as_measured().map_err(twin::TwinError::from)?;
    let opts = PieceOptions { latency_s: a.latency_s, detached: detached(trace, pendulum), ..PieceOptions::default() };
    let r = replay_pieces(trace, &measured, cut, builder.as_ref(), opts)?;
    let beats_builder = r.builder.as_ref().and_then(|b| r.twin_beats(b));
    let beats_hold = match cut {
        Cut::Windows { .. } => r.twin_beats(&r.hold),
        Cut::Segments { .. } => None,
    };
    let mut failures = Vec::new();
    if let Some(m) = a.max_rmse_x {
        match r.twin.rmse_x {
            Some(v) if v <= m => {}
            Some(v) => failures.push(format!("position RMSE {v:.6} m above --max-rmse-x {m}")),
            None => failures.push("--max-rmse-x given but the log has no position".into()),
        }
    }
    if let Some(m) = a.max_rmse_theta {
        match r.twin.rmse_theta {
            Some(v) if v <= m => {}
            Some(v) => failures.push(format!("angle RMSE {v:.6} rad above --max-rmse-theta {m}")),
            None => failures.push("--max-rmse-theta given but the log has no pendulum angle".into()),
        }
    }
    if a.require_beat_fit && beats_builder != Some(true) {
        failures.push("the twin does not beat the builder's model on every channel".into());
    }
    if r.pieces.is_empty() {
        failures.push("no piece could be scored".into());
    }
    let pass = failures.is_empty();
    if !a.quiet {
        print_table(trace, &r);
    }
    let verdict = |b: Option<bool>, who: &str| match b {
        Some(true) => format!("the twin beats {who}"),
        Some(false) => format!("{who} beats the twin"),
        None => format!("no {who} to compare"),
    };
    println!(
        "replay: {}: twin RMSE x {} θ {} over {} pieces; {}; {}; {}",
        trace.source,
        mm(r.twin.rmse_x),
        mrad(r.twin.rmse_theta),
        r.pieces.len(),
        verdict(beats_builder, "the builder's model"),
        match cut {
            Cut::Windows { .. } => verdict(beats_hold, "hold"),
            Cut::Segments { .. } => "segments start from the log".into(),
        },
        if pass { "PASS" } else { "FAIL" }
    );
    for f in &failures {
        eprintln!("replay: FAIL: {f}");
    }
    if let Some(p) = &a.json {
        let pieces: Vec<Value> = r
            .pieces
            .iter()
            .map(|p| {
                json!({
                    "first": p.first, "end": p.end, "t_start_s": p.t_start_s, "duration_s": p.duration_s,
                    "start": { "theta_rad": p.start[0], "theta_dot_rad_s": p.start[1], "x_m": p.start[2], "x_dot_m_s": p.start[3] },
                    "twin": score_json(&p.twin), "builder": p.builder.as_ref().map(score_json), "hold": score_json(&p.hold),
                })
            })
            .collect();
        let mut v = json!({
            "source": trace.source,
            "rig": rig.id,
            "mode": match cut { Cut::Segments { .. } => "segments", Cut::Windows { .. } => "horizon" },
            "horizon_s": match cut { Cut::Windows { horizon_s } => Some(horizon_s), Cut::Segments { .. } => None },
            "period_s": r.period_s,
            "latency_s": r.latency_s,
            "twin": score_json(&r.twin),
            "builder": r.builder.as_ref().map(score_json),
            "builder_model": r.builder_name,
            "hold": score_json(&r.hold),
            "twin_beats": { "builder": beats_builder, "hold": beats_hold },
            "skipped": r.skipped,
            "notes": r.notes,
            "pass": pass,
            "failures": failures,
        });
        match cut {
            Cut::Segments { .. } => v["segments"] = Value::Array(pieces),
            Cut::Windows { .. } => {
                v["windows"] = json!(r.pieces.len());
                v["pieces"] = Value::Array(pieces);
            }
        }
        write_json(p, &v)?;
    }
    if let Some(p) = &a.csv {
        write_series(p, trace, &r)?;
    }
    if let Some(p) = &a.rrd {
        replay_cli::rrd::write_pieces_rrd(p, trace, &r)?;
    }
    Ok(if pass { ExitCode::SUCCESS } else { ExitCode::from(1) })
}
