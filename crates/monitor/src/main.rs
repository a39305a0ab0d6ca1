//! The monitor process on its own; `cablearm monitor` runs the same code.

fn main() -> std::process::ExitCode {
    match monitor::run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
