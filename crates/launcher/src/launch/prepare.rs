//! The first phase: the options checked, the run registered, the recording's place made, and
//! every child's command line.

use super::private_dir::{PrivateDir, SUMMARY};
use super::{Error, LaunchOptions};
use crate::ChildSpec;
use bus::runs::RunRegistration;
use std::path::{Path, PathBuf};

/// A launch ready to start.
pub(super) struct Prepared {
    /// The run id.
    pub id: String,
    /// The recording.
    pub record: PathBuf,
    /// Where the recorder leaves its summary.
    pub summary_file: PathBuf,
    /// Control rate, Hz.
    pub rate_hz: f64,
    pub lockstep: bool,
    pub no_realtime: bool,
    /// Whether the processes are to run under real-time scheduling.
    pub realtime: bool,
    /// The recorder's `SCHED_FIFO` priority (with `realtime`), and whether it takes it only
    /// while late.
    pub recorder_priority: (i32, bool),
    /// Whether the control path is to keep the processors out of their idle states.
    pub cpus_awake: bool,
    /// The mission's duration, s.
    pub duration: f64,
    /// The recording whose targets are replayed, if any.
    pub replay: Option<PathBuf>,
    /// The arguments of the control path's processes (drives, decoupler).
    pub common: Vec<String>,
    /// The recording monitor's arguments.
    pub monitor: Vec<String>,
    /// The planner's arguments.
    pub planner: Vec<String>,
    /// The bridge's arguments and the streams it sends out, when the scenario asks for one.
    pub bridge: Option<(Vec<String>, Vec<bus::Stream>)>,
    exe: PathBuf,
    // Removed when the launch ends, after the set is down: the summary's directory, then the
    // run's registration.
    _summary_dir: PrivateDir,
    _registration: RunRegistration,
}

impl Prepared {
    /// Checks the options, sweeps what dead runs left, registers the run and makes the
    /// directories the recording and the summary go to.
    pub fn new(opts: &LaunchOptions) -> Result<Self, Error> {
        let sc = &opts.scenario;
        let rate = opts.rate_hz;
        let period_ms = 1e3 / rate;
        if !opts.lockstep && sc.config.drives.sync_shift_ms >= period_ms {
            return Err(Error::SyncShift {
                shift_ms: sc.config.drives.sync_shift_ms,
                period_ms,
                rate_hz: rate,
            });
        }
        let swept = bus::sweep_dead_runs();
        tracing::debug!("swept dead runs: {swept:?}");
        let id = opts.run_id.clone().unwrap_or_else(time_run_id);
        let registration = bus::runs::register_run(&id).map_err(|error| Error::Register {
            id: id.clone(),
            error,
        })?;
        let record = match &opts.record {
            Some(p) => p.clone(),
            None => PathBuf::from("runs").join(format!("{id}.mcap")),
        };
        if let Some(dir) = record.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| Error::RecordDir {
                path: record.clone(),
                source,
            })?;
        }
        let summary_dir = PrivateDir::create(&id).map_err(Error::SummaryDir)?;
        summary_dir.sweep_others();
        let summary_file = summary_dir.path().join(SUMMARY);
        let exe = std::env::current_exe().map_err(Error::Exe)?;
        // A replay's recorded scenario, for every process to read as it read the original.
        let scenario_file = match (&opts.scenario_file, &opts.scenario_text) {
            (None, Some(text)) => {
                let path = summary_dir.path().join("scenario.toml");
                std::fs::write(&path, text).map_err(|source| Error::RecordedScenario {
                    path: path.clone(),
                    source,
                })?;
                Some(path)
            }
            (file, _) => file.clone(),
        };
        let common = common_args(opts, scenario_file.as_deref(), &id);
        let realtime = &sc.config.realtime;
        let realtime =
            (realtime.enabled && !opts.lockstep && !opts.no_realtime).then_some(realtime);
        let mut monitor = monitor_args(opts, &id, &record, &summary_file, realtime);
        // The mission's segments by name, in the order of `JointTarget::segment`.
        let mission = planner::mission::Mission::new(sc)?;
        let names: Vec<&str> = mission.segments.iter().map(|s| s.name.as_str()).collect();
        monitor.push("--meta".into());
        monitor.push(format!(
            "segments={}",
            serde_json::to_string(&names).unwrap_or_default()
        ));
        let bridge = match sc.config.bridge.enabled() {
            true => Some(bridge_args(opts, &id, &monitor, realtime)?),
            false => None,
        };
        let mut planner = common.clone();
        planner.push("--launched".into());
        let duration = match &opts.replay {
            Some(path) => {
                planner.push("--replay".into());
                planner.push(path.display().to_string());
                replay_duration(path, rate)?
            }
            None => mission.duration(),
        };
        if opts.lockstep {
            planner.push("--recorder-ack".into());
        }
        Ok(Self {
            id,
            record,
            summary_file,
            rate_hz: rate,
            lockstep: opts.lockstep,
            no_realtime: opts.no_realtime,
            realtime: realtime.is_some(),
            recorder_priority: (
                sc.config
                    .realtime
                    .priority_of(scenario::RealtimeRole::Recorder),
                sc.config.realtime.recorder_when_late,
            ),
            cpus_awake: realtime.is_some_and(|r| r.cpus_awake),
            duration,
            replay: opts.replay.clone(),
            common,
            monitor,
            planner,
            bridge,
            exe,
            _summary_dir: summary_dir,
            _registration: registration,
        })
    }

    /// The child that runs process `name` (the running binary's subcommand) with `extra`.
    pub fn child(&self, name: &str, extra: &[String]) -> ChildSpec {
        ChildSpec {
            name: name.into(),
            program: self.exe.clone(),
            args: std::iter::once(name.to_string())
                .chain(extra.iter().cloned())
                .collect(),
            // The recorder's once-a-second JSON lines would bury the launcher's own report.
            quiet: name == bus::Process::Monitor.name(),
        }
    }
}

