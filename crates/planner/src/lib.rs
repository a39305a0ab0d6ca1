//! The trajectory planner: the paper's oil-tank mission as Cartesian segments with quintic time
//! scaling, resolved tick by tick into joint targets that keep the whole body clear of the tank.
//!
//! - [`scenario`]: robot, tank, mission and limits from TOML, with built-in defaults;
//! - [`mission`]: the tip's reference path;
//! - [`resolver`]: the redundancy resolution of one control tick;
//! - [`plan`]: the whole mission planned and checked before anything moves.

pub mod mission;
pub mod plan;
pub mod resolver;
pub mod scenario;

/// Why the process could not run.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// This version of cablearm does not have the live process yet.
    #[error("the planner process is not available in this version of cablearm yet")]
    NotAvailable,
}

/// Runs the planner process until it is told to stop.
pub fn run() -> Result<(), Error> {
    Err(Error::NotAvailable)
}
