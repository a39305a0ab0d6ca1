//! The live pipeline, run as the real processes by `cablearm launch --lockstep`: every stream
//! recorded with no gaps, the recorded cable commands are Eq. 13 of the recorded targets, the
//! estimates close the loop, and two lockstep runs record the same payloads.

mod common;

use bus::{CableCommand, CableState, JointEstimate, JointTarget, Sample, Stream};
use common::{cablearm, children_named, in_closed_chunks, SHORT};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cablearm-pipeline-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs a lockstep launch recording to `dir/run.mcap`; returns the file's bytes.
fn launch(dir: &Path, scenario: Option<&str>) -> Vec<u8> {
    let record = dir.join("run.mcap");
    let mut args = vec![
        "launch".to_string(),
        "--lockstep".into(),
        "--record".into(),
        record.display().to_string(),
    ];
    if let Some(text) = scenario {
        let file = dir.join("scenario.toml");
        std::fs::write(&file, text).unwrap();
        args.push("--scenario".into());
        args.push(file.display().to_string());
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let out = cablearm(&args);
    assert!(
        out.status.success(),
        "launch failed: {}\n{}",
        String::from_utf8_lossy(&out.stderr),
        String::from_utf8_lossy(&out.stdout)
    );
    std::fs::read(&record).expect("the recording exists")
}

/// Payloads by topic, in file order, with the wall-clock publish time zeroed.
fn payloads(bytes: &[u8]) -> BTreeMap<String, Vec<Vec<u8>>> {
    let mut out: BTreeMap<String, Vec<Vec<u8>>> = BTreeMap::new();
    for m in mcap::MessageStream::new(bytes).unwrap() {
        let m = m.unwrap();
        let mut data = m.data.to_vec();
        // Bytes 4.. are the sample; its publish_time (sec, nanosec) follows seq and stamp_ns.
        data[4 + 16..4 + 24].fill(0);
        out.entry(m.channel.topic.clone()).or_default().push(data);
    }
    out
}

fn decode<T: Sample>(data: &[u8]) -> T {
    bus::decode::<T>(data).expect("a payload of the stream's type")
}

#[test]
fn a_lockstep_run_records_every_stream_without_gaps_and_the_maps_hold() {
    let dir = temp_dir("short");
    let bytes = launch(&dir, Some(SHORT));
    let by_topic = payloads(&bytes);
    let ticks = 2001;
    for s in [
        Stream::JointTarget,
        Stream::CableCommand,
        Stream::CableState,
        Stream::JointEstimate,
    ] {
        let msgs = &by_topic[s.topic()];
        assert_eq!(msgs.len(), ticks, "{} messages", s.topic());
    }
    let targets: Vec<JointTarget> = by_topic["/arm/joint_target"]
        .iter()
        .map(|d| decode(d))
        .collect();
    let commands: Vec<CableCommand> = by_topic["/arm/cable_command"]
        .iter()
        .map(|d| decode(d))
        .collect();
    let states: Vec<CableState> = by_topic["/arm/cable_state"]
        .iter()
        .map(|d| decode(d))
        .collect();
    let estimates: Vec<JointEstimate> = by_topic["/arm/joint_estimate"]
        .iter()
        .map(|d| decode(d))
        .collect();
    // No gaps: every stream's seq runs 0, 1, 2, … and each answers the one before it.
    let robot = kinematics::RobotParams::default();
    let dist = |a: &[f64; 3], b: &[f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    let mut worst_correction = 0.0f64;
    for k in 0..ticks {
        assert_eq!(targets[k].seq, k as u64);
        assert_eq!(commands[k].seq, k as u64);
        assert_eq!(commands[k].target_seq, k as u64);
        assert_eq!(states[k].command_seq, k as u64);
        assert_eq!(estimates[k].state_seq, states[k].seq);
        // In lockstep the drives step at each command's own mission time.
        assert_eq!(states[k].stamp_ns, commands[k].stamp_ns, "tick {k}");
        // Nothing reached a drive limit.
        assert_eq!(states[k].faults, 0, "tick {k}");
        // The command is Eq. 13 of the target, its rates the cable Jacobian's of the target's
        // joint rates, and its offset the feedback's correction.
        let q = kinematics::Angles::from_column_slice(&targets[k].q);
        let qd = kinematics::Angles::from_column_slice(&targets[k].qd);
        let (dl, jacobian) = kinematics::cables::joints_to_cables_with_jacobian(&robot, &q);
        let rate = jacobian * qd;
        for c in 0..30 {
            assert_eq!(commands[k].dl[c], dl[c], "tick {k}, ΔL{}", c + 1);
            worst_correction = worst_correction.max(commands[k].offset[c].abs());
            assert!(
                (commands[k].rate[c] - rate[c]).abs() <= 1e-12,
                "tick {k}, ΔL{} rate",
                c + 1
            );
        }
        // The estimate is scored against the target of its own tick.
        let err = dist(&estimates[k].tip, &targets[k].tip_target);
        assert!((estimates[k].tip_error - err).abs() < 1e-12, "tick {k}");
    }
    // The correction is the size of what it corrects: the encoder's micrometre, not more.
    assert!(
        worst_correction > 0.0 && worst_correction < 5e-6,
        "largest correction {worst_correction} m"
    );
    // The measured tip follows the plan all along, to the encoder's resolution at the tip.
    let worst = estimates.iter().map(|e| e.tip_error).fold(0.0, f64::max);
    assert!(worst < 0.1e-3, "largest tip error {} mm", worst * 1e3);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn two_lockstep_runs_record_the_same_payloads() {
    let (a, b) = (temp_dir("det-a"), temp_dir("det-b"));
    // The second one's recorder compresses with zstd, as its scenario asks; the first one's
    // with LZ4, the default. The payloads are the same.
    let zstd = format!("{SHORT}\n[recording]\ncompression = \"zstd\"\n");
    let (fa, fb) = (launch(&a, Some(SHORT)), launch(&b, Some(&zstd)));
    for (file, want) in [(&fa, "lz4"), (&fb, "zstd")] {
        let summary = mcap::Summary::read(file).unwrap().expect("a summary");
        assert!(!summary.chunk_indexes.is_empty());
        for c in &summary.chunk_indexes {
            assert_eq!(c.compression, want);
        }
    }
    let (ra, rb) = (payloads(&fa), payloads(&fb));
    for s in [
        Stream::JointTarget,
        Stream::CableCommand,
        Stream::CableState,
        Stream::JointEstimate,
    ] {
        assert!(
            ra[s.topic()] == rb[s.topic()],
            "{} differs between two lockstep runs",
            s.topic()
        );
    }
    std::fs::remove_dir_all(&a).unwrap();
    std::fs::remove_dir_all(&b).unwrap();
}

/// The digest of a lockstep run of `SHORT` on the four control streams, committed when the
/// recordings last changed on purpose: `stream samples sha256` per line.
const DIGEST_FILE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/data/lockstep_short.sha256"
);

/// One line per control stream: its topic, how many samples it recorded, the SHA-256 of their
/// payloads in file order (the wall-clock publish time zeroed) and that of its schema record
/// (name, encoding and text).
fn digest_lines(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    let hex = |h: Sha256| -> String { h.finalize().iter().map(|b| format!("{b:02x}")).collect() };
    let by_topic = payloads(bytes);
    let summary = mcap::Summary::read(bytes).unwrap().expect("a summary");
    let mut out = String::new();
    for s in [
        Stream::JointTarget,
        Stream::CableCommand,
        Stream::CableState,
        Stream::JointEstimate,
    ] {
        let msgs = by_topic.get(s.topic()).map(Vec::as_slice).unwrap_or(&[]);
        let mut h = Sha256::new();
        for m in msgs {
            h.update(m);
        }
        let mut schema = Sha256::new();
        let channel = summary.channels.values().find(|c| c.topic == s.topic());
        if let Some(sc) = channel.and_then(|c| c.schema.as_ref()) {
            schema.update(sc.name.as_bytes());
            schema.update([0]);
            schema.update(sc.encoding.as_bytes());
            schema.update([0]);
            schema.update(&sc.data);
        }
        out.push_str(&format!(
            "{} {} {} schema {}\n",
            s.topic(),
            msgs.len(),
            hex(h),
            hex(schema)
        ));
    }
    out
}

/// The four control streams of a lockstep run are the committed bytes: a change to how samples
/// are declared, laid out, produced or recorded that alters one payload or schema byte fails
/// here. Set
/// `CABLEARM_BLESS=1` to rewrite the digest after a change to the recordings made on purpose.
#[test]
fn a_lockstep_run_records_the_committed_control_payloads() {
    let dir = temp_dir("digest");
    let got = digest_lines(&launch(&dir, Some(SHORT)));
    if std::env::var_os("CABLEARM_BLESS").is_some() {
        std::fs::create_dir_all(Path::new(DIGEST_FILE).parent().unwrap()).unwrap();
        std::fs::write(DIGEST_FILE, &got).unwrap();
    }
    let want = std::fs::read_to_string(DIGEST_FILE).expect("the committed digest");
    for (g, w) in got.lines().zip(want.lines()) {
        assert_eq!(
            g, w,
            "a control stream's payloads differ from the committed ones"
        );
    }
    assert_eq!(got.lines().count(), want.lines().count());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `launch --replay` runs the decoupler and the drives again on a recording's targets: in
/// lockstep, the new run's control streams are the old one's byte for byte (but for the
/// wall-clock publish time), with the scenario and rate taken from the recording.
#[test]
fn a_replayed_lockstep_run_reproduces_its_cable_commands_byte_for_byte() {
    let dir = temp_dir("replay");
    // Not the built-in scenario or rate: the replay must take both from the recording.
    let text = format!("{SHORT}\n[drives]\nnoise_um = 2\nseed = 5\n");
    let scenario = dir.join("scenario.toml");
    std::fs::write(&scenario, &text).unwrap();
    let first = dir.join("first.mcap");
    let out = cablearm(&[
        "launch",
        "--lockstep",
        "--rate",
        "500",
        "--scenario",
        scenario.to_str().unwrap(),
        "--record",
        first.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let again = dir.join("again.mcap");
    let out = cablearm(&[
        "launch",
        "--lockstep",
        "--replay",
        first.to_str().unwrap(),
        "--record",
        again.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (a, b) = (
        payloads(&std::fs::read(&first).unwrap()),
        payloads(&std::fs::read(&again).unwrap()),
    );
    for s in [
        Stream::JointTarget,
        Stream::CableCommand,
        Stream::CableState,
        Stream::JointEstimate,
    ] {
        let (x, y) = (&a[s.topic()], &b[s.topic()]);
        assert_eq!(x.len(), 1001, "{s}: a 2 s mission at 500 Hz");
        assert_eq!(x.len(), y.len(), "{s}");
        if let Some(k) = (0..x.len()).find(|&k| x[k] != y[k]) {
            panic!("{s}: sample {k} differs");
        }
    }
    // A different scenario makes different commands from the same targets: the comparison
    // above would see a replay that ignored the recorded one.
    let other = dir.join("other.mcap");
    let plain = dir.join("plain.toml");
    let replay_on_plain = || {
        cablearm(&[
            "launch",
            "--lockstep",
            "--replay",
            first.to_str().unwrap(),
            "--scenario",
            plain.to_str().unwrap(),
            "--rate",
            "500",
            "--record",
            other.to_str().unwrap(),
        ])
    };
    let out = replay_on_plain();
    assert_eq!(
        out.status.code(),
        Some(2),
        "the scenario file does not exist"
    );
    std::fs::write(&plain, SHORT).unwrap();
    let out = replay_on_plain();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let c = payloads(&std::fs::read(&other).unwrap());
    assert_eq!(a["/arm/joint_target"], c["/arm/joint_target"]);
    assert_ne!(a["/arm/cable_state"], c["/arm/cable_state"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A file that cannot be replayed is refused before anything starts, naming it.
#[test]
fn a_file_that_cannot_be_replayed_is_refused() {
    let dir = temp_dir("bad-replay");
    let not_mcap = dir.join("not.mcap");
    std::fs::write(&not_mcap, "not a recording").unwrap();
    common::refused(
        &[
            "launch",
            "--lockstep",
            "--replay",
            not_mcap.to_str().unwrap(),
        ],
        &["not.mcap", "not an MCAP file"],
    );
    common::refused(
        &["launch", "--replay", "/nonexistent/run.mcap"],
        &["/nonexistent/run.mcap"],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A real-time `cablearm launch` recording to `record` (stderr piped), once all four of its
/// children run (waited for, bounded only against hanging); with their pids.
fn launch_running(record: &Path) -> (std::process::Child, Vec<u32>) {
    let launch = std::process::Command::new(env!("CARGO_BIN_EXE_cablearm"))
        .args(["launch", "--record", record.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let pid = launch.id();
    let mut all = Vec::new();
    for _ in 0..3000 {
        all = ["planner", "decoupler", "driver-sim", "monitor"]
            .iter()
            .flat_map(|n| children_named(pid, n))
            .collect();
        if all.len() == 4 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    assert_eq!(all.len(), 4, "the set did not start");
    (launch, all)
}

/// Fails naming `what` if any of `pids` is still there.
fn all_gone(pids: &[u32], what: &str) {
    for p in pids {
        assert!(
            !Path::new(&format!("/proc/{p}")).exists(),
            "{what}: process {p} is still there"
        );
    }
}

/// kill -9 of each process in turn: the launcher stops the others, fails naming the one that
/// died and how, leaves no process behind, the recording reads back, and the next launch needs
/// no cleanup.
#[test]
fn a_killed_process_is_named_and_nothing_is_left_behind() {
    for victim in ["planner", "decoupler", "driver-sim", "monitor"] {
        let dir = temp_dir(&format!("kill-{victim}"));
        let record = dir.join("run.mcap");
        let (launch, all) = launch_running(&record);
        let pid = launch.id();
        // And until the recorder has flushed messages to the file (it does once a second).
        let mut before = 0;
        for _ in 0..3000 {
            before = in_closed_chunks(&std::fs::read(&record).unwrap_or_default());
            if before > 0 {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        assert!(before > 0, "{victim}: nothing was recorded");
        let target = children_named(pid, victim)[0];
        nix::sys::signal::kill(
            nix::unistd::Pid::from_raw(target as i32),
            nix::sys::signal::Signal::SIGKILL,
        )
        .unwrap();
        let out = launch.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{victim}: the launcher exited 0");
        assert!(
            stderr.contains(&format!("the {victim} was killed by SIGKILL")),
            "{victim}: {stderr}"
        );
        all_gone(&all, victim);
        // The recording reads back up to its last flush (all of it when the monitor survived).
        let bytes = std::fs::read(&record).unwrap();
        let after = in_closed_chunks(&bytes);
        assert!(
            after >= before,
            "{victim}: {after} messages read back, {before} before the kill"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
    // And the next launch starts without any manual cleanup.
    let dir = temp_dir("after-kills");
    launch(&dir, Some(SHORT));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A planner held off the processor (SIGSTOP) for longer than `limits.stale_ms` (50 ms): the
/// supervisor sees the targets go silent and stops the arm, and the run ends with exit code 3
/// naming the silent stream, the recording closed.
#[test]
fn a_planner_that_goes_silent_stops_the_arm() {
    let dir = temp_dir("silent-planner");
    let record = dir.join("run.mcap");
    let (launch, all) = launch_running(&record);
    let planner = children_named(launch.id(), "planner")[0];
    let pid = nix::unistd::Pid::from_raw(planner as i32);
    // Once it has sent targets (the recording has some), for a third of a second.
    let targets = |bytes: &[u8]| {
        mcap::io::MessageReader::new_with_options(
            bytes,
            mcap::sans_io::LinearReaderOptions::default().with_skip_end_magic(true),
        )
        .map_while(Result::ok)
        .filter(|m| m.channel.topic == Stream::JointTarget.topic())
        .count()
    };
    for _ in 0..6000 {
        if targets(&std::fs::read(&record).unwrap_or_default()) > 0 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGSTOP).unwrap();
    std::thread::sleep(std::time::Duration::from_millis(300));
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGCONT).unwrap();
    let out = launch.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    let last = stderr.trim_end().lines().last().unwrap_or_default();
    assert!(
        last.starts_with("error: protective stop at ") && last.contains("/arm/joint_target silent"),
        "{last}"
    );
    all_gone(&all, "silent planner");
    let bytes = std::fs::read(&record).unwrap();
    assert!(mcap::Summary::read(&bytes).unwrap().is_some(), "not closed");
    // The drives brake at once, though they still held 50 ms of plan sent ahead of its time.
    let by_topic = payloads(&bytes);
    let stop = by_topic[Stream::Status.topic()]
        .iter()
        .map(|d| decode::<bus::Status>(d))
        .find(|s| s.state == bus::ProcessState::ProtectiveStop.code())
        .expect("the stop is recorded");
    let braking = by_topic[Stream::CableState.topic()]
        .iter()
        .map(|d| decode::<CableState>(d))
        .find(|s| s.mode != bus::drive_mode::TRACKING)
        .expect("the drives braked");
    assert!(
        braking.stamp_ns <= stop.stamp_ns + 2_000_000,
        "braking from {} ns, the stop at {} ns",
        braking.stamp_ns,
        stop.stamp_ns
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// SIGTERM to the launcher alone (as a service manager sends it, not Ctrl-C to the whole group):
/// it stops the set in order, says so, leaves no process behind and a complete recording.
#[test]
fn a_launcher_asked_to_stop_stops_the_set_in_order() {
    let dir = temp_dir("sigterm-launcher");
    let record = dir.join("run.mcap");
    let (launch, all) = launch_running(&record);
    let pid = launch.id();
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(pid as i32),
        nix::sys::signal::Signal::SIGTERM,
    )
    .unwrap();
    // Ignored, the signal would leave the 80 s mission to run to its end, without this line.
    let out = launch.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("stopped by signal"), "{stderr}");
    all_gone(&all, "SIGTERM");
    // Closed in order: the whole file reads, summary and all.
    let bytes = std::fs::read(&record).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap();
    assert!(summary.is_some_and(|s| s.stats.is_some()), "no summary");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Extra monitors attach to a running set: one sees live data and detaches, one is frozen with
/// SIGSTOP; neither disturbs the run, which records every sample of the whole mission with no gap.
#[test]
fn extra_monitors_attach_and_a_frozen_one_does_not_slow_the_pipeline() {
    use std::io::{BufRead, BufReader};
    use std::process::{Command, Stdio};
    let dir = temp_dir("monitors");
    let record = dir.join("run.mcap");
    let run = format!("attach-{}", std::process::id());
    let launch = Command::new(env!("CARGO_BIN_EXE_cablearm"))
        .args(["launch", "--lockstep", "--run", &run, "--record"])
        .arg(&record)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let monitor = || {
        let mut m = Command::new(env!("CARGO_BIN_EXE_cablearm"))
            .args(["monitor", "--run", &run, "--headless"])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let lines = BufReader::new(m.stdout.take().unwrap()).lines();
        (m, lines)
    };
    // The run exists once the launcher has registered it; retry until a monitor attaches.
    let (mut frozen, mut frozen_lines) = loop {
        let (mut m, mut lines) = monitor();
        match lines.next() {
            Some(Ok(l)) if l.contains("\"attached\"") => break (m, lines),
            _ => {
                let _ = m.wait();
                std::thread::sleep(std::time::Duration::from_millis(20));
            }
        }
    };
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(frozen.id() as i32),
        nix::sys::signal::Signal::SIGSTOP,
    )
    .unwrap();
    let (mut live, mut live_lines) = monitor();
    assert!(live_lines.next().unwrap().unwrap().contains("\"attached\""));
    // It sees live data: a stats line with joint estimates received.
    let saw = live_lines.any(|l| {
        let l = l.unwrap();
        let v: serde_json::Value = serde_json::from_str(&l).unwrap();
        v["streams"]["/arm/joint_estimate"]["received"]
            .as_u64()
            .unwrap_or(0)
            > 0
    });
    assert!(saw, "the extra monitor saw no estimates");
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(live.id() as i32),
        nix::sys::signal::Signal::SIGTERM,
    )
    .unwrap();
    assert!(
        live.wait().unwrap().success(),
        "the detaching monitor failed"
    );
    let out = launch.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "launch failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Every sample of the whole mission, in order, with the frozen monitor attached throughout.
    let by_topic = payloads(&std::fs::read(&record).unwrap());
    for s in [
        Stream::JointTarget,
        Stream::CableCommand,
        Stream::CableState,
        Stream::JointEstimate,
    ] {
        assert_eq!(by_topic[s.topic()].len(), 80_001, "{}", s.topic());
    }
    // Thaw and stop the frozen one: it only lost its own samples.
    let pid = nix::unistd::Pid::from_raw(frozen.id() as i32);
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGCONT).unwrap();
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM).unwrap();
    let _ = frozen.wait();
    drop(frozen_lines.next());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A real-time planner asked to stop with SIGTERM stops by itself, mid-mission, and exits 0 (a
/// planner that sleeps without watching for signals would run on until the launcher kills it).
#[test]
fn a_real_time_planner_stops_on_sigterm() {
    use std::process::{Command, Stdio};
    use std::time::{Duration, Instant};
    let run = format!("sigterm-{}", std::process::id());
    let bus = bus::Bus::open(&run, "test").unwrap();
    let targets = bus
        .subscriber_with_buffer::<JointTarget>(Stream::JointTarget, bus::MAX_BUFFER)
        .unwrap();
    let mut planner = Command::new(env!("CARGO_BIN_EXE_cablearm"))
        .args(["planner", "--run", &run])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Bounds only against hanging: the mission lasts 80 s.
    let patience = Duration::from_secs(40);
    let t0 = Instant::now();
    let mut first = None;
    while first.is_none() {
        assert!(t0.elapsed() < patience, "the planner published nothing");
        std::thread::sleep(Duration::from_millis(10));
        first = targets.latest();
    }
    let pid = nix::unistd::Pid::from_raw(planner.id() as i32);
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM).unwrap();
    let t1 = Instant::now();
    let status = loop {
        if let Some(s) = planner.try_wait().unwrap() {
            break s;
        }
        if t1.elapsed() > patience {
            let _ = planner.kill();
            let _ = planner.wait();
            panic!("the planner ignored SIGTERM");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    assert!(status.success(), "{status}");
    let last = targets.latest().or(first).unwrap();
    assert!(
        last.stamp_ns < 70_000_000_000,
        "the planner ran the mission to its end ({} s) instead of stopping",
        last.stamp_ns as f64 * 1e-9
    );
}

/// A launch wakes the control path before any monitor: each stream's first reader in wake order
/// is the process that acts on it (the decoupler for targets and states, the drives for
/// commands), and the recorder comes after. (A publish wakes readers in the order they
/// subscribed, and every reader woken first delays the next.)
#[test]
fn a_launch_wakes_the_control_path_before_the_recorder() {
    use std::process::{Command, Stdio};
    use std::time::{Duration, Instant};
    let dir = temp_dir("order");
    let scenario = dir.join("short.toml");
    std::fs::write(&scenario, SHORT).unwrap();
    let run = format!("order-{}", std::process::id());
    let mut launch = Command::new(env!("CARGO_BIN_EXE_cablearm"))
        .args(["launch", "--run", &run, "--scenario"])
        .arg(&scenario)
        .arg("--record")
        .arg(dir.join("run.mcap"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let bus = bus::Bus::open(&run, "order-test").unwrap();
    let first_readers = [
        (Stream::JointTarget, "decoupler"),
        (Stream::CableCommand, "driver-sim"),
        (Stream::CableState, "decoupler"),
    ];
    // Bound only against hanging; the readers are all there once the planner runs.
    let t0 = Instant::now();
    let orders = loop {
        let orders: Vec<Vec<String>> = first_readers
            .iter()
            .map(|(s, _)| bus.wake_order(*s).unwrap())
            .collect();
        if orders.iter().all(|o| o.len() >= 2) {
            break orders;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the readers never all subscribed: {orders:?}"
        );
        assert!(launch.try_wait().unwrap().is_none(), "the launch ended");
        std::thread::sleep(Duration::from_millis(2));
    };
    for ((stream, first), order) in first_readers.iter().zip(&orders) {
        assert_eq!(order[..2], [*first, "monitor"], "{stream}: {order:?}");
    }
    assert!(launch.wait().unwrap().success());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A drive sync shift the control period cannot hold is refused before anything starts, naming
/// the key; a negative one by the scenario's own check. Lockstep has no shift to refuse.
#[test]
fn a_sync_shift_beyond_the_period_is_refused() {
    let dir = temp_dir("bad-shift");
    for (name, text, args, needles) in [
        (
            "long.toml",
            "[drives]\nsync_shift_ms = 1.5\n",
            &[][..],
            &["sync_shift_ms", "control period"][..],
        ),
        (
            "fast.toml",
            "[drives]\nsync_shift_ms = 0.4\n",
            &["--rate", "4000"][..],
            &["sync_shift_ms", "0.25 ms"][..],
        ),
        (
            "negative.toml",
            "[drives]\nsync_shift_ms = -0.1\n",
            &[][..],
            &["sync_shift_ms"][..],
        ),
    ] {
        let file = dir.join(name);
        std::fs::write(&file, text).unwrap();
        let record = dir.join("never.mcap");
        let mut all = vec!["launch", "--scenario", file.to_str().unwrap()];
        all.extend(["--record", record.to_str().unwrap()]);
        all.extend(args);
        common::refused(&all, needles);
        assert!(!record.exists(), "{name}: a recording was started");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