/// How long the replay of the recording at `path` lasts at `rate` Hz (s): from its first
/// target's mission time to one period after its last. Reading it first also refuses a file
/// that cannot be replayed before anything starts.
fn replay_duration(path: &Path, rate: f64) -> Result<f64, Error> {
    let targets = planner::process::recorded_targets(path).map_err(Error::Replay)?;
    match (targets.first(), targets.last()) {
        (Some(a), Some(b)) => Ok(b.stamp_ns.saturating_sub(a.stamp_ns) as f64 * 1e-9 + 1.0 / rate),
        _ => Err(Error::NothingToReplay {
            path: path.to_path_buf(),
        }),
    }
}

/// The processes of a launch that publish `s`, by name.
fn launched_publishers(s: bus::Stream) -> String {
    bus::topology::TOPOLOGY
        .iter()
        .filter(|n| n.publishes.contains(&s))
        .map(|n| n.process.name())
        .collect::<Vec<_>>()
        .join(", ")
}

/// The bridge's arguments (the run, its endpoints and streams, its priority in a real-time run,
/// and the run's metadata as the recorder is given it), and the streams it sends out.
fn bridge_args(
    opts: &LaunchOptions,
    id: &str,
    monitor: &[String],
    realtime: Option<&scenario::RealtimeConfig>,
) -> Result<(Vec<String>, Vec<bus::Stream>), Error> {
    let b = &opts.scenario.config.bridge;
    let bad = |why: String| Error::Bridge(why);
    let out = bus::Stream::parse_list(&b.out).map_err(|e| bad(format!("[bridge] out: {e}")))?;
    let inbound =
        bus::Stream::parse_list(&b.inbound).map_err(|e| bad(format!("[bridge] in: {e}")))?;
    // A launched set publishes every stream itself: one taken in would have two sources.
    if let Some(s) = inbound.first() {
        return Err(bad(format!(
            "[bridge] in: {} is published by this launch's {}; to take it from another host, \
             start the arm's processes and `cablearm bridge --in` without a launch",
            s.topic(),
            launched_publishers(*s)
        )));
    }
    let mut args = vec!["--run".to_string(), id.to_string()];
    for (flag, list) in [("--listen", &b.listen), ("--connect", &b.connect)] {
        for e in list {
            args.push(flag.into());
            args.push(e.clone());
        }
    }
    args.extend([
        "--out".into(),
        b.out.clone(),
        "--in".into(),
        b.inbound.clone(),
    ]);
    if b.wait_for_remote {
        args.push("--wait-for-remote".into());
    }
    if let Some(rt) = realtime.filter(|rt| rt.bridge) {
        args.push("--realtime".into());
        args.push(rt.priority_of(scenario::RealtimeRole::Bridge).to_string());
    }
    // The run's metadata, as the recorder writes it: what a far host records.
    let mut m = monitor.iter();
    while let Some(a) = m.next() {
        if a == "--meta" {
            if let Some(kv) = m.next() {
                args.extend(["--meta".into(), kv.clone()]);
            }
        }
    }
    Ok((args, out))
}

/// A run id made from the time and the process id.
fn time_run_id() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    format!("r{secs}-{}", std::process::id())
}

/// What every process is given: the run, the rate, the scenario and the scheduling flags.
fn common_args(opts: &LaunchOptions, scenario_file: Option<&Path>, id: &str) -> Vec<String> {
    let mut common = vec![
        "--run".to_string(),
        id.to_string(),
        "--rate".into(),
        opts.rate_hz.to_string(),
    ];
    if let Some(s) = scenario_file {
        common.push("--scenario".into());
        common.push(s.display().to_string());
    }
    if opts.lockstep {
        common.push("--lockstep".into());
    }
    if opts.no_realtime {
        common.push("--no-realtime".into());
    }
    common
}

/// The recording monitor's arguments: headless, recording to `record`, its summary to
/// `summary_file`, the run's metadata, and its real-time priority if it has one (taken only
/// while samples reach it late).
fn monitor_args(
    opts: &LaunchOptions,
    id: &str,
    record: &std::path::Path,
    summary_file: &std::path::Path,
    realtime: Option<&scenario::RealtimeConfig>,
) -> Vec<String> {
    let mut args = vec![
        "--run".to_string(),
        id.to_string(),
        "--record".into(),
        record.display().to_string(),
        "--headless".into(),
        "--summary".into(),
        summary_file.display().to_string(),
        "--meta".into(),
        format!("run_id={id}"),
        "--meta".into(),
        format!("rate_hz={}", opts.rate_hz),
        "--meta".into(),
        format!("lockstep={}", opts.lockstep),
        "--meta".into(),
        format!(
            "scenario={}",
            toml::to_string(&opts.scenario.config).unwrap_or_default()
        ),
    ];
    // The recorder announces that it has subscribed to every stream; in lockstep it also
    // acknowledges each estimate, which the planner waits for.
    args.push(if opts.lockstep { "--ack" } else { "--announce" }.into());
    args.push("--compression".into());
    args.push(opts.scenario.config.recording.compression.name().into());
    if let Some(rt) = realtime {
        args.push("--realtime".into());
        args.push(rt.priority_of(scenario::RealtimeRole::Recorder).to_string());
        // At the normal priority while it keeps up: a recorder that preempted the other
        // monitors on every tick would make them and itself pay for the switches.
        if rt.recorder_when_late {
            args.push("--when-late".into());
        }
    }
    args
}
