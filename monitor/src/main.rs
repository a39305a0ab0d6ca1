//! The monitor process on its own; `cablearm monitor` runs the same code.

use clap::Parser;

/// Attaches to a running cablearm process set, reports rates, latency, tracking and faults, and
/// records every stream to MCAP. Runs until SIGINT or SIGTERM.
#[derive(Debug, Parser)]
#[command(name = "monitor", version)]
struct Cli {
    #[command(flatten)]
    args: monitor::MonitorArgs,
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    node::init_logging();
    let result = cli.args.options().and_then(|o| monitor::run(&o).map(drop));
    // As every cablearm command: bad input exits with 2.
    node::exit(result, |e| if e.is_input() { 2 } else { 1 })
}
