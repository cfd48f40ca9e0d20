//! `twin validate`: are these gains safe to flash on this rig? The
//! campaign is `twin::campaign`'s; this parses the flags and prints.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::{Args, Subcommand};
use controllers::design::{GainsChoice, resolve_gains};

use crate::RigArgs;
use twin::campaign::cross_check::CrossCheck;
use twin::campaign::{self, Campaign, CampaignLimits, CampaignPlant, Progress, Report, SweepRow, VerdictRules};
use twin::margins::Margins;
use twin::error::TwinError;

#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct ValidateArgs {
    #[command(subcommand)]
    pub action: Option<ValidateAction>,
    #[command(flatten)]
    pub run: CampaignArgs,
}

#[derive(Subcommand, Debug)]
pub enum ValidateAction {
    /// Combine the JSON reports of the shards of one campaign into the report
    /// the whole campaign gives on one machine.
    Merge(MergeArgs),
}

#[derive(Args, Debug)]
pub struct MergeArgs {
    /// The shards' JSON reports (`twin validate --shard i/n --json FILE`).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    #[command(flatten)]
    pub rig: RigArgs,
    /// Write the merged JSON report.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Leave the wall time out of the JSON report, so the same campaign
    /// gives the same bytes wherever and however it ran.
    #[arg(long)]
    pub no_wall_time: bool,
}

#[derive(Args, Debug)]
pub struct CampaignArgs {
    #[command(flatten)]
    pub rig: RigArgs,
    /// The gains to validate (default: the rig's gains file).
    #[arg(long, value_name = "FILE")]
    pub gains: Option<PathBuf>,
    /// The balancing law's arithmetic every run realises the gains with:
    /// `float` (the seed firmware's) or `integer` (as
    /// `FIRMWARE_ARITHMETIC=integer` builds it).
    #[arg(long, value_name = "ARITHMETIC", value_parser = parse_arithmetic, default_value = "float")]
    pub arithmetic: controllers::Arithmetic,
    /// A must-fail check's fault put into the gains before the campaign
    /// (`negate-k`, `flip-energy-gain`, `low-energy-target`): as
    /// `FIRMWARE_MUTATION` builds it, to validate such a firmware in PIL.
    #[arg(long, value_name = "MUTATION", value_parser = parse_mutation)]
    pub mutation: Option<controllers::design::realisation::Mutation>,
    /// Monte Carlo runs.
    #[arg(long, default_value_t = 1000)]
    pub runs: u64,
    /// Campaign seed: run i draws from (seed, i).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Threads (default: all cores). Results do not depend on it.
    #[arg(long, value_name = "J")]
    pub jobs: Option<usize>,
    /// Write the JSON report (identical for the same seed except wall_time_s).
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Leave the wall time out of the JSON report: the same campaign then
    /// gives the same bytes on one machine, in shards merged, or under a
    /// scheduler (docs/scale-out.md).
    #[arg(long)]
    pub no_wall_time: bool,
    /// Folder for the failure scenarios and recordings.
    #[arg(long, value_name = "DIR", default_value = "validate-out")]
    pub out: PathBuf,
    /// Run only shard i of n (indices ≡ i mod n), for batch schedulers.
    #[arg(long, value_name = "i/n", value_parser = parse_shard)]
    pub shard: Option<(u64, u64)>,
    /// Write a Rerun recording of the distributions and the worst runs into --out.
    #[arg(long)]
    pub rrd: bool,
    /// Search Q weights for the best robust pass rate (runs per candidate: --runs).
    #[arg(long)]
    pub sweep_q: bool,
    /// Processor-in-the-loop: validate a firmware ELF in simavr.
    #[arg(long, value_name = "ELF")]
    pub firmware: Option<PathBuf>,
    /// Validate the swing-up: every run starts near hanging, pumps with the
    /// gains file's [swing_up], must catch within 15 s and balance 10 s.
    #[arg(long)]
    pub swing_up: bool,
    /// Validate the catch from a hand: every run starts as the start-up
    /// sequence ends, hanging still and zeroed; a hand lifts the pendulum
    /// to the catch (the lift's start, length, end and release drawn,
    /// either way), then 10 s of balancing after the hand lets go.
    #[arg(long, conflicts_with_all = ["swing_up", "sweep_q", "firmware"])]
    pub hand_lift: bool,
    /// The plant of every run: rapier (the twin), or analytic, the fast path
    /// (RK4; every failure and a sample re-run on rapier, see --cross-check).
    #[arg(long, value_enum, default_value_t = PlantArg::Rapier)]
    pub plant: PlantArg,
    /// With --plant analytic: the RK4 step, s (default: the physics step).
    #[arg(long, value_name = "S")]
    pub rk4_step: Option<f64>,
    /// With --plant analytic: the fraction of passing runs also re-run on
    /// rapier (at least 20 runs' worth; every failure is re-run anyway).
    #[arg(long, value_name = "FRACTION", default_value_t = 0.02)]
    pub cross_check: f64,
    /// Minimum pass rate for "safe to flash".
    #[arg(long, default_value_t = 0.99)]
    pub min_pass_rate: f64,
    /// A run fails when |x| exceeds this, m (default: 0.0625 m short of the rig's track-end kill line, at most 0.30 m; 0.30 on the seed).
    #[arg(long, value_name = "M")]
    pub max_abs_x: Option<f64>,
    /// The tap on the bob: |impulse| up to this, N·s (default 0.01; 0: no tap).
    #[arg(long, value_name = "N_S")]
    pub tap: Option<f64>,
    /// Each run's length, s (default 10; a swing-up campaign's 25).
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// A run fails when |θ| exceeds this, rad (default 0.25).
    #[arg(long, value_name = "RAD")]
    pub max_abs_theta: Option<f64>,
}

