//! `twin swingup`: design the swing-up for a rig by a search over the twin,
//! and write it into the gains file beside the LQR gains.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::Args;
use controllers::design::{GainsChoice, GainsFile, SwingUpParams, resolve_gains, swing_up_config};

use crate::RigArgs;
use twin::campaign::swing_search::{self, Judged, SearchOptions};
use twin::campaign::{Campaign, CampaignLimits, VerdictRules};
use twin::error::TwinError;

#[derive(Args, Debug)]
pub struct SwingUpArgs {
    #[command(flatten)]
    pub rig: RigArgs,
    /// The gains file whose LQR catches the pendulum (default: the rig's);
    /// its [swing_up], if any, is where the search starts.
    #[arg(long, value_name = "FILE")]
    pub gains: Option<PathBuf>,
    /// Runs judging each candidate (the same runs for all of them).
    #[arg(long, default_value_t = 64)]
    pub runs: u64,
    /// Candidates judged in all, the start included.
    #[arg(long, default_value_t = 40)]
    pub candidates: usize,
    /// Runs of the final check of the chosen design (another seed).
    #[arg(long, default_value_t = 400)]
    pub confirm: u64,
    /// Search seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The largest duty the swing-up may command (default: the rig's cap).
    #[arg(long, value_name = "COUNTS")]
    pub max_duty: Option<u16>,
    /// Threads (default: all cores). The result does not depend on it.
    #[arg(long, value_name = "J")]
    pub jobs: Option<usize>,
    /// Start from the built-in starting point even if the gains file has a [swing_up].
    #[arg(long)]
    pub fresh: bool,
    /// Write the chosen [swing_up] into this gains file (the LQR gains and
    /// the rest of the file are kept; the file must hold the same K).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

fn describe(p: &SwingUpParams) -> String {
    format!(
        "target {}, gain {} m/s, pump {} m/s, band {} m, centring {} /s, wall {} /s, speed loop {} /s, catch {} rad ±{} energy",
        p.energy_target, p.energy_gain_m_s, p.pump_speed_m_s, p.cart_band_m, p.cart_gain_per_s, p.wall_gain_per_s, p.speed_loop_per_s, p.catch_window_rad, p.catch_energy_band
    )
}

fn figures(j: &Judged) -> String {
    let f = |v: Option<f64>, unit: &str| v.map_or("—".to_string(), |x| format!("{x:.2} {unit}"));
    format!(
        "pass {:5.1} %, catch p50 {} p95 {}, track p95 {}",
        100.0 * j.pass_rate(),
        f(j.report.distributions.get("time_to_catch_s").and_then(|d| d.p50), "s"),
        f(j.p95("time_to_catch_s"), "s"),
        f(j.p95("track_used_m"), "m")
    )
}

pub fn run(a: &SwingUpArgs) -> Result<ExitCode, TwinError> {
    if a.runs == 0 || a.candidates == 0 || a.confirm == 0 {
        return Err(TwinError::Input("--runs, --candidates and --confirm must each be at least 1".into()));
    }
    let rig = a.rig.load()?;
    let Some(h) = rig.hardware.as_ref() else {
        return Err(TwinError::Input(format!("rig '{}' has no hardware profile: the swing-up is designed on the rig's motor, encoders, loop and tolerances; use --rig DIR", rig.id)));
    };
    let cap = h.pwm.duty_cap_counts.value;
    let max_duty = match a.max_duty {
        Some(d) if f64::from(d) > cap || d == 0 => return Err(TwinError::Input(format!("--max-duty {d}: expected 1 to the rig's duty cap ({cap})"))),
        Some(d) => f64::from(d),
        None => cap,
    };
    let gains = resolve_gains(&rig, &[GainsChoice::File(a.gains.as_deref()), GainsChoice::RigDefault])?;
    if let Some(w) = gains.warning() {
        eprintln!("{w}");
    }
    let base = Campaign {
        limits: CampaignLimits::swing_up_for_rig(&rig),
        rig: rig.clone(),
        k: gains.k,
        gains_source: gains.source.clone(),
        seed: a.seed,
        runs: a.runs,
        rules: VerdictRules::default(),
        firmware: None,
        swing_up: None,
        balance: gains.balance.clone(),
    };
    let start = match (gains.swing_up, a.fresh) {
        (Some(p), false) => SwingUpParams { max_duty, ..p },
        _ => swing_search::initial_params(&base, max_duty),
    };
    println!("swing-up design for rig {} with K = [{}] ({})", rig.id, gains.k.map(|v| format!("{v:.4}")).join(", "), gains.source);
    println!("  {} candidates × {} runs (seed {}, physics {} ms), max duty {max_duty}; success = caught by {} s, then balanced {} s without a kill", a.candidates, a.runs, a.seed, twin::campaign::SWING_UP_SEARCH_PHYSICS_DT_S * 1e3, base.limits.catch_by_s.unwrap_or(0.0), base.limits.balanced_for_s.unwrap_or(0.0));
    let opts = SearchOptions { runs: a.runs, candidates: a.candidates, lambda: 4, seed: a.seed, jobs: a.jobs.unwrap_or(0) };
    let t0 = Instant::now();
    // The search on a step twice as coarse; the check below on the validation's.
    let searched = Campaign { limits: CampaignLimits { physics_dt_s: Some(twin::campaign::SWING_UP_SEARCH_PHYSICS_DT_S), ..base.limits }, ..base.clone() };
    let best = swing_search::search(&searched, start, &opts, &mut |n, j, incumbent| {
        if incumbent {
            println!("  #{n:<3} {}   ← {}", figures(j), describe(&j.params));
        }
    })?;
    println!("  search: {:.1} s wall", t0.elapsed().as_secs_f64());

    // The chosen design on runs it was not chosen on.
    let check = Campaign { seed: a.seed.wrapping_add(1_000_003), runs: a.confirm, ..base.clone() };
    let confirmed = swing_search::judge(&check, best.params, opts.jobs, &())?;
    println!("chosen: {}", describe(&best.params));
    println!("  check on {} other runs (seed {}, physics {} ms): {}", a.confirm, check.seed, check.limits.physics_dt_s.unwrap_or(0.001) * 1e3, figures(&confirmed));
    if let Some(k) = confirmed.report.kill_reasons.iter().map(|(k, n)| format!("{k}: {n}")).reduce(|a, b| format!("{a}, {b}")) {
        println!("  kills: {k}");
    }
    // The firmware build maps the same table: refuse now what it would refuse.
    let config = controllers::design::controller_config(&rig, gains.k, h.control.period_s.value, controllers::design::EstimatorChoice::BackwardDifference)?;
    swing_up_config(&rig, &best.params, &config).map_err(|p| TwinError::Input(format!("the chosen swing_up.{} is refused for rig '{}': {}", p.key, rig.id, p.message)))?;
    if let Some(path) = &a.out {
        write_swing_up(path, gains.k, best.params)?;
        println!("  wrote [swing_up] into {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// Puts `params` into the gains file at `path` as its [swing_up], keeping
/// its leading comment and everything else; the file must hold `k` (the
/// LQR the swing-up was designed to hand over to). Nothing is written if
/// the result would not read back.
fn write_swing_up(path: &Path, k: [f64; 4], params: SwingUpParams) -> Result<(), TwinError> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| TwinError::io(path, format!("cannot read (--out edits an existing gains file, e.g. one written by `twin lqr --out`): {e}")))?;
    let mut file = GainsFile::from_toml_str(&text, &shown).map_err(|e| TwinError::Input(e.to_string()))?;
    if file.k != k {
        return Err(TwinError::Input(format!("{shown}: its K is not the K the swing-up was designed with; give it as --gains too")));
    }
    file.swing_up = Some(params);
    let comment: String = text.lines().take_while(|l| l.starts_with('#')).map(|l| format!("{l}\n")).collect();
    let body = file.to_toml_string().map_err(|e| TwinError::Input(e.to_string()))?;
    let out = comment + &body;
    GainsFile::from_toml_str(&out, &shown).map_err(|e| TwinError::Input(format!("internal: the gains file would not read back: {e}")))?;
    std::fs::write(path, out).map_err(|e| TwinError::io(path, format!("cannot write: {e}")))
}
