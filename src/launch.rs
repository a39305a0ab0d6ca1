//! `cablearm launch`: the whole process set in a fresh run, with recording, watched to its end.
//!
//! Start order: the drives and the decoupler; once they read their streams, the recording
//! monitor; once every stream has its readers, the planner. A publisher wakes its readers in the
//! order they subscribed, so the control path is always woken before any monitor. When the planner has run the mission the others stop in order
//! (decoupler, drives, then the monitor, which finishes the MCAP file). If any child ends on its
//! own, the others are stopped and the launcher fails naming it and how it ended. Ctrl-C stops
//! everything in order. Every child is reaped, whatever happens.

use crate::cli::{input_error, StopError, STOP_EXIT_CODE};
use anyhow::{bail, Context, Result};
use bus::topology::{self, readers_before, Role, TOPOLOGY};
use bus::{Bus, JointEstimate, PerStream, Stream};
use launcher::{describe, ChildSpec, Ending, StopSignal, Supervisor};
use std::path::PathBuf;
use std::time::{Duration, Instant};

#[derive(Debug, Default, clap::Args)]
pub struct LaunchArgs {
    /// Scenario and rate, for every process.
    #[command(flatten)]
    mission: crate::plan_cmd::MissionArgs,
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

/// How long the processes may take to open their streams before the launch is called failed.
const READY_TIMEOUT: Duration = Duration::from_secs(30);

pub fn run(args: &LaunchArgs) -> Result<()> {
    // The scenario is read here first, so a bad file is refused before anything starts.
    let sc = args.mission.load()?;
    let rate = args.mission.rate;
    let period_ms = 1e3 / rate;
    if !args.lockstep && sc.config.drives.sync_shift_ms >= period_ms {
        return Err(input_error(format!(
            "drives: sync_shift_ms = {} must be below the control period ({period_ms} ms at --rate {rate})",
            sc.config.drives.sync_shift_ms
        )));
    }
    let swept = bus::sweep_dead_runs();
    tracing::debug!("swept dead runs: {swept:?}");
    let id = match &args.run {
        Some(id) => id.clone(),
        None => {
            let secs = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0);
            format!("r{secs}-{}", std::process::id())
        }
    };
    let _registration = bus::runs::register_run(&id)
        .map_err(|e| input_error(format!("cannot register run {id}: {e}")))?;
    let record = match &args.record {
        Some(p) => p.clone(),
        None => PathBuf::from("runs").join(format!("{id}.mcap")),
    };
    if let Some(dir) = record.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the directory of {}", record.display()))?;
    }
    let summary_dir =
        PrivateDir::create(&id).context("cannot create a directory for the recorder's summary")?;
    summary_dir.sweep_others();
    let summary_file = summary_dir.0.join(SUMMARY);
    let exe = std::env::current_exe().context("cannot find the cablearm binary")?;
    let mut common = vec![
        "--run".to_string(),
        id.clone(),
        "--rate".into(),
        rate.to_string(),
    ];
    if let Some(s) = &args.mission.scenario {
        common.push("--scenario".into());
        common.push(s.display().to_string());
    }
    if args.lockstep {
        common.push("--lockstep".into());
    }
    if args.no_realtime {
        common.push("--no-realtime".into());
    }
    let realtime = &sc.config.realtime;
    let realtime = (realtime.enabled && !args.lockstep && !args.no_realtime).then_some(realtime);
    let spec = |name: &str, extra: &[String]| ChildSpec {
        name: name.into(),
        program: exe.clone(),
        args: std::iter::once(name.to_string())
            .chain(extra.iter().cloned())
            .collect(),
        // The recorder's once-a-second JSON lines would bury the launcher's own report.
        quiet: name == bus::Process::Monitor.name(),
    };
    let mut monitor_args = vec![
        "--run".to_string(),
        id.clone(),
        "--record".into(),
        record.display().to_string(),
        "--headless".into(),
        "--summary".into(),
        summary_file.display().to_string(),
        "--meta".into(),
        format!("run_id={id}"),
        "--meta".into(),
        format!("rate_hz={}", rate),
        "--meta".into(),
        format!("lockstep={}", args.lockstep),
        "--meta".into(),
        format!(
            "scenario={}",
            toml::to_string(&sc.config).unwrap_or_default()
        ),
    ];
    // The recorder announces that it has subscribed to every stream; in lockstep it also
    // acknowledges each estimate, which the planner waits for.
    monitor_args.push(if args.lockstep { "--ack" } else { "--announce" }.into());
    if let Some(rt) = realtime {
        monitor_args.push("--realtime".into());
        monitor_args.push(rt.priority_of(scenario::RealtimeRole::Recorder).to_string());
    }
    // The mission's segments by name, in the order of `JointTarget::segment`.
    let mission = planner::mission::Mission::new(&sc)?;
    let names: Vec<&str> = mission.segments.iter().map(|s| s.name.as_str()).collect();
    monitor_args.push("--meta".into());
    monitor_args.push(format!(
        "segments={}",
        serde_json::to_string(&names).unwrap_or_default()
    ));
    // Open the bus and listen for the recorder's announcement before anything starts.
    let bus = Bus::open(&id, "launcher")?;
    // After the bus: opening it installs iceoryx2's own SIGINT/SIGTERM handlers, which would
    // replace ours; registered after them, ours runs first and then hands the signal on.
    let stop = StopSignal::register()?;
    let reports =
        bus.observer_with_buffer::<bus::RecorderReport>(Stream::RecorderReport, bus::MAX_BUFFER)?;
    let mut planner_args = common.clone();
    planner_args.push("--launched".into());
    if args.lockstep {
        planner_args.push("--recorder-ack".into());
    }
    // The set in the topology's order, each process once every one before it reads what it
    // reads (and has announced itself, where it does).
    let mut sup = Supervisor::start(&[])?;
    let mut reports = Some(reports);
    for (k, node) in TOPOLOGY.iter().enumerate() {
        if let Some(r) = reports.as_ref().filter(|_| k > 0) {
            let announced = TOPOLOGY[..k].iter().any(|n| n.announces());
            wait_until_ready(&bus, &mut sup, &stop, r, &readers_before(k), announced)?;
        }
        let extra = match node.role {
            Role::Control => &common,
            Role::Recorder => &monitor_args,
            Role::Source => {
                // Unread from here on, it would still cost every status writer a
                // notification and an overflow per sample.
                reports = None;
                &planner_args
            }
        };
        sup.spawn(&spec(node.process.name(), extra))?;
    }
    let duration = mission.duration();
    eprintln!(
        "cablearm: run {id}, {} mission of {duration:.0} s at {:.0} Hz, recording to {}",
        if args.lockstep {
            "lockstep"
        } else {
            "real-time"
        },
        rate,
        record.display()
    );
    eprintln!("  attach another monitor: cablearm monitor --run {id}");
    let progress = indicatif::ProgressBar::new((duration * 1e3) as u64);
    progress.set_style(
        indicatif::ProgressStyle::with_template(
            "  {bar:40} {pos:>6}/{len} ms mission time  {elapsed_precise}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let estimates = bus.observer_with_buffer::<JointEstimate>(Stream::JointEstimate, 1)?;
    let started = Instant::now();
    // Said once every process runs as it asked, or after a few seconds (the planner asks only
    // once it has checked the mission).
    let mut scheduling_told = args.lockstep;
    let ending = loop {
        match sup.watch(&stop, Some(Duration::from_millis(100))) {
            Ending::TimedOut => {
                while let Some(e) = estimates.try_recv() {
                    progress.set_position(e.stamp_ns / 1_000_000);
                }
                if !scheduling_told {
                    let all = sup
                        .pids()
                        .iter()
                        .all(|(_, pid)| fifo_priority(*pid).is_some());
                    if all || realtime.is_none() || started.elapsed() > SCHEDULING_SETTLES {
                        scheduling_told = true;
                        let line = scheduling_line(&sup, realtime.is_some(), args.no_realtime);
                        progress.suspend(|| eprintln!("{line}"));
                    }
                }
            }
            other => break other,
        }
    };
    progress.finish_and_clear();
    if !scheduling_told {
        eprintln!(
            "{}",
            scheduling_line(&sup, realtime.is_some(), args.no_realtime)
        );
    }
    // The topology's stop order: the control path, then the recorder for as long as its file
    // grows, then anything left (a child that has ended already is skipped).
    let stop_set = |sup: &mut Supervisor| {
        for process in topology::stop_order() {
            let recorder = TOPOLOGY
                .iter()
                .any(|n| n.process == process && n.role == Role::Recorder);
            if recorder {
                sup.stop_while_progressing(process.name(), RECORDER_STALL, || {
                    std::fs::metadata(&record).map_or(0, |m| m.len())
                });
            } else {
                sup.stop_while_progressing(process.name(), GRACE, || 0);
            }
        }
        sup.shutdown(&[], GRACE);
    };
    // The source's end ends the run.
    let source = TOPOLOGY
        .iter()
        .find(|n| n.role == Role::Source)
        .map_or("", |n| n.process.name());
    let mut stopped = false;
    // Once the set is down: what a killed child left on the bus goes too, so nothing of the run
    // stays (the launcher's own node, the last, then removes the run's last file).
    let tidy = |bus: &Bus| {
        let n = bus.cleanup_dead_nodes();
        if n > 0 {
            tracing::debug!("removed {n} dead nodes of run {id}");
        }
    };
    match ending {
        Ending::Exited { name, status } if name == source && status.success() => {
            stop_set(&mut sup);
        }
        // The supervisor stopped the arm, and the planner ended the mission.
        Ending::Exited { name, status }
            if name == source && status.code() == Some(STOP_EXIT_CODE.into()) =>
        {
            stop_set(&mut sup);
            stopped = true;
        }
        Ending::Exited { name, status } => {
            stop_set(&mut sup);
            tidy(&bus);
            bail!("the {name} {}; the others were stopped", describe(&status));
        }
        Ending::Stopped | Ending::TimedOut => {
            stop_set(&mut sup);
            eprintln!("cablearm: stopped by signal; the recording is closed");
        }
    }
    tidy(&bus);
    let summary = print_summary(&summary_file, started.elapsed())?;
    if stopped {
        let stop = &summary["protective_stop"];
        let line = match (stop["t_s"].as_f64(), stop["reason"].as_str()) {
            (Some(t), Some(reason)) => format!("protective stop at {t:.3} s: {reason}"),
            _ => "protective stop (the recording holds no reason)".into(),
        };
        return Err(StopError { line, quiet: false }.into());
    }
    Ok(())
}

/// How long a stopped child of the control path may take to end before it is killed: it only
/// has to leave its loop.
const GRACE: Duration = Duration::from_secs(5);
/// The recorder writes out what it still has queued and closes the file, which on a loaded
/// machine can take long; killing it would cut the recording. It is waited for as long as its
/// file grows, and killed only once the file has not grown for this long.
const RECORDER_STALL: Duration = Duration::from_secs(10);

/// What the process set runs under, in one line: the real-time priority each process was
/// granted (read back from `/proc`), or that it runs at the normal priority and why.
fn scheduling_line(sup: &Supervisor, requested: bool, refused_by_flag: bool) -> String {
    if !requested {
        return format!(
            "  scheduling: normal ({})",
            if refused_by_flag {
                "--no-realtime"
            } else {
                "[realtime] enabled = false"
            }
        );
    }
    let mut granted = Vec::new();
    let mut normal = Vec::new();
    for (name, pid) in sup.pids() {
        let name = if name == bus::Process::Monitor.name() {
            "recorder".into()
        } else {
            name
        };
        match fifo_priority(pid) {
            Some(p) => granted.push(format!("{name} {p}")),
            None => normal.push(name),
        }
    }
    match (granted.is_empty(), normal.is_empty()) {
        (_, true) => format!("  scheduling: SCHED_FIFO, {}", granted.join(", ")),
        (true, false) => {
            "  scheduling: normal, real time not permitted here (see the warnings above)".into()
        }
        (false, false) => format!(
            "  scheduling: SCHED_FIFO, {}; normal for {} (see the warnings above)",
            granted.join(", "),
            normal.join(", ")
        ),
    }
}

/// The real-time priority of process `pid`'s main thread, if it runs under SCHED_FIFO or
/// SCHED_RR (`/proc/<pid>/stat` fields 40 and 41).
fn fifo_priority(pid: u32) -> Option<u32> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    // Field n of the man page is index n - 3 after the name.
    let priority: u32 = fields.get(37)?.parse().ok()?;
    let policy: u32 = fields.get(38)?.parse().ok()?;
    let fifo_or_rr = [libc_sched::FIFO, libc_sched::RR];
    fifo_or_rr
        .contains(&(policy & !libc_sched::RESET_ON_FORK))
        .then_some(priority)
}

