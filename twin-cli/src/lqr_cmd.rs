//! `twin lqr`: design LQR gains for the rig and write the gains file.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, ValueEnum};
use controllers::design::{self, GainsFile, Method};
use nalgebra::DMatrix;
use serde_json::json;

use crate::RigArgs;
use twin::error::TwinError;
use controllers::design::rig_stamp;

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// Continuous-time LQR (CARE).
    Continuous,
    /// Discrete LQR (DARE) on the zero-order-hold plant, Q and R unchanged.
    Discrete,
    /// Sampled-data LQR: the continuous cost integrated over one period.
    Sampled,
}

impl From<MethodArg> for Method {
    fn from(m: MethodArg) -> Method {
        match m {
            MethodArg::Continuous => Method::Continuous,
            MethodArg::Discrete => Method::Discrete,
            MethodArg::Sampled => Method::Sampled,
        }
    }
}

#[derive(Args, Debug)]
pub struct LqrArgs {
    #[command(flatten)]
    pub rig: RigArgs,
    /// Diagonal of the state weight Q for (θ, θ̇, x, ẋ).
    #[arg(long, value_name = "q1,q2,q3,q4", value_parser = parse_q, default_value = "1,1,1,1")]
    pub q: QDiag,
    /// Input weight R (> 0).
    #[arg(long, value_name = "R", default_value_t = 1.0, value_parser = parse_r)]
    pub r: f64,
    #[arg(long, value_enum, default_value_t = MethodArg::Continuous)]
    pub method: MethodArg,
    /// Sample period in seconds for discrete and sampled designs (default: the
    /// rig's control period).
    #[arg(long, value_name = "S", value_parser = parse_period)]
    pub period: Option<f64>,
    /// One JSON object on stdout instead of the human summary.
    #[arg(long)]
    pub json: bool,
    /// Write the gains file (TOML) here.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub balance: BalanceArgs,
}

/// What the balancing law may add to K (each written to the gains file).
#[derive(Args, Debug, Clone, Default)]
pub struct BalanceArgs {
    /// Also design the balancing filter: a steady-state Kalman filter on the
    /// rig's model at the period, for the encoders' quantisation and the
    /// rig's force disturbance (`[balance.observer]`).
    #[arg(long)]
    pub observer: bool,
    /// The filter's force disturbance σ in newtons (default: from the rig's
    /// identified friction and duty step).
    #[arg(long, value_name = "N", value_parser = parse_positive, requires = "observer")]
    pub force_noise: Option<f64>,
    /// The filter's torque disturbance on the pendulum σ in N·m (default 0):
    /// how little it may trust its own model of the pendulum.
    #[arg(long, value_name = "N_M", value_parser = parse_positive, requires = "observer")]
    pub torque_noise: Option<f64>,
    /// Give the filter a fifth state, a force on the cart its model lacks
    /// (friction, an actuator error), as a random walk of this intensity in
    /// N/√s; the law cancels it.
    #[arg(long, value_name = "N_PER_SQRT_S", value_parser = parse_positive, requires = "observer")]
    pub disturbance: Option<f64>,
    /// Integral action on the cart position (LQI) with this weight on
    /// ∫(x − x_ref)dt; K is designed with it (`[balance.integral]`, sampled only).
    #[arg(long, value_name = "Q_I", value_parser = parse_positive)]
    pub integral: Option<f64>,
    /// The most force the integral may add, N.
    #[arg(long, value_name = "N", value_parser = parse_positive, default_value_t = DEFAULT_INTEGRAL_LIMIT_N)]
    pub integral_limit: f64,
    /// Add the dead-band feed-forward (`[balance.dead_band]`): the rig's Coulomb
    /// friction plus half a duty count, in the direction the law asks.
    #[arg(long)]
    pub dead_band: bool,
    /// The request at which the whole feed-forward applies, N.
    #[arg(long, value_name = "N", value_parser = parse_positive, default_value_t = DEFAULT_DEAD_BAND_WIDTH_N, requires = "dead_band")]
    pub dead_band_width: f64,
    /// Design for the integer law: the design must fold into i32 gains per
    /// encoder count (K, the force limit, force → duty, and `--integral`,
    /// `--dead-band`, `--catch-gains` with it; not the Kalman filter), and
    /// one it cannot hold is refused with the reason. The arithmetic itself
    /// is chosen when building (`FIRMWARE_ARITHMETIC=integer`) or running
    /// (`[controller] arithmetic = "integer"`, `twin validate --arithmetic
    /// integer`); `twin tune` judges its candidates on the integer law.
    #[arg(long, conflicts_with = "observer")]
    pub integer_law: bool,
    /// Catch with the K of this gains file (the rig's own gains.toml, say)
    /// and hand over to the design after `--catch-hold` seconds
    /// (`[balance.catch]`): the quiet designs lose a pendulum lifted by
    /// hand, gentle gains do not (docs/quiet-balance.md).
    #[arg(long, value_name = "FILE")]
    pub catch_gains: Option<PathBuf>,
    /// How long the catch's gains hold, s.
    #[arg(long, value_name = "S", value_parser = parse_positive, default_value_t = DEFAULT_CATCH_HOLD_S, requires = "catch_gains")]
    pub catch_hold: f64,
    /// Then how long K takes to go from the catch's to the design's, s.
    #[arg(long, value_name = "S", value_parser = parse_non_negative, default_value_t = DEFAULT_CATCH_RAMP_S, requires = "catch_gains")]
    pub catch_ramp: f64,
}

