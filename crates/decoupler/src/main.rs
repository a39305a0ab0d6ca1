//! The decoupler process on its own; `cablearm decoupler` runs the same code.

fn main() -> std::process::ExitCode {
    match decoupler::run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