/// Linux scheduling policy codes as `/proc/<pid>/stat` gives them.
mod libc_sched {
    pub const FIFO: u32 = 1;
    pub const RR: u32 = 2;
    pub const RESET_ON_FORK: u32 = 0x4000_0000;
}

/// How long after the planner starts the launcher waits for every process to run under the
/// real-time priority it asked for before it says which do not.
const SCHEDULING_SETTLES: Duration = Duration::from_secs(5);

/// The recorder's summary, in the launcher's [`PrivateDir`].
const SUMMARY: &str = "summary.json";

/// A directory of this user's alone, in the temporary directory, removed with what it holds
/// when dropped: where the recorder leaves its summary for the launcher. A fixed name in the
/// shared temporary directory could be taken first by another user, or be a link elsewhere.
struct PrivateDir(PathBuf);

impl PrivateDir {
    fn create(tag: &str) -> std::io::Result<PrivateDir> {
        use std::os::unix::fs::DirBuilderExt;
        let base = std::env::temp_dir();
        let mut n = 0u32;
        loop {
            let dir = base.join(format!("cablearm-{tag}-{}-{n}", std::process::id()));
            match std::fs::DirBuilder::new().mode(0o700).create(&dir) {
                Ok(()) => return Ok(PrivateDir(dir)),
                // Taken (by anyone): another name.
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && n < 100 => n += 1,
                Err(e) => return Err(e),
            }
        }
    }

