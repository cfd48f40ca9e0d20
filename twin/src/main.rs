//! `twin`: the cart-pole digital twin's command line.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let args = twin::cli::Cli::parse();
    match twin::cli::run(args) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            // 2: the input was bad (a file, an option); 1 is kept for "ran, failed a check".
            ExitCode::from(2)
        }
    }
}
