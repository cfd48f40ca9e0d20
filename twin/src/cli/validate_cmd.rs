//! `twin validate`: are these gains safe to flash on this rig?

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use clap::{Args, Subcommand};
use rayon::prelude::*;

use super::RigArgs;
use crate::validate::{self, CampaignLimits, Report, RunRecord, VerdictRules};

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
}

#[derive(Args, Debug)]
pub struct CampaignArgs {
    #[command(flatten)]
    pub rig: RigArgs,
    /// The gains to validate (default: the rig's gains file).
    #[arg(long, value_name = "FILE")]
    pub gains: Option<PathBuf>,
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
    /// Minimum pass rate for "safe to flash".
    #[arg(long, default_value_t = 0.99)]
    pub min_pass_rate: f64,
    /// A run fails when |x| exceeds this, m (default 0.30: short of the 0.3625 m kill margin).
    #[arg(long, value_name = "M")]
    pub max_abs_x: Option<f64>,
    /// A run fails when |θ| exceeds this, rad (default 0.25).
    #[arg(long, value_name = "RAD")]
    pub max_abs_theta: Option<f64>,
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

fn resolve_gains(rig: &model::Rig, path: Option<&Path>) -> Result<([f64; 4], String), String> {
    match path {
        Some(p) => {
            let g = crate::gains::load(p)?;
            if let Some(w) = crate::gains::mismatch_warning(&g, p, rig) {
                eprintln!("{w}");
            }
            Ok((g.k, p.display().to_string()))
        }
        None => {
            let (p, text) = rig.default_gains.as_ref().ok_or_else(|| format!("rig '{}' names no gains file: give --gains FILE", rig.id))?;
            let g = controllers::design::GainsFile::from_toml_str(text, &p.display().to_string()).map_err(|e| e.to_string())?;
            Ok((g.k, p.display().to_string()))
        }
    }
}

/// Run a campaign's indices in parallel, with progress on stderr.
#[allow(clippy::too_many_arguments)]
fn campaign(
    rig: &model::Rig,
    k: [f64; 4],
    seed: u64,
    indices: &[u64],
    limits: &CampaignLimits,
    jobs: Option<usize>,
    label: &str,
    firmware: Option<&Path>,
) -> Result<Vec<RunRecord>, String> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(jobs.unwrap_or(0)).build().map_err(|e| e.to_string())?;
    let total = indices.len() as u64;
    let done = AtomicU64::new(0);
    let bar = if std::io::stderr().is_terminal() {
        let b = indicatif::ProgressBar::new(total);
        b.set_style(
            indicatif::ProgressStyle::with_template("{prefix} [{bar:40}] {pos}/{len} runs, {per_sec}, ETA {eta}")
                .map_err(|e| e.to_string())?
                .progress_chars("=> "),
        );
        b.set_prefix(label.to_string());
        Some(b)
    } else {
        None
    };
    let start = Instant::now();
    let results: Vec<Result<RunRecord, String>> = pool.install(|| {
        indices
            .par_iter()
            .map(|&i| {
                let r = validate::sample_scenario(rig, k, seed, i, limits).and_then(|sc| validate::run_one(rig, &sc, i, firmware));
                let n = done.fetch_add(1, Ordering::Relaxed) + 1;
                match &bar {
                    Some(b) => b.inc(1),
                    None => {
                        if n % (total / 10).max(1) == 0 || n == total {
                            let el = start.elapsed().as_secs_f64();
                            eprintln!("{label}: {n}/{total} runs, {:.1} s elapsed, ETA {:.1} s", el, el / n as f64 * (total - n) as f64);
                        }
                    }
                }
                r
            })
            .collect()
    });
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    results.into_iter().collect()
}

