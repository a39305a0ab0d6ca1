//! The live pipeline in real time, against the floor of bare iceoryx2, and the launcher's
//! reaction to a killed child.
//!
//! `cargo bench --bench pipeline [-- floor realtime reaction viewer bridge]` (the first three by
//! default) prints Markdown tables for BENCHMARKS.md:
//!
//! - `floor`: bare iceoryx2 in the pipeline's own shape, with the bus's service settings
//!   (publish-subscribe plus a paired event, history 1, safe overflow, 128-sample reader
//!   buffers) and its waits: this process sends a ping at the control rate as the planner
//!   sends targets (`ping/0`); a relay process, as the decoupler, forwards it at once
//!   (`ping/1`); a drive process, as the drives, is not woken by it but steps on the same
//!   phase-locked clock (`driver_sim::clock`) and sends `ping/2` at each step; the relay
//!   forwards that too (`ping/3`). Once alone and once with four extra reader processes of
//!   every stream, as the real-time run has four monitors; they are woken after the relay and
//!   the drive, as the bus wakes observers after the control path. A relay's hop is its forward's
//!   stamp minus the stamp of what it forwards (publish to publish, as the decoupler's hop is
//!   taken from the recording); a reader's is its receive time minus the stamp.
//! - `realtime`: `cablearm launch` with recording, the whole mission at 1 kHz, and three extra
//!   monitors attached for the whole run. Gaps per stream and per monitor; per-hop latency
//!   (publish to a monitor's receive) per stream and monitor; the stages (a target's publish to
//!   its cable command's, and so on) and the planner's tick jitter, from the recording.
//! - `reaction`: `kill -9` of each process of a real-time run in turn; the time until the
//!   launcher has stopped and reaped a surviving child, and until it has exited.
//! - `viewer` (only when named): `CABLEARM_BENCH_ROUNDS` pairs of real-time runs without and
//!   with `cablearm view` and a client subscribed to all it serves: the decoupler's hops of
//!   each, the viewer's CPU per second and what it served a second (see [`viewer`]).
//! - `bridge` (only when named; root, for two network namespaces): bare Zenoh against the
//!   bridge over the same veth, the bridge's CPU, its effect on the control path, and higher
//!   rates (see [`bridge`]).
//!
//!
//! The sequence is floor, then `CABLEARM_BENCH_ROUNDS` (default 3) times real time and floor
//! again. Each round's ratios are against the floors just before and after it (pooled), and the
//! table gives every round and the median: our two decoupler hops (target to command, state to
//! estimate) against the relay's two, and the median over streams and readers of each reader's
//! p50 (p99) on each stream, the recorder among them, against the same median over the floor's
//! four readers.
//!
//! The floor's processes are scheduled as the ones in their places: when the scenario asks for
//! real time, the origin at the planner's `SCHED_FIFO` priority, the relay at the decoupler's,
//! the drive at the drives', the first reader as the recorder's reader (at normal priority,
//! raised to the recorder's `SCHED_FIFO` priority while late), and the other three as the
//! extra monitors are: at normal priority, or with `CABLEARM_BENCH_OBSERVERS=realtime` at the
//! recorder's priority too (`cablearm monitor --realtime`).
//!
//! Each floor and each round also list what every process cost the processors, from the
//! kernel's scheduler statistics (`/proc/PID/task/*/schedstat`): runs a second, µs on a CPU and
//! µs waiting for one per run (a run is about a wake-up). A last table sets the decoupler, the
//! recorder and the monitors against the floor's processes in their places.
//!
//! Each floor and each round starts once the 1-minute load average is below 0.5, the
//! previous one's processes gone from it, waiting at most `CABLEARM_BENCH_SETTLE_S` (default
//! 120) s; not under an added load.
//!
//! Beside every ratio stand the floor's own figure, the load average and the CPU the rest of
//! the machine used meanwhile (`/proc/stat` less this benchmark's processes). A round is left
//! out of the medians, and shown in brackets, when a floor around it has a p99 tail more than
//! twice the quietest floor of the run, when other work used more than 0.3 cores beside it, or
//! when the run ended in a protective stop (shown with its reason; the bench goes on).
//! `CABLEARM_BENCH_LOAD=N` runs everything beside N busy processes
//! (`python3 -c 'while 1: pass'`), the load of `cargo bench --bench load`; their CPU is not
//! counted as other work.

