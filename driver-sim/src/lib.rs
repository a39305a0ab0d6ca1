//! The simulated cable motor driver: 30 cable axes with lag, speed and acceleration limits, stroke, encoder, tension and a watchdog.
//!
//! - [`model`]: the drive model, pure;
//! - [`clock`]: the real-time step clock, locked to the commands' phase, pure;
//! - [`process`]: the process on the bus ([`run`]).

pub mod clock;
pub mod model;
pub mod process;

pub use process::{run, run_args, Options, ProcessError};
