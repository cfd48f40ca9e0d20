//! `twin`'s command line: each subcommand parses its flags, calls the
//! library (crate `twin`) with values, and prints. Exit codes:
//! [`twin::error`]. `replay`'s command line shares [`RigArgs`].

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use twin::error::TwinError;

mod junit;
pub mod lqr_cmd;
pub mod model_cmd;
pub mod run_cmd;
pub mod suite_cmd;
pub mod swingup_cmd;
pub mod tune_cmd;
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
    /// Design the swing-up for a rig by a search over the twin (the rapier
    /// plant, the real actuator, encoders and loop timing, the rig's
    /// tolerances) and write it into the gains file.
    Swingup(swingup_cmd::SwingUpArgs),
    /// Choose LQR gains by the validation campaign: a search over Q on the
    /// fast path for the quietest balance (p95 steady RMS of x and θ) with
    /// margins and every run passing, checked on other draws, written to a
    /// gains file.
    Tune(tune_cmd::TuneArgs),
}

pub mod rig_choice;
pub use rig_choice::RigArgs;

pub fn run(cli: Cli) -> Result<ExitCode, TwinError> {
    match cli.command {
        Command::Model(a) => model_cmd::run(&a),
        Command::Lqr(a) => lqr_cmd::run(&a),
        Command::Run(a) => run_cmd::run(&a),
        Command::Suite(a) => suite_cmd::run(&a),
        Command::Validate(a) => validate_cmd::run(&a),
        Command::Swingup(a) => swingup_cmd::run(&a),
        Command::Tune(a) => tune_cmd::run(&a),
    }
}