/// The longest campaign run `--duration` accepts, s (an hour of balancing).
pub(crate) const MAX_RUN_S: f64 = 3600.0;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum PlantArg {
    Rapier,
    Analytic,
}

fn parse_shard(s: &str) -> Result<(u64, u64), String> {
    let (i, n) = s.split_once('/').ok_or_else(|| format!("'{s}': expected i/n, e.g. 0/4"))?;
    let i: u64 = i.trim().parse().map_err(|_| format!("'{i}' in '{s}': expected a shard number"))?;
    let n: u64 = n.trim().parse().map_err(|_| format!("'{n}' in '{s}': expected a shard count"))?;
    if n == 0 || i >= n {
        return Err(format!("'{s}': expected 0 ≤ i < n"));
    }
    Ok((i, n))
}

/// Progress on stderr: a bar on a terminal, a line every tenth otherwise.
pub(crate) struct Shown {
    label: String,
    bar: Option<indicatif::ProgressBar>,
    start: Instant,
}

impl Shown {
    pub(crate) fn new(label: &str, total: u64) -> Shown {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new(total);
            if let Ok(style) = indicatif::ProgressStyle::with_template("{prefix} [{bar:40}] {pos}/{len} runs, {per_sec}, ETA {eta}") {
                b.set_style(style.progress_chars("=> "));
            }
            b.set_prefix(label.to_string());
            b
        });
        Shown { label: label.to_string(), bar, start: Instant::now() }
    }
}

impl Progress for Shown {
    fn done(&self, n: u64, total: u64) {
        match &self.bar {
            Some(b) => {
                b.inc(1);
                if n == total {
                    b.finish_and_clear();
                }
            }
            None => {
                if n % (total / 10).max(1) == 0 || n == total {
                    let el = self.start.elapsed().as_secs_f64();
                    eprintln!("{}: {n}/{total} runs, {:.1} s elapsed, ETA {:.1} s", self.label, el, el / n as f64 * (total - n) as f64);
                }
            }
        }
    }
}

