//! The floor: bare iceoryx2 in the pipeline's shape, measured with and without extra readers.

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;

use crate::cpu::{print_sched, Sched};
use crate::ping::{
    ping_config, ping_services, ping_writer, send_ping, Ping, PingService, PingWriter, LAST,
};
use crate::quiet::{mark, Quiet};
use crate::stats::{median, pct, Pct};
use crate::{
    cpus_awake, observer_priority, pings, priority, recorder_when_late, HOPS, PERIOD, PING_WORDS,
};
use scenario::RealtimeRole;

/// One floor measurement, in µs.
pub(crate) struct Floor {
    /// The relay's hops `ping/0 → ping/1` (as target → command) and `ping/2 → ping/3` (as
    /// state → estimate), with the gaps it saw.
    pub(crate) relay: [(Pct, u64); 2],
    /// A fresh `ping/1` to the `ping/2` of its step (as command → state).
    pub(crate) drive: Pct,
    /// Per stream, every reader's latency pooled (none without readers).
    pub(crate) watchers: Vec<(Pct, u64)>,
    /// Every reader's latency on every stream, apart: the figures the monitors' hop is the
    /// median of on our side, so both sides take the same statistic.
    pub(crate) per_reader: Vec<Pct>,
    /// What each ping process cost the processors, by name: `relay`, `drive`, `reader 1`, …
    pub(crate) sched: Vec<(String, Sched)>,
    /// The machine meanwhile.
    pub(crate) quiet: Quiet,
}

/// One hop as a ping process saw it: latencies (ns) and gaps.
type HopSeen = (Vec<i64>, u64);

/// Reads the JSON a ping process printed: per hop, (latencies ns, gaps); and its scheduler
/// statistics.
fn ping_output(child: Child) -> (Vec<HopSeen>, Sched) {
    let out = child.wait_with_output().expect("ping output");
    assert!(out.status.success(), "a ping process failed");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("ping json");
    let hops = v["hops"]
        .as_array()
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
        .collect();
    (hops, Sched::from_json(&v["sched"]))
}

/// Pings through the pipeline's shape at 1 kHz with `watchers` extra readers of every stream,
/// each process scheduled as the one in its place: the origin as the planner, the relay as
/// the decoupler, the drive as the drives, the first reader as the recorder's reader and the
/// others as the extra monitors ([`crate::observer_priority`]).
pub(crate) fn floor(when: &str, watchers: usize) -> Floor {
    let start = mark();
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
    let spawn = |role: &str, realtime: Option<RealtimeRole>| {
        let mut c = Command::new(&exe);
        c.env("CABLEARM_PING_ROLE", role)
            .env("CABLEARM_PING_PREFIX", &prefix)
            .stdout(Stdio::piped());
        let fifo = match realtime {
            Some(r) => priority(r),
            // An extra monitor's place.
            None if role == "watch" => observer_priority(),
            None => None,
        };
        match (fifo, realtime) {
            // The recorder's reader takes real time only while late.
            (Some(p), Some(RealtimeRole::Recorder)) if recorder_when_late() => {
                c.env("CABLEARM_PING_WHEN_LATE", p.to_string());
            }
            (Some(p), _) => {
                c.env("CABLEARM_PING_FIFO", p.to_string());
            }
            (None, _) => {}
        }
        if matches!(
            realtime,
            Some(RealtimeRole::Decoupler | RealtimeRole::Drives)
        ) && cpus_awake()
        {
            c.env("CABLEARM_PING_AWAKE", "1");
        }
        c.spawn().expect("ping process")
    };
    let relay = spawn("relay", Some(RealtimeRole::Decoupler));
    let drive = spawn("drive", Some(RealtimeRole::Drives));
    let watching: Vec<Child> = (0..watchers)
        .map(|k| spawn("watch", (k == 0).then_some(RealtimeRole::Recorder)))
        .collect();
    await_subscribers(&services, watchers);
    std::thread::sleep(Duration::from_millis(200));
    let sent = Instant::now();
    let (pings, origin_sched) = send_pings(&node, &origin);
    let mut floor = collect(relay, drive, watching);
    floor.sched.insert(0, ("origin".into(), origin_sched));
    floor.quiet = start.since();
    print_floor(when, pings, watchers, &floor, sent.elapsed().as_secs_f64());
    floor
}

