//! The viewer on its own; `cablearm view` runs the same code.

use clap::Parser;

/// Serves a running cablearm set in 3D to Foxglove, over its WebSocket protocol.
#[derive(Debug, Parser)]
#[command(name = "viewer", version)]
struct Cli {
    #[command(flatten)]
    args: viewer::ViewArgs,
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    node::init_logging();
    let result = viewer::run(&cli.args)
        .map(|v| eprintln!("view: {} samples, {} scenes", v.samples, v.scenes));
    node::exit(result, |e| if e.is_input() { 2 } else { 1 })
}
