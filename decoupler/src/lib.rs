//! The decoupler process: joint targets to the 30 cable commands (Eq. 13) with feedback on the
//! measured cables, measured cables back to joint angles, tip and clearance (the decoupling
//! solve), and the supervisor that stops the arm when a limit is crossed.
//!
//! - [`maps`]: the two maps and the target guard, pure;
//! - [`control`]: the plan remembered by tick, and the feedback in cable space, pure;
//! - [`supervisor`]: the checks of every measured state and the protective stop, pure;
//! - [`process`]: the process on the bus ([`run_args`]).

pub mod control;
pub mod maps;
pub mod process;
pub mod supervisor;

pub use process::{run_args, ProcessError};