fn print_report(r: &Report) {
    println!("validation of K = [{}] ({}) on rig {}", r.k.map(|v| format!("{v:.6}")).join(", "), r.gains_source, r.rig);
    if let Some(f) = &r.firmware {
        println!("  processor in the loop: every run on {f} in simavr (its own period, latency and estimator; no sensor noise on the pins)");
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
    let m = &r.margins;
    println!("  sampled-data loop at the plant input (nominal rig, its period, latency and estimator):");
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
    if r.safe_to_flash {
        println!("  verdict: SAFE TO FLASH");
    } else {
        println!("  verdict: NOT SAFE TO FLASH");
        for why in &r.verdict_reasons {
            println!("    - {why}");
        }
    }
}

fn write_json(path: &Path, r: &Report) -> Result<(), String> {
    let text = serde_json::to_string_pretty(r).map_err(|e| e.to_string())?;
    std::fs::write(path, text + "\n").map_err(|e| format!("{}: cannot write: {e}", path.display()))
}

/// The scenario files of the failures, and recordings when asked.
fn write_outputs(args: &CampaignArgs, rig: &model::Rig, k: [f64; 4], limits: &CampaignLimits, r: &Report) -> Result<Vec<PathBuf>, String> {
    let failures: Vec<&RunRecord> = r.records.iter().filter(|x| !x.pass).collect();
    if failures.is_empty() && !args.rrd {
        return Ok(Vec::new());
    }
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: cannot create: {e}", args.out.display()))?;
    let mut written = Vec::new();
    for f in &failures {
        let sc = validate::sample_scenario(rig, k, r.seed, f.index, limits)?;
        let path = args.out.join(format!("failure-{:06}.toml", f.index));
        let header = format!(
            "# Failure {} of `twin validate --seed {}`: {}.\n# Reproduce: twin run {}\n",
            f.index,
            r.seed,
            f.failed.join(", "),
            path.display()
        );
        let body = toml::to_string(&sc).map_err(|e| e.to_string())?;
        std::fs::write(&path, header + &body).map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
        written.push(path);
    }
    if args.rrd {
        let path = args.out.join("campaign.rrd");
        let rec = rerun::RecordingStreamBuilder::new("cartpole-twin-validate")
            .save(&path)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        for (name, d) in &r.distributions {
            let counts: Vec<i64> = d.histogram.iter().map(|&c| c as i64).collect();
            let bins = counts.len().max(1);
            let (lo, hi) = (d.min.unwrap_or(0.0), d.max.unwrap_or(0.0));
            let centres: Vec<f64> = (0..bins).map(|b| lo + (hi - lo) * (b as f64 + 0.5) / bins as f64).collect();
            rec.log_static(format!("distributions/{name}"), &rerun::BarChart::new(counts.as_slice()).with_abscissa(centres.as_slice()))
                .map_err(|e| e.to_string())?;
        }
        rec.flush_blocking().map_err(|e| e.to_string())?;
        // The worst runs by max |θ|, each as its own recording.
        let mut by_theta: Vec<&RunRecord> = r.records.iter().collect();
        by_theta.sort_by(|a, b| b.max_abs_theta_rad.total_cmp(&a.max_abs_theta_rad).then(a.index.cmp(&b.index)));
        for w in by_theta.iter().take(3) {
            let sc = validate::sample_scenario(rig, k, r.seed, w.index, limits)?;
            let setup = crate::sim::prepare(&sc, Path::new("worst"), rig, None)?;
            let file = args.out.join(format!("worst-{:06}.rrd", w.index));
            let mut recorder = crate::record::Recorder::create(&file, &setup.rig, &sc.name, crate::cli::run_cmd::record_every(&setup))?;
            crate::sim::run(&setup, &mut [&mut recorder])?;
            recorder.finish()?;
            written.push(file);
        }
        written.push(path);
    }
    Ok(written)
}

fn sweep(args: &CampaignArgs, rig: &model::Rig, limits: &CampaignLimits, rules: VerdictRules) -> Result<ExitCode, String> {
    use controllers::design::{self, Method};
    use model::linear::{self, Equilibrium};
    use nalgebra::DMatrix;
    let lin = linear::linearise(&rig.plant(), Equilibrium::Upright);
    let a = DMatrix::from_fn(4, 4, |r, c| lin.a[(r, c)]);
    let b = DMatrix::from_fn(4, 1, |r, _| lin.b[r]);
    let period = rig.hardware.as_ref().map_or(0.002, |h| h.control.period_s.value);
    println!("Q/R sweep: Q = diag(qθ, 1, qx, 1), R = 1, sampled-data at {period} s; {} runs each, seed {}", args.runs, args.seed);
    println!("{:>6} {:>6} {:>40} {:>8} {:>10} {:>10} {:>8} {:>8}", "qθ", "qx", "K", "pass %", "p95 |x| m", "p50 settle", "PM °", "DM ms");
    let mut best: Option<(f64, f64, [f64; 4], f64, f64)> = None;
    for q_theta in [1.0, 10.0, 100.0] {
        for q_x in [1.0, 10.0, 100.0, 1000.0] {
            let q = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&[q_theta, 1.0, q_x, 1.0]));
            let r = DMatrix::from_element(1, 1, 1.0);
            let d = design::design(Method::Sampled, &a, &b, &q, &r, Some(period)).map_err(|e| e.to_string())?;
            let kr = d.k_row();
            let k = [kr[0], kr[1], kr[2], kr[3]];
            let indices = validate::shard_indices(args.runs, None);
            let recs = campaign(rig, k, args.seed, &indices, limits, args.jobs, &format!("qθ={q_theta} qx={q_x}"), None)?;
            let rep = validate::report(rig, k, "sweep", args.seed, args.runs, None, *limits, rules, recs, 0.0);
            let p95x = rep.distributions["max_abs_x_m"].p95.unwrap_or(f64::NAN);
            let settle = rep.distributions["settle_time_s"].p50;
            println!(
                "{:>6} {:>6} {:>40} {:>8.1} {:>10.4} {:>10} {:>8} {:>8}",
                q_theta,
                q_x,
                format!("[{}]", k.map(|v| format!("{v:.3}")).join(", ")),
                100.0 * rep.pass_rate,
                p95x,
                settle.map_or("—".to_string(), |s| format!("{s:.2}")),
                rep.margins.phase_margin_deg.map_or("—".to_string(), |p| format!("{p:.1}")),
                rep.margins.delay_margin_s.map_or("—".to_string(), |d| format!("{:.2}", d * 1e3)),
            );
            let better = match best {
                None => true,
                Some((pr, px, _, _, _)) => rep.pass_rate > pr || (rep.pass_rate == pr && p95x < px),
            };
            if better {
                best = Some((rep.pass_rate, p95x, k, q_theta, q_x));
            }
        }
    }
    if let Some((pr, px, k, qt, qx)) = best {
        println!(
            "best: qθ = {qt}, qx = {qx}: pass rate {:.1} %, p95 max |x| {px:.4} m, K = [{}]",
            100.0 * pr,
            k.map(|v| format!("{v:.6}")).join(", ")
        );
        println!("  design it with: twin lqr --method sampled --q {qt},1,{qx},1 --out gains.toml");
    }
    Ok(ExitCode::SUCCESS)
}