fn rig_period_s(rig: &model::Rig) -> f64 {
    rig.hardware.as_ref().map_or(0.002, |h| h.control.period_s.value)
}

/// The campaign's plant from the flags.
fn campaign_plant(a: &CampaignArgs, limits: &CampaignLimits) -> Result<CampaignPlant, TwinError> {
    match a.plant {
        PlantArg::Rapier => {
            if a.rk4_step.is_some() {
                return Err(TwinError::Input("--rk4-step applies to --plant analytic only".into()));
            }
            Ok(CampaignPlant::Rapier)
        }
        PlantArg::Analytic => {
            if a.firmware.is_some() {
                return Err(TwinError::Input("--plant analytic with --firmware: the fast path is for SIL campaigns; a PIL campaign's cost is the simulated processor, not the plant".into()));
            }
            let physics_dt = limits.physics_dt_s.unwrap_or(twin::plant::rapier_plant::DEFAULT_PHYSICS_DT_S);
            let h = a.rk4_step.unwrap_or(physics_dt);
            if !(h.is_finite() && h > 0.0 && h <= physics_dt) {
                return Err(TwinError::Input(format!("--rk4-step {h}: expected a step in (0, {physics_dt}] s (at most the physics step)")));
            }
            if !(0.0..=1.0).contains(&a.cross_check) {
                return Err(TwinError::Input(format!("--cross-check {}: expected a fraction in [0, 1]", a.cross_check)));
            }
            Ok(CampaignPlant::Analytic { rk4_step_s: h, cross_check_fraction: a.cross_check })
        }
    }
}

fn print_cross_check(x: &CrossCheck) {
    println!(
        "  rapier cross-check: {} failures, {} borderline passes (≥ 80 % of a limit) and {} sampled passes ({:.1} % of the others) re-run on rapier",
        x.failures_rerun,
        x.borderline_rerun,
        x.sampled_rerun,
        100.0 * x.sample_fraction,
    );
    println!(
        "    pass rate: analytic {:.2} %, rapier estimated {:.2} ± {:.2} %; max |x| bias (rapier − analytic) {:+.1} ± {:.1} mm",
        100.0 * x.analytic_pass_rate,
        100.0 * x.rapier_pass_rate,
        100.0 * x.rapier_pass_rate_se,
        1e3 * x.max_x_bias_m,
        1e3 * x.max_x_bias_se_m
    );
    println!(
        "    |Δ max|x|| p50/p95/max {:.2e}/{:.2e}/{:.2e} m; |Δ max|θ|| {:.2e}/{:.2e}/{:.2e} rad",
        x.abs_diff_max_x_m[0], x.abs_diff_max_x_m[1], x.abs_diff_max_x_m[2], x.abs_diff_max_theta_rad[0], x.abs_diff_max_theta_rad[1], x.abs_diff_max_theta_rad[2]
    );
    println!("    {} runs with a different verdict on the two plants (borderline runs; see docs/validate.md){}", x.verdict_flips.len(), if x.disagreements.is_empty() { "; the verdicts agree" } else { "" });
    for r in x.runs.iter().filter(|r| !r.agrees()).take(10) {
        println!(
            "    run {}: analytic {} (max|x| {:.4} m, max|θ| {:.4} rad), rapier {} ({:.4} m, {:.4} rad)",
            r.index,
            if r.analytic_pass { "pass" } else { "FAIL" },
            r.analytic_max_abs_x_m,
            r.analytic_max_abs_theta_rad,
            if r.rapier_pass { "pass" } else { "FAIL" },
            r.rapier_max_abs_x_m,
            r.rapier_max_abs_theta_rad
        );
    }
}

