//! The logging of every cablearm binary, and the end of a standalone one.

use std::error::Error;
use std::process::ExitCode;

/// The filter without `RUST_LOG`: warnings, but Zenoh's own only from errors up (it warns of
/// every endpoint that does not answer yet, which the bridge retries and reports itself).
pub const DEFAULT_FILTER: &str = "warn,zenoh=error";

/// Logs through `tracing` to stderr, filtered by `RUST_LOG` (default [`DEFAULT_FILTER`]). A
/// second call changes nothing.
pub fn init_logging() {
    use tracing_subscriber::EnvFilter;
    let filter =
        EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(DEFAULT_FILTER));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}

/// How a standalone process binary ends: success, or `error: …` on stderr and the exit code
/// `code` gives for the error. The line is the error and every cause under it, joined by `: `,
/// as the `cablearm` command prints its own errors.
pub fn exit<E: Error>(result: Result<(), E>, code: impl FnOnce(&E) -> u8) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", bus::one_line(&e));
            ExitCode::from(code(&e))
        }
    }
}
