//! The player on its own; `cablearm play` runs the same code.

use clap::Parser;

/// Publishes a recording's samples back onto a run's bus at their recorded timing.
#[derive(Debug, Parser)]
#[command(name = "player", version)]
struct Cli {
    #[command(flatten)]
    args: player::PlayArgs,
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    node::init_logging();
    let result = player::run(&cli.args).map(|s| player::print(&s, cli.args.json));
    node::exit(result, |e| if e.is_input() { 2 } else { 1 })
}
