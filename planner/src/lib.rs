//! The trajectory planner: the paper's oil-tank mission as Cartesian segments with quintic time
//! scaling, resolved tick by tick into joint targets that keep the whole body clear of the tank.
//!
//! - [`scenario`]: robot, tank, mission, limits and drives from TOML, with built-in defaults;
//! - [`mission`]: the tip's reference path;
//! - [`resolver`]: the redundancy resolution of one control tick;
//! - [`plan`]: the whole mission planned and checked before anything moves;
//! - [`process`]: the planner process on the bus ([`run_args`]).

pub mod mission;
pub mod plan;
pub mod process;
pub mod resolver;
/// The scenario (its own crate, shared by every process).
pub use ::scenario;

pub use process::{run_args, ProcessError};
