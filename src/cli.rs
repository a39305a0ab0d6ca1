//! Command-line parsing and dispatch.

use anyhow::Result;
use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// A usage or input error: the command exits with code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

/// Makes an [`InputError`] from anything printable.
pub fn input_error(msg: impl Into<String>) -> anyhow::Error {
    InputError(msg.into()).into()
}

/// A protective stop ended the run: the command exits with code 3. `quiet` when a launcher
/// reports it itself.
#[derive(Debug, thiserror::Error)]
#[error("{line}")]
pub struct StopError {
    /// What stopped the arm, when, in one line.
    pub line: String,
    /// Print nothing.
    pub quiet: bool,
}

/// The exit code of a run that a protective stop ended.
pub use launcher::launch::STOP_EXIT_CODE;

/// Renders an error chain on one line.
pub fn one_line(e: &anyhow::Error) -> String {
    format!("{e:#}").replace('\n', " ")
}

#[derive(Debug, Parser)]
#[command(
    name = "cablearm",
    version,
    about = "Drives a cable-driven hyper-redundant (snake) arm: 10 universal joints, 30 cables",
    long_about = None
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The kinematics calculator: joint angles → tip, frames and cables, or cables → joint angles.
    Kin(crate::kin::KinArgs),
    /// Plan the mission offline: one CSV row per control tick and a JSON summary.
    Plan(crate::plan_cmd::PlanArgs),
    /// Start the whole process set in a fresh run, record it, and run the mission (the default
    /// with no subcommand).
    Launch(crate::launch::LaunchArgs),
    /// Run the trajectory planner process.
    Planner(PlannerArgs),
    /// Run the joint-to-cable decoupler process.
    Decoupler(scenario::ProcessArgs),
    /// Run the simulated cable motor driver process.
    DriverSim(scenario::ProcessArgs),
    /// Run a monitor that attaches to a running process set (and records it).
    Monitor(MonitorCmd),
    /// Analyse a recording offline: a summary like `mcap info`, then the run in the paper's
    /// terms (ranges, tracking, clearance, latency, gaps, faults).
    Analyze(crate::analyze_cmd::AnalyzeArgs),
    /// Rewrite a damaged recording (e.g. a killed recorder's) into a valid MCAP file.
    Recover(crate::analyze_cmd::RecoverArgs),
    /// Publish a recording back onto a run's bus at its recorded timing (pause, step, rate,
    /// seek while it plays).
    Play(player::PlayArgs),
    /// Serve a running set in 3D to Foxglove (WebSocket, ws://127.0.0.1:8765): the arm, the
    /// tank, the tip's paths, the clearance and every stream raw.
    View(viewer::ViewArgs),
    /// Join a run's bus and a Zenoh session: send its streams to other hosts, take in the
    /// streams allowed in.
    Bridge(bridge::BridgeArgs),
    /// The bus from a shell: list a run's streams and who is on them, print a stream's samples,
    /// measure its rate (as an observer: never disturbs the run).
    #[command(subcommand)]
    Topic(topic::TopicCommand),
}

/// The monitor's command line.
#[derive(Debug, clap::Args)]
struct MonitorCmd {
    #[command(flatten)]
    args: monitor::MonitorArgs,
    /// When the monitor stops, write its summary (JSON) here.
    #[arg(long, value_name = "FILE.json")]
    summary: Option<PathBuf>,
    /// Attach to a run on another host through its bridge (repeatable: the endpoints of one
    /// bridge), e.g. tcp/10.0.0.1:7447; --run names the run when that bridge serves several
    #[arg(long, value_name = "tcp/HOST:PORT")]
    connect: Vec<String>,
}

/// The planner process's command line.
#[derive(Debug, clap::Args)]
struct PlannerArgs {
    #[command(flatten)]
    args: scenario::ProcessArgs,
    /// In lockstep, also wait for the recorder's acknowledgement of every tick.
    #[arg(long)]
    recorder_ack: bool,
    /// Send the targets of this recording instead of planning the mission: in their recorded
    /// order, at their recorded mission times.
    #[arg(long, value_name = "FILE.mcap")]
    replay: Option<PathBuf>,
    /// Started by `cablearm launch`, which reports a protective stop itself.
    #[arg(long, hide = true)]
    launched: bool,
}

/// Where a robot parameter file is named on the command line.
#[derive(Debug, clap::Args)]
pub struct ParamsArg {
    /// Robot parameters (TOML, millimetres and degrees); the defaults when absent.
    #[arg(long, value_name = "FILE.toml")]
    pub params: Option<PathBuf>,
}

impl ParamsArg {
    /// Loads and validates the robot parameters, or the defaults.
    pub fn load(&self) -> Result<kinematics::RobotParams> {
        load_file(
            "--params",
            &self.params,
            kinematics::RobotParams::from_toml_str,
        )
    }
}