    /// Removes the directories like this one of launchers that were killed before they could
    /// (this user's, of a process that no longer exists).
    fn sweep_others(&self) {
        use std::os::unix::fs::MetadataExt;
        let me = std::fs::metadata(&self.0).map(|m| m.uid()).ok();
        let Ok(entries) = std::fs::read_dir(std::env::temp_dir()) else {
            return;
        };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            // "cablearm-<run id>-<pid>-<n>"
            let mut parts = name.rsplitn(3, '-');
            let (Some(n), Some(pid), Some(head)) = (parts.next(), parts.next(), parts.next())
            else {
                continue;
            };
            let ours = std::fs::symlink_metadata(e.path())
                .is_ok_and(|m| m.is_dir() && Some(m.uid()) == me && m.mode() & 0o777 == 0o700);
            // Nothing in it but a summary: it is one of these.
            let summary_only = || {
                std::fs::read_dir(e.path())
                    .is_ok_and(|mut d| d.all(|f| f.is_ok_and(|f| f.file_name() == SUMMARY)))
            };
            if head.starts_with("cablearm-")
                && n.parse::<u32>().is_ok()
                && pid.parse::<u32>().is_ok()
                && ours
                && !std::path::Path::new("/proc").join(pid).exists()
                && summary_only()
            {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
    }
}

impl Drop for PrivateDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Waits until every stream has `need` readers and, if `recorder`, the recorder has announced
/// itself; fails if a child ends first or it takes too long. Monitors attached from outside may
/// count among the readers; the announcement is what makes sure the recorder is one of them.
fn wait_until_ready(
    bus: &Bus,
    sup: &mut Supervisor,
    stop: &StopSignal,
    reports: &bus::Subscriber<bus::RecorderReport>,
    need: &PerStream<usize>,
    recorder: bool,
) -> Result<()> {
    let recorder_pid = sup
        .pids()
        .into_iter()
        .find(|(n, _)| n == bus::Process::Monitor.name())
        .map(|(_, p)| p)
        .unwrap_or(0);
    let mut announced = false;
    let probes = bus.reader_probes()?;
    let started = Instant::now();
    loop {
        let have = probes.readers();
        while let Some(r) = reports.try_recv() {
            announced |= bus::report::announced_by(&r) == Some(recorder_pid);
        }
        let mut missing: Vec<String> = need
            .iter()
            .filter(|(s, need)| have[*s] < **need)
            .map(|(s, need)| format!("{} has {} of {need} readers", s.topic(), have[s]))
            .collect();
        if recorder && !announced {
            missing.push("the recorder has not announced itself".into());
        }
        if missing.is_empty() {
            return Ok(());
        }
        match sup.watch(stop, Some(Duration::from_millis(20))) {
            Ending::Exited { name, status } => {
                bail!("the {name} {} while starting", describe(&status))
            }
            Ending::Stopped => bail!("stopped by signal while starting"),
            Ending::TimedOut => {}
        }
        if started.elapsed() > READY_TIMEOUT {
            bail!(
                "the processes did not start in time: {}",
                missing.join(", ")
            );
        }
    }
}

/// Prints the recorder's summary in millimetres and microseconds; returns it.
fn print_summary(path: &std::path::Path, wall: Duration) -> Result<serde_json::Value> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("the monitor left no summary at {}", path.display()))?;
    let s: serde_json::Value = serde_json::from_str(&text)?;
    println!(
        "cablearm: run {} done in {:.1} s",
        s["run"].as_str().unwrap_or("?"),
        wall.as_secs_f64()
    );
    println!(
        "  {:<22} {:>8} {:>6} {:>10} {:>10} {:>10}",
        "stream", "samples", "gaps", "p50 µs", "p99 µs", "max µs"
    );
    if let Some(streams) = s["streams"].as_object() {
        for (topic, v) in streams {
            // A stream with no delivery to time (only history samples, sent before the
            // recorder attached) has no latency: a dash, not a number.
            let us = |k: &str| {
                v["latency_us"][k]
                    .as_f64()
                    .map_or_else(|| "-".to_string(), |x| format!("{x:.1}"))
            };
            println!(
                "  {:<22} {:>8} {:>6} {:>10} {:>10} {:>10}",
                topic,
                v["received"].as_u64().unwrap_or(0),
                v["gaps"].as_u64().unwrap_or(0),
                us("p50"),
                us("p99"),
                us("max")
            );
        }
    }
    if let Some(e) = s["tip_error_max_m"].as_f64() {
        println!(
            "  tip tracking, reconstructed from the measured cables, against the plan: max {:.4} mm, RMS {:.4} mm",
            e * 1e3,
            s["tip_error_rms_m"].as_f64().unwrap_or(f64::NAN) * 1e3
        );
    }
    if let Some(c) = s["clearance_min_m"].as_f64() {
        println!("  least body clearance (reconstructed) {:.3} mm", c * 1e3);
    }
    println!("  faults: {}", s["faults"]);
    let stop = &s["protective_stop"];
    if let (Some(t), Some(reason)) = (stop["t_s"].as_f64(), stop["reason"].as_str()) {
        let rest = stop["to_rest_s"].as_f64().map_or_else(String::new, |r| {
            format!("; at rest {:.0} ms later", r * 1e3)
        });
        println!("  protective stop at {t:.3} s: {reason}{rest}");
    }
    if let Some(m) = s["mcap"].as_str() {
        println!("  recording: {m}");
    }
    Ok(s)
}
