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
    /// Replay the targets of this recording in the plan's place, to run the decoupler and the
    /// drives again on them. The scenario and rate are the recording's, unless --scenario is
    /// given (then --rate too).
    #[arg(long, value_name = "FILE.mcap")]
    replay: Option<PathBuf>,
    /// Start a bridge that listens here for other hosts (repeatable; `[bridge] listen`), e.g.
    /// tcp/0.0.0.0:7447: monitors, viewers and recorders there attach with --connect.
    #[arg(long, value_name = "tcp/HOST:PORT")]
    bridge_listen: Vec<String>,
    /// Start a bridge that connects to another host's bridge here (repeatable; `[bridge]
    /// connect`).
    #[arg(long, value_name = "tcp/HOST:PORT")]
    bridge_connect: Vec<String>,
    /// Start the mission only once another host subscribes to every stream the bridge sends
    /// (`[bridge] wait_for_remote`), so that it records every sample.
    #[arg(long)]
    bridge_wait_for_remote: bool,
}

impl LaunchArgs {
    /// The launcher's options, the scenario read first so a bad file is refused (exit code 2)
    /// before anything starts.
    fn options(&self) -> Result<LaunchOptions> {
        let recorded = match (&self.replay, &self.mission.scenario) {
            (Some(file), None) => recorded_mission(file)?,
            _ => None,
        };
        let (mut scenario, scenario_text, rate_hz) = match recorded {
            Some((sc, text, rate)) => (sc, Some(text), rate),
            None => (
                crate::plan_cmd::load_mission(&self.mission)?,
                None,
                self.mission.rate,
            ),
        };
        let b = &mut scenario.config.bridge;
        b.listen.extend(self.bridge_listen.iter().cloned());
        b.connect.extend(self.bridge_connect.iter().cloned());
        b.wait_for_remote |= self.bridge_wait_for_remote;
        for e in b.listen.iter().chain(&b.connect) {
            bridge::check_endpoint(e).map_err(|e| input_error(format!("[bridge]: {e}")))?;
        }
        Ok(LaunchOptions {
            scenario,
            scenario_text,
            replay: self.replay.clone(),
            scenario_file: self.mission.scenario.clone(),
            rate_hz,
            lockstep: self.lockstep,
            record: self.record.clone(),
            run_id: self.run.clone(),
            no_realtime: self.no_realtime,
        })
    }
}

/// The scenario (parsed, and its text) and rate a recording was made with, from its "run"
/// metadata; `None` (with a warning) for a file that has none.
fn recorded_mission(file: &std::path::Path) -> Result<Option<(scenario::Scenario, String, f64)>> {
    let bad = |why: String| input_error(format!("--replay {}: {why}", file.display()));
    let f = std::fs::File::open(file).map_err(|e| bad(e.to_string()))?;
    let meta = analysis::replay::run_metadata(std::io::BufReader::new(f))
        .map_err(|e| bad(analysis::one_line(&e)))?;
    let Some(meta) = meta.filter(|m| m.contains_key("scenario")) else {
        tracing::warn!(
            "{} names no scenario: replaying with the built-in one",
            file.display()
        );
        return Ok(None);
    };
    let text = meta["scenario"].clone();
    let sc = scenario::Scenario::from_toml_str(&text)
        .map_err(|e| bad(format!("its recorded scenario: {}", node::one_line(&e))))?;
    let rate = match meta.get("rate_hz").map(|r| r.parse::<f64>()) {
        Some(Ok(r)) => r,
        Some(Err(_)) => {
            return Err(bad(format!(
                "its rate_hz {:?} is not a number",
                meta["rate_hz"]
            )))
        }
        None => 1000.0,
    };
    scenario::check_rate("the recorded rate_hz", rate).map_err(input_error)?;
    Ok(Some((sc, text, rate)))
}

/// Launches the run; the options' faults exit with 2, a protective stop with 3.
pub fn run(args: &LaunchArgs) -> Result<()> {
    launcher::launch::run(&args.options()?).map_err(|e| match e {
        e if e.is_input() => input_error(node::one_line(&e)),
        Error::ProtectiveStop { line } => StopError { line, quiet: false }.into(),
        e => e.into(),
    })
}
