//! `cablearm play`: a recording published back onto a real run's bus, read there by real
//! readers (the recorder, `topic echo`), driven through its control lines.

mod common;

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use bus::{Decoded, Stream};
use common::{cablearm, ended, record_short, refused, signal};
use serde_json::Value;

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cablearm-play-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn spawn(args: &[&str], stdin: Stdio, stdout: Stdio) -> Child {
    Command::new(env!("CARGO_BIN_EXE_cablearm"))
        .args(args)
        .stdin(stdin)
        .stdout(stdout)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// A stream's payloads in file order, the sample's wall-clock publish time zeroed.
fn payloads(file: &Path, stream: Stream) -> Vec<Vec<u8>> {
    let bytes = std::fs::read(file).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == stream.topic())
        .map(|m| {
            let mut data = m.data.to_vec();
            data[4 + 16..4 + 24].fill(0);
            data
        })
        .collect()
}

/// The player's summary (`--json`) of a play that succeeded.
fn summary(out: &std::process::Output) -> Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn a_played_recording_is_recorded_again_as_it_was() {
    let dir = temp_dir("again");
    let original = record_short(&dir, "play");
    let run = format!("play-{}", std::process::id());
    let again = dir.join("again.mcap");
    let mut recorder = spawn(
        &[
            "monitor",
            "--run",
            &run,
            "--wait",
            "--headless",
            "--record",
            again.to_str().unwrap(),
        ],
        Stdio::null(),
        Stdio::null(),
    );
    let out = cablearm(&[
        "play",
        original.to_str().unwrap(),
        "--run",
        &run,
        "--topics",
        "joint_target,/arm/cable_state",
        "--wait-for-readers",
        "1",
        // The lockstep recording took 0.1-0.3 s for its 2 s: played over a few seconds, so the
        // recorder, an observer at the normal priority, keeps up.
        "--rate",
        "0.1",
        "--json",
    ]);
    let summary = summary(&out);
    assert_eq!(summary["ended"], "end");
    assert_eq!(summary["by_topic"]["/arm/joint_target"], 2001);
    assert_eq!(summary["by_topic"]["/arm/cable_state"], 2001);
    assert!(summary["by_topic"].get("/arm/cable_command").is_none());
    signal(&recorder, nix::sys::signal::Signal::SIGINT);
    assert!(ended(&mut recorder, "the recorder").success());
    for s in [Stream::JointTarget, Stream::CableState] {
        let (a, b) = (payloads(&original, s), payloads(&again, s));
        assert_eq!(a.len(), 2001, "{s}");
        assert_eq!(a.len(), b.len(), "{s}");
        if let Some(k) = (0..a.len()).find(|&k| a[k] != b[k]) {
            let at = (0..a[k].len()).find(|&i| a[k][i] != b[k][i]).unwrap();
            panic!("{s}: sample {k} differs from byte {at}: not the sample recorded");
        }
    }
    assert!(payloads(&again, Stream::CableCommand).is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_paused_player_steps_seeks_and_quits_on_its_control_lines() {
    let dir = temp_dir("control");
    let original = record_short(&dir, "control");
    let run = format!("ctl-{}", std::process::id());
    let mut echo = spawn(
        &[
            "topic",
            "echo",
            "joint_target",
            "--run",
            &run,
            "--wait",
            "--json",
        ],
        Stdio::null(),
        Stdio::piped(),
    );
    let mut echoed = BufReader::new(echo.stdout.take().unwrap()).lines();
    let mut player = spawn(
        &[
            "play",
            original.to_str().unwrap(),
            "--run",
            &run,
            "--topics",
            "joint_target",
            "--start-paused",
            "--wait-for-readers",
            "1",
            "--json",
        ],
        Stdio::piped(),
        Stdio::piped(),
    );
    let mut control = player.stdin.take().unwrap();
    let mut say = |line: &str| writeln!(control, "{line}").unwrap();
    let mut next_stamp = || {
        let line = echoed.next().expect("an echoed target").unwrap();
        let v: Value = serde_json::from_str(&line).unwrap();
        v["stamp_ns"].as_u64().unwrap()
    };
    // Paused: nothing goes out until a step, then exactly the burst asked for.
    say("step 3");
    let stamps: Vec<u64> = (0..3).map(|_| next_stamp()).collect();
    assert_eq!(stamps, [0, 1_000_000, 2_000_000]);
    // A seek, then one step: the first target logged at or after that offset.
    let (first_log, targets) = {
        let bytes = std::fs::read(&original).unwrap();
        let all: Vec<_> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap())
            .collect();
        let first = all.iter().map(|m| m.log_time).min().unwrap();
        let targets: Vec<(u64, u64)> = all
            .iter()
            .filter(|m| m.channel.topic == Stream::JointTarget.topic())
            .map(|m| {
                (
                    m.log_time,
                    Decoded::decode(Stream::JointTarget, &m.data)
                        .unwrap()
                        .stamp_ns(),
                )
            })
            .collect();
        (first, targets)
    };
    let span = targets.last().unwrap().0 - first_log;
    let at = span / 2;
    let want = targets
        .iter()
        .filter(|t| t.0 >= first_log + at)
        .min_by_key(|t| t.0)
        .unwrap()
        .1;
    say(&format!("seek {}", at as f64 * 1e-9));
    say("step");
    assert_eq!(next_stamp(), want, "the target after seeking to {at} ns");
    say("quit");
    drop(control);
    let out = player.wait_with_output().unwrap();
    let summary = summary(&out);
    assert_eq!(summary["ended"], "quit");
    assert_eq!(summary["published"], 4);
    assert!(ended(&mut echo, "the echo").success());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn what_cannot_be_played_is_refused_with_exit_code_2() {
    let dir = temp_dir("refused");
    let not_mcap = dir.join("not.mcap");
    std::fs::write(&not_mcap, "hello").unwrap();
    refused(
        &["play", not_mcap.to_str().unwrap()],
        &["not.mcap", "not an MCAP file"],
    );
    refused(
        &["play", "/nonexistent/run.mcap"],
        &["/nonexistent/run.mcap"],
    );
    let original = record_short(&dir, "refused");
    let file = original.to_str().unwrap();
    refused(
        &["play", file, "--topics", "/arm/nothing"],
        &["no stream \"/arm/nothing\""],
    );
    refused(&["play", file, "--rate", "0"], &["--rate"]);
    refused(
        &["play", file, "--start-offset", "3600"],
        &["no sample", "from 3600 s on"],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Into a live run, the player refuses the streams its own processes publish.
#[test]
fn a_live_run_s_own_streams_are_never_played_into() {
    let dir = temp_dir("collide");
    let original = record_short(&dir, "collide");
    let scenario = dir.join("long.toml");
    // Long enough to be live while the player is refused.
    std::fs::write(
        &scenario,
        common::SHORT.replace("duration_s = 2", "duration_s = 30"),
    )
    .unwrap();
    let run = format!("live-{}", std::process::id());
    let mut launch = spawn(
        &[
            "launch",
            "--run",
            &run,
            "--scenario",
            scenario.to_str().unwrap(),
            "--record",
            dir.join("live.mcap").to_str().unwrap(),
        ],
        Stdio::null(),
        Stdio::null(),
    );
    let t0 = Instant::now();
    loop {
        let v: Value = serde_json::from_slice(&cablearm(&["topic", "list", "--json"]).stdout)
            .unwrap_or(Value::Null);
        let publishes = v["runs"].as_array().into_iter().flatten().any(|r| {
            r["run"] == run.as_str()
                && r["streams"][0]["publishers"] == serde_json::json!(["planner"])
        });
        if publishes {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the run never started"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    refused(
        &[
            "play",
            original.to_str().unwrap(),
            "--run",
            &run,
            "--topics",
            "joint_target",
        ],
        &["already publishes /arm/joint_target (planner)"],
    );
    signal(&launch, nix::sys::signal::Signal::SIGINT);
    let _ = ended(&mut launch, "the launch");
    std::fs::remove_dir_all(&dir).unwrap();
}