fn print_margins(m: &Margins) {
    if m.stable {
        println!(
            "    gain margin {} / {} (stable for input gains in [{}, {}])",
            m.gain_margin_lower_db.map_or("—".to_string(), |d| format!("{d:+.2} dB")),
            m.gain_margin_upper_db.map_or("+∞ dB".to_string(), |d| format!("{d:+.2} dB")),
            m.gain_lower.map_or("0".to_string(), |g| format!("{g:.3}")),
            m.gain_upper.map_or("∞".to_string(), |g| format!("{g:.3}")),
        );
        println!(
            "    phase margin {} at {}; delay margin {}",
            m.phase_margin_deg.map_or("—".to_string(), |p| format!("{p:.1}°")),
            m.phase_crossover_rad_s.map_or("—".to_string(), |w| format!("{w:.2} rad/s")),
            m.delay_margin_s.map_or("—".to_string(), |d| format!("{:.2} ms", d * 1e3)),
        );
    } else {
        println!("    UNSTABLE: spectral radius {:.4}", m.spectral_radius);
    }
}

pub(crate) fn print_report(r: &Report) {
    println!("validation of K = [{}] ({}) on rig {}", r.k.map(|v| format!("{v:.6}")).join(", "), r.gains_source, r.rig);
    if !r.balance.is_empty() {
        let b = &r.balance;
        let names: Vec<&str> = [(b.observer.is_some(), "the Kalman filter"), (b.integral.is_some(), "integral action"), (b.dead_band.is_some(), "the dead-band feed-forward")]
            .into_iter().filter_map(|(on, n)| on.then_some(n)).collect();
        println!("  every run balances with {} (the judged margins below are the loop without them; the complete loop's follow them)", names.join(", "));
    }
    if !r.limits.arithmetic.is_float() {
        println!("  every run's law runs in integers per encoder count (--arithmetic integer)");
    }
    if let Some(f) = &r.firmware {
        println!("  processor in the loop: every run on {f} in simavr (its own period, latency and estimator; no sensor noise on the pins)");
    }
    if let Some(h) = &r.limits.hand {
        println!(
            "  every run: hanging still and zeroed, a hand lifts the pendulum from {}–{} s over {}–{} s (either way, ending {:+}–{:+} rad short of upright), lets go {}–{} s after, the catch, balancing",
            h.lift_start_s[0], h.lift_start_s[1], h.lift_duration_s[0], h.lift_duration_s[1], h.end_offset_rad[0], h.end_offset_rad[1], h.release_after_s[0], h.release_after_s[1]
        );
    }
    println!(
        "  {} runs, seed {}{}: {} passed, {} failed — pass rate {:.2} %",
        r.records.len(),
        r.seed,
        r.shard.as_ref().map_or(String::new(), |s| format!(", shard {s}")),
        r.passed,
        r.failed,
        100.0 * r.pass_rate
    );
    if !r.kill_reasons.is_empty() {
        let k: Vec<String> = r.kill_reasons.iter().map(|(k, n)| format!("{k}: {n}")).collect();
        println!("  kills: {}", k.join(", "));
    }
    println!("  {:<22} {:>10} {:>10} {:>10} {:>10} {:>10} {:>6}", "metric", "min", "p05", "p50", "p95", "max", "n");
    let f = |v: Option<f64>| v.map_or("—".to_string(), |x| format!("{x:.4}"));
    for (name, d) in &r.distributions {
        println!("  {:<22} {:>10} {:>10} {:>10} {:>10} {:>10} {:>6}", name, f(d.min), f(d.p05), f(d.p50), f(d.p95), f(d.max), d.count);
    }
    println!("  sampled-data loop at the plant input (K on the per-axis estimator, nominal rig, its period and latency; judged):");
    print_margins(&r.margins);
    if !r.catch_margins.is_empty() {
        println!("  the same loop with the catch's K and the hand-over's blends of it (each frozen; judged):");
        for c in &r.catch_margins {
            println!("   share {} of the catch's K, K = [{}]:", c.share, c.k.map(|v| format!("{v:.3}")).join(", "));
            print_margins(&c.margins);
        }
    }
    if let Some(l) = &r.loop_margins {
        println!("  the complete flashed loop (estimator, filter, integral, feed-forward; rig as measured; reported, not judged yet):");
        println!("   at the controller's force:");
        print_margins(&l.force);
        if let Some(m) = &l.motor {
            println!("   at the motor's input (back-EMF compensation on the estimated velocity, rotor inertia):");
            print_margins(m);
        }
    }
    if let Some(x) = &r.cross_check {
        print_cross_check(x);
    }
    if r.safe_to_flash {
        println!("  verdict: SAFE TO FLASH");
    } else {
        println!("  verdict: NOT SAFE TO FLASH");
        for why in &r.verdict_reasons {
            println!("    - {why}");
        }
    }
}

