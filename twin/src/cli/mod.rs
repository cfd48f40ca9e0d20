//! `twin`'s command line: each subcommand parses its flags, calls the
//! library with values, and prints. Exit codes: [`crate::error`].

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use model::Rig;

use crate::error::TwinError;

pub mod lqr_cmd;
pub mod model_cmd;
pub mod run_cmd;
pub mod suite_cmd;
pub mod validate_cmd;

#[derive(Parser, Debug)]
#[command(name = "twin", version, about = "Digital twin of a self-balancing cart-pole: model, design, simulate, validate")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Print the rig's parameters, its linearisation about the upright, eigenvalues,
    /// stability and controllability.
    Model(model_cmd::ModelArgs),
    /// Design LQR gains (continuous, discrete or sampled-data) and write a gains file.
    Lqr(lqr_cmd::LqrArgs),
    /// Run one scenario headless and check its pass criteria (exit 0 pass,
    /// 1 a criterion failed, 2 bad input, 3 the run itself failed).
    Run(run_cmd::RunArgs),
    /// Run every scenario in a folder in parallel: a table, JUnit XML, and a
    /// non-zero exit code if any fails.
    Suite(suite_cmd::SuiteArgs),
    /// Validate gains before flashing: a Monte Carlo campaign over the rig's
    /// tolerances, the loop's margins and a verdict (exit 0 safe, 1 not).
    Validate(validate_cmd::ValidateArgs),
}

/// Which rig to load: the embedded seed rig unless told otherwise.
#[derive(Args, Debug, Clone)]
pub struct RigArgs {
    /// A rig folder holding rig.toml and the URDF it names.
    #[arg(long, value_name = "DIR", conflicts_with = "urdf")]
    pub rig: Option<PathBuf>,
    /// A bare URDF file (no hardware profile; gravity 9.81 unless --gravity).
    #[arg(long, value_name = "FILE")]
    pub urdf: Option<PathBuf>,
    /// Override gravity, m/s².
    #[arg(long, value_name = "G", value_parser = parse_gravity)]
    pub gravity: Option<f64>,
}

fn parse_gravity(s: &str) -> Result<f64, String> {
    let g: f64 = s.parse().map_err(|_| format!("'{s}' is not a number: expected gravity in m/s², e.g. 9.81"))?;
    if g.is_finite() && g > 0.0 {
        Ok(g)
    } else {
        Err(format!("{g}: expected gravity > 0 m/s²"))
    }
}

impl RigArgs {
    pub fn load(&self) -> Result<Rig, TwinError> {
        let rig = match (&self.rig, &self.urdf) {
            (Some(dir), _) => Rig::load_dir(dir)?,
            (None, Some(file)) => Rig::from_urdf_file(file, model::rig::STANDARD_GRAVITY_M_S2)?,
            (None, None) => Rig::seed(),
        };
        Ok(match self.gravity {
            Some(g) => rig.with_gravity(g),
            None => rig,
        })
    }
}

pub fn run(cli: Cli) -> Result<ExitCode, TwinError> {
    match cli.command {
        Command::Model(a) => model_cmd::run(&a),
        Command::Lqr(a) => lqr_cmd::run(&a),
        Command::Run(a) => run_cmd::run(&a),
        Command::Suite(a) => suite_cmd::run(&a),
        Command::Validate(a) => validate_cmd::run(&a),
    }
}
