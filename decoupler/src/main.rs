//! The decoupler process on its own; `cablearm decoupler` runs the same code.

use clap::Parser;
use std::process::ExitCode;

#[derive(Parser)]
#[command(about = "The decoupler of a cablearm run")]
struct Cli {
    #[command(flatten)]
    args: scenario::ProcessArgs,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    node::init_logging();
    node::exit(decoupler::run_args(&cli.args), |_| 1)
}