pub(crate) fn write_json(path: &Path, r: &Report) -> Result<(), TwinError> {
    write_report(path, r, true)
}

/// The report as JSON at `path`, with or without its wall time.
fn write_report(path: &Path, r: &Report, wall_time: bool) -> Result<(), TwinError> {
    let timeless;
    let r = if wall_time {
        r
    } else {
        timeless = Report { wall_time_s: None, ..r.clone() };
        &timeless
    };
    let text = serde_json::to_string_pretty(r).map_err(|e| TwinError::io(path, e))?;
    std::fs::write(path, text + "\n").map_err(|e| TwinError::io(path, format!("cannot write: {e}")))
}

fn print_sweep_header(c: &Campaign, period_s: f64) {
    println!("Q/R sweep: Q = diag(qθ, 1, qx, 1), R = 1, sampled-data at {period_s} s; {} runs each, seed {}", c.runs, c.seed);
    println!("{:>6} {:>6} {:>40} {:>8} {:>10} {:>10} {:>8} {:>8}", "qθ", "qx", "K", "pass %", "p95 |x| m", "p50 settle", "PM °", "DM ms");
}

fn print_sweep_row(row: &SweepRow) {
    let rep = &row.report;
    println!(
        "{:>6} {:>6} {:>40} {:>8.1} {:>10.4} {:>10} {:>8} {:>8}",
        row.q_theta,
        row.q_x,
        format!("[{}]", row.k.map(|v| format!("{v:.3}")).join(", ")),
        100.0 * rep.pass_rate,
        row.p95_max_abs_x_m(),
        rep.distributions["settle_time_s"].p50.map_or("—".to_string(), |s| format!("{s:.2}")),
        rep.margins.phase_margin_deg.map_or("—".to_string(), |p| format!("{p:.1}")),
        rep.margins.delay_margin_s.map_or("—".to_string(), |d| format!("{:.2}", d * 1e3)),
    );
}

