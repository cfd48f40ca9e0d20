//! `twin tune`: choose LQR gains by the validation campaign
//! (`twin::campaign::tune`), check the choice on other draws with the
//! rapier cross-check, and write the gains file.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::Args;
use controllers::design::{GainsFile, GainsChoice, Method, resolve_gains, rig_stamp};

use crate::RigArgs;
use crate::validate_cmd::{MAX_RUN_S, Shown, print_report, write_json};
use twin::campaign::cross_check::cross_check;
use twin::campaign::tune::{self, Candidate, MAX_SATURATION_P95_S, TARGET_RMS_X_M};
use twin::campaign::{self, Campaign, CampaignLimits, CampaignPlant, VerdictRules};
use twin::error::TwinError;

/// Hand lifts per feasible candidate unless told.
pub const DEFAULT_HAND_LIFTS: u64 = 100;

#[derive(Args, Debug)]
pub struct TuneArgs {
    #[command(flatten)]
    pub rig: RigArgs,
    /// Campaign runs per candidate in the search.
    #[arg(long, default_value_t = 200)]
    pub runs: u64,
    /// Runs of the check of the chosen gains (seed + 1, fast path with the
    /// rapier cross-check).
    #[arg(long, default_value_t = 1000)]
    pub confirm: u64,
    /// The search's campaign seed (the check draws from seed + 1).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Each run's length, s: the steady window is from 5 s after the catch.
    #[arg(long, value_name = "S", default_value_t = 20.0)]
    pub duration: f64,
    /// The loop period to design and run at, s (default: the rig's; e.g.
    /// 0.001 for a 1 kHz loop on the seed).
    #[arg(long, value_name = "S")]
    pub period: Option<f64>,
    /// The campaigns' tap on the bob, N·s (default: the campaign's 0.01).
    /// `--tap 0` judges the balance's quietness alone; the chosen gains
    /// still need a campaign with the tap (`twin validate`) to be trusted.
    #[arg(long, value_name = "N_S")]
    pub tap: Option<f64>,
    /// Hand lifts each feasible candidate must catch at the verdict's pass
    /// rate (`twin validate --hand-lift`'s runs; the check runs as many on
    /// other draws). 0: the catch from a hand is not judged, and the
    /// chosen gains may lose it.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_HAND_LIFTS)]
    pub hand_lifts: u64,
    /// Threads (default: all cores).
    #[arg(long, value_name = "J")]
    pub jobs: Option<usize>,
    /// Write the chosen gains here (an existing [swing_up] table is kept).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Write the check's JSON report.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// What every candidate balances with beside K (designed for its Q).
    #[command(flatten)]
    pub balance: crate::lqr_cmd::BalanceArgs,
}

fn print_row(c: &Candidate) {
    let q = format!("{},{},{},{}", c.q[0], c.q[1], c.q[2], c.q[3]);
    let m = &c.report.margins;
    println!(
        "{:>16} {:>38} {:>7.1} {:>7} {:>9.2} {:>9.2} {:>8.3} {:>6} {:>6} {:>8}  {}",
        q,
        format!("[{}]", c.k.map(|v| format!("{v:.2}")).join(", ")),
        100.0 * c.report.pass_rate,
        c.hand_pass_rate.map_or("—".into(), |p| format!("{:.1}", 100.0 * p)),
        1e3 * c.p95_rms_x_m,
        1e3 * c.p95_rms_theta_rad,
        c.p95_saturation_s,
        m.phase_margin_deg.map_or("—".into(), |p| format!("{p:.1}")),
        m.delay_margin_s.map_or("—".into(), |d| format!("{:.1}", d * 1e3)),
        c.score.map_or("—".into(), |s| format!("{s:.3}")),
        c.why_not.join("; ")
    );
}

