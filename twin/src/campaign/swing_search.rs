//! The swing-up's design: a search over its parameters in the twin.
//!
//! Every candidate is judged by a swing-up campaign of the same runs
//! (common random numbers: the same seed, so two candidates meet the same
//! rigs, noise and starts and differ only by their parameters), on the
//! rapier plant with the real actuator, encoders and loop timing. The cost
//! puts robustness first: the fraction of runs that fail, then the p95
//! time to the catch and the p95 track used, each scaled to its limit and
//! weighted so that one failed run in a hundred outweighs both.
//!
//! The search is a seeded (1 + λ) evolution strategy on the logarithms of
//! the parameters, inside bounds derived from the rig: each generation
//! draws λ mutants of the incumbent, the best replaces it if it costs
//! less, and the step shrinks when a generation brings nothing. It is
//! deterministic for a seed, whatever the number of threads.

use controllers::design::SwingUpParams;

use super::{Campaign, CampaignLimits, Progress, Report, run_indices, shard_indices};
use crate::error::TwinError;
use crate::rng::Rng;

/// The searched parameters and their bounds: (name, lower, upper).
pub struct Bounds(pub Vec<(&'static str, f64, f64)>);

impl Bounds {
    /// Bounds for `campaign`'s rig: the band within the track-end kill
    /// line, the catch inside the kill angle, pumping up to 1 g.
    pub fn for_campaign(c: &Campaign) -> Bounds {
        let h = c.rig.hardware.as_ref();
        let kill_line = h.map_or(0.3, |h| c.rig.mechanics.travel_half_m - h.safety.kill_margin_m.value);
        let kill_angle = h.map_or(0.785, |h| h.safety.kill_angle_rad.value);
        Bounds(vec![
            ("energy_target", 1.9, 2.6),
            ("energy_gain_m_s", 0.05, 20.0),
            ("pump_speed_m_s", 0.05, 3.0),
            ("cart_band_m", 0.15 * kill_line, 0.75 * kill_line),
            ("cart_gain_per_s", 0.02, 20.0),
            ("wall_gain_per_s", 1.0, 200.0),
            ("speed_loop_per_s", 1.0, 100.0),
            ("catch_window_rad", 0.1, 0.5 * kill_angle),
            ("catch_energy_band", 0.05, 1.0),
        ])
    }
}

/// The starting point for a rig without a swing-up yet: pumping at
/// 0.5 m/s over a band of 40 % of the kill line, a gentle centring, the
/// catch at 40 % of the kill angle.
pub fn initial_params(c: &Campaign, max_duty: f64) -> SwingUpParams {
    let h = c.rig.hardware.as_ref();
    let kill_line = h.map_or(0.3, |h| c.rig.mechanics.travel_half_m - h.safety.kill_margin_m.value);
    let kill_angle = h.map_or(0.785, |h| h.safety.kill_angle_rad.value);
    SwingUpParams {
        energy_target: 2.0,
        // Saturated until the energy is within about 0.2 of the target
        // (|sin θ| ≈ 0.7 near the top): short of that, the last few per
        // cent are asked at a speed inside the motor's dead band, and 4
        // runs in 1000 of the seed's swing-up stalled 0.4 rad short of the
        // top at k_E = 1 m/s.
        energy_gain_m_s: 5.0 * 0.5,
        pump_speed_m_s: 0.5,
        cart_band_m: 0.4 * kill_line,
        cart_gain_per_s: 1.0,
        wall_gain_per_s: 20.0,
        speed_loop_per_s: 20.0,
        catch_window_rad: 0.4 * kill_angle,
        catch_energy_band: 0.5,
        catch_grace_s: 1.0,
        max_duty,
    }
}

fn get(p: &SwingUpParams, name: &str) -> f64 {
    match name {
        "energy_target" => p.energy_target,
        "energy_gain_m_s" => p.energy_gain_m_s,
        "pump_speed_m_s" => p.pump_speed_m_s,
        "cart_band_m" => p.cart_band_m,
        "cart_gain_per_s" => p.cart_gain_per_s,
        "wall_gain_per_s" => p.wall_gain_per_s,
        "speed_loop_per_s" => p.speed_loop_per_s,
        "catch_window_rad" => p.catch_window_rad,
        "catch_energy_band" => p.catch_energy_band,
        _ => f64::NAN,
    }
}

fn set(p: &mut SwingUpParams, name: &str, v: f64) {
    match name {
        "energy_target" => p.energy_target = v,
        "energy_gain_m_s" => p.energy_gain_m_s = v,
        "pump_speed_m_s" => p.pump_speed_m_s = v,
        "cart_band_m" => p.cart_band_m = v,
        "cart_gain_per_s" => p.cart_gain_per_s = v,
        "wall_gain_per_s" => p.wall_gain_per_s = v,
        "speed_loop_per_s" => p.speed_loop_per_s = v,
        "catch_window_rad" => p.catch_window_rad = v,
        "catch_energy_band" => p.catch_energy_band = v,
        _ => {}
    }
}

/// Rounds to 4 significant digits: a gains file a person can read, and the
/// very values that were judged.
fn round4(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let scale = 10f64.powi(3 - v.abs().log10().floor() as i32);
    (v * scale).round() / scale
}

/// One judged candidate.
#[derive(Debug, Clone)]
pub struct Judged {
    pub params: SwingUpParams,
    pub cost: f64,
    pub report: Report,
}

impl Judged {
    pub fn pass_rate(&self) -> f64 {
        self.report.pass_rate
    }
    pub fn p95(&self, metric: &str) -> Option<f64> {
        self.report.distributions.get(metric).and_then(|d| d.p95)
    }
}

/// The cost of a report (lower is better); see the module docs.
pub fn cost(report: &Report, limits: &CampaignLimits, kill_line_m: f64) -> f64 {
    let failed = 1.0 - report.pass_rate;
    let catch_by = limits.catch_by_s.unwrap_or(limits.duration_s);
    let p95 = |m: &str| report.distributions.get(m).and_then(|d| d.p95);
    let catch = p95("time_to_catch_s").map_or(1.0, |t| (t / catch_by).min(1.0));
    let track = p95("track_used_m").map_or(1.0, |x| (x / kill_line_m).min(1.0));
    failed + 0.004 * catch + 0.004 * track
}

/// What the search is told to do.
pub struct SearchOptions {
    /// Runs judging each candidate.
    pub runs: u64,
    /// Candidates judged in all (the start included).
    pub candidates: usize,
    /// Mutants per generation.
    pub lambda: usize,
    pub seed: u64,
    pub jobs: usize,
}

/// Judges `params` on `base`'s campaign (its seed and runs).
pub fn judge(base: &Campaign, params: SwingUpParams, jobs: usize, progress: &dyn Progress) -> Result<Judged, TwinError> {
    let c = Campaign { swing_up: Some(params), ..base.clone() };
    let records = run_indices(&c, &shard_indices(c.runs, None), jobs, progress)?;
    let report = c.report(None, records, 0.0);
    let kill_line = c.rig.hardware.as_ref().map_or(0.3, |h| c.rig.mechanics.travel_half_m - h.safety.kill_margin_m.value);
    Ok(Judged { params, cost: cost(&report, &c.limits, kill_line), report })
}

/// The search (see the module docs); `seen` is told of every candidate
/// judged, in order, with whether it became the incumbent.
pub fn search(base: &Campaign, start: SwingUpParams, opts: &SearchOptions, seen: &mut dyn FnMut(usize, &Judged, bool)) -> Result<Judged, TwinError> {
    let bounds = Bounds::for_campaign(base);
    let clamp_to_bounds = |mut p: SwingUpParams| {
        for (name, lo, hi) in &bounds.0 {
            let v = round4(get(&p, name).clamp(*lo, *hi));
            set(&mut p, name, v);
        }
        p
    };
    let campaign = Campaign { runs: opts.runs, seed: opts.seed, ..base.clone() };
    let mut best = judge(&campaign, clamp_to_bounds(start), opts.jobs, &())?;
    seen(0, &best, true);
    let mut rng = Rng::derive(opts.seed, 0x5eed_5717);
    let mut step = 0.5;
    let mut judged = 1;
    while judged < opts.candidates {
        let mut generation_best: Option<Judged> = None;
        for _ in 0..opts.lambda.max(1) {
            if judged >= opts.candidates {
                break;
            }
            let mut p = best.params;
            for (name, _, _) in &bounds.0 {
                let v = get(&p, name) * (step * rng.gaussian()).exp();
                set(&mut p, name, v);
            }
            let j = judge(&campaign, clamp_to_bounds(p), opts.jobs, &())?;
            judged += 1;
            let better = generation_best.as_ref().is_none_or(|g| j.cost < g.cost);
            seen(judged - 1, &j, false);
            if better {
                generation_best = Some(j);
            }
        }
        match generation_best {
            Some(g) if g.cost < best.cost => {
                seen(judged - 1, &g, true);
                best = g;
            }
            _ => step = (step * 0.7).max(0.05),
        }
    }
    Ok(best)
}