mod bridge;
#[path = "../common/mod.rs"]
mod common;
mod cpu;
mod floor;
mod ping;
mod quiet;
mod ratio;
mod reaction;
mod realtime;
mod recording;
mod stats;
mod viewer;

use common::machine;

use std::path::PathBuf;
use std::time::Duration;

const CABLEARM: &str = env!("CARGO_BIN_EXE_cablearm");
/// Streams of the pipeline in the order they follow each other: target, command, state,
/// estimate.
const HOPS: usize = 4;
/// Extra monitors attached to the real-time run (besides its recorder).
const MONITORS: usize = 3;
/// Pings per floor measurement (at 1 kHz: 20 s); `CABLEARM_BENCH_PINGS` overrides it.
const PINGS: u64 = 20_000;

fn pings() -> u64 {
    common::env_or("CABLEARM_BENCH_PINGS", PINGS)
}
/// Real-time runs, each followed by a floor; `CABLEARM_BENCH_ROUNDS` overrides it.
const ROUNDS: usize = 3;

fn rounds() -> usize {
    common::rounds("CABLEARM_BENCH_ROUNDS", ROUNDS)
}
const PERIOD: Duration = Duration::from_millis(1);
/// The ping's size: that of a joint target.
const PING_WORDS: usize = size_of::<bus::JointTarget>() / 8;

fn main() {
    if let Ok(role) = std::env::var("CABLEARM_ZENOH_ROLE") {
        bridge::role(&role);
        return;
    }
    if let Ok(role) = std::env::var("CABLEARM_PING_ROLE") {
        let prefix = std::env::var("CABLEARM_PING_PREFIX").expect("prefix");
        if let Some(p) = std::env::var("CABLEARM_PING_FIFO")
            .ok()
            .and_then(|p| p.parse().ok())
        {
            ::realtime::enter(&format!("ping {role}"), p, true);
        }
        // As the decoupler and the drives do in a run of the same scenario: the floor is
        // measured with the processors' idle states as the run has them.
        if std::env::var_os("CABLEARM_PING_AWAKE").is_some() {
            ::realtime::hold_cpu_latency(0).expect("hold the processors awake");
        }
        match role.as_str() {
            "relay" => ping::relay(&prefix),
            "drive" => ping::drive(&prefix),
            _ => ping::watcher(&prefix),
        }
        return;
    }
    let asked: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let wants = |what: &str| asked.is_empty() || asked.iter().any(|a| a == what);
    println!("# Pipeline benchmark, {}", machine());
    let load = Load::start();
    println!("\n{}; {}", scheduling(), load);
    // The shape alone, and with as many extra readers as the real-time run has monitors.
    let floors_of = |when: &str| {
        [0, MONITORS + 1]
            .into_iter()
            .map(|w| floor::floor(when, w))
            .collect::<Vec<_>>()
    };
    let mut floors = Vec::new();
    if wants("floor") {
        floors.push(floors_of("before round 1"));
    }
    if wants("realtime") {
        let mut ours = Vec::new();
        for round in 1..=rounds() {
            ours.push(realtime::realtime(round));
            if wants("floor") {
                floors.push(floors_of(&format!("after round {round}")));
            }
        }
        if wants("floor") {
            ratio::ratio(&ours, &floors);
        }
    }
    if wants("reaction") {
        reaction::reaction();
    }
    // Only when asked for by name: it adds 6 runs of the whole mission.
    if asked.iter().any(|a| a == "bridge") {
        bridge::bridge();
    }
    if asked.iter().any(|a| a == "viewer") {
        viewer::viewer();
    }
    drop(load);
    remove_floor_leftovers();
}

/// The busy processes the whole benchmark runs beside: `CABLEARM_BENCH_LOAD` (default 0)
/// CPU-bound processes at normal priority, the load of `cargo bench --bench load`'s `busy`.
struct Load(Vec<std::process::Child>);

