//! The driver-sim process on its own; `cablearm driver-sim` runs the same code.

use clap::Parser;
use std::process::ExitCode;

#[derive(Parser)]
#[command(about = "The simulated cable drives of a cablearm run")]
struct Cli {
    #[command(flatten)]
    args: scenario::ProcessArgs,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    node::init_logging();
    node::exit(driver_sim::run_args(&cli.args), |_| 1)
}
