//! The monitor: attaches to a running process set, shows rates, latency, tracking and limits, and records every stream to MCAP.
//!
//! Not built yet: [`run`] refuses with a clear message until the process exists.

/// Why the process could not run.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// This version of cablearm does not have the process yet.
    #[error("the monitor process is not available in this version of cablearm yet")]
    NotAvailable,
}

/// Runs the process until it is told to stop.
pub fn run() -> Result<(), Error> {
    Err(Error::NotAvailable)
}
