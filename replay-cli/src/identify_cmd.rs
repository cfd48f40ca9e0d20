//! `replay identify LOG... --fit SET`: rig parameters from the rig's own
//! logs ([`replay::identify`]), reported with their uncertainty, and
//! written into the rig's `[measured]` with `--out`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use replay::ReplayError;
use replay::csvlog::{CsvMapping, MappingFile, read_csv};
use replay::identify::{Case, IdentifyOptions, Identification, LATENCY_KEY, identify, lumped, parse_fit, rig_with};
use replay::piecewise::Cut;
use replay::run::detached;
use replay::stream::DEFAULT_FIRST_LINES;
use serde_json::json;

use crate::args::{IdentifyArgs, PendulumArg, Weigh};
use crate::measured::{measured_table, splice};
use crate::run_cmd::{load_rig, pendulum_choice};
use crate::{open, write_json};

/// The mapping of log `i`: the i-th `--mapping`, the only one, or the
/// rig's `logs/STEM.toml`.
fn mapping_for(a: &IdentifyArgs, i: usize, log: &Path, rig_dir: Option<&Path>) -> Result<PathBuf, ReplayError> {
    match a.mapping.len() {
        0 => {}
        1 => return Ok(a.mapping[0].clone()),
        n if n == a.logs.len() => return Ok(a.mapping[i].clone()),
        n => return Err(ReplayError::Input(format!("--mapping given {n} times for {} logs: expected once, or once per log", a.logs.len()))),
    }
    let stem = log.file_stem().and_then(|s| s.to_str()).unwrap_or_default();
    let dir = rig_dir.ok_or_else(|| ReplayError::Input(format!("{}: no --mapping and no --rig DIR to find logs/{stem}.toml in", log.display())))?;
    let p = dir.join("logs").join(format!("{stem}.toml"));
    if !p.exists() {
        return Err(ReplayError::Input(format!("{}: no mapping: expected --mapping or {}", log.display(), p.display())));
    }
    Ok(p)
}

fn fmt(v: Option<f64>, scale: f64, unit: &str) -> String {
    v.map_or("-".into(), |v| format!("{:.3} {unit}", v * scale))
}

fn print(r: &Identification) {
    println!("{:<32} {:>14} {:>14} {:>12} {:>12} {:>8}", "parameter", "start", "identified", "std error", "jackknife", "rel");
    for p in &r.params {
        let jk = p.jackknife_error.map_or("-".to_string(), |j| format!("{j:.3e}"));
        println!("{:<32} {:>14.6e} {:>14.6e} {:>12.3e} {:>12} {:>7.2}%", p.key, p.start, p.value, p.standard_error, jk, 100.0 * p.uncertainty() / p.value.abs());
    }
    for w in &r.warnings {
        println!("warning: {w}");
    }
    println!("{:<40} {:>7} {:>6} {:>12} {:>12} {:>12} {:>14} {:>14} {:>14}", "file (rapier plant)", "pieces", "weight", "x before", "x after", "x builder", "θ before", "θ after", "θ builder");
    for f in &r.files {
        let b = f.builder.unwrap_or_default();
        println!(
            "{:<40} {:>7} {:>6.3} {:>12} {:>12} {:>12} {:>14} {:>14} {:>14}",
            f.name,
            f.pieces,
            f.weight,
            fmt(f.before.rmse_x, 1e3, "mm"),
            fmt(f.after.rmse_x, 1e3, "mm"),
            fmt(b.rmse_x, 1e3, "mm"),
            fmt(f.before.rmse_theta, 1e3, "mrad"),
            fmt(f.after.rmse_theta, 1e3, "mrad"),
            fmt(b.rmse_theta, 1e3, "mrad")
        );
    }
    println!("held-in RMSE (analytic plant): x {} θ {}", fmt(r.held_in.x, 1e3, "mm"), fmt(r.held_in.theta, 1e3, "mrad"));
    if let Some(cv) = &r.cross_validated {
        println!("cross-validated RMSE ({}): x {} θ {}", r.cross_validation, fmt(cv.x, 1e3, "mm"), fmt(cv.theta, 1e3, "mrad"));
    }
    println!("optimiser: {}; {} predictions of every log in {:.1} s", r.optimiser, r.evaluations, r.wall_s);
}

