//! The planner process on its own; `cablearm planner` runs the same code.

fn main() -> std::process::ExitCode {
    match planner::run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
