//! Robustness margins of the sampled-data loop at the plant input.

use model::Rig;
use twin::margins::{Estimation, LoopSpec, margins};

const SEED_K: [f64; 4] = [9.35777, 2.05238, -0.968795, -1.56884];
const CONTINUOUS_K: [f64; 4] = [9.58986, 2.10880, -1.0, -1.61837];

#[test]
fn a_fast_loop_with_true_velocities_has_the_lqr_guarantees() {
    // Continuous-time LQR at the plant input: gain margin [1/2, ∞), phase
    // margin ≥ 60°. Sampled fast, with no delay and no estimator, the loop
    // must come close to them.
    let spec = LoopSpec::state_feedback(CONTINUOUS_K, 1e-4, 0.0, 0);
    let m = margins(&Rig::seed(), &spec);
    assert!(m.stable);
    let lower = m.gain_lower.unwrap();
    assert!(lower <= 0.51, "lower gain edge {lower}");
    assert!(m.gain_upper.is_none_or(|u| u > 50.0), "upper {:?}", m.gain_upper);
    assert!(m.phase_margin_deg.unwrap() >= 59.0, "{:?}", m.phase_margin_deg);
}

#[test]
fn the_delay_margin_is_where_an_extra_delay_destabilises() {
    let rig = Rig::seed();
    let base = LoopSpec::state_feedback(SEED_K, 0.002, 0.0005, 10);
    let m = margins(&rig, &base);
    assert!(m.stable, "{m:?}");
    let dm = m.delay_margin_s.expect("a crossover exists");
    // Add the delay margin as real latency: the loop must sit near the edge,
    // stable a little below and unstable a little above.
    let below = margins(&rig, &LoopSpec { latency_s: base.latency_s + 0.8 * dm, ..base });
    let above = margins(&rig, &LoopSpec { latency_s: base.latency_s + 1.25 * dm, ..base });
    assert!(below.stable, "0.8 × DM = {:.5} s should still be stable: {below:?}", 0.8 * dm);
    assert!(!above.stable, "1.25 × DM = {:.5} s should be unstable: {above:?}", 1.25 * dm);
}

#[test]
fn the_gain_edges_are_where_the_loop_turns_unstable() {
    let rig = Rig::seed();
    let spec = LoopSpec::state_feedback(SEED_K, 0.002, 0.0005, 10);
    let m = margins(&rig, &spec);
    let lo = m.gain_lower.unwrap();
    let scaled = |g: f64| margins(&rig, &LoopSpec { k: SEED_K.map(|v| v * g), ..spec });
    assert!(scaled(lo * 1.02).stable);
    assert!(!scaled(lo * 0.98).stable);
    if let Some(hi) = m.gain_upper {
        assert!(scaled(hi * 0.98).stable);
        assert!(!scaled(hi * 1.02).stable);
    }
    // The estimator's lag and the latency cost phase: less margin than the ideal loop.
    let ideal = margins(&rig, &LoopSpec { latency_s: 0.0, estimation: Estimation::TrueState, ..spec });
    assert!(m.phase_margin_deg.unwrap() < ideal.phase_margin_deg.unwrap());
}

#[test]
fn gains_with_the_wrong_sign_are_unstable() {
    let m = margins(&Rig::seed(), &LoopSpec::state_feedback(SEED_K.map(|v| -v), 0.002, 0.0005, 10));
    assert!(!m.stable);
    assert!(m.spectral_radius > 1.0);
}
