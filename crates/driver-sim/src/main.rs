//! The driver-sim process on its own; `cablearm driver-sim` runs the same code.

fn main() -> std::process::ExitCode {
    match driver_sim::run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