impl Load {
    fn start() -> Load {
        let n: usize = common::env_or("CABLEARM_BENCH_LOAD", 0);
        let load: Vec<_> = (0..n).map(|_| common::busy_process()).collect();
        let _ = quiet::ADDED_LOAD.set(load.iter().map(std::process::Child::id).collect());
        Load(load)
    }
}

impl std::fmt::Display for Load {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0.len() {
            0 => write!(f, "no load added"),
            n => write!(
                f,
                "under load: {n} × `python3 -c 'while 1: pass'` throughout"
            ),
        }
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// How the run and the floor are scheduled, as the scenario's `[realtime]` asks.
fn scheduling() -> String {
    let idle = match cpus_awake() {
        true => {
            "; idle states off for both (the control path and the floor's relay and drive \
                 hold /dev/cpu_dma_latency at 0 µs)"
        }
        false => "; idle states on",
    };
    let observers = match observer_priority() {
        Some(p) => format!("; the extra monitors and the floor's readers 2-4 at SCHED_FIFO {p}"),
        None => "; the extra monitors and the floor's readers 2-4 at normal priority".into(),
    };
    let recorder = match recorder_when_late() {
        true => " (the recorder and reader 1 raised only while late)",
        false => " (the recorder and reader 1 throughout)",
    };
    match priority(scenario::RealtimeRole::Drives) {
        Some(p) => format!(
            "real time asked (SCHED_FIFO from {p}), the floor's processes at the priorities of \
             the ones in their places{recorder}{observers}{idle}"
        ),
        None => "real time off, the floor at normal priority".into(),
    }
}

/// The `SCHED_FIFO` priority the run gives `role`, if the scenario asks for real time: the
/// floor's process in its place asks for the same.
fn priority(role: scenario::RealtimeRole) -> Option<i32> {
    let rt = &bench_scenario().config.realtime;
    rt.enabled.then(|| rt.priority_of(role))
}

/// The `SCHED_FIFO` priority of the extra monitors and of the floor's readers in their place:
/// none (normal priority), unless `CABLEARM_BENCH_OBSERVERS=realtime` puts them at the
/// recorder's when the scenario asks for real time (`cablearm monitor --realtime`).
fn observer_priority() -> Option<i32> {
    match std::env::var("CABLEARM_BENCH_OBSERVERS").as_deref() {
        Ok("realtime") => priority(scenario::RealtimeRole::Recorder),
        _ => None,
    }
}

/// Whether the scenario's recorder takes real time only while late (and the floor's reader 1
/// in its place).
fn recorder_when_late() -> bool {
    bench_scenario().config.realtime.recorder_when_late
}

/// Whether the scenario's control path keeps the processors out of their idle states.
fn cpus_awake() -> bool {
    let rt = &bench_scenario().config.realtime;
    rt.enabled && rt.cpus_awake
}

/// Removes the one file each floor leaves in `/dev/shm` (iceoryx2's node counter of its
/// prefix, which it never removes), once every process of the floors has ended: only this
/// benchmark's, by its process id in the prefix.
fn remove_floor_leftovers() {
    let ours = format!("pingbench_{}_", std::process::id());
    let Ok(entries) = std::fs::read_dir("/dev/shm") else {
        return;
    };
    for e in entries.flatten() {
        if e.file_name().to_string_lossy().starts_with(&ours) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// The scenario's `[control] lead_ms`: how long before its tick a command comes.
fn lead_ms() -> f64 {
    bench_scenario().config.control.lead_ms
}

/// The scenario of the run: `CABLEARM_BENCH_SCENARIO`, else the built-in one.
fn bench_scenario() -> scenario::Scenario {
    std::env::var("CABLEARM_BENCH_SCENARIO")
        .ok()
        .map(|path| {
            let text = std::fs::read_to_string(path).expect("scenario");
            scenario::Scenario::from_toml_str(&text).expect("scenario")
        })
        .unwrap_or_default()
}

fn temp_dir(tag: &str) -> PathBuf {
    common::scratch_dir("bench", tag)
}