impl BalanceArgs {
    /// The flags as written on a command line (empty: none), for headers.
    pub fn flags(&self) -> String {
        let mut s = String::new();
        if self.observer {
            s.push_str(" --observer");
        }
        if let Some(f) = self.force_noise {
            s.push_str(&format!(" --force-noise {f}"));
        }
        if let Some(t) = self.torque_noise {
            s.push_str(&format!(" --torque-noise {t}"));
        }
        if let Some(d) = self.disturbance {
            s.push_str(&format!(" --disturbance {d}"));
        }
        if let Some(q) = self.integral {
            s.push_str(&format!(" --integral {q}"));
            if self.integral_limit != DEFAULT_INTEGRAL_LIMIT_N {
                s.push_str(&format!(" --integral-limit {}", self.integral_limit));
            }
        }
        if self.dead_band {
            s.push_str(" --dead-band");
            if self.dead_band_width != DEFAULT_DEAD_BAND_WIDTH_N {
                s.push_str(&format!(" --dead-band-width {}", self.dead_band_width));
            }
        }
        if self.integer_law {
            s.push_str(" --integer-law");
        }
        if let Some(f) = &self.catch_gains {
            s.push_str(&format!(" --catch-gains {}", f.display()));
            if self.catch_hold != DEFAULT_CATCH_HOLD_S {
                s.push_str(&format!(" --catch-hold {}", self.catch_hold));
            }
            if self.catch_ramp != DEFAULT_CATCH_RAMP_S {
                s.push_str(&format!(" --catch-ramp {}", self.catch_ramp));
            }
        }
        s
    }

    /// `[balance.catch]` from `--catch-gains` (its K, checked against the
    /// rig's stamp as any gains file is) and `--catch-hold`.
    fn catch(&self, rig: &model::Rig) -> Result<Option<design::CatchParams>, TwinError> {
        let Some(path) = &self.catch_gains else { return Ok(None) };
        let g = design::resolve_gains(rig, &[design::GainsChoice::File(Some(path))])?;
        if let Some(why) = &g.mismatch {
            return Err(TwinError::Input(format!("--catch-gains {}: {why}", path.display())));
        }
        let p = design::CatchParams { k: g.k, hold_s: self.catch_hold, ramp_s: self.catch_ramp, from: Some(path.display().to_string()) };
        p.check().map_err(|e| TwinError::Input(format!("--catch-gains {}: balance.catch.{}: {}", path.display(), e.key, e.message)))?;
        Ok(Some(p))
    }
}

