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
    /// Send the targets of this recording instead of planning the mission.
    #[arg(long, value_name = "FILE.mcap")]
    replay: Option<std::path::PathBuf>,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    node::init_logging();
    node::exit(
        planner::run_args(&cli.args, cli.recorder_ack, cli.replay.as_deref()),
        |e| match e {
            // Exit code 3, as `cablearm planner` gives.
            planner::ProcessError::ProtectiveStop(_) => 3,
            planner::ProcessError::Replay { .. } => 2,
            _ => 1,
        },
    )
}