pub fn run(a: &TuneArgs) -> Result<ExitCode, TwinError> {
    if a.runs == 0 || a.confirm == 0 {
        return Err(TwinError::Input("--runs and --confirm: expected at least one run each".into()));
    }
    if !(a.duration.is_finite() && a.duration > twin::metrics::STEADY_FROM_CATCH_S && a.duration <= MAX_RUN_S) {
        return Err(TwinError::Input(format!("--duration {}: expected more than the {} s before the steady window, at most {MAX_RUN_S} s", a.duration, twin::metrics::STEADY_FROM_CATCH_S)));
    }
    let rig = a.rig.load()?;
    let Some(h) = rig.hardware.as_ref() else {
        return Err(TwinError::Input(format!("rig '{}' has no hardware profile: tuning samples within rig.toml's tolerances; use --rig DIR", rig.id)));
    };
    let rig_period_s = h.control.period_s.value;
    let period_s = a.period.unwrap_or(rig_period_s);
    if !(period_s.is_finite() && (0.000_1..=0.02).contains(&period_s)) {
        return Err(TwinError::Input(format!("--period {period_s}: expected a loop period in [0.0001, 0.02] s")));
    }
    let jobs = a.jobs.unwrap_or(0);
    let physics_dt = twin::plant::rapier_plant::DEFAULT_PHYSICS_DT_S;
    let tap_n_s = match a.tap {
        Some(t) if !(t.is_finite() && (0.0..=1.0).contains(&t)) => {
            return Err(TwinError::Input(format!("--tap {t}: expected an impulse in [0, 1] N·s")));
        }
        Some(t) => t,
        None => CampaignLimits::for_rig(&rig).tap_n_s,
    };
    let limits = CampaignLimits {
        duration_s: a.duration,
        tap_n_s,
        control_period_s: ((period_s - rig_period_s).abs() > 1e-12).then_some(period_s),
        plant: CampaignPlant::Analytic { rk4_step_s: physics_dt, cross_check_fraction: 0.02 },
        // `--integer-law`: every candidate runs as the integer firmware would.
        arithmetic: if a.balance.integer_law { twin::scenario::ArithmeticKind::Integer } else { twin::scenario::ArithmeticKind::Float },
        ..CampaignLimits::for_rig(&rig)
    };
    // The builder's gains only fill the campaign's K until each candidate's.
    let base_gains = resolve_gains(&rig, &[GainsChoice::RigDefault])?;
    let base = Campaign { rig: rig.clone(), k: base_gains.k, gains_source: "tune".into(), seed: a.seed, runs: a.runs, limits, rules: VerdictRules::default(), firmware: None, swing_up: None, balance: Default::default() };
    let unit = tune::theta_count_rad(&rig);
    println!(
        "tuning LQR on rig {}: Q = diag(qθ, 1, qx, qẋ), R = 1, sampled-data at {period_s} s; {} runs of {} s per candidate on the fast path, seed {}",
        rig.id, a.runs, a.duration, a.seed
    );
    println!(
        "objective J = p95 steady RMS x / {} mm + p95 steady RMS θ / {:.2} mrad (one count); feasible: every run passes, margins, p95 time at the cap ≤ {MAX_SATURATION_P95_S} s",
        TARGET_RMS_X_M * 1e3,
        unit * 1e3
    );
    if a.hand_lifts > 0 {
        println!("then {} hand lifts for each feasible candidate, caught at the verdict's pass rate ('hand %')", a.hand_lifts);
    } else {
        println!("--hand-lifts 0: the catch from a hand is not judged (`twin validate --hand-lift` judges the chosen gains)");
    }
    println!("{:>16} {:>38} {:>7} {:>7} {:>9} {:>9} {:>8} {:>6} {:>6} {:>8}", "Q diag", "K", "pass %", "hand %", "x mm", "θ mrad", "cap s", "PM °", "DM ms", "J");
    let start = Instant::now();
    let design = |q: [f64; 4]| {
        let k = tune::design_k(&rig, q, period_s)?;
        crate::lqr_cmd::design_with_additions(&rig, q, k, Some(period_s), &a.balance)
    };
    let (rows, best) = tune::tune(&base, &design, a.hand_lifts, jobs, &|_| Box::new(()), &mut print_row)?;
    println!("search: {} candidates in {:.1} s", rows.len(), start.elapsed().as_secs_f64());
    let Some(best) = best.map(|i| &rows[i]) else {
        println!("no candidate is feasible: nothing written");
        return Ok(ExitCode::from(1));
    };
    println!("chosen: Q = diag({}), K = [{}], J = {:.3}", best.q.map(|v| v.to_string()).join(", "), best.k.map(|v| format!("{v:.6}")).join(", "), best.score.unwrap_or(f64::NAN));

    // The check: other draws, the cross-check on rapier, the verdict.
    let check = Campaign { k: best.k, gains_source: "twin tune".into(), seed: a.seed + 1, runs: a.confirm, balance: best.balance.clone(), ..base.clone() };
    let indices = campaign::shard_indices(a.confirm, None);
    let t0 = Instant::now();
    let records = campaign::run_indices(&check, &indices, jobs, &Shown::new("check", a.confirm))?;
    let cross = cross_check(&check, &records, jobs, &())?;
    let report = check.report(None, records, t0.elapsed().as_secs_f64()).with_cross_check(cross);
    print_report(&report);
    let mut checked = tune::judge(best.q, best.k, best.balance.clone(), report.clone(), unit);
    println!(
        "  check: p95 steady RMS x {:.2} mm, θ {:.2} mrad; {:.1} s",
        1e3 * checked.p95_rms_x_m,
        1e3 * checked.p95_rms_theta_rad,
        report.wall_time_s.unwrap_or(0.0)
    );
    // The hand lifts' check on other draws, with their cross-check.
    let mut safe = report.safe_to_flash;
    if a.hand_lifts > 0 {
        let hand = check.hand_lifts(a.hand_lifts);
        let records = campaign::run_indices(&hand, &campaign::shard_indices(a.hand_lifts, None), jobs, &Shown::new("hand lifts", a.hand_lifts))?;
        let cross = cross_check(&hand, &records, jobs, &())?;
        let hand_report = hand.report(None, records, 0.0).with_cross_check(cross);
        tune::judge_hand(&mut checked, &hand_report);
        println!(
            "  hand lifts: {} of {} caught{}",
            hand_report.passed,
            hand_report.records.len(),
            if hand_report.safe_to_flash { "" } else { "; NOT SAFE TO FLASH on them" }
        );
        for why in &hand_report.verdict_reasons {
            println!("    - {why}");
        }
        safe &= hand_report.safe_to_flash;
    }
    if let Some(p) = &a.json {
        write_json(p, &report)?;
    }
    if let Some(path) = &a.out {
        let file = GainsFile {
            k: best.k,
            method: Method::Sampled,
            period_s: Some(period_s),
            q: (0..4).map(|i| (0..4).map(|j| if i == j { best.q[i] } else { 0.0 }).collect()).collect(),
            r: 1.0,
            designed_with: format!("twin tune {}", env!("CARGO_PKG_VERSION")),
            rig: rig_stamp(&rig),
            swing_up: None,
            balance: best.balance.clone(),
        };
        let header = format!(
            "# LQR gains for rig '{}' chosen by `twin tune --runs {} --confirm {} --seed {} --duration {}{}`:\n\
             # the lowest J = p95 steady RMS x / 1 cm + p95 steady RMS theta / one count over the\n\
             # search's campaigns. Its check on {} other runs: p95 steady RMS x {:.2} mm, theta {:.2} mrad,\n\
             # pass rate {:.2} %{}, {}. F = -K (theta, theta_dot, x - x_ref, x_dot).\n",
            rig.id,
            a.runs,
            a.confirm,
            a.seed,
            a.duration,
            format!(
                "{}{}{}{}",
                a.period.map_or(String::new(), |p| format!(" --period {p}")),
                a.tap.map_or(String::new(), |t| format!(" --tap {t}")),
                if a.hand_lifts == DEFAULT_HAND_LIFTS { String::new() } else { format!(" --hand-lifts {}", a.hand_lifts) },
                a.balance.flags()
            ),
            a.confirm,
            1e3 * checked.p95_rms_x_m,
            1e3 * checked.p95_rms_theta_rad,
            100.0 * report.pass_rate,
            checked.hand_pass_rate.map_or(String::new(), |p| format!(", hand lifts caught {:.1} %", 100.0 * p)),
            if safe { "SAFE TO FLASH" } else { "NOT SAFE TO FLASH" }
        );
        crate::lqr_cmd::write_redesigned(path, &header, file)?;
        println!("  wrote {}", path.display());
    }
    Ok(if safe { ExitCode::SUCCESS } else { ExitCode::from(1) })
}
