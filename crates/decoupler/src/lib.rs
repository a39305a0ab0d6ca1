//! The decoupler process: joint targets to the 30 cable commands (Eq. 13), and measured cables back to joint angles, tip and clearance (the decoupling solve).
//!
//! - [`maps`]: the two maps and the target guard, pure;
//! - [`process`]: the process on the bus ([`run_args`]).

pub mod maps;
pub mod process;

pub use process::{run_args, ProcessError};
