//! The live pipeline in real time, against the floor of bare iceoryx2, and the launcher's
//! reaction to a killed child.
//!
//! `cargo bench --bench pipeline [-- floor realtime reaction]` (all three by default) prints
//! Markdown tables for BENCHMARKS.md:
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
//!
//!
//! The sequence is floor, then `CABLEARM_BENCH_ROUNDS` (default 3) times real time and floor
//! again. Each round's ratios are against the floors just before and after it (pooled), and the
//! table gives every round and the median: our two decoupler hops (target to command, state to
//! estimate) against the relay's two, and the median over streams and monitors of our monitors'
//! per-stream p50 (p99) against the floor's readers.

#[path = "../common/mod.rs"]
mod common;
mod floor;
mod ping;
mod ratio;
mod reaction;
mod realtime;
mod recording;
mod stats;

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
    if let Ok(role) = std::env::var("CABLEARM_PING_ROLE") {
        let prefix = std::env::var("CABLEARM_PING_PREFIX").expect("prefix");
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
    remove_floor_leftovers();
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
    std::env::var("CABLEARM_BENCH_SCENARIO")
        .ok()
        .map(|path| {
            let text = std::fs::read_to_string(path).expect("scenario");
            scenario::Scenario::from_toml_str(&text).expect("scenario")
        })
        .unwrap_or_default()
        .config
        .control
        .lead_ms
}

fn temp_dir(tag: &str) -> PathBuf {
    common::scratch_dir("bench", tag)
}