/// The integral's force limit unless told: 0.5 N, about eight duty counts
/// on the seed — enough to cancel friction, too little to fight the law.
pub const DEFAULT_INTEGRAL_LIMIT_N: f64 = 0.5;
/// The feed-forward's band unless told: 0.1 N, about a duty count and a half.
pub const DEFAULT_DEAD_BAND_WIDTH_N: f64 = 0.1;
/// The catch's hold and the hand-over's ramp unless told: 1 s and 2 s, so
/// the design balances alone from 3 s, before the steady window (5 s after
/// the catch). With gains-quiet.toml's K and the builder's as the catch,
/// every hold and ramp tried (hold 0.5–2 s, ramp 2–4 s) caught the four
/// hand lifts of docs/quiet-balance.md in SIL. In 1000-run campaigns
/// (`twin validate --plant analytic --duration 20`, seed 1), a 2 s hold
/// lost 3–5 runs at the track limit, and a hold of 1 s or less lost none.
/// Without a ramp (2 s hold) 43 were lost.
pub const DEFAULT_CATCH_HOLD_S: f64 = 1.0;
pub const DEFAULT_CATCH_RAMP_S: f64 = 2.0;

fn parse_non_negative(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    if v.is_finite() && v >= 0.0 { Ok(v) } else { Err(format!("{v}: expected a finite number ≥ 0")) }
}

fn parse_positive(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    if v.is_finite() && v > 0.0 { Ok(v) } else { Err(format!("{v}: expected a finite number > 0")) }
}

/// K (from the LQI design when asked) and the balancing additions.
pub(crate) fn design_with_additions(
    rig: &model::Rig,
    q: [f64; 4],
    k_plain: [f64; 4],
    period_s: Option<f64>,
    args: &BalanceArgs,
) -> Result<([f64; 4], design::BalanceParams), TwinError> {
    let mut params = design::BalanceParams { catch: args.catch(rig)?, ..Default::default() };
    if !(args.observer || args.integral.is_some() || args.dead_band || args.integer_law) {
        return Ok((k_plain, params));
    }
    let period_s = period_s.ok_or_else(|| TwinError::Input(
        "--observer, --integral, --dead-band and --integer-law are for a sampled design: use --method sampled (or discrete) with the loop's period".into()))?;
    let mut k = k_plain;
    if let Some(q_i) = args.integral {
        let (k4, k_i) = design::design_lqi(rig, q, q_i, period_s)?;
        k = k4;
        params.integral = Some(design::IntegralParams { q_i, k_i, limit_n: args.integral_limit });
    }
    let config = design::controller_config(rig, k, period_s, design::EstimatorChoice::BackwardDifference)?;
    if args.observer {
        let mut spec = design::rig_noise(rig, &config)?;
        if let Some(f) = args.force_noise {
            spec.force_sd_n = f;
        }
        if let Some(t) = args.torque_noise {
            spec.torque_sd_n_m = t;
        }
        spec.disturbance_n_per_sqrt_s = args.disturbance;
        let o = design::design_observer(rig, &config, period_s, &spec)?;
        params.observer = Some(o.params);
    }
    if args.dead_band {
        params.dead_band = Some(design::DeadBandParams::from_rig(rig, &config, args.dead_band_width)?);
    }
    if args.integer_law {
        // Folded here, so a design the integer law cannot hold is refused
        // before anything is written. The file does not say the arithmetic:
        // the build or the run chooses it (FIRMWARE_ARITHMETIC=integer).
        let mut config = config;
        params.apply(rig, period_s, &mut config).map_err(|e| TwinError::Input(format!("--integer-law: {e}")))?;
        design::apply_arithmetic(controllers::Arithmetic::Integer, &mut config).map_err(|e| TwinError::Input(format!("--integer-law: {e}")))?;
    }
    Ok((k, params))
}

