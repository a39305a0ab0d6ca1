//! The bridge between two hosts, as two hosts: two Linux network namespaces joined by a veth
//! pair, each process started in a mount namespace of its own with a private tmpfs on
//! `/dev/shm` and `/tmp`, so no shared memory and no run registry crosses between them. The
//! control set runs on host A (`launch --bridge-listen`), a recording monitor on host B
//! (`monitor --connect`). Needs root (CI is): creating the namespaces fails the test, saying
//! why, rather than skipping it.

mod common;

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use common::hosts::Hosts;
use common::Reaped;
use serde_json::Value;

/// One pair of hosts at a time: each run is a real-time launch.
static HOSTS: Mutex<()> = Mutex::new(());

/// A scenario of `seconds` of the short arc, its limits wide enough that a stall of a shared
/// host does not end it in a protective stop.
fn scenario(dir: &Path, seconds: u32) -> PathBuf {
    let text = common::short_live().replace("duration_s = 2", &format!("duration_s = {seconds}"));
    let path = dir.join("mission.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// A directory of this test's own, outside `/tmp` (which each host has to itself).
fn test_dir(tag: &str) -> PathBuf {
    let d =
        Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("bridge-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Every message of a recording: (topic, payload), in file order.
fn messages(path: &Path) -> Vec<(String, Vec<u8>)> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.channel.topic.clone(), m.data.into_owned())
        })
        .collect()
}

/// A Status payload's process and state codes (after the 4-byte CDR header, the 24-byte
/// sample header).
fn status_codes(payload: &[u8]) -> (u32, u32) {
    let word = |at: usize| u32::from_le_bytes(payload[at..at + 4].try_into().unwrap());
    (word(28), word(32))
}

