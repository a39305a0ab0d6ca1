//! The bridge between two hosts, as two hosts: two Linux network namespaces joined by a veth
//! pair, each with a mount namespace of its own that has a private tmpfs on `/dev/shm` and
//! `/tmp`, so no shared memory and no run registry crosses between them. The control set runs
//! on host A (`launch --bridge-listen`, or its processes one by one), a recording monitor or
//! the operator's player on host B. Needs root (CI is): creating the namespaces fails the test,
//! saying why, rather than skipping it.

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

/// `SCHED_FIFO`, as `/proc` shows a thread's policy.
const SCHED_FIFO: u32 = 1;

/// Each thread of process `pid`: its name and its (policy, real-time priority).
fn thread_policies(pid: u32) -> Vec<(String, (u32, u32))> {
    let mut out = Vec::new();
    for task in std::fs::read_dir(format!("/proc/{pid}/task")).unwrap() {
        let stat = std::fs::read_to_string(task.unwrap().path().join("stat")).unwrap();
        let (head, rest) = stat.rsplit_once(')').unwrap();
        let name = head.split_once('(').map_or("", |(_, n)| n).to_string();
        // After the name: state is field 3, rt_priority 40 and policy 41.
        let f: Vec<&str> = rest.split_whitespace().collect();
        out.push((name, (f[38].parse().unwrap(), f[37].parse().unwrap())));
    }
    out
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

/// Host B's recording monitor, connected to host A's bridge, waiting for its run, with
/// `extra` flags.
fn remote_monitor(hosts: &Hosts, dir: &Path, extra: &[&str]) -> Reaped {
    let (record, summary) = (dir.join("remote.mcap"), dir.join("remote-summary.json"));
    Reaped(
        hosts
            .remote_monitor(&record, &summary)
            .args(extra)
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
    // Host B's monitor under SCHED_FIFO: its mirror's threads, Zenoh's among them, take it.
    let remote = remote_monitor(&hosts, &dir, &["--realtime", "50"]);
    let local = launch(&hosts, &dir, &sc);
    // Once the mission goes, every thread of the bridge, Zenoh's among them, is under
    // SCHED_FIFO one below the recorder (80 - 21 in the default `[realtime]`).
    let bridge_threads = {
        let record = dir.join("remote.mcap");
        let start = Instant::now();
        while std::fs::metadata(&record).map_or(0, |m| m.len()) < 100_000 {
            assert!(
                start.elapsed() < Duration::from_secs(60),
                "host B recorded nothing"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        let pid = *common::children_named(local.id(), "bridge")
            .first()
            .expect("the launch has no bridge");
        (thread_policies(pid), thread_policies(remote.id()))
    };
    let (bridge_threads, remote_threads) = bridge_threads;
    let mirror: Vec<_> = remote_threads
        .iter()
        .filter(|(name, _)| {
            [
                "app-",
                "net-",
                "acc-",
                "tx-",
                "rx-",
                "bridge-in",
                "mirror-clock",
            ]
            .iter()
            .any(|p| name.starts_with(p))
        })
        .collect();
    assert!(mirror.len() > 3, "{remote_threads:?}");
    assert!(
        mirror.iter().all(|(_, p)| *p == (SCHED_FIFO, 50)),
        "host B's monitor's threads (name, (policy, priority)): {remote_threads:?}"
    );
    assert!(bridge_threads.len() > 3, "{bridge_threads:?}");
    assert!(
        bridge_threads.iter().all(|(_, p)| *p == (SCHED_FIFO, 59)),
        "the bridge's threads (name, (policy, priority)): {bridge_threads:?}"
    );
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
    let remote = remote_monitor(&hosts, &dir, &[]);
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

/// `cablearm args` on host `ns`, its standard error to `dir/<name>.err` and its standard
/// output to `dir/<name>.out`.
fn on_host(hosts: &Hosts, ns: &str, dir: &Path, name: &str, args: &[&str]) -> Reaped {
    let file = |ext: &str| std::fs::File::create(dir.join(format!("{name}.{ext}"))).unwrap();
    Reaped(
        hosts
            .cablearm(ns, args)
            .stdout(file("out"))
            .stderr(file("err"))
            .spawn()
            .unwrap(),
    )
}

/// Stops `child` with SIGINT and waits for it.
fn stop(mut child: Reaped, who: &str) {
    common::signal(&child, nix::sys::signal::Signal::SIGINT);
    common::ended(&mut child.0, who);
}

/// The samples of `topic` in a recording, decoded, in file order.
fn decoded<T: bus::Sample>(path: &Path, topic: &str) -> Vec<T> {
    messages(path)
        .iter()
        .filter(|(t, _)| t == topic)
        .map(|(_, p)| bus::decode(p).unwrap())
        .collect()
}

#[test]
fn targets_from_another_host_drive_the_arm_and_pass_its_guard() {
    use bus::{command_mode, fault, CableCommand, JointTarget, Process, ProcessState, Status};
    let _one = HOSTS.lock().unwrap_or_else(|p| p.into_inner());
    let hosts = Hosts::new(4);
    let dir = test_dir("command");
    // The operator's plan, played on host B: the targets of a real-time run of the short arc
    // (a lockstep run's would come faster than the arm moves).
    let plan = dir.join("plan.mcap");
    let mut planning = common::launch_live(
        &format!("plan{}", std::process::id()),
        &scenario(&dir, 3),
        &plan,
    );
    let planned_ok = common::ended(&mut planning, "the plan's run");
    assert!(planned_ok.success(), "the plan's run failed");
    let planned: Vec<JointTarget> = decoded(&plan, "/arm/joint_target");
    let bend = |t: &JointTarget| t.q.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let peak = planned.iter().map(bend).fold(0.0, f64::max);
    // Host A's arm allows half the plan's largest bend: the plan goes beyond it halfway.
    let limit_deg = peak.to_degrees() / 2.0;
    let arm = dir.join("arm.toml");
    std::fs::write(
        &arm,
        common::short_live().replace(
            "[limits]\n",
            &format!("[limits]\nmax_angle_deg = {limit_deg}\n"),
        ) + &format!("[robot]\njoint_limit_deg = {limit_deg}\n"),
    )
    .unwrap();
    let run = format!("cmd{}", std::process::id());
    let arm_s = arm.to_str().unwrap();
    let record = dir.join("arm.mcap");
    let a = &hosts.a;
    let drives = on_host(
        &hosts,
        a,
        &dir,
        "a-drives",
        &["driver-sim", "--run", &run, "--scenario", arm_s],
    );
    let decoupler = on_host(
        &hosts,
        a,
        &dir,
        "a-decoupler",
        &["decoupler", "--run", &run, "--scenario", arm_s],
    );
    let recorder = on_host(
        &hosts,
        a,
        &dir,
        "a-recorder",
        &[
            "monitor",
            "--run",
            &run,
            "--wait",
            "--headless",
            "--record",
            record.to_str().unwrap(),
        ],
    );
    // The arm host takes joint targets in once its recorder hears the drives.
    let start = Instant::now();
    while std::fs::metadata(&record).map_or(0, |m| m.len()) < 200_000 {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "host A recorded nothing"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let listen = hosts.endpoint().replace(&hosts.addr_a, "0.0.0.0");
    let a_bridge = on_host(
        &hosts,
        a,
        &dir,
        "a-bridge",
        &[
            "bridge",
            "--run",
            &run,
            "--listen",
            &listen,
            "--in",
            "joint_target",
            "--out",
            "none",
            "--json",
        ],
    );
    // Host B: the player makes the run there and waits for the bridge, which subscribes only
    // once host A does.
    let b = &hosts.b;
    let player = on_host(
        &hosts,
        b,
        &dir,
        "b-player",
        &[
            "play",
            plan.to_str().unwrap(),
            "--run",
            &run,
            "--topics",
            "joint_target",
            "--wait-for-readers",
            "1",
            "--json",
        ],
    );
    let endpoint = hosts.endpoint();
    let b_bridge = on_host(
        &hosts,
        b,
        &dir,
        "b-bridge",
        &[
            "bridge",
            "--run",
            &run,
            "--wait",
            "--connect",
            &endpoint,
            "--out",
            "joint_target",
            "--wait-for-remote",
            "--json",
        ],
    );
    let mut player = player;
    let played = common::ended(&mut player.0, "host B's player");
    assert!(
        played.success(),
        "{}",
        std::fs::read_to_string(dir.join("b-player.err")).unwrap()
    );
    // The last targets' way to host A's bus, then each side stops, the recorder last.
    std::thread::sleep(Duration::from_secs(1));
    stop(b_bridge, "host B's bridge");
    stop(a_bridge, "host A's bridge");
    stop(decoupler, "host A's decoupler");
    stop(drives, "host A's drives");
    stop(recorder, "host A's recorder");

    // Every target of the plan reached host A's bus, in order, as planned.
    let arrived: Vec<JointTarget> = decoded(&record, "/arm/joint_target");
    assert_eq!(arrived.len(), planned.len(), "targets planned and arrived");
    for (k, (p, a)) in planned.iter().zip(&arrived).enumerate() {
        assert!(
            p.q == a.q && p.stamp_ns == a.stamp_ns,
            "target {k} changed on the way"
        );
    }
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("a-bridge.out")).unwrap()).unwrap();
    assert_eq!(summary["received"], planned.len(), "{summary}");
    assert_eq!(summary["rejected"], 0, "{summary}");
    // The first beyond host A's limit, well into the plan.
    let limit = limit_deg.to_radians();
    let first_bad = arrived.iter().position(|t| bend(t) > limit).unwrap();
    assert!(
        first_bad > 100,
        "the plan is beyond the limit from target {first_bad}"
    );
    // Each target before it became one tracking command, and nothing after it did: host A's
    // decoupler held the arm, naming the fault.
    let mut commands: Vec<CableCommand> = decoded(&record, "/arm/cable_command");
    commands.sort_by_key(|c| c.seq);
    let tracked: Vec<u64> = commands
        .iter()
        .filter(|c| c.mode == command_mode::TRACK)
        .map(|c| c.target_seq)
        .collect();
    let good: Vec<u64> = arrived[..first_bad].iter().map(|t| t.seq).collect();
    assert_eq!(
        tracked, good,
        "the targets within the limit and the tracking commands"
    );
    let held = commands
        .iter()
        .position(|c| c.mode == command_mode::HOLD)
        .unwrap();
    assert!(
        commands[held..]
            .iter()
            .all(|c| (c.mode, c.fault) == (command_mode::HOLD, fault::TARGET_BEYOND_LIMIT)),
        "a command after the stop is not a hold for the target beyond the limit"
    );
    let statuses: Vec<Status> = decoded(&record, "/arm/status");
    let stop = statuses
        .iter()
        .find(|s| {
            s.process == Process::Decoupler.code() && s.state == ProcessState::ProtectiveStop.code()
        })
        .expect("host A's decoupler reported no protective stop");
    assert_eq!(
        (stop.fault, stop.stamp_ns),
        (fault::TARGET_BEYOND_LIMIT, arrived[first_bad].stamp_ns),
        "the stop names the first target beyond the limit"
    );
}

#[test]
fn a_viewer_on_another_host_draws_the_arm_from_its_estimates() {
    use bus::{Decoded, Stream};
    use std::io::BufReader;
    use std::os::fd::AsRawFd;
    let _one = HOSTS.lock().unwrap_or_else(|p| p.into_inner());
    let hosts = Hosts::new(5);
    let dir = test_dir("view");
    let sc = scenario(&dir, 3);
    let endpoint = hosts.endpoint();
    let mut viewer = Reaped(
        hosts
            .cablearm(
                &hosts.b,
                &["view", "--connect", &endpoint, "--wait", "--port", "0"],
            )
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let local = launch(&hosts, &dir, &sc);
    let mut err = BufReader::new(viewer.0.stderr.take().unwrap());
    let wanted = ["/view/frames", "/arm/joint_estimate"];
    // The client runs on host B: its thread joins host B's network namespace.
    let (info, got) = std::thread::scope(|s| {
        s.spawn(|| {
            let ns = std::fs::File::open(format!("/run/netns/{}", hosts.b)).unwrap();
            // SAFETY: a valid namespace descriptor; only this thread changes namespace.
            let rc = unsafe { libc::setns(ns.as_raw_fd(), libc::CLONE_NEWNET) };
            assert_eq!(rc, 0, "cannot join host B's network namespace");
            let mut ws = common::ws::connect(&mut err);
            let (info, channels) = common::ws::adverts(&mut ws, &wanted);
            common::ws::subscribe(&mut ws, &wanted, &channels);
            let mut got: Vec<Vec<Vec<u8>>> = vec![Vec::new(); wanted.len()];
            // Everything until the viewer ends with the run and closes the connection.
            loop {
                match ws.read() {
                    Ok(tungstenite::Message::Binary(b))
                        if b.first() == Some(&1) && b.len() >= 13 =>
                    {
                        let sub = u32::from_le_bytes(b[1..5].try_into().unwrap()) as usize;
                        got[sub].push(b[13..].to_vec());
                    }
                    Ok(tungstenite::Message::Close(_)) | Err(_) => break,
                    Ok(_) => {}
                }
            }
            (info, got)
        })
        .join()
        .unwrap()
    });
    let local = wait_for(local, Duration::from_secs(120), "the launch on host A");
    assert!(
        local.status.success(),
        "launch: {}",
        String::from_utf8_lossy(&local.stderr)
    );
    assert!(common::ended(&mut viewer.0, "host B's viewer").success());
    let run = format!("br{}", std::process::id());
    assert!(info["name"].as_str().unwrap().contains(&run), "{info}");

    // Host A's recorded estimates, by publish time.
    let estimates: HashMap<i64, (Vec<u8>, [f64; 20])> = messages(&dir.join("local.mcap"))
        .into_iter()
        .filter(|(t, _)| t == Stream::JointEstimate.topic())
        .map(|(_, p)| {
            let Decoded::JointEstimate(e) = Decoded::decode(Stream::JointEstimate, &p).unwrap()
            else {
                unreachable!()
            };
            (e.publish_time.as_nanos(), (p, e.q))
        })
        .collect();
    // Each frame host B drew is forward kinematics of one of host A's estimates. (The bridge
    // starts before the recorder: host B also has the estimates of the first milliseconds,
    // which host A's recording does not.)
    let first = *estimates.keys().min().unwrap();
    let robot = kinematics::RobotParams::default();
    let mut drawn = 0;
    for data in &got[0] {
        let (ns, t) = common::ws::tip(data);
        if ns < first {
            continue;
        }
        let (_, q) = estimates
            .get(&ns)
            .unwrap_or_else(|| panic!("a frame of an estimate host A did not record ({ns})"));
        let want = kinematics::fk::tip(&robot, &kinematics::Angles::from_column_slice(q));
        let off = (0..3)
            .map(|i| (t[i] - want.origin[i]).abs())
            .fold(0.0, f64::max);
        assert!(off < 1e-9, "tip frame {off} m off FK of its estimate");
        drawn += 1;
    }
    assert!(drawn >= 10, "{drawn} frames of {}", got[0].len());
    // The raw estimates host B served are host A's recorded bytes.
    let mut same = 0;
    for data in &got[1] {
        let d = Decoded::decode(Stream::JointEstimate, data).unwrap();
        let at = d.publish_time().as_nanos();
        if at < first {
            continue;
        }
        assert_eq!(&estimates[&at].0, data, "an estimate changed on the way");
        same += 1;
    }
    assert!(
        same * 2 > estimates.len(),
        "{same} raw estimates of host A's {}",
        estimates.len()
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
    // A launch publishes every stream itself: it takes none in.
    let dir = test_dir("refused");
    let taking = dir.join("in.toml");
    std::fs::write(
        &taking,
        "[bridge]\nlisten = [\"tcp/127.0.0.1:0\"]\nin = \"joint_target\"\n",
    )
    .unwrap();
    common::refused(
        &[
            "launch",
            "--lockstep",
            "--scenario",
            taking.to_str().unwrap(),
        ],
        &["[bridge] in: /arm/joint_target is published by this launch's planner"],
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
