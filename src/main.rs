//! `cablearm`: the one command a user types. Its subcommands start each process of the arm's
//! software and the tools that go with it.

mod analyze_cmd;
mod cli;
mod kin;
mod launch;
mod plan_cmd;
mod remote;

use std::process::ExitCode;

fn main() -> ExitCode {
    node::init_logging();
    match cli::run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            if let Some(stop) = e.downcast_ref::<cli::StopError>() {
                if !stop.quiet {
                    eprintln!("error: {}", stop.line);
                }
                return ExitCode::from(cli::STOP_EXIT_CODE);
            }
            // One line that names the problem; usage and input errors exit with 2.
            eprintln!("error: {}", cli::one_line(&e));
            if e.downcast_ref::<cli::InputError>().is_some() {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}
