//! `twin lqr`: design LQR gains for the rig and write the gains file.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, ValueEnum};
use controllers::design::{self, GainsFile, Method};
use model::linear::{self, Equilibrium};
use nalgebra::DMatrix;
use serde_json::json;

use super::RigArgs;
use crate::error::TwinError;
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
    let lin = linear::linearise(&rig.plant(), Equilibrium::Upright);
    let a = DMatrix::from_fn(4, 4, |r, c| lin.a[(r, c)]);
    let b = DMatrix::from_fn(4, 1, |r, _| lin.b[r]);
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&args.q.0));
    let r = DMatrix::from_element(1, 1, args.r);
    let d = design::design(method, &a, &b, &q, &r, period_s)?;
    let k = d.k_row();
    let k4 = [k[0], k[1], k[2], k[3]];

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
        if let Some(p) = &args.out {
            println!("  wrote {}", p.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}
