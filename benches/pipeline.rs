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

mod common;
use common::{children, gone, machine};

use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use bus::{CableCommand, CableState, JointEstimate, Stream};
use iceoryx2::config::Config;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;

const CABLEARM: &str = env!("CARGO_BIN_EXE_cablearm");
/// Streams of the pipeline in the order they follow each other: target, command, state,
/// estimate.
const HOPS: usize = 4;
/// Extra monitors attached to the real-time run (besides its recorder).
const MONITORS: usize = 3;
/// Pings per floor measurement (at 1 kHz: 20 s); `CABLEARM_BENCH_PINGS` overrides it.
const PINGS: u64 = 20_000;

fn pings() -> u64 {
    std::env::var("CABLEARM_BENCH_PINGS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(PINGS)
}
/// Real-time runs, each followed by a floor; `CABLEARM_BENCH_ROUNDS` overrides it.
const ROUNDS: usize = 3;

fn rounds() -> usize {
    std::env::var("CABLEARM_BENCH_ROUNDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(ROUNDS)
        .max(1)
}
const PERIOD: Duration = Duration::from_millis(1);
/// The ping's size: that of a joint target.
const PING_WORDS: usize = size_of::<bus::JointTarget>() / 8;

fn main() {
    if let Ok(role) = std::env::var("CABLEARM_PING_ROLE") {
        let prefix = std::env::var("CABLEARM_PING_PREFIX").expect("prefix");
        match role.as_str() {
            "relay" => relay(&prefix),
            "drive" => drive(&prefix),
            _ => watcher(&prefix),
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
            .map(|w| floor(when, w))
            .collect::<Vec<_>>()
    };
    let mut floors = Vec::new();
    if wants("floor") {
        floors.push(floors_of("before round 1"));
    }
    if wants("realtime") {
        let mut ours = Vec::new();
        for round in 1..=rounds() {
            ours.push(realtime(round));
            if wants("floor") {
                floors.push(floors_of(&format!("after round {round}")));
            }
        }
        if wants("floor") {
            ratio(&ours, &floors);
        }
    }
    if wants("reaction") {
        reaction();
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

fn wall_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// p50, p99 and max of `v` (sorted here), in µs from ns.
#[derive(Debug, Clone, Copy)]
struct Pct {
    p50: f64,
    p99: f64,
    max: f64,
    n: usize,
}

fn pct(v: &mut [i64]) -> Pct {
    v.sort_unstable();
    if v.is_empty() {
        return Pct {
            p50: f64::NAN,
            p99: f64::NAN,
            max: f64::NAN,
            n: 0,
        };
    }
    let at = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1] as f64 / 1e3;
    Pct {
        p50: at(0.5),
        p99: at(0.99),
        max: v[v.len() - 1] as f64 / 1e3,
        n: v.len(),
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

// ---------------------------------------------------------------------------------------------
// The floor: bare iceoryx2 in the pipeline's shape.

#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("bench/Ping")]
struct Ping {
    seq: u64,
    sent_ns: u64,
    pad: [u64; PING_WORDS - 2],
}

/// Marks the last ping.
const LAST: u64 = u64::MAX;

fn ping_config(prefix: &str) -> Config {
    let mut config = Config::default();
    config.global.prefix = FileName::new(prefix.as_bytes()).expect("prefix");
    // The bus's own root (this user's), so the floor leaves no directory of its own behind.
    let root = format!("{}/", bus::bus_root().display());
    config
        .global
        .set_root_path(&iceoryx2::prelude::Path::new(root.as_bytes()).expect("root"));
    config
}

type PingService =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, Ping, ()>;
type EventService = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

/// The services of stream `k` (`ping/k`), configured as the bus configures its streams: the
/// publish-subscribe service, and the events of its control-path readers and of its observers.
fn ping_services(node: &Node<ipc::Service>, k: usize) -> (PingService, EventService, EventService) {
    let name = format!("ping/{k}");
    let pubsub = node
        .service_builder(&ServiceName::new(&name).expect("name"))
        .publish_subscribe::<Ping>()
        .history_size(bus::HISTORY)
        .subscriber_max_buffer_size(bus::MAX_BUFFER)
        .max_subscribers(bus::MAX_SUBSCRIBERS)
        .max_publishers(bus::MAX_PUBLISHERS)
        .max_nodes(bus::MAX_NODES)
        .enable_safe_overflow(true)
        .open_or_create()
        .expect("ping service");
    let event = |name: &str| {
        node.service_builder(&ServiceName::new(name).expect("name"))
            .event()
            .max_listeners(bus::MAX_SUBSCRIBERS)
            .max_notifiers(bus::MAX_PUBLISHERS)
            .max_nodes(bus::MAX_NODES)
            .open_or_create()
            .expect("ping event")
    };
    let control = event(&name);
    let observers = event(&format!("{name}/observers"));
    (pubsub, control, observers)
}

type PingReader = (
    iceoryx2::port::subscriber::Subscriber<ipc::Service, Ping, ()>,
    iceoryx2::port::listener::Listener<ipc::Service>,
);

/// A subscriber of `ping/k` with the bus's reader buffer, and its listener: in the control
/// path's group, or the observers'.
fn ping_reader(node: &Node<ipc::Service>, k: usize, observer: bool) -> PingReader {
    let (p, control, observers) = ping_services(node, k);
    let sub = p
        .subscriber_builder()
        .buffer_size(bus::MAX_BUFFER)
        .create()
        .expect("subscriber");
    let event = if observer { observers } else { control };
    (sub, event.listener_builder().create().expect("listener"))
}

/// A publisher of `ping/k` and its two notifiers, control path first, as the bus publishes.
struct PingWriter {
    publisher: iceoryx2::port::publisher::Publisher<ipc::Service, Ping, ()>,
    control: iceoryx2::port::notifier::Notifier<ipc::Service>,
    observers: iceoryx2::port::notifier::Notifier<ipc::Service>,
}

fn ping_writer(node: &Node<ipc::Service>, k: usize) -> PingWriter {
    let (p, control, observers) = ping_services(node, k);
    PingWriter {
        publisher: p.publisher_builder().create().expect("publisher"),
        control: control.notifier_builder().create().expect("notifier"),
        observers: observers.notifier_builder().create().expect("notifier"),
    }
}

/// Stamps `ping` now, sends it and wakes the stream's readers; returns the stamp.
fn send_ping(out: &PingWriter, mut ping: Ping) -> u64 {
    ping.sent_ns = wall_ns();
    out.publisher.send_copy(ping).expect("send");
    out.control.notify().expect("notify");
    out.observers.notify().expect("notify");
    ping.sent_ns
}

/// The decoupler's place: one WaitSet on `ping/0` and `ping/2`, each ping forwarded at once on
/// `ping/1` and `ping/3`. Prints the two hops (forward stamp minus incoming stamp, ns) as JSON
/// once the last ping has passed both.
fn relay(prefix: &str) {
    let node = NodeBuilder::new()
        .config(&ping_config(prefix))
        .create::<ipc::Service>()
        .expect("node");
    // Publishers first, as the decoupler opens them before it subscribes.
    let outs = [ping_writer(&node, 1), ping_writer(&node, 3)];
    let ins = [ping_reader(&node, 0, false), ping_reader(&node, 2, false)];
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .expect("waitset");
    let guards: Vec<_> = ins
        .iter()
        .map(|(_, l)| waitset.attach_notification(l).expect("attach"))
        .collect();
    let mut seen = [Seen::default(), Seen::default()];
    while !seen.iter().all(|s| s.done) {
        let r = waitset.wait_and_process_once_with_timeout(
            |id| {
                for (i, g) in guards.iter().enumerate() {
                    if id.has_event_from(g) {
                        let (sub, listener) = &ins[i];
                        let _ = listener.try_wait(|_| {});
                        while let Ok(Some(s)) = sub.receive() {
                            let ping = *s.payload();
                            drop(s);
                            let sent = send_ping(&outs[i], ping);
                            seen[i].add(&ping, sent);
                        }
                    }
                }
                CallbackProgression::Continue
            },
            Duration::from_secs(10),
        );
        check(r, "relay");
    }
    // A publisher that goes away takes its unread samples with it: stay until the readers
    // have surely taken the last ping.
    std::thread::sleep(Duration::from_millis(500));
    let all: Vec<_> = seen.iter().map(Seen::json).collect();
    println!("{}", serde_json::json!(all));
}

/// The drives' place: reads `ping/1` without being woken by it, on the drives' clock locked to
/// the default shift after it (`driver_sim::clock::StepClock`), and sends `ping/2` at every
/// step. Prints the age of each fresh ping at its step's send (ns) as JSON after the last one.
fn drive(prefix: &str) {
    let node = NodeBuilder::new()
        .config(&ping_config(prefix))
        .create::<ipc::Service>()
        .expect("node");
    let out = ping_writer(&node, 2);
    let (sub, listener) = ping_reader(&node, 1, false);
    bus::tight_timer_slack();
    let dt = PERIOD.as_secs_f64();
    let shift = scenario::DriveConfig::default().sync_shift_ms * 1e-3;
    let mut clock = driver_sim::clock::StepClock::new(0.0, dt, shift);
    let started = Instant::now();
    let mut seen = Seen::default();
    let mut step = 0u64;
    let mut ping = Ping {
        seq: 0,
        sent_ns: 0,
        pad: [0; PING_WORDS - 2],
    };
    while !seen.done {
        let due = started + Duration::from_secs_f64(clock.next_step());
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            node.wait(wait).expect("drive sleep");
            continue;
        }
        let now = started.elapsed().as_secs_f64();
        let wall = wall_ns();
        let _ = listener.try_wait(|_| {});
        let mut fresh = None;
        while let Ok(Some(s)) = sub.receive() {
            let p = *s.payload();
            if p.seq == LAST {
                seen.done = true;
            } else {
                fresh = Some(p);
            }
        }
        let age = fresh.map(|p| (wall as i64 - p.sent_ns as i64) as f64 * 1e-9);
        for i in 0..clock.stepped(now, age) {
            ping.seq = step;
            let sent = send_ping(&out, ping);
            if let Some(p) = fresh.filter(|_| i == 0) {
                seen.lat.push(sent as i64 - p.sent_ns as i64);
            }
            step += 1;
        }
    }
    ping.seq = LAST;
    send_ping(&out, ping);
    std::thread::sleep(Duration::from_millis(500));
    println!("{}", serde_json::json!([seen.json()]));
}

/// A bare reader of every stream, as a monitor reads every stream: one WaitSet over the four
/// listeners; prints each stream's latencies and gaps as JSON when the last ping has passed all.
fn watcher(prefix: &str) {
    let node = NodeBuilder::new()
        .config(&ping_config(prefix))
        .create::<ipc::Service>()
        .expect("node");
    let ports: Vec<_> = (0..HOPS).map(|k| ping_reader(&node, k, true)).collect();
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .expect("waitset");
    let guards: Vec<_> = ports
        .iter()
        .map(|(_, l)| waitset.attach_notification(l).expect("attach"))
        .collect();
    let mut seen: Vec<Seen> = (0..HOPS).map(|_| Seen::default()).collect();
    while !seen.iter().all(|s| s.done) {
        let r = waitset.wait_and_process_once_with_timeout(
            |id| {
                for (k, g) in guards.iter().enumerate() {
                    if id.has_event_from(g) {
                        let (sub, listener) = &ports[k];
                        let _ = listener.try_wait(|_| {});
                        while let Ok(Some(s)) = sub.receive() {
                            let now = wall_ns();
                            seen[k].add(s.payload(), now);
                        }
                    }
                }
                CallbackProgression::Continue
            },
            Duration::from_secs(10),
        );
        check(r, "watcher");
    }
    let all: Vec<_> = seen.iter().map(Seen::json).collect();
    println!("{}", serde_json::json!(all));
}

fn check(r: Result<WaitSetRunResult, impl std::fmt::Debug>, who: &str) {
    match r {
        Ok(WaitSetRunResult::AllEventsHandled) | Ok(WaitSetRunResult::Interrupt) => {}
        other => panic!("{who}: wait ended: {other:?}"),
    }
}

/// What one reader saw of one hop.
#[derive(Default)]
struct Seen {
    lat: Vec<i64>,
    gaps: u64,
    next: Option<u64>,
    done: bool,
}

impl Seen {
    fn add(&mut self, ping: &Ping, now: u64) {
        if ping.seq == LAST {
            self.done = true;
            return;
        }
        self.lat.push(now as i64 - ping.sent_ns as i64);
        self.gaps += ping.seq.saturating_sub(self.next.unwrap_or(ping.seq));
        self.next = Some(ping.seq + 1);
    }

    fn json(&self) -> serde_json::Value {
        serde_json::json!({ "gaps": self.gaps, "lat_ns": self.lat })
    }
}

/// One floor measurement, in µs.
struct Floor {
    /// The relay's hops `ping/0 → ping/1` (as target → command) and `ping/2 → ping/3` (as
    /// state → estimate), with the gaps it saw.
    relay: [(Pct, u64); 2],
    /// A fresh `ping/1` to the `ping/2` of its step (as command → state).
    drive: Pct,
    /// Per stream, every reader's latency pooled (none without readers).
    watchers: Vec<(Pct, u64)>,
}

/// Reads the JSON a ping process printed: per hop, (latencies ns, gaps).
fn ping_output(child: Child) -> Vec<(Vec<i64>, u64)> {
    let out = child.wait_with_output().expect("ping output");
    assert!(out.status.success(), "a ping process failed");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("ping json");
    v.as_array()
        .expect("hops")
        .iter()
        .map(|h| {
            let lat = h["lat_ns"]
                .as_array()
                .expect("lat")
                .iter()
                .map(|x| x.as_i64().unwrap_or(0))
                .collect();
            (lat, h["gaps"].as_u64().unwrap_or(0))
        })
        .collect()
}

/// Pings through the pipeline's shape at 1 kHz with `watchers` extra readers of every stream.
fn floor(when: &str, watchers: usize) -> Floor {
    let prefix = format!(
        "pingbench_{}_{}_{watchers}_",
        std::process::id(),
        when.replace(' ', "_")
    );
    let node = NodeBuilder::new()
        .config(&ping_config(&prefix))
        .create::<ipc::Service>()
        .expect("node");
    let origin = ping_writer(&node, 0);
    let services: Vec<_> = (0..HOPS).map(|k| ping_services(&node, k).0).collect();
    let exe = std::env::current_exe().expect("exe");
    let spawn = |role: &str| {
        Command::new(&exe)
            .env("CABLEARM_PING_ROLE", role)
            .env("CABLEARM_PING_PREFIX", &prefix)
            .stdout(Stdio::piped())
            .spawn()
            .expect("ping process")
    };
    let relay = spawn("relay");
    let drive = spawn("drive");
    let watching: Vec<Child> = (0..watchers).map(|_| spawn("watch")).collect();
    // Every reader subscribed: the relay reads ping/0 and ping/2, the drive ping/1, and the
    // watchers all four.
    use iceoryx2::service::port_factory::PortFactory as _;
    let readers = [1, 1, 1, 0].map(|r| r + watchers);
    let t0 = Instant::now();
    while services
        .iter()
        .zip(readers)
        .any(|(s, r)| s.dynamic_config().number_of_subscribers() < r)
    {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "the ping processes did not start"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(200));
    // Timed as the planner's ticks.
    bus::tight_timer_slack();
    let start = Instant::now();
    let mut ping = Ping {
        seq: 0,
        sent_ns: 0,
        pad: [0; PING_WORDS - 2],
    };
    let pings = pings();
    for seq in 0..=pings {
        let due = start + PERIOD * seq as u32;
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            node.wait(wait).expect("origin sleep");
        }
        ping.seq = if seq == pings { LAST } else { seq };
        send_ping(&origin, ping);
    }
    let stats = |(mut lat, gaps): (Vec<i64>, u64)| (pct(&mut lat), gaps);
    let mut relayed = ping_output(relay).into_iter().map(stats);
    let relay = [
        relayed.next().expect("hop A"),
        relayed.next().expect("hop C"),
    ];
    let drive = stats(ping_output(drive).remove(0)).0;
    let mut pooled: Vec<(Vec<i64>, u64)> = (0..HOPS).map(|_| (Vec::new(), 0)).collect();
    for w in watching {
        for (k, (lat, gaps)) in ping_output(w).into_iter().enumerate() {
            pooled[k].0.extend(lat);
            pooled[k].1 += gaps;
        }
    }
    let watchers_pct: Vec<(Pct, u64)> = pooled
        .into_iter()
        .filter(|(lat, _)| !lat.is_empty())
        .map(stats)
        .collect();
    println!(
        "\n## Floor ({when}): bare iceoryx2 in the pipeline's shape, {pings} pings at 1 kHz, \
         {watchers} extra readers of every stream\n"
    );
    println!("| hop | samples | gaps | p50 µs | p99 µs | max µs |");
    println!("|---|---|---|---|---|---|");
    let row = |name: &str, p: &Pct, gaps: u64| {
        println!(
            "| {name} | {} | {gaps} | {:.1} | {:.1} | {:.1} |",
            p.n, p.p50, p.p99, p.max
        )
    };
    row(
        "ping/0 → ping/1 (relay, as target → command)",
        &relay[0].0,
        relay[0].1,
    );
    row(
        "ping/1 → ping/2 (drive step, as command → state)",
        &drive,
        0,
    );
    row(
        "ping/2 → ping/3 (relay, as state → estimate)",
        &relay[1].0,
        relay[1].1,
    );
    for (k, (p, gaps)) in watchers_pct.iter().enumerate() {
        row(&format!("ping/{k} → {watchers} readers"), p, *gaps);
    }
    Floor {
        relay,
        drive,
        watchers: watchers_pct,
    }
}

// ---------------------------------------------------------------------------------------------
// The real-time run.

/// What one monitor saw, by topic: received, gaps, latency.
type Reader = BTreeMap<String, (u64, u64, Pct)>;

struct Ours {
    /// Per-stream p50/p99 of every monitor (recorder included), data streams only.
    hop_p50: Vec<f64>,
    hop_p99: Vec<f64>,
    /// The decoupler's hops: a target's publish to its cable command's, and a cable state's
    /// to its joint estimate's.
    decoupler: Pct,
    estimate: Pct,
    /// A cable command's publish to that of the first cable state that answers it.
    drive: Pct,
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cablearm-bench-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn realtime(round: usize) -> Ours {
    let dir = temp_dir("realtime");
    let record = dir.join("run.mcap");
    let run = format!("bench-{}", std::process::id());
    let t0 = Instant::now();
    let mut launch = Command::new(CABLEARM);
    launch
        .args(["launch", "--run", &run, "--record"])
        .arg(&record);
    if let Ok(scenario) = std::env::var("CABLEARM_BENCH_SCENARIO") {
        launch.arg("--scenario").arg(scenario);
    }
    let launch = launch
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("launch");
    while !bus::runs::active_runs().contains(&run) {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "the run did not start"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    let monitors: Vec<(Child, PathBuf)> = (1..=MONITORS)
        .map(|k| {
            let summary = dir.join(format!("monitor{k}.json"));
            let child = Command::new(CABLEARM)
                .args(["monitor", "--run", &run, "--headless", "--node-name"])
                .arg(format!("bench-monitor-{k}"))
                .arg("--summary")
                .arg(&summary)
                .stdout(Stdio::null())
                .spawn()
                .expect("monitor");
            (child, summary)
        })
        .collect();
    let out = launch.wait_with_output().expect("launch output");
    assert!(out.status.success(), "the launch failed");
    let mut summaries = Vec::new();
    for (mut child, summary) in monitors {
        let pid = nix::unistd::Pid::from_raw(child.id() as i32);
        nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM).expect("stop monitor");
        child.wait().expect("monitor");
        let text = std::fs::read_to_string(&summary).expect("monitor summary");
        summaries.push(serde_json::from_str::<serde_json::Value>(&text).expect("summary json"));
    }

    let bytes = std::fs::read(&record).expect("recording");
    let rec = Recording::read(&bytes);
    let _ = std::fs::remove_dir_all(&dir);

    println!(
        "\n## Real time, round {round}: the whole mission at 1 kHz, recorded, {MONITORS} extra monitors\n"
    );
    println!("| stream | reader | samples | gaps | p50 µs | p99 µs | max µs |");
    println!("|---|---|---|---|---|---|---|");
    let mut hop_p50 = Vec::new();
    let mut hop_p99 = Vec::new();
    let mut readers: Vec<(String, Reader)> = vec![(
        "recorder".into(),
        rec.streams
            .iter()
            .map(|(t, s)| {
                let mut lat = s.latency.clone();
                (t.clone(), (s.count, s.gaps, pct(&mut lat)))
            })
            .collect(),
    )];
    for (k, s) in summaries.iter().enumerate() {
        let mut m = BTreeMap::new();
        for (topic, v) in s["streams"].as_object().expect("streams") {
            let l = &v["latency_us"];
            let f = |k: &str| l[k].as_f64().unwrap_or(f64::NAN);
            m.insert(
                topic.clone(),
                (
                    v["received"].as_u64().unwrap_or(0),
                    v["gaps"].as_u64().unwrap_or(0),
                    Pct {
                        p50: f("p50"),
                        p99: f("p99"),
                        max: f("max"),
                        n: 0,
                    },
                ),
            );
        }
        readers.push((format!("monitor {}", k + 1), m));
    }
    for s in Stream::ALL {
        for (reader, m) in &readers {
            if let Some((n, gaps, p)) = m.get(s.topic()) {
                println!(
                    "| {} | {reader} | {n} | {gaps} | {:.1} | {:.1} | {:.1} |",
                    s.topic(),
                    p.p50,
                    p.p99,
                    p.max
                );
                if s != Stream::Status {
                    hop_p50.push(p.p50);
                    hop_p99.push(p.p99);
                }
            }
        }
    }
    println!("\nStages, from the recording (publish to publish, µs):\n");
    println!("| stage | samples | p50 µs | p99 µs | max µs |\n|---|---|---|---|---|");
    for (name, mut v) in [
        (
            "target → cable command (decoupler: guard, Eq. 13)",
            rec.decoupler_hop.clone(),
        ),
        (
            "cable command → cable state (drives: the step at the sync shift after the freshest command)",
            rec.drive_hop.clone(),
        ),
        (
            "cable state → joint estimate (decoupler: solve, FK, clearance)",
            rec.estimate_hop.clone(),
        ),
    ] {
        let p = pct(&mut v);
        println!(
            "| {name} | {} | {:.1} | {:.1} | {:.1} |",
            p.n, p.p50, p.p99, p.max
        );
    }
    // By seq: a target the recorder lost leaves a hole, not a shift. The first `lead` ticks'
    // targets all go out at the start (each goes out `lead` before its time): from there on.
    let lead = (lead_ms() * 1e-3 / PERIOD.as_secs_f64()).round() as u64;
    let scheduled: Vec<(u64, i64)> = rec
        .target_wall
        .iter()
        .copied()
        .filter(|&(k, _)| k >= lead)
        .collect();
    let mut period_dev: Vec<i64> = scheduled
        .windows(2)
        .filter(|w| w[1].0 == w[0].0 + 1)
        .map(|w| (w[1].1 - w[0].1 - PERIOD.as_nanos() as i64).abs())
        .collect();
    let first = scheduled.first().map_or(0, |&(_, t)| t);
    let first_seq = scheduled.first().map_or(0, |&(k, _)| k);
    let mut lateness: Vec<i64> = scheduled
        .iter()
        .map(|&(k, t)| t - first - (k - first_seq) as i64 * PERIOD.as_nanos() as i64)
        .collect();
    let least = lateness.iter().copied().min().unwrap_or(0);
    lateness.iter_mut().for_each(|l| *l -= least);
    let j = pct(&mut period_dev);
    let l = pct(&mut lateness);
    println!(
        "\nPlanner ticks: {} consecutive pairs; |period − 1 ms| p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs; \
         lateness against the schedule p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs",
        j.n,
        j.p50,
        j.p99,
        j.max,
        l.p50,
        l.p99,
        l.max
    );
    println!(
        "Launcher output:\n```\n{}```",
        String::from_utf8_lossy(&out.stdout)
    );
    let mut hop = rec.decoupler_hop.clone();
    let mut estimate = rec.estimate_hop.clone();
    let mut drive = rec.drive_hop.clone();
    Ours {
        drive: pct(&mut drive),
        hop_p50,
        hop_p99,
        decoupler: pct(&mut hop),
        estimate: pct(&mut estimate),
    }
}

#[derive(Default)]
struct StreamRec {
    count: u64,
    gaps: u64,
    next: Option<u64>,
    latency: Vec<i64>,
}

#[derive(Default)]
struct Recording {
    streams: BTreeMap<String, StreamRec>,
    /// (seq, wall-clock publish time ns) of every target recorded.
    target_wall: Vec<(u64, i64)>,
    decoupler_hop: Vec<i64>,
    drive_hop: Vec<i64>,
    estimate_hop: Vec<i64>,
}

impl Recording {
    fn read(bytes: &[u8]) -> Recording {
        let mut r = Recording::default();
        // Publish times by seq: the drives and the decoupler publish before the first target.
        let mut target_wall: HashMap<u64, i64> = HashMap::new();
        // Commands by stamp: a state answers the command that came `lead` before its own tick
        // (the freshest at its step), not the one it follows, which came `lead` earlier.
        let mut command_wall: HashMap<u64, i64> = HashMap::new();
        let lead_ns = (lead_ms() * 1e6).round() as u64;
        let mut state_wall: HashMap<u64, i64> = HashMap::new();
        for m in mcap::MessageStream::new(bytes).expect("mcap") {
            let m = m.expect("message");
            let data = &m.data[..];
            let word = |at: usize| u64::from_le_bytes(data[4 + at..12 + at].try_into().unwrap());
            let seq = word(0);
            let sec = i32::from_le_bytes(data[20..24].try_into().unwrap());
            let nsec = u32::from_le_bytes(data[24..28].try_into().unwrap());
            let published = i64::from(sec) * 1_000_000_000 + i64::from(nsec);
            let topic = m.channel.topic.clone();
            let s = r.streams.entry(topic.clone()).or_default();
            s.count += 1;
            // The status stream has several publishers: its gaps come from the monitors.
            if topic != Stream::Status.topic() {
                s.gaps += seq.saturating_sub(s.next.unwrap_or(seq));
                s.next = Some(seq + 1);
            }
            s.latency.push(m.log_time as i64 - published);
            match topic.as_str() {
                t if t == Stream::JointTarget.topic() => {
                    r.target_wall.push((seq, published));
                    target_wall.insert(seq, published);
                }
                t if t == Stream::CableCommand.topic() => {
                    let c: CableCommand = bus::decode(data).expect("command");
                    command_wall.insert(c.stamp_ns, published);
                    if let Some(t) = target_wall.get(&c.target_seq) {
                        r.decoupler_hop.push(published - t);
                    }
                }
                t if t == Stream::CableState.topic() => {
                    let c: CableState = bus::decode(data).expect("state");
                    state_wall.insert(seq, published);
                    // Count only the first state that answers a command.
                    if let Some(t) = command_wall.remove(&(c.stamp_ns + lead_ns)) {
                        r.drive_hop.push(published - t);
                    }
                }
                t if t == Stream::JointEstimate.topic() => {
                    let e: JointEstimate = bus::decode(data).expect("estimate");
                    if let Some(t) = state_wall.remove(&e.state_seq) {
                        r.estimate_hop.push(published - t);
                    }
                }
                _ => {}
            }
        }
        r
    }
}

/// Picks a quantile of a [`Pct`] (µs).
type Quantile = fn(&Pct) -> f64;
/// Picks the floor's hop that matches one of ours.
type FloorHop = fn(&Floor) -> Pct;

/// The ratio rows of one round: (name, ours, floor alone, floor with readers), µs.
fn ratio_rows(ours: &Ours, around: &[&Vec<Floor>]) -> Vec<(String, f64, f64, f64)> {
    // around[..][0]: the shape alone; [..][1]: with a reader per monitor. The floors before
    // and after the round pooled: their median.
    let floor =
        |i: usize, f: &dyn Fn(&Floor) -> f64| median(around.iter().map(|r| f(&r[i])).collect());
    let quantiles: [(&str, Quantile); 2] = [("p50", |p| p.p50), ("p99", |p| p.p99)];
    // A hop's p50 and p99 rows, the p50 one saying what it is compared with.
    let name = |hop: &str, q: &str, against: &str| match q {
        "p50" => format!("{hop} p50 ({against})"),
        _ => format!("{hop} {q}"),
    };
    let mut rows = Vec::new();
    let hops: [(&str, &str, &Pct, FloorHop); 3] = [
        (
            "target → command",
            "vs relay ping/0 → ping/1",
            &ours.decoupler,
            |f| f.relay[0].0,
        ),
        (
            "command → state",
            "the sync shift; vs drive ping/1 → ping/2",
            &ours.drive,
            |f| f.drive,
        ),
        (
            "state → estimate",
            "vs relay ping/2 → ping/3",
            &ours.estimate,
            |f| f.relay[1].0,
        ),
    ];
    for (hop, against, mine, of) in hops {
        for (q, at) in quantiles {
            rows.push((
                name(hop, q, against),
                at(mine),
                floor(0, &|f| at(&of(f))),
                floor(1, &|f| at(&of(f))),
            ));
        }
    }
    for ((q, at), mine) in quantiles.into_iter().zip([&ours.hop_p50, &ours.hop_p99]) {
        let watchers = |f: &Floor| median(f.watchers.iter().map(|w| at(&w.0)).collect());
        rows.push((
            name("monitor hop", q, "publish → monitor vs reader"),
            median(mine.clone()),
            f64::NAN,
            floor(1, &watchers),
        ));
    }
    rows
}

fn ratio(ours: &[Ours], floors: &[Vec<Floor>]) {
    let rounds: Vec<_> = ours
        .iter()
        .enumerate()
        .map(|(k, o)| ratio_rows(o, &[&floors[k], &floors[k + 1]]))
        .collect();
    let with = MONITORS + 1;
    for (k, rows) in rounds.iter().enumerate() {
        println!(
            "\n## Round {}: per-hop latency against the floors before and after it\n",
            k + 1
        );
        println!("| | ours µs | shape alone µs | ratio | shape + {with} readers µs | ratio |");
        println!("|---|---|---|---|---|---|");
        for (name, o, f0, f1) in rows {
            let alone = if f0.is_nan() {
                "– | –".to_string()
            } else {
                format!("{f0:.1} | {:.2}×", o / f0)
            };
            println!("| {name} | {o:.1} | {alone} | {f1:.1} | {:.2}× |", o / f1);
        }
    }
    println!("\n## Ratios against the shape with {with} readers, every round and their median\n");
    let heads: Vec<String> = (1..=rounds.len()).map(|k| format!("round {k}")).collect();
    println!("| | {} | median |", heads.join(" | "));
    println!("|---|{}---|", "---|".repeat(rounds.len()));
    for (i, (name, ..)) in rounds[0].iter().enumerate() {
        let each: Vec<f64> = rounds.iter().map(|r| r[i].1 / r[i].3).collect();
        let cells: Vec<String> = each.iter().map(|x| format!("{x:.2}×")).collect();
        println!(
            "| {name} | {} | **{:.2}×** |",
            cells.join(" | "),
            median(each)
        );
    }
}

// ---------------------------------------------------------------------------------------------
// The launcher's reaction to a killed child.

fn reaction() {
    println!("\n## The launcher's reaction to kill -9 of a child (real time)\n");
    println!("| killed | first other child stopped and reaped ms | launcher exited ms |");
    println!("|---|---|---|");
    for victim in ["planner", "decoupler", "driver-sim", "monitor"] {
        let dir = temp_dir(&format!("kill-{victim}"));
        let mut launch = Command::new(CABLEARM)
            .arg("launch")
            .arg("--record")
            .arg(dir.join("run.mcap"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("launch");
        let t0 = Instant::now();
        let mut kids = Vec::new();
        // All four by name (a child caught between fork and exec still has the launcher's).
        let names = ["planner", "decoupler", "driver-sim", "monitor"];
        while !names.iter().all(|n| kids.iter().any(|(_, k)| k == n)) {
            if let Some(status) = launch.try_wait().expect("wait") {
                panic!("the launch ended ({status}) before the whole set ran");
            }
            assert!(
                t0.elapsed() < Duration::from_secs(30),
                "the set did not start"
            );
            std::thread::sleep(Duration::from_millis(5));
            kids = children(launch.id());
        }
        // Let the mission run a little.
        std::thread::sleep(Duration::from_secs(2));
        let (pid, _) = kids
            .iter()
            .find(|(_, n)| n == victim)
            .cloned()
            .expect("victim");
        let others: Vec<u32> = kids
            .iter()
            .filter(|(_, n)| n != victim)
            .map(|(p, _)| *p)
            .collect();
        let killed = Instant::now();
        nix::sys::signal::kill(
            nix::unistd::Pid::from_raw(pid as i32),
            nix::sys::signal::Signal::SIGKILL,
        )
        .expect("kill");
        let mut first = None;
        let exited = loop {
            if first.is_none() && others.iter().any(|p| gone(*p)) {
                first = Some(killed.elapsed());
            }
            if let Some(status) = launch.try_wait().expect("wait") {
                assert!(!status.success(), "the launcher exited 0 after a kill");
                break killed.elapsed();
            }
            std::thread::sleep(Duration::from_micros(500));
        };
        let first = first.unwrap_or(exited);
        println!(
            "| {victim} | {:.1} | {:.1} |",
            first.as_secs_f64() * 1e3,
            exited.as_secs_f64() * 1e3
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
