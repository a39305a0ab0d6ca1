//! The planner process on its own; `cablearm planner` runs the same code.

use clap::Parser;
use std::process::ExitCode;

#[derive(Parser)]
#[command(about = "The trajectory planner of a cablearm run")]
struct Cli {
    #[command(flatten)]
    args: scenario::ProcessArgs,
    /// In lockstep, also wait for the recorder's acknowledgement of every tick.
    #[arg(long)]
    recorder_ack: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match planner::run_args(&cli.args, cli.recorder_ack) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e @ planner::ProcessError::ProtectiveStop(_)) => {
            // Exit code 3, as `cablearm planner` gives.
            eprintln!("error: {e}");
            ExitCode::from(3)
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
