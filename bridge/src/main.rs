//! The bridge process on its own; `cablearm bridge` runs the same code.

use clap::Parser;

/// Joins a cablearm run's bus and a Zenoh session: sends the run's streams to other hosts and
/// takes the streams allowed in. Runs until SIGINT or SIGTERM.
#[derive(Debug, Parser)]
#[command(name = "bridge", version)]
struct Cli {
    #[command(flatten)]
    args: bridge::BridgeArgs,
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    node::init_logging();
    let result = cli
        .args
        .options()
        .and_then(|o| bridge::run(&o))
        .map(|summary| {
            bridge::print(&summary, cli.args.json);
        });
    node::exit(
        result,
        |e: &bridge::BridgeError| if e.is_input() { 2 } else { 1 },
    )
}
