//! Logs the twin writes itself with known parameters, for the tests of
//! identification (replay/tests/identify.rs) and of its plot
//! (replay-cli/tests/plot.rs, which includes this file by path).

use model::Rig;
use replay::identify::Case;
use replay::piecewise::{Cut, PieceOptions, replay_pieces};
use replay::trace::Trace;
use twin::scenario::Engine;

/// A cart-only step log of `duty` for 0.6 s at 1 ms, positions from the
/// twin (analytic plant) on `rig`: the truth the fit must recover.
pub fn synthetic(rig: &Rig, duty: i16, name: &str) -> Case {
    let n = 600;
    let t: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3).collect();
    // At rest for the first 5 ms, so the log's first positions give the
    // start velocity the run had: 0.
    let duty = (0..n).map(|i| if i < 5 { 0 } else { duty }).collect();
    let mut trace = Trace::new(name, "csv", t, vec![0.0; n], duty);
    let opts = PieceOptions { detached: true, engine: Engine::Analytic, ..PieceOptions::default() };
    let r = replay_pieces(&trace, rig, Cut::Segments { on_command: false }, None, opts).unwrap();
    trace.x_m = r.series.x_true.clone();
    assert!(trace.x_m[..6].iter().all(|x| *x == 0.0), "at rest before the step");
    Case { name: name.into(), trace, cut: Cut::Segments { on_command: false }, detached: true, weight: 1.0 }
}