/// Writes the identification into `path`'s `[measured]` (the rest of the
/// file, comments included, stays as it is: [`crate::measured`]), then
/// reloads the rig folder to prove the file still loads.
fn write_measured(path: &Path, r: &Identification, fitted: &model::Rig, files: &[String]) -> Result<(), ReplayError> {
    let text = model::text_file::read_bounded(path, model::text_file::MAX_TEXT_FILE_BYTES).map_err(|e| ReplayError::Input(format!("{}: cannot read: {e}", path.display())))?;
    let doc: toml::Table = toml::from_str(&text).map_err(|e| ReplayError::Input(format!("{}: {e}", path.display())))?;
    let old = match doc.get("measured") {
        None => None,
        Some(toml::Value::Table(t)) => Some(t),
        Some(_) => return Err(ReplayError::Input(format!("{}: measured is not a table", path.display()))),
    };
    // The command that reproduces the values: output-only options (where
    // the report, recording and plot went) are left out.
    let mut command: Vec<String> = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        if ["--json", "--rrd", "--plot"].contains(&a.as_str()) {
            args.next();
        } else if !(a.starts_with("--json=") || a.starts_with("--rrd=") || a.starts_with("--plot=")) {
            command.push(a);
        }
    }
    let table = measured_table(old, r, fitted, files, &command);
    let out = splice(&text, &table).map_err(|e| ReplayError::Input(format!("{}: not written: {e}", path.display())))?;
    // Refuse to write a profile that would not load (a value outside its
    // tolerance): the whole rig is assembled from the new text first, and
    // the user's file stays as it was.
    let dir = path.parent().unwrap_or(Path::new("."));
    let profile = model::HardwareProfile::parse(path, &out).map_err(|e| ReplayError::Input(format!("not written: {e}")))?;
    let urdf_path = dir.join(&profile.urdf);
    let urdf = model::text_file::read_bounded(&urdf_path, model::text_file::MAX_TEXT_FILE_BYTES).map_err(|e| ReplayError::Input(format!("{}: cannot read: {e}", urdf_path.display())))?;
    model::Rig::from_texts(model::RigOrigin::Directory(dir.to_path_buf()), path, &out, &urdf_path, &urdf)
        .map_err(|e| ReplayError::Input(format!("not written: {e}")))?;
    let tmp = path.with_extension("toml.tmp");
    std::fs::write(&tmp, &out).map_err(|e| ReplayError::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| ReplayError::io(path, e))?;
    model::Rig::load_dir(dir).map_err(|e| ReplayError::Input(format!("{} written but the rig does not load: {e}", path.display())))?;
    Ok(())
}

