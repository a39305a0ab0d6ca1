//! `viewer`: what `cablearm view` costs a real-time run. Pairs of runs of the whole mission,
//! one with no viewer and one with a viewer and a Foxglove client (a WebSocket client in this
//! process, subscribed to every channel the viewer advertises), in turn, no extra monitors in
//! either. From each recording, the decoupler's two hops; from the viewer, its CPU per second
//! of the run (scheduler statistics of all its threads) and the messages and bytes its client
//! received a second.

use std::collections::HashMap;
use std::io::{BufRead, BufReader};
use std::process::{Child, ChildStderr, Command, Stdio};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

use crate::quiet::{mark, Quiet};
use crate::realtime::{last_line, launch_watched};
use crate::recording::Recording;
use crate::stats::{median, pct, Pct};
use crate::{rounds, temp_dir, CABLEARM};

/// What the viewer's client received.
#[derive(Debug, Clone, Default)]
pub(crate) struct Served {
    /// Messages (channel data), in all and by topic.
    pub(crate) messages: u64,
    pub(crate) by_topic: HashMap<String, u64>,
    /// Bytes of the messages' payloads.
    pub(crate) bytes: u64,
    /// From the client's connection to the viewer's close, s.
    pub(crate) seconds: f64,
}

/// A viewer attached to a run, and its client on a thread of its own.
pub(crate) struct Attached {
    viewer: Option<Child>,
    client: Option<JoinHandle<Served>>,
}

