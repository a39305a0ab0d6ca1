//! `cablearm topic`: the tools attach to a real run as observers (woken after the control path,
//! never holding it up), and what they print is what the run recorded.

mod common;

use std::collections::HashMap;
use std::io::{BufRead, BufReader, Read};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use bus::{Decoded, Stream};
use common::{cablearm, ended, json, refused, signal};
use serde_json::Value;

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cablearm-topic-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn tool(args: &[String], stdout: Stdio) -> Child {
    Command::new(env!("CARGO_BIN_EXE_cablearm"))
        .args(args)
        .stdout(stdout)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// The first line a tool writes on standard error (its "attached to run" line); the rest of
/// its standard error is read by the thread returned.
fn attached(child: &mut Child) -> (String, std::thread::JoinHandle<String>) {
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut first = String::new();
    err.read_line(&mut first).unwrap();
    let rest = std::thread::spawn(move || {
        let mut s = String::new();
        err.read_to_string(&mut s).unwrap();
        s
    });
    (first, rest)
}

/// Every recorded sample of `stream`, by seq.
fn recorded(bytes: &[u8], stream: Stream) -> HashMap<u64, Decoded> {
    mcap::MessageStream::new(bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == stream.topic())
        .map(|m| {
            let d = Decoded::decode(stream, &m.data).unwrap();
            (d.seq(), d)
        })
        .collect()
}

#[test]
fn topic_tools_observe_a_live_run_and_print_what_it_records() {
    let dir = temp_dir("live");
    let scenario = dir.join("short.toml");
    std::fs::write(&scenario, common::short_live()).unwrap();
    let record = dir.join("run.mcap");
    let run = format!("topic-{}", std::process::id());
    let with_run = |args: &[&str]| {
        let mut all: Vec<String> = args.iter().map(|a| a.to_string()).collect();
        all.extend(["--run".into(), run.clone(), "--wait".into()]);
        all
    };
    // Started before the run exists: each waits for it, and so may subscribe before the
    // control path does (and before the recorder: it sees samples the recording does not).
    let hz_args = with_run(&[
        "topic",
        "hz",
        "/arm/cable_state",
        "--json",
        "--window",
        "200",
    ]);
    let mut hz = tool(&hz_args, Stdio::piped());
    let frozen_args = with_run(&["topic", "echo", "cable_command"]);
    let mut frozen = tool(&frozen_args, Stdio::null());
    let mut launch = common::launch_live(&run, &scenario, &record);
    let hz_out = hz.stdout.take().unwrap();
    let hz_lines = std::thread::spawn(move || {
        BufReader::new(hz_out)
            .lines()
            .map(|l| l.unwrap())
            .collect::<Vec<_>>()
    });
    let (first, frozen_rest) = attached(&mut frozen);
    assert!(first.contains(&format!("attached to run {run}")), "{first}");
    // Held off the processors for the rest of the run: its buffer fills, nobody waits for it.
    signal(&frozen, nix::sys::signal::Signal::SIGSTOP);

    // Who is on each stream, while the run is live: every tool is an observer, after the
    // control path, whichever subscribed first.
    let t0 = Instant::now();
    let listed = loop {
        let out = cablearm(&["topic", "list", "--run", &run, "--json"]);
        if out.status.success() {
            let v = json(&out);
            let state = &v["runs"][0]["streams"][2];
            let observers = state["observers"].to_string();
            // The launcher's probes of each stream are gone once the planner publishes.
            let target = &v["runs"][0]["streams"][0]["publishers"];
            if state["control"] == serde_json::json!(["decoupler"])
                && observers.contains("topic-hz")
                && *target == serde_json::json!(["planner"])
            {
                break v;
            }
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "never listed the readers"
        );
        assert!(
            launch.try_wait().unwrap().is_none(),
            "the launch ended first"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    // Started once the planner publishes, so that every sample it prints is recorded too.
    let echo_args = with_run(&["topic", "echo", "joint_estimate", "--count", "50", "--json"]);
    let mut echo = tool(&echo_args, Stdio::piped());
    let echo_out = echo.stdout.take().unwrap();
    let echo_lines = std::thread::spawn(move || {
        BufReader::new(echo_out)
            .lines()
            .map(|l| l.unwrap())
            .collect::<Vec<_>>()
    });
    let streams = listed["runs"][0]["streams"].as_array().unwrap();
    assert_eq!(streams.len(), Stream::COUNT);
    let by_topic = |t: &str| streams.iter().find(|s| s["topic"] == t).unwrap();
    let target = by_topic("/arm/joint_target");
    assert_eq!(target["schema"], "cablearm/msg/JointTarget");
    assert_eq!(target["publishers"], serde_json::json!(["planner"]));
    assert_eq!(target["control"], serde_json::json!(["decoupler"]));
    let command = by_topic("/arm/cable_command");
    assert_eq!(command["control"], serde_json::json!(["driver-sim"]));
    assert!(
        command["observers"].to_string().contains("topic-echo"),
        "{command}"
    );
    for s in streams {
        assert!(!s["control"].to_string().contains("topic-"), "{s}");
    }
    // The same as the bus's own wake order.
    let bus = bus::Bus::open(&run, "topic-test").unwrap();
    let order = bus.wake_order(Stream::CableState).unwrap();
    assert_eq!(order[0], "decoupler", "{order:?}");
    drop(bus);

    let status = ended(&mut launch, "the launch");
    let mut launch_err = String::new();
    launch
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut launch_err)
        .unwrap();
    assert!(status.success(), "{launch_err}");
    let bytes = std::fs::read(&record).unwrap();

    // Nothing was lost in the run, the frozen reader notwithstanding.
    let v = json(&cablearm(&["analyze", "--json", record.to_str().unwrap()]));
    for s in v["streams"].as_array().unwrap() {
        assert_eq!(s["gaps"]["from_seq"], 0, "{}", s["topic"]);
        assert_eq!(s["gaps"]["recorder"], 0, "{}", s["topic"]);
    }
    // The frozen one, let go, sees the run has ended and says what it lost.
    signal(&frozen, nix::sys::signal::Signal::SIGCONT);
    assert!(ended(&mut frozen, "the frozen echo").success());
    let rest = frozen_rest.join().unwrap();
    let taken: usize = rest
        .split_once(": ")
        .and_then(|(_, r)| r.split_once(" sample"))
        .and_then(|(n, _)| n.parse().ok())
        .unwrap_or_else(|| panic!("{rest}"));
    assert!(rest.ends_with("lost; the run ended\n"), "{rest}");
    // Held off for the run, it kept only what its buffer holds of the run's commands.
    let commands = recorded(&std::fs::read(&record).unwrap(), Stream::CableCommand).len();
    assert!(taken <= bus::MAX_BUFFER + 1 && taken < commands, "{rest}");

    // echo: 50 estimates, each exactly the recorded one of its seq, with units.
    assert!(ended(&mut echo, "echo").success());
    let lines = echo_lines.join().unwrap();
    assert_eq!(lines.len(), 50);
    let estimates = recorded(&bytes, Stream::JointEstimate);
    for line in &lines {
        let e: Value = serde_json::from_str(line).unwrap();
        assert_eq!(e["topic"], "/arm/joint_estimate");
        assert_eq!(e["units"]["q"], "rad");
        let seq = e["seq"].as_u64().unwrap();
        let Decoded::JointEstimate(r) = estimates[&seq] else {
            unreachable!()
        };
        assert_eq!(e["stamp_ns"], r.stamp_ns);
        assert_eq!(e["publish_time"]["nanosec"], r.publish_time.nanosec);
        let q: Vec<f64> = serde_json::from_value(e["q"].clone()).unwrap();
        assert_eq!(q, r.q, "seq {seq}");
        let tip: Vec<f64> = serde_json::from_value(e["tip"].clone()).unwrap();
        assert_eq!(tip, r.tip, "seq {seq}");
        assert_eq!(e["clearance"].as_f64().unwrap(), r.clearance, "seq {seq}");
    }

    // hz: each report's rate and periods are those of the recorded publish times of the
    // samples its window held.
    assert!(ended(&mut hz, "hz").success());
    let reports: Vec<Value> = hz_lines
        .join()
        .unwrap()
        .iter()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let states = recorded(&bytes, Stream::CableState);
    let mut checked = 0;
    for r in &reports {
        assert_eq!(r["gaps"], 0, "{r}");
        let (Some(seqs), Some(rate)) = (r["seqs"].as_array(), r["rate_hz"].as_f64()) else {
            continue;
        };
        let (a, b) = (seqs[0].as_u64().unwrap(), seqs[1].as_u64().unwrap());
        assert_eq!(r["window"].as_u64().unwrap(), b - a + 1, "{r}");
        if !(a..=b).all(|s| states.contains_key(&s)) {
            continue;
        }
        let t: Vec<i64> = (a..=b)
            .map(|s| states[&s].publish_time().as_nanos())
            .collect();
        let periods: Vec<f64> = t.windows(2).map(|w| (w[1] - w[0]) as f64 * 1e-6).collect();
        let want = periods.len() as f64 / ((t[t.len() - 1] - t[0]) as f64 * 1e-9);
        assert!((rate - want).abs() < 1e-9 * want, "{rate} against {want}");
        let min = periods.iter().copied().fold(f64::INFINITY, f64::min);
        let max = periods.iter().copied().fold(0.0, f64::max);
        assert!(
            (r["period_ms"]["min"].as_f64().unwrap() - min).abs() < 1e-9,
            "{r}"
        );
        assert!(
            (r["period_ms"]["max"].as_f64().unwrap() - max).abs() < 1e-9,
            "{r}"
        );
        checked += 1;
    }
    assert!(checked >= 1, "no report with a window: {reports:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_topic_input_is_refused_with_exit_code_2() {
    refused(
        &["topic", "echo", "/arm/nothing"],
        &["no stream \"/arm/nothing\"", "/arm/cable_state"],
    );
    refused(
        &["topic", "hz", "cable_state", "--window", "1"],
        &["--window"],
    );
    refused(
        &["topic", "echo", "cable_state", "--duration", "0"],
        &["--duration"],
    );
    refused(
        &["topic", "echo", "cable_state", "--once", "--count", "3"],
        &["--count"],
    );
    refused(
        &["topic", "list", "--run", "never-started-run"],
        &["run \"never-started-run\" is not active"],
    );
    refused(
        &[
            "topic",
            "echo",
            "joint_estimate",
            "--run",
            "never-started-run",
        ],
        &["run \"never-started-run\" is not active"],
    );
}