/// Waits until every reader has subscribed: the relay reads ping/0 and ping/2, the drive
/// ping/1, and the watchers all four.
fn await_subscribers(services: &[PingService], watchers: usize) {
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
}

/// Sends the pings at 1 kHz, timed as the planner's ticks, then the last one; returns how many
/// and what the sending cost this thread.
fn send_pings(node: &Node<ipc::Service>, origin: &PingWriter) -> (u64, Sched) {
    bus::tight_timer_slack();
    let realtime = priority(RealtimeRole::Planner).map(|p| realtime::enter("origin", p, false));
    let before = Sched::this_thread();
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
        send_ping(origin, ping);
    }
    let spent = Sched::this_thread().since(&before);
    if realtime.is_some_and(|r| r.is_realtime()) {
        realtime::leave(0);
    }
    (pings, spent)
}

/// What the ping processes saw, once each has printed it and ended: the watchers' pooled by
/// stream.
fn collect(relay: Child, drive: Child, watching: Vec<Child>) -> Floor {
    let stats = |(mut lat, gaps): HopSeen| (pct(&mut lat), gaps);
    let (relayed, relay_sched) = ping_output(relay);
    let mut relayed = relayed.into_iter().map(stats);
    let relay = [
        relayed.next().expect("hop A"),
        relayed.next().expect("hop C"),
    ];
    let (mut driven, drive_sched) = ping_output(drive);
    let drive = stats(driven.remove(0)).0;
    let mut sched = vec![("relay".into(), relay_sched), ("drive".into(), drive_sched)];
    let mut pooled: Vec<HopSeen> = (0..HOPS).map(|_| (Vec::new(), 0)).collect();
    let mut per_reader = Vec::new();
    for (k, w) in watching.into_iter().enumerate() {
        let (hops, s) = ping_output(w);
        sched.push((format!("reader {}", k + 1), s));
        for (k, (mut lat, gaps)) in hops.into_iter().enumerate() {
            pooled[k].0.extend_from_slice(&lat);
            per_reader.push(pct(&mut lat));
            pooled[k].1 += gaps;
        }
    }
    let watchers = pooled
        .into_iter()
        .filter(|(lat, _)| !lat.is_empty())
        .map(stats)
        .collect();
    Floor {
        relay,
        drive,
        watchers,
        per_reader,
        sched,
        quiet: Quiet::default(),
    }
}

fn print_floor(when: &str, pings: u64, watchers: usize, floor: &Floor, seconds: f64) {
    println!(
        "\n## Floor ({when}): bare iceoryx2 in the pipeline's shape, {pings} pings at 1 kHz, \
         {watchers} extra readers of every stream\n"
    );
    println!("{}\n", floor.quiet);
    println!("| hop | samples | gaps | p50 µs | p99 µs | max µs |");
    println!("|---|---|---|---|---|---|");
    let row = |name: &str, p: &Pct, gaps: u64| {
        println!(
            "| {name} | {} | {gaps} | {:.1} | {:.1} | {:.1} |",
            p.n, p.p50, p.p99, p.max
        )
    };
    let relay = &floor.relay;
    row(
        "ping/0 → ping/1 (relay, as target → command)",
        &relay[0].0,
        relay[0].1,
    );
    row(
        "ping/1 → ping/2 (drive step, as command → state)",
        &floor.drive,
        0,
    );
    row(
        "ping/2 → ping/3 (relay, as state → estimate)",
        &relay[1].0,
        relay[1].1,
    );
    for (k, (p, gaps)) in floor.watchers.iter().enumerate() {
        row(&format!("ping/{k} → {watchers} readers"), p, *gaps);
    }
    if !floor.per_reader.is_empty() {
        println!(
            "\nEach reader on each stream apart, the median of their p50 / p99 (the statistic of \
             the monitors' hop): {:.1} / {:.1} µs",
            reader_median(floor, |p| p.p50),
            reader_median(floor, |p| p.p99)
        );
    }
    print_sched(floor.sched.iter().map(|(n, s)| (n.as_str(), s)), seconds);
}

/// The median over streams and readers of each one's `at` (µs), as the monitors' hop is taken
/// on our side: NaN without readers.
pub(crate) fn reader_median(floor: &Floor, at: fn(&Pct) -> f64) -> f64 {
    median(floor.per_reader.iter().map(at).collect())
}