impl Attached {
    /// Starts `cablearm view --run RUN` on a free port and connects a client to it.
    pub(crate) fn start(run: &str) -> Attached {
        let mut viewer = Command::new(CABLEARM)
            .args(["view", "--run", run, "--port", "0"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("viewer");
        let err = viewer.stderr.take().expect("viewer stderr");
        let client = std::thread::spawn(move || client(err));
        Attached {
            viewer: Some(viewer),
            client: Some(client),
        }
    }

    pub(crate) fn pid(&self) -> u32 {
        self.viewer.as_ref().map_or(0, |v| v.id())
    }

    /// Waits for the viewer to end with its run, and for its client: what it was served.
    pub(crate) fn finish(mut self) -> Served {
        let t0 = Instant::now();
        let mut viewer = self.viewer.take().expect("viewer");
        while viewer.try_wait().expect("viewer").is_none() {
            assert!(
                t0.elapsed() < Duration::from_secs(30),
                "the viewer did not end with its run"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        self.client
            .take()
            .expect("client")
            .join()
            .expect("viewer client")
    }
}

impl Drop for Attached {
    fn drop(&mut self) {
        if let Some(mut v) = self.viewer.take() {
            let pid = nix::unistd::Pid::from_raw(v.id() as i32);
            let _ = nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM);
            let _ = v.wait();
        }
    }
}

/// Connects to the viewer whose standard error is `err`, subscribes to every channel it
/// advertises, and counts what arrives until the viewer closes the connection.
fn client(err: ChildStderr) -> Served {
    let mut err = BufReader::new(err);
    let mut first = String::new();
    err.read_line(&mut first).expect("viewer's first line");
    let port = viewer::port_in_banner(&first).unwrap_or_else(|| panic!("no address in {first:?}"));
    // The rest of its output is drained, so it never blocks on a full pipe.
    std::thread::spawn(move || std::io::copy(&mut err, &mut std::io::sink()));
    let mut request = format!("ws://127.0.0.1:{port}/")
        .into_client_request()
        .expect("request");
    request.headers_mut().insert(
        "sec-websocket-protocol",
        "foxglove.sdk.v1".parse().expect("header"),
    );
    let (mut ws, _) = tungstenite::connect(request).expect("the viewer accepts");
    let t0 = Instant::now();
    let mut topics: HashMap<u32, String> = HashMap::new();
    let mut served = Served::default();
    loop {
        match ws.read() {
            Ok(Message::Text(text)) => {
                let v: serde_json::Value = serde_json::from_str(&text).expect("json");
                if v["op"] != "advertise" {
                    continue;
                }
                let mut subs = Vec::new();
                for c in v["channels"].as_array().expect("channels") {
                    let (id, topic) = (c["id"].as_u64().unwrap_or(0), &c["topic"]);
                    let sub = topics.len() as u32;
                    topics.insert(sub, topic.as_str().unwrap_or("?").to_string());
                    subs.push(serde_json::json!({"id": sub, "channelId": id}));
                }
                let msg = serde_json::json!({"op": "subscribe", "subscriptions": subs});
                ws.send(Message::Text(msg.to_string().into()))
                    .expect("subscribe");
            }
            Ok(Message::Binary(b)) if b.first() == Some(&1) && b.len() >= 13 => {
                let sub = u32::from_le_bytes(b[1..5].try_into().expect("four bytes"));
                served.messages += 1;
                served.bytes += (b.len() - 13) as u64;
                let topic = topics.get(&sub).cloned().unwrap_or_default();
                *served.by_topic.entry(topic).or_default() += 1;
            }
            Ok(Message::Close(_)) | Err(_) => break,
            Ok(_) => {}
        }
    }
    served.seconds = t0.elapsed().as_secs_f64();
    served
}

/// A figure of a run.
type Figure = fn(&Run) -> f64;

/// One run of the pair.
struct Run {
    with_viewer: bool,
    quiet: Quiet,
    decoupler: Pct,
    estimate: Pct,
    gaps: u64,
    /// The viewer's CPU, ms per second of the run.
    viewer_ms_per_s: f64,
    served: Option<Served>,
    stopped: Option<String>,
}

fn one(round: usize, with_viewer: bool) -> Run {
    let dir = temp_dir("viewer");
    let record = dir.join("run.mcap");
    let run = format!("bench-view-{}-{round}", std::process::id());
    let start = mark();
    let t0 = Instant::now();
    let (out, _, sched, served) = launch_watched(&run, &dir, &record, 0, with_viewer);
    let seconds = t0.elapsed().as_secs_f64();
    let quiet = start.since();
    let bytes = std::fs::read(&record).expect("recording");
    let rec = Recording::read(&bytes);
    let _ = std::fs::remove_dir_all(&dir);
    let stopped = (!out.status.success()).then(|| last_line(&out.stderr));
    Run {
        with_viewer,
        quiet,
        decoupler: pct(&mut rec.decoupler_hop.clone()),
        estimate: pct(&mut rec.estimate_hop.clone()),
        gaps: rec.streams.values().map(|s| s.gaps).sum(),
        viewer_ms_per_s: sched
            .get("viewer")
            .map_or(f64::NAN, |s| s.on_cpu_ns as f64 / 1e6 / seconds),
        served,
        stopped,
    }
}

pub(crate) fn viewer() {
    println!(
        "\n## The viewer's cost: the whole mission at 1 kHz, recorded, without and with `cablearm view` and a client subscribed to all it serves\n"
    );
    let mut runs = Vec::new();
    for round in 1..=rounds() {
        for with_viewer in [false, true] {
            runs.push(one(round, with_viewer));
        }
    }
    println!(
        "| round | viewer | load avg | other work (cores) | target → command p50 / p99 µs | state → estimate p50 / p99 µs | recorder gaps | viewer CPU ms/s | messages/s served | MB/s served |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (i, r) in runs.iter().enumerate() {
        let (msgs, mb) = r.served.as_ref().map_or((f64::NAN, f64::NAN), |s| {
            (
                s.messages as f64 / s.seconds,
                s.bytes as f64 / 1e6 / s.seconds,
            )
        });
        let note = r
            .stopped
            .as_ref()
            .map_or(String::new(), |w| format!(" (stopped: {w})"));
        println!(
            "| {} | {} | {:.2} | {:.2} | {:.1} / {:.1} | {:.1} / {:.1} | {} | {:.1} | {:.0} | {:.2} |{note}",
            i / 2 + 1,
            if r.with_viewer { "yes" } else { "no" },
            r.quiet.load,
            r.quiet.foreign,
            r.decoupler.p50,
            r.decoupler.p99,
            r.estimate.p50,
            r.estimate.p99,
            r.gaps,
            r.viewer_ms_per_s,
            msgs,
            mb
        );
    }
    let counted = |with: bool, f: Figure| {
        median(
            runs.iter()
                .filter(|r| r.with_viewer == with && r.stopped.is_none())
                .map(f)
                .collect(),
        )
    };
    println!("\nMedians over the runs that did not stop (with / without, ratio):\n");
    println!("| figure | without | with | ratio |\n|---|---|---|---|");
    let rows: [(&str, Figure); 4] = [
        ("target → command p50 µs", |r| r.decoupler.p50),
        ("target → command p99 µs", |r| r.decoupler.p99),
        ("state → estimate p50 µs", |r| r.estimate.p50),
        ("state → estimate p99 µs", |r| r.estimate.p99),
    ];
    for (name, f) in rows {
        let (a, b) = (counted(false, f), counted(true, f));
        println!("| {name} | {a:.1} | {b:.1} | {:.2} |", b / a);
    }
    if let Some(s) = runs.iter().rev().find_map(|r| r.served.as_ref()) {
        let mut topics: Vec<_> = s.by_topic.iter().collect();
        topics.sort();
        println!("\nServed by topic in the last run with a viewer (messages/s):\n");
        println!("| topic | messages/s |\n|---|---|");
        for (t, n) in topics {
            println!("| {t} | {:.1} |", *n as f64 / s.seconds);
        }
    }
}
