//! Replay: how fast a recording's targets run the control path again in lockstep
//! (`cablearm launch --lockstep --replay`), against the planned mission in the same sitting, and
//! how closely `cablearm play` keeps a real-time recording's timing.
//!
//! `cargo bench --bench replay [-- lockstep play]` (both by default) prints Markdown for
//! BENCHMARKS.md, with the machine and the load average before each run.
//!
//! - `lockstep`: `CABLEARM_BENCH_ROUNDS` (default 3) pairs, alternated: the default mission in
//!   lockstep (the baseline: the planner planning and sending), then its recording replayed in
//!   lockstep. Steps per second of wall time (80,001 steps), and whether the replay's cable
//!   commands are the original's byte for byte (the wall-clock publish time aside).
//! - `play`: a 10 s real-time recording, then `cablearm play` of it into a fresh run at rates 1
//!   and 4, `CABLEARM_BENCH_ROUNDS` times each: how late each sample went out against its due
//!   time (the recorded publish time, over the rate, from the first), p50 / p99 / max.

mod common;
use common::{load_average, machine};

use std::path::Path;
use std::process::Command;
use std::time::Instant;

const CABLEARM: &str = env!("CARGO_BIN_EXE_cablearm");

fn cablearm(args: &[&str]) -> std::process::Output {
    let out = Command::new(CABLEARM)
        .args(args)
        .output()
        .expect("cablearm runs");
    assert!(
        out.status.success(),
        "cablearm {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// The cable commands' payloads in file order, the wall-clock publish time zeroed.
fn commands(file: &Path) -> Vec<Vec<u8>> {
    let bytes = std::fs::read(file).expect("the recording");
    mcap::MessageStream::new(&bytes)
        .expect("an MCAP file")
        .map(|m| m.expect("a message"))
        .filter(|m| m.channel.topic == bus::Stream::CableCommand.topic())
        .map(|m| {
            let mut d = m.data.to_vec();
            d[4 + 16..4 + 24].fill(0);
            d
        })
        .collect()
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn lockstep(dir: &Path, rounds: usize) {
    println!("### Lockstep replay against the planned mission\n");
    println!("| round | load avg | planned: s | planned: steps/s | replayed: s | replayed: steps/s | commands identical |");
    println!("|---|---|---:|---:|---:|---:|---|");
    let (mut planned, mut replayed) = (Vec::new(), Vec::new());
    for r in 1..=rounds {
        let load = load_average();
        let a = dir.join(format!("planned-{r}.mcap"));
        let t = Instant::now();
        cablearm(&["launch", "--lockstep", "--record", a.to_str().unwrap()]);
        let ta = t.elapsed().as_secs_f64();
        let b = dir.join(format!("replayed-{r}.mcap"));
        let t = Instant::now();
        cablearm(&[
            "launch",
            "--lockstep",
            "--replay",
            a.to_str().unwrap(),
            "--record",
            b.to_str().unwrap(),
        ]);
        let tb = t.elapsed().as_secs_f64();
        let (ca, cb) = (commands(&a), commands(&b));
        let steps = ca.len() as f64;
        println!(
            "| {r} | {load} | {ta:.2} | {:.0} | {tb:.2} | {:.0} | {} ({} commands) |",
            steps / ta,
            steps / tb,
            if ca == cb { "yes" } else { "**no**" },
            ca.len()
        );
        planned.push(steps / ta);
        replayed.push(steps / tb);
        let _ = std::fs::remove_file(&a);
        let _ = std::fs::remove_file(&b);
    }
    println!(
        "\nMedian steps/s: planned {:.0}, replayed {:.0} (ratio {:.2}).\n",
        median(&mut planned),
        median(&mut replayed),
        median(&mut replayed.clone()) / median(&mut planned.clone())
    );
}

fn play(dir: &Path, rounds: usize) {
    println!("### `cablearm play` against the recorded timing\n");
    let scenario = dir.join("ten.toml");
    std::fs::write(
        &scenario,
        "[[mission.segments]]\nkind = \"arc\"\nvia_mm = [1999.726, 14.808, 14.808]\nto_mm = [1998.904, 29.606, 29.606]\nduration_s = 10\n",
    )
    .unwrap();
    let rec = dir.join("realtime.mcap");
    println!(
        "Recording: a real-time launch of a 10 s mission (load avg {}).\n",
        load_average()
    );
    cablearm(&[
        "launch",
        "--scenario",
        scenario.to_str().unwrap(),
        "--record",
        rec.to_str().unwrap(),
    ]);
    println!(
        "| rate | round | load avg | samples | wall s | late p50 µs | late p99 µs | late max µs |"
    );
    println!("|---:|---|---|---:|---:|---:|---:|---:|");
    for rate in ["1", "4"] {
        for r in 1..=rounds {
            let load = load_average();
            let out = cablearm(&["play", rec.to_str().unwrap(), "--rate", rate, "--json"]);
            let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("a summary");
            let l = &v["lateness_us"];
            println!(
                "| {rate} | {r} | {load} | {} | {:.2} | {:.1} | {:.1} | {:.1} |",
                v["published"],
                v["elapsed_s"].as_f64().unwrap_or(0.0),
                l["p50"].as_f64().unwrap_or(f64::NAN),
                l["p99"].as_f64().unwrap_or(f64::NAN),
                l["max"].as_f64().unwrap_or(f64::NAN)
            );
        }
    }
    println!();
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let all = args.is_empty();
    let rounds = common::rounds("CABLEARM_BENCH_ROUNDS", 3);
    let dir = common::scratch_dir("bench", "replay");
    println!(
        "Machine: {}; `cargo bench --bench replay`; load average {} at the start.\n",
        machine(),
        load_average()
    );
    if all || args.iter().any(|a| a == "lockstep") {
        lockstep(&dir, rounds);
    }
    if all || args.iter().any(|a| a == "play") {
        play(&dir, rounds);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