/// Waits for `child` to end within `limit` (killed when it does not); its output, read as it
/// comes so a full pipe never holds it up.
fn wait_for(mut child: Reaped, limit: Duration, what: &str) -> Output {
    use std::io::Read;
    let drain = |pipe: Option<Box<dyn Read + Send>>| {
        std::thread::spawn(move || {
            let mut bytes = Vec::new();
            if let Some(mut p) = pipe {
                let _ = p.read_to_end(&mut bytes);
            }
            bytes
        })
    };
    let out = drain(
        child
            .0
            .stdout
            .take()
            .map(|p| Box::new(p) as Box<dyn Read + Send>),
    );
    let err = drain(
        child
            .0
            .stderr
            .take()
            .map(|p| Box::new(p) as Box<dyn Read + Send>),
    );
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.0.try_wait().unwrap() {
            break s;
        }
        assert!(
            start.elapsed() < limit,
            "{what} did not end within {limit:?}"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    Output {
        status,
        stdout: out.join().unwrap(),
        stderr: err.join().unwrap(),
    }
}

/// Host B's recording monitor, connected to host A's bridge, waiting for its run.
fn remote_monitor(hosts: &Hosts, dir: &Path) -> Reaped {
    let (record, summary) = (dir.join("remote.mcap"), dir.join("remote-summary.json"));
    Reaped(
        hosts
            .remote_monitor(&record, &summary)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    )
}

/// Host A's real-time launch with a bridge that waits for host B to subscribe.
fn launch(hosts: &Hosts, dir: &Path, scenario: &Path) -> Reaped {
    let endpoint = hosts.endpoint().replace(&hosts.addr_a, "0.0.0.0");
    let record = dir.join("local.mcap");
    let run = format!("br{}", std::process::id());
    let args = [
        "launch",
        "--run",
        &run,
        "--scenario",
        scenario.to_str().unwrap(),
        "--record",
        record.to_str().unwrap(),
        "--bridge-listen",
        &endpoint,
        "--bridge-wait-for-remote",
    ];
    Reaped(
        hosts
            .cablearm(&hosts.a, &args)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    )
}

fn json_lines(out: &Output) -> Vec<Value> {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

/// The recorder's counts of a recording, by topic: (received, gaps).
fn recorded_counts(path: &Path) -> BTreeMap<String, (u64, u64)> {
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut counts = BTreeMap::new();
    for index in &summary.metadata_indexes {
        if index.name != "recording" {
            continue;
        }
        let meta = mcap::read::metadata(&bytes, index).unwrap();
        for (k, v) in &meta.metadata {
            if let Some(topic) = k.strip_suffix(".received") {
                counts.entry(topic.to_string()).or_insert((0, 0)).0 = v.parse().unwrap();
            }
            if let Some(topic) = k.strip_suffix(".gaps") {
                counts.entry(topic.to_string()).or_insert((0, 0)).1 = v.parse().unwrap();
            }
        }
    }
    counts
}

#[test]
fn a_remote_host_records_every_sample_of_a_run_with_the_same_payloads() {
    let _one = HOSTS.lock().unwrap_or_else(|p| p.into_inner());
    let hosts = Hosts::new(1);
    let dir = test_dir("healthy");
    let sc = scenario(&dir, 3);
    let remote = remote_monitor(&hosts, &dir);
    let local = launch(&hosts, &dir, &sc);
    let local = wait_for(local, Duration::from_secs(120), "the launch on host A");
    assert!(
        local.status.success(),
        "launch: {}",
        String::from_utf8_lossy(&local.stderr)
    );
    // The run's end reaches host B through the bridge: its monitor ends by itself.
    let remote = wait_for(remote, Duration::from_secs(30), "the monitor on host B");
    assert!(
        remote.status.success(),
        "remote monitor: {}",
        String::from_utf8_lossy(&remote.stderr)
    );
    let summary: Value =
        serde_json::from_slice(&std::fs::read(dir.join("remote-summary.json")).unwrap()).unwrap();
    assert_eq!(summary["ended"], "run_ended", "{summary}");
    let link = &summary["link"];
    assert_eq!(link["source_ended"], true, "{link}");
    assert_eq!(link["outages"], 0, "{link}");
    assert_eq!(link["rejected"], 0, "{link}");
    assert!(link["clock_offset_us"].is_number(), "{link}");
    for (topic, s) in summary["streams"].as_object().unwrap() {
        assert_eq!(
            s["gaps"], 0,
            "{topic} lost samples over a healthy link: {s}"
        );
    }

    // Every sample recorded on host A is in host B's recording, byte for byte, but the
    // bridge's own last status (sent after it stopped sending).
    let local = messages(&dir.join("local.mcap"));
    let remote = messages(&dir.join("remote.mcap"));
    let mut have: HashMap<(String, Vec<u8>), usize> = HashMap::new();
    for m in remote {
        *have.entry(m).or_default() += 1;
    }
    let bridge = bus::Process::Bridge.code();
    let stopped = bus::ProcessState::Stopped.code();
    let mut missing = Vec::new();
    let mut by_topic: BTreeMap<String, usize> = BTreeMap::new();
    for m in local {
        *by_topic.entry(m.0.clone()).or_default() += 1;
        match have.get_mut(&m) {
            Some(n) if *n > 0 => *n -= 1,
            _ if m.0 == "/arm/status" && status_codes(&m.1) == (bridge, stopped) => {}
            _ => missing.push((m.0.clone(), status_codes(&m.1))),
        }
    }
    assert!(
        missing.is_empty(),
        "{} samples of host A are not on host B: {:?}",
        missing.len(),
        &missing[..missing.len().min(10)]
    );
    // 3 s at 1 kHz, and the estimates before the mission starts.
    assert!(by_topic["/arm/joint_estimate"] > 2_900, "{by_topic:?}");
    assert_eq!(by_topic.len(), bus::Stream::COUNT, "{by_topic:?}");
}

#[test]
fn a_cut_link_costs_the_run_s_host_no_sample_and_the_far_side_recovers() {
    let _one = HOSTS.lock().unwrap_or_else(|p| p.into_inner());
    let hosts = Hosts::new(2);
    let dir = test_dir("cut");
    let sc = scenario(&dir, 12);
    let remote = remote_monitor(&hosts, &dir);
    let local = launch(&hosts, &dir, &sc);
    // Cut once host B has heard the run for a while, for 2 s.
    let record = dir.join("remote.mcap");
    let start = Instant::now();
    while std::fs::metadata(&record).map_or(0, |m| m.len()) < 2_000_000 {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "host B recorded nothing"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    hosts.link(false);
    std::thread::sleep(Duration::from_secs(2));
    hosts.link(true);
    let local = wait_for(local, Duration::from_secs(120), "the launch on host A");
    assert!(
        local.status.success(),
        "launch: {}",
        String::from_utf8_lossy(&local.stderr)
    );
    let remote = wait_for(remote, Duration::from_secs(60), "the monitor on host B");

    // Host A lost nothing: its recorder counted no gap on any stream.
    let counts = recorded_counts(&dir.join("local.mcap"));
    assert_eq!(counts.len(), bus::Stream::COUNT, "{counts:?}");
    for (topic, (received, gaps)) in &counts {
        assert_eq!(
            *gaps, 0,
            "{topic}: host A lost samples when the link was cut"
        );
        if topic == "/arm/joint_estimate" {
            assert!(*received > 11_000, "{topic}: {received}");
        }
    }

    // Host B said the link was down while it was, and up again after, with more samples.
    let lines = json_lines(&remote);
    let links: Vec<&Value> = lines
        .iter()
        .filter(|l| l["kind"] == "stats")
        .map(|l| &l["link"])
        .collect();
    let down = links
        .iter()
        .position(|l| l["up"] == false && l["outages"] == 1)
        .unwrap_or_else(|| panic!("no stats line says the link is down: {links:?}"));
    let received_down = links[down]["received"].as_u64().unwrap();
    let up = links[down..]
        .iter()
        .position(|l| l["up"] == true && l["received"].as_u64().unwrap() > received_down)
        .unwrap_or_else(|| panic!("the link never came back: {:?}", &links[down..]));
    assert!(down > 0 && up > 0, "{links:?}");
    let summary = lines.last().unwrap();
    assert_eq!(summary["kind"], "summary", "{summary}");
    assert_eq!(summary["ended"], "run_ended", "{summary}");
    let longest = summary["link"]["longest_outage_s"].as_f64().unwrap();
    assert!(longest >= 1.0, "the outage lasted {longest} s: {summary}");
    // What came after the outage is the run's later part: host B's last estimate is at the
    // end of the mission.
    let last_stamp = messages(&record)
        .iter()
        .filter(|(t, _)| t == "/arm/joint_estimate")
        .map(|(_, p)| u64::from_le_bytes(p[12..20].try_into().unwrap()))
        .max()
        .unwrap();
    assert!(
        last_stamp as f64 * 1e-9 > 11.0,
        "host B's last estimate is at {} s of a 12 s mission",
        last_stamp as f64 * 1e-9
    );
}

#[test]
fn a_bridge_that_cannot_be_made_is_refused_naming_why() {
    // Bad endpoints and stream lists are refused before anything is opened.
    common::refused(
        &["bridge", "--run", "r1", "--listen", "udp/127.0.0.1:7447"],
        &["udp/127.0.0.1:7447", "only tcp/HOST:PORT"],
    );
    common::refused(
        &["bridge", "--run", "r1", "--connect", "tcp/127.0.0.1"],
        &["tcp/127.0.0.1", "no port"],
    );
    common::refused(&["bridge", "--run", "r1"], &["no endpoint", "--listen"]);
    common::refused(
        &[
            "bridge",
            "--listen",
            "tcp/127.0.0.1:0",
            "--out",
            "status,bogus",
        ],
        &["\"bogus\" is not a stream", "joint_estimate"],
    );
    common::refused(
        &[
            "bridge",
            "--listen",
            "tcp/127.0.0.1:0",
            "--out",
            "status",
            "--in",
            "status",
        ],
        &["/arm/status cannot go both out and in"],
    );
    common::refused(
        &["launch", "--bridge-listen", "tcp/nowhere"],
        &["[bridge]", "tcp/nowhere"],
    );
    // A run that is not there, and a remote run that does not answer.
    common::refused(
        &[
            "bridge",
            "--run",
            "no-such-run",
            "--listen",
            "tcp/127.0.0.1:0",
        ],
        &["no-such-run", "not active"],
    );
    common::refused(
        &["monitor", "--connect", "tcp/127.0.0.1:9", "--headless"],
        &["no cablearm run answered", "tcp/127.0.0.1:9"],
    );
}
