//! `twin`: the cart-pole digital twin's command line.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let args = twin_cli::Cli::parse();
    match twin_cli::run(args) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            // 2: bad input; 3: the run itself failed (twin::error).
            ExitCode::from(e.exit_code())
        }
    }
}
