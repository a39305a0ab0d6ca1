//! `cablearm launch`: the whole process set in a fresh run, with recording, watched to its end
//! (the `launcher` crate's `launch`).

use crate::cli::{input_error, StopError};
use anyhow::Result;
use launcher::launch::{Error, LaunchOptions};
use std::path::PathBuf;

#[derive(Debug, Default, clap::Args)]
pub struct LaunchArgs {
    /// Scenario and rate, for every process.
    #[command(flatten)]
    mission: scenario::MissionArgs,
    /// As fast as possible, each stage waiting for the one before it: deterministic runs.
    #[arg(long)]
    lockstep: bool,
    /// Where to record every stream [default: runs/<run id>.mcap].
    #[arg(long, value_name = "FILE.mcap")]
    record: Option<PathBuf>,
    /// The run id (letters, digits, '-', '_') [default: one made from the time and process id].
    #[arg(long, value_name = "ID", value_parser = bus::runs::parse_run_id)]
    run: Option<String>,
    /// Normal scheduling for every process, even where the scenario asks for real time
    /// (`[realtime]`, on by default in real-time runs).
    #[arg(long)]
    no_realtime: bool,
}

impl LaunchArgs {
    /// The launcher's options, the scenario read first so a bad file is refused (exit code 2)
    /// before anything starts.
    fn options(&self) -> Result<LaunchOptions> {
        Ok(LaunchOptions {
            scenario: crate::plan_cmd::load_mission(&self.mission)?,
            scenario_file: self.mission.scenario.clone(),
            rate_hz: self.mission.rate,
            lockstep: self.lockstep,
            record: self.record.clone(),
            run_id: self.run.clone(),
            no_realtime: self.no_realtime,
        })
    }
}

/// Launches the run; the options' faults exit with 2, a protective stop with 3.
pub fn run(args: &LaunchArgs) -> Result<()> {
    launcher::launch::run(&args.options()?).map_err(|e| match e {
        e if e.is_input() => input_error(node::one_line(&e)),
        Error::ProtectiveStop { line } => StopError { line, quiet: false }.into(),
        e => e.into(),
    })
}
