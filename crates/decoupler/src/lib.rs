//! The decoupler process: joint targets to the 30 cable commands (Eq. 13), and measured cables back to joint angles, tip and clearance (the decoupling solve).
//!
//! [`maps`] holds the two maps with the target guard; the process around them is not built yet:
//! [`run`] refuses with a clear message until it exists.

pub mod maps;

/// Why the process could not run.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// This version of cablearm does not have the process yet.
    #[error("the decoupler process is not available in this version of cablearm yet")]
    NotAvailable,
}

/// Runs the process until it is told to stop.
pub fn run() -> Result<(), Error> {
    Err(Error::NotAvailable)
}
