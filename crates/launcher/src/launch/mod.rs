//! A whole run launched: the process set started in a fresh run, recorded, watched to its end.
//!
//! Start order: the drives and the decoupler; once they read their streams, the recording
//! monitor; once every stream has its readers, the planner. A publisher wakes its readers in the
//! order they subscribed, so the control path is always woken before any monitor. When the
//! planner has run the mission the others stop in order (decoupler, drives, then the monitor,
//! which finishes the MCAP file). If any child ends on its own, the others are stopped and the
//! launch fails naming it and how it ended. Ctrl-C stops everything in order. Every child is
//! reaped, whatever happens.
//!
//! Each child is the running binary again, with the process's subcommand (`planner`,
//! `decoupler`, `driver-sim`, `monitor`) as its first argument. [`run`] goes through the phases
//! in turn, a module each: `prepare`, `start` in the topology's order, `watch` until the end,
//! `stop` in order, and print the recorder's `summary`.

mod error;
mod prepare;
mod private_dir;
mod schedule;
mod start;
mod stop;
mod summary;
mod watch;

pub use error::Error;

use prepare::Prepared;
use scenario::Scenario;
use start::ProcessSet;
use std::path::PathBuf;

/// The exit code of a process, and of a launch, that a protective stop ended.
pub const STOP_EXIT_CODE: u8 = 3;

/// What to launch: `cablearm launch`'s options.
#[derive(Debug, Clone)]
pub struct LaunchOptions {
    /// The scenario, already read and checked, so a bad file is refused before anything starts.
    pub scenario: Scenario,
    /// The file the scenario was read from, passed on to every process; `None` for the built-in
    /// one.
    pub scenario_file: Option<PathBuf>,
    /// Control rate, Hz.
    pub rate_hz: f64,
    /// As fast as possible, each stage waiting for the one before it.
    pub lockstep: bool,
    /// Where to record every stream; `runs/<run id>.mcap` when `None`.
    pub record: Option<PathBuf>,
    /// The run id; one made from the time and the process id when `None`.
    pub run_id: Option<String>,
    /// Normal scheduling for every process, even where the scenario asks for real time.
    pub no_realtime: bool,
    /// Replay this recording's targets in the plan's place (the planner process sends them).
    pub replay: Option<PathBuf>,
    /// The scenario's text, to be written for the processes when `scenario_file` is `None`
    /// (the one a replayed recording was made with); the built-in scenario when both are `None`.
    pub scenario_text: Option<String>,
}

/// Launches the run and watches it to its end; prints the recorder's summary on stdout. A
/// protective stop that ended the mission is [`Error::ProtectiveStop`], after the summary.
pub fn run(opts: &LaunchOptions) -> Result<(), Error> {
    let run = Prepared::new(opts)?;
    let mut set = ProcessSet::start(&run)?;
    // The estimates' reader lives until the set is down, as the set's own readers do.
    let (ending, started, _estimates) = set.watch(&run)?;
    let stopped = set.stop(&run, ending)?;
    let summary = summary::print(&run.summary_file, started.elapsed())?;
    if stopped {
        return Err(Error::ProtectiveStop {
            line: summary::stop_line(&summary),
        });
    }
    Ok(())
}
