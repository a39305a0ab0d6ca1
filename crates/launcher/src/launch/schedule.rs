//! What the process set runs under: the real-time priorities and the hold on the processors'
//! idle states, read back from `/proc`.

use super::prepare::Prepared;
use crate::Supervisor;
use realtime::CPU_LATENCY_FILE as CPU_LATENCY;
use std::time::Duration;

/// How long after the planner starts the launcher waits for every process to run under the
/// real-time priority it asked for before it says which do not.
pub(super) const SCHEDULING_SETTLES: Duration = Duration::from_secs(5);

/// The processes that keep the processors out of their idle states in a real-time run.
const KEEP_AWAKE: [bus::Process; 3] = [
    bus::Process::DriverSim,
    bus::Process::Decoupler,
    bus::Process::Planner,
];

/// Whether every child runs under a real-time policy already, and, with `cpus_awake`, every
/// process of the control path holds the processors awake.
pub(super) fn all_realtime(sup: &Supervisor, run: &Prepared) -> bool {
    let when_late = run.recorder_priority.1;
    sup.pids().iter().all(|(name, pid)| {
        granted_to(name, *pid, when_late).is_some()
            && (!run.cpus_awake || !keeps_awake(name) || holds_cpu_latency(*pid))
    })
}

/// What process `name` (`pid`) was granted: `Some(Some(priority))` its `SCHED_FIFO`
/// priority; `Some(None)`, with `recorder_when_late`, the recorder at the normal priority
/// while it keeps up, which holds its memory locked only where it may be raised
/// (`realtime::probe`); `None`: nothing.
fn granted_to(name: &str, pid: u32, recorder_when_late: bool) -> Option<Option<u32>> {
    let late_recorder = recorder_when_late && name == bus::Process::Monitor.name();
    match fifo_priority(pid) {
        Some(p) => Some(Some(p)),
        None if late_recorder && locked_memory(pid) => Some(None),
        None => None,
    }
}

/// Whether process `pid` has memory locked (`VmLck` in `/proc/<pid>/status`).
fn locked_memory(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/status")).is_ok_and(|s| {
        s.lines()
            .find_map(|l| l.strip_prefix("VmLck:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
            .is_some_and(|kb| kb > 0)
    })
}

fn keeps_awake(name: &str) -> bool {
    KEEP_AWAKE.iter().any(|p| p.name() == name)
}

/// What the process set runs under, in one line: the real-time priority each process was
/// granted (read back from `/proc`), or that it runs at the normal priority and why; then which
/// processes hold the processors awake.
pub(super) fn scheduling_line(sup: &Supervisor, run: &Prepared) -> String {
    let line = priorities(
        sup,
        run.realtime.then_some(run.recorder_priority),
        run.no_realtime,
    );
    if !run.cpus_awake {
        return line;
    }
    let (mut holding, mut not) = (Vec::new(), Vec::new());
    for (name, pid) in sup.pids() {
        if keeps_awake(&name) {
            match holds_cpu_latency(pid) {
                true => holding.push(name),
                false => not.push(name),
            }
        }
    }
    match (holding.is_empty(), not.is_empty()) {
        (_, true) => format!(
            "{line}; idle states off ({} hold {CPU_LATENCY} at 0 µs)",
            holding.join(", ")
        ),
        (true, false) => {
            format!("{line}; idle states on ({CPU_LATENCY} not held, see the warnings above)")
        }
        (false, false) => format!(
            "{line}; idle states off ({} hold {CPU_LATENCY} at 0 µs; not {})",
            holding.join(", "),
            not.join(", ")
        ),
    }
}

/// Whether process `pid` has the wake-up latency file open (its hold on the idle states).
fn holds_cpu_latency(pid: u32) -> bool {
    let Ok(fds) = std::fs::read_dir(format!("/proc/{pid}/fd")) else {
        return false;
    };
    fds.flatten().any(|fd| {
        std::fs::read_link(fd.path()).is_ok_and(|target| target.as_os_str() == CPU_LATENCY)
    })
}

/// The priorities part of [`scheduling_line`]; `recorder`: the recorder's priority and whether
/// it takes it only while late, if real time was asked for.
fn priorities(sup: &Supervisor, recorder: Option<(i32, bool)>, refused_by_flag: bool) -> String {
    let Some((recorder, when_late)) = recorder else {
        return format!(
            "  scheduling: normal ({})",
            if refused_by_flag {
                "--no-realtime"
            } else {
                "[realtime] enabled = false"
            }
        );
    };
    let mut granted = Vec::new();
    let mut normal = Vec::new();
    for (name, pid) in sup.pids() {
        let is_recorder = name == bus::Process::Monitor.name();
        let shown = if is_recorder {
            "recorder".into()
        } else {
            name.clone()
        };
        match granted_to(&name, pid, when_late) {
            // Raised now or not, the recorder takes real time only while late.
            Some(_) if is_recorder && when_late => {
                granted.push(format!("{shown} {recorder} when late"))
            }
            Some(Some(p)) => granted.push(format!("{shown} {p}")),
            _ => normal.push(shown),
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