/// A PIL campaign validates the gains a firmware was built with: it must
/// start balancing (start-running) and carry the K under validation.
fn check_firmware(elf: &Path, k: [f64; 4], source: &str) -> Result<(), String> {
    let header = crate::pil::read_header(elf)?;
    if header.start_mode != controllers::Mode::Running {
        return Err(format!(
            "--firmware {}: starts in {}; a campaign samples balance runs, so it needs the firmware built with start-running (firmware-avr/build-pil.sh → balance.elf, the same logic and gains as the one flashed)",
            elf.display(),
            header.start_mode.as_str()
        ));
    }
    let want = controllers::telemetry::gains_hash(&k.map(|v| v as f32));
    if header.gains_hash != want {
        return Err(format!(
            "--firmware {}: its gains (hash {:08x}) are not the K under validation ({source}, hash {want:08x}): give --gains the file the firmware was built with (FIRMWARE_GAINS)",
            elf.display(),
            header.gains_hash
        ));
    }
    Ok(())
}

pub fn run(args: &ValidateArgs) -> Result<ExitCode, String> {
    if let Some(ValidateAction::Merge(m)) = &args.action {
        return merge(m);
    }
    let a = &args.run;
    if a.runs == 0 {
        return Err("--runs 0: expected at least one run".to_string());
    }
    if !(0.0..=1.0).contains(&a.min_pass_rate) {
        return Err(format!("--min-pass-rate {}: expected a fraction in [0, 1]", a.min_pass_rate));
    }
    let rig = a.rig.load()?;
    if rig.hardware.is_none() {
        return Err(format!("rig '{}' has no hardware profile: a campaign samples within rig.toml's tolerances; use --rig DIR", rig.id));
    }
    let mut limits = CampaignLimits::default();
    for (flag, v, slot) in [("--max-abs-x", a.max_abs_x, &mut limits.max_abs_x_m), ("--max-abs-theta", a.max_abs_theta, &mut limits.max_abs_theta_rad)] {
        if let Some(v) = v {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{flag} {v}: expected a positive limit"));
            }
            *slot = v;
        }
    }
    let rules = VerdictRules { min_pass_rate: a.min_pass_rate, ..VerdictRules::default() };
    if a.sweep_q {
        if a.firmware.is_some() {
            return Err("--sweep-q with --firmware: a firmware's gains are built in; sweep in SIL, then build and validate the chosen gains".to_string());
        }
        return sweep(a, &rig, &limits, rules);
    }
    let (k, source) = resolve_gains(&rig, a.gains.as_deref())?;
    if let Some(elf) = &a.firmware {
        check_firmware(elf, k, &source)?;
    }
    let indices = validate::shard_indices(a.runs, a.shard);
    let start = Instant::now();
    let records = campaign(&rig, k, a.seed, &indices, &limits, a.jobs, "validate", a.firmware.as_deref())?;
    let wall = start.elapsed().as_secs_f64();
    let shard = a.shard.map(|(i, n)| format!("{i}/{n}"));
    let mut r = validate::report(&rig, k, &source, a.seed, a.runs, shard, limits, rules, records, wall);
    r.firmware = a.firmware.as_ref().map(|p| p.display().to_string());
    print_report(&r);
    let steps: f64 = r.records.len() as f64 * limits.duration_s / crate::plant::rapier_plant::DEFAULT_PHYSICS_DT_S;
    println!("  {:.1} s wall for {} runs: {:.0} runs/s, ≈{:.2e} physics steps/s", wall, r.records.len(), r.records.len() as f64 / wall, steps / wall);
    let written = write_outputs(a, &rig, k, &limits, &r)?;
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
        write_json(p, &r)?;
    }
    Ok(if r.safe_to_flash { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

fn merge(m: &MergeArgs) -> Result<ExitCode, String> {
    let rig = m.rig.load()?;
    let mut parts: Vec<Report> = Vec::new();
    for f in &m.files {
        let text = std::fs::read_to_string(f).map_err(|e| format!("{}: cannot read: {e}", f.display()))?;
        let r: Report = serde_json::from_str(&text).map_err(|e| format!("{}: not a `twin validate --json` report: {e}", f.display()))?;
        parts.push(r);
    }
    let first = &parts[0];
    for (f, p) in m.files.iter().zip(&parts) {
        if p.seed != first.seed || p.runs != first.runs || p.k != first.k || p.limits != first.limits || p.rig_fingerprint != first.rig_fingerprint || p.firmware != first.firmware {
            return Err(format!("{}: a shard of another campaign (seed, runs, gains, limits, rig or firmware differ from {})", f.display(), m.files[0].display()));
        }
    }
    if first.rig_fingerprint != rig.fingerprint() {
        return Err(format!("the shards were run on rig fingerprint {}, but this rig is {}: give the same --rig", first.rig_fingerprint, rig.fingerprint()));
    }
    let mut records: Vec<RunRecord> = parts.iter().flat_map(|p| p.records.iter().cloned()).collect();
    records.sort_by_key(|r| r.index);
    let before = records.len();
    records.dedup_by_key(|r| r.index);
    if records.len() != before {
        return Err("the shards overlap: the same run appears twice".to_string());
    }
    if records.len() as u64 != first.runs {
        return Err(format!("the shards hold {} of the campaign's {} runs: a shard is missing", records.len(), first.runs));
    }
    let wall: f64 = parts.iter().map(|p| p.wall_time_s).sum();
    let mut r = validate::report(&rig, first.k, &first.gains_source, first.seed, first.runs, None, first.limits, first.rules, records, wall);
    r.firmware = first.firmware.clone();
    print_report(&r);
    if let Some(p) = &m.json {
        write_json(p, &r)?;
    }
    Ok(if r.safe_to_flash { ExitCode::SUCCESS } else { ExitCode::from(1) })
}
