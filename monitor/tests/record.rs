//! The monitor binary against a test "pipeline": this process publishes all five streams on a
//! run of its own while the monitor runs as a child process; the MCAP it writes is read back.
//!
//! Every test has its own run id and runs dir, so they run in parallel. Pacing is by the
//! monitor's acknowledgements, and waits poll with generous timeouts only to fail instead of
//! hanging: nothing depends on how fast the machine is.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use bus::runs::{register_run_in, RUNS_DIR_ENV};
use bus::{
    cable_fault, fault, recorder_report, wait_any, Bus, CableCommand, CableState, JointEstimate,
    JointTarget, Process, ProcessState, Publisher, RecorderReport, Sample, Status, Stream,
    Subscriber,
};
use mcap::records::Record;
use mcap::sans_io::LinearReaderOptions;
use mcap::Message;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use serde_json::Value;

/// Bound on any wait that should succeed: only there to fail instead of hanging.
const PATIENCE: Duration = Duration::from_secs(60);

fn run_id(test: &str) -> String {
    format!("t{}-{test}", std::process::id())
}

/// A fresh scratch directory for one test.
fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("monitor-test-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

// The samples of round `k`, one function per stream (header fields are the publisher's).

fn fill_target(s: &mut JointTarget, k: u64) {
    s.stamp_ns = 1_000_000 * k;
    s.q = core::array::from_fn(|j| 0.01 * j as f64 + k as f64);
    s.qd = core::array::from_fn(|j| -0.001 * j as f64 * k as f64);
    s.tip_target = [1.8, -0.3, k as f64];
}

fn fill_command(s: &mut CableCommand, k: u64) {
    s.stamp_ns = 1_000_000 * k + 1;
    s.target_seq = k;
    s.dl = core::array::from_fn(|j| 1e-4 * j as f64 - 1e-3 * k as f64);
}

fn fill_state(s: &mut CableState, k: u64) {
    s.stamp_ns = 1_000_000 * k + 2;
    s.command_seq = k;
    s.dl = core::array::from_fn(|j| 1e-5 * j as f64 + k as f64);
    s.rate = core::array::from_fn(|j| -1e-3 * j as f64);
    s.tension = core::array::from_fn(|j| 10.0 + j as f64);
    s.faults = if k.is_multiple_of(5) {
        cable_fault::SLACK | cable_fault::WATCHDOG
    } else {
        0
    };
}

fn fill_status(s: &mut Status, k: u64) {
    s.stamp_ns = 1_000_000 * k + 3;
    s.process = Process::Decoupler.code();
    s.state = ProcessState::Running.code();
    s.fault = if k % 7 == 3 { fault::WATCHDOG } else { 0 };
    s.detail = 2;
    s.value = 0.25 * k as f64;
    s.heartbeat = k;
}

fn fill_estimate(s: &mut JointEstimate, k: u64) {
    s.stamp_ns = 1_000_000 * k + 4;
    s.state_seq = k;
    s.q = core::array::from_fn(|j| 0.02 * j as f64 - k as f64);
    s.tip = [1.0, 2.0, k as f64];
    s.tip_error = 0.001 * (k % 10) as f64;
    s.clearance = 0.05 - 0.0005 * k as f64;
}

/// The test's stand-in for planner, decoupler and driver-sim.
struct Pipeline {
    target: Publisher<JointTarget>,
    command: Publisher<CableCommand>,
    state: Publisher<CableState>,
    status: Publisher<Status>,
    estimate: Publisher<JointEstimate>,
    reports: Subscriber<RecorderReport>,
    _bus: Bus,
}

impl Pipeline {
    fn open(run: &str) -> Pipeline {
        let bus = Bus::open(run, "pipeline").unwrap();
        Pipeline {
            target: bus.publisher(Stream::JointTarget).unwrap(),
            command: bus.publisher(Stream::CableCommand).unwrap(),
            state: bus.publisher(Stream::CableState).unwrap(),
            status: bus.publisher(Stream::Status).unwrap(),
            estimate: bus.publisher(Stream::JointEstimate).unwrap(),
            reports: bus
                .subscriber_with_buffer(Stream::RecorderReport, bus::MAX_BUFFER)
                .unwrap(),
            _bus: bus,
        }
    }

    /// Publishes round `k` (the estimate last) and waits for the monitor's ack of it.
    fn round(&mut self, k: u64) {
        assert_eq!(self.target.publish(|s| fill_target(s, k)).unwrap(), k);
        assert_eq!(self.command.publish(|s| fill_command(s, k)).unwrap(), k);
        assert_eq!(self.state.publish(|s| fill_state(s, k)).unwrap(), k);
        assert_eq!(self.status.publish(|s| fill_status(s, k)).unwrap(), k);
        assert_eq!(self.estimate.publish(|s| fill_estimate(s, k)).unwrap(), k);
        let deadline = Instant::now() + PATIENCE;
        loop {
            while let Some(r) = self.reports.try_recv() {
                // The monitor's announcement acknowledges no estimate.
                if r.kind == recorder_report::ACK {
                    assert_eq!(r.estimate_seq, k, "ack of estimate {k}");
                    assert_eq!(r.estimates, k + 1, "estimates recorded");
                    assert_eq!(r.stamp_ns, 1_000_000 * k + 4);
                    return;
                }
            }
            assert!(Instant::now() < deadline, "no ack of estimate {k}");
            wait_any(&[&self.reports], Duration::from_secs(1)).unwrap();
        }
    }
}

/// The monitor binary running as a child, its stdout read line by line.
struct MonitorProcess {
    child: Child,
    lines: Receiver<String>,
}

impl MonitorProcess {
    fn spawn(args: &[&str], runs_dir: &Path) -> MonitorProcess {
        let mut child = Command::new(env!("CARGO_BIN_EXE_monitor"))
            .args(args)
            .env(RUNS_DIR_ENV, runs_dir)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap();
        let stdout = child.stdout.take().unwrap();
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        MonitorProcess { child, lines }
    }

    /// The next JSON line, `None` once stdout is closed.
    fn next(&self) -> Option<Value> {
        match self.lines.recv_timeout(PATIENCE) {
            Ok(line) => Some(
                serde_json::from_str(&line).unwrap_or_else(|e| panic!("{e}: not JSON: {line}")),
            ),
            Err(RecvTimeoutError::Disconnected) => None,
            Err(RecvTimeoutError::Timeout) => {
                panic!("the monitor printed nothing for {PATIENCE:?}")
            }
        }
    }

    /// Skips lines up to the first of `kind` for which `accept` holds.
    fn until(&self, kind: &str, accept: impl Fn(&Value) -> bool) -> Value {
        loop {
            let line = self
                .next()
                .unwrap_or_else(|| panic!("the monitor ended before a {kind} line"));
            if line["kind"] == kind && accept(&line) {
                return line;
            }
        }
    }

    fn signal(&self, signal: Signal) {
        kill(Pid::from_raw(self.child.id() as i32), signal).unwrap();
    }

    /// Waits for the monitor to end; its exit status and its remaining lines.
    fn end(&mut self) -> (ExitStatus, Vec<Value>) {
        let mut rest = Vec::new();
        while let Some(line) = self.next() {
            rest.push(line);
        }
        (self.child.wait().unwrap(), rest)
    }
}

impl Drop for MonitorProcess {
    fn drop(&mut self) {
        // A failed test must not leave the monitor running (a no-op once reaped).
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Checks that `messages` are samples 0, 1, … of `fill`'s round function, in order.
fn check_samples<T: Sample>(messages: &[&Message], fill: fn(&mut T, u64)) {
    for (k, m) in messages.iter().enumerate() {
        let k = k as u64;
        let got: T = bus::decode(&m.data).unwrap();
        assert_eq!(got.seq(), k, "{}", T::STREAM);
        let mut want = T::zeroed();
        fill(&mut want, k);
        want.set_header(k, got.publish_time());
        assert_eq!(
            bytemuck::bytes_of(&got),
            bytemuck::bytes_of(&want),
            "{} sample {k}",
            T::STREAM
        );
        assert!(got.publish_time().sec > 1_600_000_000, "wall clock stamped");
        assert_eq!(m.sequence, k as u32);
        assert_eq!(m.publish_time, got.stamp_ns());
    }
}

/// Checks every message read back: schema and encoding per channel, strictly increasing
/// `log_time`, and per topic samples 0, 1, … of the rounds (the recorder's reports: its
/// announcement, then its acks). Returns the message count per topic (acks under "acks").
fn check_messages(messages: &[Message]) -> BTreeMap<String, usize> {
    for w in messages.windows(2) {
        assert!(
            w[0].log_time < w[1].log_time,
            "log_time strictly increasing"
        );
    }
    let mut by_topic: BTreeMap<&str, Vec<&Message>> = BTreeMap::new();
    for m in messages {
        let stream = Stream::from_topic(&m.channel.topic).expect("a bus topic");
        assert_eq!(m.channel.message_encoding, "cdr");
        let schema = m.channel.schema.as_ref().expect("a schema");
        assert_eq!(schema.name, stream.schema_name());
        assert_eq!(schema.encoding, "ros2msg");
        assert_eq!(&schema.data[..], stream.schema_text().as_bytes());
        by_topic.entry(stream.topic()).or_default().push(m);
    }
    let get = |s: Stream| by_topic.get(s.topic()).cloned().unwrap_or_default();
    check_samples(&get(Stream::JointTarget), fill_target);
    check_samples(&get(Stream::CableCommand), fill_command);
    check_samples(&get(Stream::CableState), fill_state);
    check_samples(&get(Stream::JointEstimate), fill_estimate);
    let statuses = get(Stream::Status);
    check_samples(&statuses, fill_status);
    // The monitor's first report announces it has subscribed (seq 0); then one ack per
    // estimate.
    let reports = get(Stream::RecorderReport);
    let (announce, acks) = reports.split_first().expect("the monitor's announcement");
    let first: RecorderReport = bus::decode(&announce.data).unwrap();
    assert_eq!((first.seq, first.kind), (0, recorder_report::ANNOUNCE));
    for (k, m) in acks.iter().enumerate() {
        let a: RecorderReport = bus::decode(&m.data).unwrap();
        assert_eq!(
            (a.seq, a.kind, a.estimate_seq, a.estimates),
            (k as u64 + 1, recorder_report::ACK, k as u64, k as u64 + 1)
        );
    }
    let mut counts: BTreeMap<String, usize> = by_topic
        .iter()
        .map(|(t, v)| (t.to_string(), v.len()))
        .collect();
    counts.insert("acks".into(), acks.len());
    counts
}

/// The metadata records of a file, by name, read linearly (the end magic may be missing).
fn metadata(bytes: &[u8]) -> BTreeMap<String, BTreeMap<String, String>> {
    let reader = mcap::read::LinearReader::new_with_options(
        bytes,
        mcap::read::Options::IgnoreEndMagic.into(),
    )
    .unwrap();
    let mut found = BTreeMap::new();
    for record in reader {
        match record {
            Ok(Record::Metadata(m)) => {
                found.insert(m.name, m.metadata);
            }
            Ok(_) => {}
            Err(_) => break,
        }
    }
    found
}

/// Reads a possibly truncated file linearly: every message up to the first damage, and whether
/// there was any (a file cut short ends in an error after its last message).
fn recover_with_damage(bytes: &[u8]) -> (Vec<Message<'static>>, bool) {
    let mut messages = Vec::new();
    let reader = mcap::io::MessageReader::new_with_options(
        bytes,
        LinearReaderOptions::default().with_skip_end_magic(true),
    );
    for m in reader {
        match m {
            Ok(m) => messages.push(m),
            Err(_) => return (messages, true),
        }
    }
    (messages, false)
}

fn recover(bytes: &[u8]) -> Vec<Message<'static>> {
    recover_with_damage(bytes).0
}

#[test]
fn records_every_stream_and_acknowledges_each_estimate() {
    const ROUNDS: u64 = 60;
    let dir = scratch("record");
    let run = run_id("record");
    let file = dir.join("run.mcap");
    let mut pipeline = Pipeline::open(&run);
    // Attach through the registry: the only run registered in this test's runs dir.
    let registration = register_run_in(&dir.join("runs"), &run).unwrap();
    let mut monitor = MonitorProcess::spawn(
        &[
            "--record",
            file.to_str().unwrap(),
            "--headless",
            "--ack",
            "--meta",
            "scenario=[mission]\nrate = 1000",
            "--meta",
            "params=default",
        ],
        &dir.join("runs"),
    );
    let attached = monitor.until("attached", |_| true);
    assert_eq!(attached["run"], run.as_str());
    assert_eq!(attached["ack"], true);
    assert_eq!(attached["recording"], file.to_str().unwrap());

    for k in 0..ROUNDS {
        pipeline.round(k);
    }
    // Wait for the report that counts everything (the acks and the announcement are on
    // `/arm/recorder`, which the monitor records too).
    let n = ROUNDS;
    let stats = monitor.until("stats", |l| {
        l["streams"]["/arm/joint_target"]["received"] == n
            && l["streams"]["/arm/cable_command"]["received"] == n
            && l["streams"]["/arm/cable_state"]["received"] == n
            && l["streams"]["/arm/status"]["received"] == n
            && l["streams"]["/arm/recorder"]["received"] == n + 1
    });
    assert_eq!(stats["run"], run.as_str());
    assert_eq!(stats["acks"], n);
    assert_eq!(stats["recording"], file.to_str().unwrap());
    for s in Stream::ALL {
        let st = &stats["streams"][s.topic()];
        assert_eq!(st["gaps"], 0, "{s}");
        assert!(st["rate_hz"].as_f64().unwrap() >= 0.0);
        let run_lat = &st["latency_run_us"];
        let (p50, p99, max) = (
            run_lat["p50"].as_f64().unwrap(),
            run_lat["p99"].as_f64().unwrap(),
            run_lat["max"].as_f64().unwrap(),
        );
        assert!(0.0 <= p50 && p50 <= p99 && p99 <= max, "{s}: {run_lat}");
    }
    assert_eq!(stats["tracking"]["tip_error_max_m"], 0.001 * 9.0);
    assert_eq!(
        stats["tracking"]["tip_error_last_m"],
        0.001 * ((n - 1) % 10) as f64
    );

    monitor.signal(Signal::SIGTERM);
    let (status, rest) = monitor.end();
    assert!(status.success(), "{status}");
    let summary = rest.last().expect("a summary line");
    assert_eq!(summary["kind"], "summary");
    assert_eq!(summary["run"], run.as_str());
    assert_eq!(summary["ended"], "signal");
    assert_eq!(summary["acks"], n);
    assert_eq!(summary["mcap"], file.to_str().unwrap());
    assert_eq!(summary["tip_error_max_m"], 0.001 * 9.0);
    let clearance_min = summary["clearance_min_m"].as_f64().unwrap();
    assert!((clearance_min - (0.05 - 0.0005 * (n - 1) as f64)).abs() < 1e-12);
    for s in Stream::ALL {
        // The recorder's announcement, then one ack per estimate.
        let want = if s == Stream::RecorderReport {
            n + 1
        } else {
            n
        };
        assert_eq!(summary["streams"][s.topic()]["received"], want, "{s}");
        assert_eq!(summary["streams"][s.topic()]["gaps"], 0, "{s}");
        assert!(summary["streams"][s.topic()]["latency_us"]["p99"].is_f64());
    }
    let watchdogs = (0..n).filter(|k| k % 7 == 3).count();
    let cable = (0..n).filter(|k| k.is_multiple_of(5)).count();
    assert_eq!(
        summary["faults"]["status"]["decoupler: watchdog"],
        watchdogs
    );
    assert_eq!(summary["faults"]["cable"]["slack"], cable);
    assert_eq!(summary["faults"]["cable"]["watchdog"], cable);

    // The file is complete: a strict reader takes it, with every channel in its summary.
    let bytes = std::fs::read(&file).unwrap();
    let index = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section");
    let topics: Vec<&str> = index.channels.values().map(|c| &c.topic[..]).collect();
    for s in Stream::ALL {
        assert!(topics.contains(&s.topic()), "{s} channel");
    }
    assert_eq!(index.stats.unwrap().message_count, 6 * n + 1);
    let messages: Vec<Message> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    let counts = check_messages(&messages);
    let n = n as usize;
    for s in Stream::ALL
        .into_iter()
        .filter(|s| *s != Stream::RecorderReport)
    {
        assert_eq!(counts[s.topic()], n, "{s} messages");
    }
    assert_eq!(counts[Stream::RecorderReport.topic()], n + 1);
    assert_eq!(counts["acks"], n);

    let meta = metadata(&bytes);
    assert_eq!(meta["run"]["run_id"], run);
    assert_eq!(meta["run"]["scenario"], "[mission]\nrate = 1000");
    assert_eq!(meta["run"]["params"], "default");
    let rec = &meta["recording"];
    assert_eq!(rec["ended"], "signal");
    for s in Stream::ALL {
        // The recorder's announcement, then one ack per estimate.
        let want = if s == Stream::RecorderReport {
            n + 1
        } else {
            n
        };
        assert_eq!(rec[&format!("{}.received", s.topic())], want.to_string());
        assert_eq!(rec[&format!("{}.gaps", s.topic())], "0");
    }

    drop(registration);
    drop(pipeline);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_killed_recorder_leaves_its_flushed_messages_readable() {
    const FLUSHED: u64 = 40;
    const MORE: u64 = 25;
    let dir = scratch("kill");
    let run = run_id("kill");
    let file = dir.join("killed.mcap");
    let mut pipeline = Pipeline::open(&run);
    let mut monitor = MonitorProcess::spawn(
        &[
            "--run",
            &run,
            "--record",
            file.to_str().unwrap(),
            "--headless",
            "--ack",
        ],
        &dir.join("runs"),
    );
    monitor.until("attached", |_| true);
    for k in 0..FLUSHED {
        pipeline.round(k);
    }
    // Wait until a flush has written everything so far (five streams plus the acks).
    let everything = 6 * FLUSHED as usize;
    let deadline = Instant::now() + PATIENCE;
    while recover(&std::fs::read(&file).unwrap()).len() < everything {
        assert!(Instant::now() < deadline, "nothing flushed");
        std::thread::sleep(Duration::from_millis(20));
    }
    // More rounds, some of them still in the open chunk when the recorder dies: the writer
    // streams a chunk into the file as it fills it, so the kill comes once the file has grown.
    let flushed_len = std::fs::metadata(&file).unwrap().len();
    for k in FLUSHED..FLUSHED + MORE {
        pipeline.round(k);
    }
    while std::fs::metadata(&file).unwrap().len() == flushed_len {
        assert!(
            Instant::now() < deadline,
            "the open chunk never reached the file"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    monitor.signal(Signal::SIGKILL);
    let (status, _) = monitor.end();
    assert!(!status.success());

    let bytes = std::fs::read(&file).unwrap();
    assert!(
        !matches!(mcap::Summary::read(&bytes), Ok(Some(_))),
        "a killed recorder writes no summary"
    );
    let (messages, damaged) = recover_with_damage(&bytes);
    assert!(damaged, "the file ends without its data end record");
    assert!(messages.len() >= everything, "{} messages", messages.len());
    assert!(messages.len() <= 6 * (FLUSHED + MORE) as usize);
    // What was read is the start of what was published, message for message.
    let counts = check_messages(&messages);
    for s in Stream::ALL {
        assert!(counts[s.topic()] >= FLUSHED as usize, "{s}");
    }
    assert!(counts["acks"] >= FLUSHED as usize);
    assert_eq!(metadata(&bytes)["run"]["run_id"], run);

    drop(pipeline);
    // The killed monitor's node: nobody opens this run again to sweep it.
    bus::sweep_dead_runs();
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn without_a_run_id_it_needs_exactly_one_active_run() {
    let dir = scratch("choose");
    let runs = dir.join("runs");
    let attempt = || {
        let out = Command::new(env!("CARGO_BIN_EXE_monitor"))
            .arg("--headless")
            .env(RUNS_DIR_ENV, &runs)
            .stdin(Stdio::null())
            .output()
            .unwrap();
        assert!(!out.status.success());
        assert!(out.stdout.is_empty());
        String::from_utf8(out.stderr).unwrap()
    };
    assert_eq!(
        attempt(),
        "error: no cablearm run is active (--wait waits for one)\n"
    );
    let _b = register_run_in(&runs, "beta-2").unwrap();
    let _a = register_run_in(&runs, "alpha_1").unwrap();
    assert_eq!(
        attempt(),
        "error: 2 runs are active (alpha_1, beta-2): choose one with --run ID\n"
    );
    drop((_a, _b));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_named_run_that_is_not_active_is_refused_unless_waited_for() {
    let dir = scratch("wait");
    let runs = dir.join("runs");
    let run = run_id("wait");
    let out = Command::new(env!("CARGO_BIN_EXE_monitor"))
        .args(["--run", &run, "--headless"])
        .env(RUNS_DIR_ENV, &runs)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(out.stdout.is_empty());
    assert_eq!(
        String::from_utf8(out.stderr).unwrap(),
        format!("error: run \"{run}\" is not active (no run is); --wait waits for it\n")
    );
    // With --wait it attaches once the run is there.
    let mut monitor = MonitorProcess::spawn(&["--run", &run, "--wait", "--headless"], &runs);
    let registration = register_run_in(&runs, &run).unwrap();
    assert_eq!(monitor.until("attached", |_| true)["run"], run.as_str());
    drop(registration);
    monitor.signal(Signal::SIGINT);
    let (status, _) = monitor.end();
    assert!(status.success(), "{status}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn attached_through_the_registry_it_ends_with_the_run() {
    let dir = scratch("run_ends");
    let run = run_id("run_ends");
    let file = dir.join("empty.mcap");
    let registration = register_run_in(&dir.join("runs"), &run).unwrap();
    let mut monitor = MonitorProcess::spawn(
        &["--record", file.to_str().unwrap(), "--headless"],
        &dir.join("runs"),
    );
    assert_eq!(monitor.until("attached", |_| true)["run"], run.as_str());
    drop(registration);
    let (status, rest) = monitor.end();
    assert!(status.success(), "{status}");
    let summary = rest.last().expect("a summary line");
    assert_eq!(summary["kind"], "summary");
    assert_eq!(summary["ended"], "run_ended");
    assert_eq!(summary["acks"], 0);
    assert!(summary["tip_error_max_m"].is_null());
    assert!(summary["streams"]["/arm/status"]["latency_us"].is_null());

    // No message, yet every schema and channel and both metadata records are there.
    let bytes = std::fs::read(&file).unwrap();
    let index = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section");
    assert_eq!(index.channels.len(), Stream::COUNT);
    assert_eq!(index.schemas.len(), Stream::COUNT);
    for c in index.channels.values() {
        let stream = Stream::from_topic(&c.topic).unwrap();
        assert_eq!(c.message_encoding, "cdr");
        assert_eq!(c.schema.as_ref().unwrap().name, stream.schema_name());
    }
    assert_eq!(index.stats.unwrap().message_count, 0);
    let meta = metadata(&bytes);
    assert_eq!(meta["run"]["run_id"], run);
    assert_eq!(meta["recording"]["ended"], "run_ended");
    assert_eq!(meta["recording"]["/arm/joint_target.received"], "0");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The nice value in a `/proc/…/stat` line (field 19, counted after the name in parentheses).
#[cfg(target_os = "linux")]
fn nice_of(stat: &str) -> Option<i64> {
    let (_, rest) = stat.rsplit_once(") ")?;
    rest.split(' ').nth(16)?.parse().ok()
}

/// The nice value of each thread of process `pid`, by thread name (Linux `/proc`).
#[cfg(target_os = "linux")]
fn thread_nice(pid: u32) -> BTreeMap<String, i64> {
    let mut found = BTreeMap::new();
    for task in std::fs::read_dir(format!("/proc/{pid}/task")).unwrap() {
        let task = task.unwrap().path();
        let name = std::fs::read_to_string(task.join("comm")).unwrap_or_default();
        let stat = std::fs::read_to_string(task.join("stat")).unwrap_or_default();
        if let Some(nice) = nice_of(&stat) {
            found.insert(name.trim_end().to_string(), nice);
        }
    }
    found
}

#[cfg(target_os = "linux")]
#[test]
fn the_file_writer_yields_the_cpu_to_the_run() {
    let dir = scratch("nice");
    let run = run_id("nice");
    let file = dir.join("run.mcap");
    let _pipeline = Pipeline::open(&run);
    let mut monitor = MonitorProcess::spawn(
        &[
            "--run",
            &run,
            "--record",
            file.to_str().unwrap(),
            "--headless",
        ],
        &dir.join("runs"),
    );
    monitor.until("attached", |_| true);
    let ours = nice_of(&std::fs::read_to_string("/proc/self/stat").unwrap()).unwrap();
    // The writer thread lowers its own priority as it starts, which may come just after the
    // monitor says it attached: look again until it has (bounded only against hanging).
    let mut threads = thread_nice(monitor.child.id());
    for _ in 0..500 {
        if threads.get("mcap-writer") == Some(&19) {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
        threads = thread_nice(monitor.child.id());
    }
    assert_eq!(threads.get("mcap-writer"), Some(&19), "{threads:?}");
    assert_eq!(threads.get("monitor"), Some(&ours), "{threads:?}");
    monitor.signal(Signal::SIGTERM);
    let (status, _) = monitor.end();
    assert!(status.success(), "{status}");
    std::fs::remove_dir_all(&dir).unwrap();
}