#[derive(Clone, Copy, Debug)]
pub struct QDiag(pub [f64; 4]);

fn parse_q(s: &str) -> Result<QDiag, String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 4 {
        return Err(format!("'{s}' has {} value(s): expected four comma-separated weights q1,q2,q3,q4", parts.len()));
    }
    let mut q = [0.0; 4];
    for (i, p) in parts.iter().enumerate() {
        let v: f64 = p.parse().map_err(|_| format!("'{p}' (weight {}) is not a number", i + 1))?;
        if !(v.is_finite() && v >= 0.0) {
            return Err(format!("weight {} = {v}: expected a finite weight ≥ 0", i + 1));
        }
        q[i] = v;
    }
    Ok(QDiag(q))
}

fn parse_r(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    if v.is_finite() && v > 0.0 { Ok(v) } else { Err(format!("{v}: expected R > 0")) }
}

fn parse_period(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("'{s}' is not a number: expected seconds, e.g. 0.002"))?;
    if v.is_finite() && v > 0.0 { Ok(v) } else { Err(format!("{v}: expected a period > 0 s")) }
}

/// Writes a (re)designed gains file at `path` under `header`: the design
/// replaces the file's K and its provenance, and keeps the swing-up
/// already designed in it.
pub(crate) fn write_redesigned(path: &std::path::Path, header: &str, mut file: GainsFile) -> Result<(), TwinError> {
    file.swing_up = std::fs::read_to_string(path).ok().and_then(|t| GainsFile::from_toml_str(&t, &path.display().to_string()).ok()).and_then(|g| g.swing_up);
    let text = file.to_toml_string().map_err(|e| TwinError::io(path, e))?;
    std::fs::write(path, format!("{header}{text}")).map_err(|e| TwinError::io(path, format!("cannot write: {e}")))
}