pub fn run(args: &ValidateArgs) -> Result<ExitCode, TwinError> {
    if let Some(ValidateAction::Merge(m)) = &args.action {
        let rig = m.rig.load()?;
        let r = campaign::merge(&rig, &m.files)?;
        print_report(&r);
        if let Some(p) = &m.json {
            write_report(p, &r, !m.no_wall_time)?;
        }
        return Ok(if r.safe_to_flash { ExitCode::SUCCESS } else { ExitCode::from(1) });
    }
    let a = &args.run;
    if a.runs == 0 {
        return Err(TwinError::Input("--runs 0: expected at least one run".into()));
    }
    let held = campaign::shard_len(a.runs, a.shard);
    if held > campaign::MAX_RUNS_PER_PROCESS {
        return Err(TwinError::Input(format!(
            "--runs {}: this process would hold {held} runs' records, at most {} fit one process; split the campaign with --shard i/N (docs/scale-out.md)",
            a.runs,
            campaign::MAX_RUNS_PER_PROCESS
        )));
    }
    if !(0.0..=1.0).contains(&a.min_pass_rate) {
        return Err(TwinError::Input(format!("--min-pass-rate {}: expected a fraction in [0, 1]", a.min_pass_rate)));
    }
    let rig = a.rig.load()?;
    if rig.hardware.is_none() {
        return Err(TwinError::Input(format!("rig '{}' has no hardware profile: a campaign samples within rig.toml's tolerances; use --rig DIR", rig.id)));
    }
    let mut limits = if a.swing_up {
        CampaignLimits::swing_up_for_rig(&rig)
    } else if a.hand_lift {
        CampaignLimits::hand_lift_for_rig(&rig)
    } else {
        CampaignLimits::for_rig(&rig)
    };
    for (flag, v, slot) in [("--max-abs-x", a.max_abs_x, &mut limits.max_abs_x_m), ("--max-abs-theta", a.max_abs_theta, &mut limits.max_abs_theta_rad)] {
        if let Some(v) = v {
            if !(v.is_finite() && v > 0.0) {
                return Err(TwinError::Input(format!("{flag} {v}: expected a positive limit")));
            }
            *slot = v;
        }
    }
    if let Some(d) = a.duration {
        if !(d.is_finite() && d > 0.0 && d <= MAX_RUN_S) {
            return Err(TwinError::Input(format!("--duration {d}: expected a run length in (0, {MAX_RUN_S}] s")));
        }
        if limits.catch_by_s.is_some_and(|c| d < c) {
            return Err(TwinError::Input(format!("--duration {d}: a swing-up run must last past its catch deadline")));
        }
        if let Some(h) = limits.hand.filter(|h| d <= h.latest_release_s()) {
            return Err(TwinError::Input(format!("--duration {d}: a hand-lift run must last past the latest release ({} s)", h.latest_release_s())));
        }
        limits.duration_s = d;
    }
    if let Some(t) = a.tap {
        if !(t.is_finite() && (0.0..=1.0).contains(&t)) {
            return Err(TwinError::Input(format!("--tap {t}: expected an impulse in [0, 1] N·s")));
        }
        limits.tap_n_s = t;
    }
    limits.plant = campaign_plant(a, &limits)?;
    let rules = VerdictRules { min_pass_rate: a.min_pass_rate, ..VerdictRules::default() };
    let jobs = a.jobs.unwrap_or(0);
    if a.sweep_q && a.firmware.is_some() {
        return Err(TwinError::Input("--sweep-q with --firmware: a firmware's gains are built in; sweep in SIL, then build and validate the chosen gains".into()));
    }
    let mut gains = resolve_gains(&rig, &[GainsChoice::File(a.gains.as_deref()), GainsChoice::RigDefault])?;
    if let Some(w) = gains.warning() {
        eprintln!("{w}");
    }
    if let Some(m) = a.mutation {
        m.apply(&mut gains).map_err(TwinError::Input)?;
    }
    limits.arithmetic = twin::scenario::ArithmeticKind::of(a.arithmetic);
    let swing_up = match (a.swing_up, gains.swing_up) {
        (false, _) => None,
        (true, Some(p)) => Some(p),
        (true, None) => return Err(TwinError::Input(format!("--swing-up: {} has no [swing_up] table: design one with `twin swingup --out FILE`", gains.source))),
    };
    if swing_up.is_some() && (a.firmware.is_some() || a.sweep_q) {
        return Err(TwinError::Input("--swing-up validates in SIL (each run starts pumping at t = 0, where no firmware starts); the firmware's swing-up runs in the PIL suite".into()));
    }
    // Gains designed for another period run at it (a 1 kHz design).
    let rig_period = rig_period_s(&rig);
    if let Some(p) = gains.period_s.filter(|p| (p - rig_period).abs() > 1e-12) {
        // (A firmware runs at its own period; a sweep designs at the rig's.)
        if a.firmware.is_none() && !a.sweep_q {
            println!("note: {} was designed for a {p} s period: every run's loop runs at it, not at the rig's {rig_period} s", gains.source);
            limits.control_period_s = Some(p);
        }
    }
    let c = Campaign { rig, k: gains.k, gains_source: gains.source, seed: a.seed, runs: a.runs, limits, rules, firmware: a.firmware.clone(), swing_up, balance: gains.balance };
    if a.sweep_q {
        print_sweep_header(&c, c.rig.hardware.as_ref().map_or(0.002, |h| h.control.period_s.value));
        let (rows, best) = campaign::sweep_q(&c, jobs, &|qt, qx| Box::new(Shown::new(&format!("qθ={qt} qx={qx}"), c.runs)), &mut print_sweep_row)?;
        if let Some(b) = best.map(|i| &rows[i]) {
            println!(
                "best: qθ = {}, qx = {}: pass rate {:.1} %, p95 max |x| {:.4} m, K = [{}]",
                b.q_theta,
                b.q_x,
                100.0 * b.report.pass_rate,
                b.p95_max_abs_x_m(),
                b.k.map(|v| format!("{v:.6}")).join(", ")
            );
            println!("  design it with: twin lqr --method sampled --q {},1,{},1 --out gains.toml", b.q_theta, b.q_x);
        }
        return Ok(ExitCode::SUCCESS);
    }
    c.check_firmware()?;
    let indices = campaign::shard_indices(a.runs, a.shard);
    let start = Instant::now();
    let records = campaign::run_indices(&c, &indices, jobs, &Shown::new("validate", indices.len() as u64))?;
    let runs_wall = start.elapsed().as_secs_f64();
    let cross_start = Instant::now();
    let cross = campaign::cross_check::cross_check(&c, &records, jobs, &())?;
    let cross_wall = cross_start.elapsed().as_secs_f64();
    let wall = start.elapsed().as_secs_f64();
    let r = c.report(a.shard, records, wall).with_cross_check(cross);
    print_report(&r);
    if r.limits.hand.is_none() && r.swing_up.is_none() {
        println!("  not judged here: the catch from a hand (every run starts balancing near rest); `twin validate --hand-lift` judges it");
    }
    let steps: f64 = r.records.len() as f64 * limits.duration_s / limits.physics_dt_s.unwrap_or(twin::plant::rapier_plant::DEFAULT_PHYSICS_DT_S);
    let on = if limits.plant.is_rapier() { "rapier" } else { "analytic" };
    println!("  {:.1} s wall for {} runs on the {on} plant: {:.0} runs/s, ≈{:.2e} physics steps/s", runs_wall, r.records.len(), r.records.len() as f64 / runs_wall, steps / runs_wall);
    if let Some(x) = &r.cross_check {
        println!("  {:.1} s wall for the cross-check's {} rapier runs; {:.1} s in all", cross_wall, x.runs.len(), wall);
    }
    let mut written = campaign::write_outputs(&c, &r, &a.out, a.rrd.then_some(&recording::Rrd as &dyn twin::record::RecordingSink))?;
    if a.rrd {
        let chart = a.out.join("campaign.rrd");
        recording::distributions(&chart, &r)?;
        written.push(chart);
    }
    let failures: Vec<&PathBuf> = written.iter().filter(|p| p.extension().is_some_and(|x| x == "toml")).collect();
    if !failures.is_empty() {
        println!("  failure scenarios ({}), each reproducible with `twin run FILE`:", failures.len());
        for f in failures.iter().take(20) {
            println!("    {}", f.display());
        }
        if failures.len() > 20 {
            println!("    … and {} more in {}", failures.len() - 20, a.out.display());
        }
    }
    for p in written.iter().filter(|p| p.extension().is_some_and(|x| x == "rrd")) {
        println!("  recording: {}", p.display());
    }
    if let Some(p) = &a.json {
        write_report(p, &r, !a.no_wall_time)?;
    }
    Ok(if r.safe_to_flash { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

fn parse_arithmetic(s: &str) -> Result<controllers::Arithmetic, String> {
    controllers::design::realisation::parse_arithmetic(s)
}

fn parse_mutation(s: &str) -> Result<controllers::design::realisation::Mutation, String> {
    controllers::design::realisation::Mutation::parse(s)
}