pub fn run(a: IdentifyArgs) -> Result<ExitCode, ReplayError> {
    let keys = parse_fit(&a.fit)?;
    if let Some(p) = &a.plot {
        replay_cli::plot::check_plot_path(p)?;
    }
    if let Some(h) = a.horizon
        && !(h.is_finite() && h > 0.0)
    {
        return Err(ReplayError::Input(format!("--horizon {h}: expected a duration > 0 s")));
    }
    // The rig: --rig, else the first mapping's.
    let first_map = a.mapping.first().map(|p| MappingFile::read(p).map(|m| (m, p.clone()))).transpose()?;
    let (rig, rig_dir) = load_rig(&a.rig, first_map.as_ref().map(|(m, p)| (m, p.as_path())))?;
    let mut cases = Vec::new();
    let mut names = Vec::new();
    for (i, log) in a.logs.iter().enumerate() {
        let map_path = mapping_for(&a, i, log, rig_dir.as_deref())?;
        let mf = MappingFile::read(&map_path)?;
        let mut m = CsvMapping::for_rig(&rig);
        m.apply_file(&mf).map_err(|e| ReplayError::Input(format!("{}: {e}", map_path.display())))?;
        if let Some(h) = a.horizon {
            m.horizon_s = Some(h);
        }
        m.validate().map_err(|e| ReplayError::Input(format!("{}: {e}", map_path.display())))?;
        let source = log.display().to_string();
        let trace = read_csv(open(log)?, &m, &source, DEFAULT_FIRST_LINES)?;
        let cut = match m.horizon_s {
            Some(h) => Cut::Windows { horizon_s: h },
            None => Cut::Segments { on_command: m.segment_on_command },
        };
        let choice = pendulum_choice(PendulumArg::Auto, Some(&mf));
        let detached = detached(&trace, choice);
        names.push(source.clone());
        cases.push(Case { name: log.file_name().map_or(source, |n| n.to_string_lossy().to_string()), trace, cut, detached, weight: 1.0 });
    }
    let mut opts = IdentifyOptions::new(keys);
    opts.cross_validate = !a.no_cross_validation;
    opts.sigma_x_m = a.sigma_x;
    opts.sigma_theta_rad = a.sigma_theta;
    opts.builder = match rig_dir.as_deref() {
        Some(d) => replay::baseline::BuilderModel::of_rig_dir(d)?,
        None => None,
    };
    opts.relative_to_builder = a.weigh == Weigh::RelativeToBuilder;
    let r = identify(&cases, &rig, &opts)?;
    print(&r);
    let base = replay::identify::base_for(&rig, &r.params.iter().map(|p| p.key).collect::<Vec<_>>())?;
    let written = rig_with(&base, &r.params.iter().map(|p| p.key).collect::<Vec<_>>(), &r.params.iter().map(|p| p.value).collect::<Vec<_>>()).map_err(ReplayError::Input)?;
    let (before, after) = (lumped(&rig), lumped(&written));
    let cart_fitted = r.params.iter().any(|p| replay::identify::group("cart").is_some_and(|g| g.contains(&p.key)));
    if let (true, Some(b), Some(f)) = (cart_fitted, &before, &after) {
        println!("lumped cart (profile → identified): force per count at standstill {:.5} → {:.5} N, per volt {:.4} → {:.4} N; damping {:.3} → {:.3} N·s/m; Coulomb {:.4} → {:.4} N ({:.2} → {:.2} counts); offset u0 {:.3} → {:.3} counts; ẍ = c·V + d·ẋ: c {:.4} → {:.4}, d {:.3} → {:.3}",
            b.force_per_count_n, f.force_per_count_n, b.force_per_volt_n, f.force_per_volt_n, b.damping_n_s_m, f.damping_n_s_m, b.coulomb_n, f.coulomb_n, b.coulomb_counts, f.coulomb_counts, b.offset_counts, f.offset_counts, b.c_m_s2_per_v, f.c_m_s2_per_v, b.d_per_s, f.d_per_s);
    }
    if let Some(p) = &a.json {
        write_json(p, &json!({ "rig": rig.id, "logs": names, "identification": r, "lumped": { "profile": before, "identified": after } }))?;
    }
    if let Some(p) = &a.plot {
        replay_cli::plot::write_identify_plot(p, &cases, &r)?;
        println!("wrote {}", p.display());
    }
    if let Some(p) = &a.rrd {
        replay_cli::rrd::write_identify_rrd(p, &cases, &r)?;
        println!("wrote {}", p.display());
    }
    if let Some(l) = r.params.iter().find(|p| p.key == LATENCY_KEY) {
        println!(
            "the logs' command latency: {:.2} ms ± {:.2} ms; it is how the logger stamped its commands, not a rig parameter: put latency_s = {:.5} in the mappings ({} does not write it)",
            1e3 * l.value,
            1e3 * l.uncertainty(),
            l.value,
            if a.out.is_some() { "--out" } else { "replay identify" }
        );
    }
    if let Some(p) = &a.out {
        write_measured(p, &r, &written, &names)?;
        println!("wrote [measured] into {}", p.display());
    }
    Ok(ExitCode::SUCCESS)
}