pub fn run(args: &LqrArgs) -> Result<ExitCode, TwinError> {
    let rig = args.rig.load()?;
    let method: Method = args.method.into();
    let period_s = match method {
        Method::Continuous => None,
        _ => Some(match args.period {
            Some(p) => p,
            None => rig.hardware.as_ref().map(|h| h.control.period_s.value).ok_or_else(|| {
                TwinError::Input(format!("--method {} needs --period S: this rig has no hardware profile to take the control period from", method.name()))
            })?,
        }),
    };
    let (a, b) = design::upright_ab(&rig);
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&args.q.0));
    let r = DMatrix::from_element(1, 1, args.r);
    let d = design::design(method, &a, &b, &q, &r, period_s)?;
    let k = d.k_row();
    if args.balance.integral.is_some() && method != Method::Sampled {
        return Err(TwinError::Input("--integral designs with the sampled method: add --method sampled".into()));
    }
    let (k4, balance) = design_with_additions(&rig, args.q.0, [k[0], k[1], k[2], k[3]], d.period_s, &args.balance)?;

    if let Some(path) = &args.out {
        let file = GainsFile {
            k: k4,
            method,
            period_s: d.period_s,
            q: (0..4).map(|i| (0..4).map(|j| q[(i, j)]).collect()).collect(),
            r: args.r,
            designed_with: format!("twin lqr {}", env!("CARGO_PKG_VERSION")),
            rig: rig_stamp(&rig),
            swing_up: None,
            balance: balance.clone(),
        };
        let header = format!("# LQR gains for rig '{}', written by `twin lqr`. F = -K (theta, theta_dot, x - x_ref, x_dot).\n", rig.id);
        write_redesigned(path, &header, file)?;
    }

    if args.json {
        let out = json!({
            "K": k4,
            "method": method.name(),
            "period": d.period_s,
            "Q": args.q.0,
            "R": args.r,
            "closed_loop_eigenvalues": d.closed_loop_eigenvalues.iter().map(|&(re, im)| [re, im]).collect::<Vec<_>>(),
            "closed_loop_magnitudes": if d.period_s.is_some() { Some(d.closed_loop_magnitudes()) } else { None },
            "riccati_residual": d.riccati_residual,
            "rig": rig.id,
            "fingerprint": rig.fingerprint(),
            "observer": balance.observer.as_ref().map(|o| json!({"force_sd_n": o.force_sd_n, "torque_sd_n_m": o.torque_sd_n_m, "theta_sd_rad": o.theta_sd_rad, "x_sd_m": o.x_sd_m, "latency_s": o.latency_s, "disturbance_n_per_sqrt_s": o.disturbance_n_per_sqrt_s, "correction": o.correction})),
            "integral": balance.integral.map(|i| json!({"q_i": i.q_i, "k_i": i.k_i, "limit_n": i.limit_n})),
            "dead_band": balance.dead_band.map(|d| json!({"coulomb_n": d.coulomb_n, "truncation_n": d.truncation_n, "band_n": d.band_n})),
            "catch": balance.catch.as_ref().map(|c| json!({"k": c.k, "hold_s": c.hold_s, "ramp_s": c.ramp_s, "from": c.from})),
        });
        println!("{}", serde_json::to_string_pretty(&out).map_err(|e| TwinError::Input(e.to_string()))?);
    } else {
        println!("LQR for rig {} — method {}{}", rig.id, method.name(), match d.period_s {
            Some(t) => format!(", period {t} s"),
            None => String::new(),
        });
        println!("  Q = diag({}), R = {}", args.q.0.map(|v| v.to_string()).join(", "), args.r);
        println!("  K = [{}]   (F = −K·(θ, θ̇, x − x_ref, ẋ))", k4.map(|v| format!("{v:.6}")).join(", "));
        println!("  Riccati residual (relative): {:.2e}", d.riccati_residual);
        let eig: Vec<String> = d
            .closed_loop_eigenvalues
            .iter()
            .map(|&(re, im)| if im == 0.0 { format!("{re:.5}") } else { format!("{re:.5}{im:+.5}i") })
            .collect();
        match d.period_s {
            None => println!("  closed-loop eigenvalues [rad/s]: {}", eig.join(", ")),
            Some(_) => {
                println!("  closed-loop eigenvalues (z-plane): {}", eig.join(", "));
                let mags: Vec<String> = d.closed_loop_magnitudes().iter().map(|m| format!("{m:.6}")).collect();
                println!("  magnitudes: {}", mags.join(", "));
            }
        }
        if args.balance.integral.is_some() {
            println!("  (K designed with the integral as a fifth state; closed-loop figures above are the 4-state design's)");
        }
        if let Some(o) = &balance.observer {
            println!("  observer: steady-state Kalman filter, σ_F {:.4} N, σ_τ {:.2e} N·m, σ_θ {:.3e} rad, σ_x {:.3e} m, latency {} s{}", o.force_sd_n, o.torque_sd_n_m, o.theta_sd_rad, o.x_sd_m, o.latency_s,
                o.disturbance_n_per_sqrt_s.map_or(String::new(), |q| format!(", disturbance state {q} N/√s")));
            println!("    M (θ, x) = {}", o.correction.iter().map(|r| format!("[{:.4e}, {:.4e}]", r[0], r[1])).collect::<Vec<_>>().join(", "));
        }
        if let Some(i) = &balance.integral {
            println!("  integral: q_i {}, k_i {:.6} N/(m·s), limit {} N", i.q_i, i.k_i, i.limit_n);
        }
        if let Some(d) = &balance.dead_band {
            println!("  dead band: {:.4} N friction + {:.4} N truncation over a {} N band", d.coulomb_n, d.truncation_n, d.band_n);
        }
        if let Some(c) = &balance.catch {
            println!("  catch: K = [{}] from {} for {} s after the catch, then over {} s to the design's", c.k.map(|v| format!("{v:.6}")).join(", "), c.from.as_deref().unwrap_or("?"), c.hold_s, c.ramp_s);
        }
        if let Some(p) = &args.out {
            println!("  wrote {}", p.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}