/// Reads the file named by `flag` and parses it, or gives the default when no file is named.
/// Either failure is an input error that names the flag or the file.
pub fn load_file<T: Default, E: std::fmt::Display>(
    flag: &str,
    path: &Option<PathBuf>,
    parse: impl FnOnce(&str) -> Result<T, E>,
) -> Result<T> {
    let Some(path) = path else {
        return Ok(T::default());
    };
    let text = scenario::read_text_file(path)
        .map_err(|e| input_error(format!("cannot read {flag} {}: {e}", path.display())))?;
    parse(&text).map_err(|e| input_error(format!("{}: {e}", path.display())))
}

pub fn run() -> Result<()> {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion)
                || e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            {
                e.exit();
            }
            // clap's message up to its usage block, on one line.
            let text = e.render().to_string();
            let msg: Vec<&str> = text
                .lines()
                .take_while(|l| !l.starts_with("Usage:"))
                .map(str::trim)
                .filter(|l| !l.is_empty() && !l.starts_with("tip:"))
                .collect();
            let msg = msg.join(" ");
            let msg = msg.strip_prefix("error: ").unwrap_or(&msg);
            return Err(input_error(format!("{msg} (try --help)")));
        }
    };
    match cli.command {
        Some(Command::Kin(args)) => crate::kin::run(&args),
        Some(Command::Plan(args)) => crate::plan_cmd::run(&args),
        Some(Command::Launch(args)) => crate::launch::run(&args),
        None => crate::launch::run(&crate::launch::LaunchArgs::default()),
        Some(Command::Planner(a)) => {
            match planner::run_args(&a.args, a.recorder_ack, a.replay.as_deref()) {
                Err(planner::ProcessError::ProtectiveStop(stop)) => Err(StopError {
                    line: stop.to_string(),
                    quiet: a.launched,
                }
                .into()),
                Err(e @ planner::ProcessError::Replay { .. }) => Err(input_error(e.to_string())),
                other => Ok(other?),
            }
        }
        Some(Command::Decoupler(args)) => Ok(decoupler::run_args(&args)?),
        Some(Command::DriverSim(args)) => Ok(driver_sim::run_args(&args)?),
        Some(Command::Monitor(m)) => {
            // A bad --scenario or --meta-file is the user's input: exit code 2.
            let input = |e: monitor::MonitorError| match e.is_input() {
                true => input_error(node::one_line(&e)),
                false => e.into(),
            };
            let mut opts = m.args.options().map_err(input)?;
            // Declared before the monitor runs, dropped after it: the mirror of a remote run.
            let _mirror = match m.connect.is_empty() {
                true => None,
                false => Some(crate::remote::mirror_for_monitor(
                    &m.connect,
                    &mut opts,
                    m.args.scenario.is_some(),
                )?),
            };
            let summary = monitor::run(&opts).map_err(input)?;
            if let Some(path) = &m.summary {
                std::fs::write(path, serde_json::to_string_pretty(&summary)?).map_err(|e| {
                    anyhow::anyhow!("cannot write --summary {}: {e}", path.display())
                })?;
            }
            Ok(())
        }
        Some(Command::Analyze(args)) => crate::analyze_cmd::run_analyze(&args),
        Some(Command::Recover(args)) => crate::analyze_cmd::run_recover(&args),
        Some(Command::Play(args)) => {
            let summary = player::run(&args).map_err(|e| match e.is_input() {
                true => input_error(node::one_line(&e)),
                false => e.into(),
            })?;
            player::print(&summary, args.json);
            Ok(())
        }
        Some(Command::View(args)) => {
            let input = |e: viewer::ViewError| match e.is_input() {
                true => input_error(node::one_line(&e)),
                false => e.into(),
            };
            let viewed = match args.connect.is_empty() {
                true => viewer::run(&args).map_err(input)?,
                false => {
                    let mirror =
                        crate::remote::start(&args.connect, args.run.clone(), args.wait, None)?;
                    let sc = crate::remote::remote_scenario(&mirror);
                    viewer::run_mirrored(&args, mirror.run_id(), sc).map_err(input)?
                }
            };
            eprintln!("view: {} samples, {} scenes", viewed.samples, viewed.scenes);
            Ok(())
        }
        Some(Command::Bridge(args)) => {
            let input = |e: bridge::BridgeError| match e.is_input() {
                true => input_error(e.to_string()),
                false => e.into(),
            };
            let summary = bridge::run(&args.options().map_err(input)?).map_err(input)?;
            bridge::print(&summary, args.json);
            Ok(())
        }
        Some(Command::Topic(cmd)) => topic::run(&cmd).map_err(|e| match e.is_input() {
            true => input_error(node::one_line(&e)),
            false => e.into(),
        }),
    }
}
