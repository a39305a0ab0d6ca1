//! The simulated cable motor driver: 30 cable axes with lag, speed and acceleration limits, stroke, encoder, tension and a watchdog.
//!
//! [`model`] is the drive model; the process around it is not built yet: [`run`] refuses with a
//! clear message until it exists.

pub mod model;

/// Why the process could not run.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// This version of cablearm does not have the process yet.
    #[error("the driver-sim process is not available in this version of cablearm yet")]
    NotAvailable,
}

/// Runs the process until it is told to stop.
pub fn run() -> Result<(), Error> {
    Err(Error::NotAvailable)
}
