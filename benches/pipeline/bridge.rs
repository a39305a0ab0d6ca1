//! `bridge`: the bridge between two hosts, as two network namespaces on this machine (the
//! same veth for every figure). Each round, in turn:
//!
//! - bare Zenoh alone: a publisher on host A and a subscriber on host B (this binary again, in
//!   each namespace) carrying the traffic a bridge carries at 1 kHz ([`MIX`]: four streams at
//!   their bridged sizes and phases), with the bridge's Zenoh settings (TCP, express, drop):
//!   publish to arrival, stamped in Zenoh's callback as the mirror stamps a bridged sample;
//! - a real-time run on host A without a bridge (the control path's baseline) with bare Zenoh
//!   beside it, and again with the bare publisher and subscriber under `SCHED_FIFO`: the
//!   baselines of the bridge at each priority;
//! - the run with a bridge at `SCHED_FIFO` (the launch's default) and host B's recording monitor
//!   (`monitor --connect --realtime`, its mirror's threads under `SCHED_FIFO` too) at the same
//!   priority, and with both at the normal priority: publish on host A's
//!   bus to arrival on host B (the link's latency the mirror measures), the bridge's put to
//!   arrival, and on to host B's monitor; the gaps on both hosts; the bridge's CPU a second;
//!   the control path's hops beside the baseline's;
//! - the FIFO bridge's run again with the link cut for [`CUT`]: the control path's hops and
//!   gaps, host B's outage.
//!
//! Then the FIFO bridge at 2, 2.5, 4 and 5 kHz (`CABLEARM_BENCH_RATES`, e.g. `2000,4000`, or
//! empty for none), `CABLEARM_BENCH_ROUNDS` runs each: the gaps at each rate. The host's clock is one, so latencies across the namespaces need no offset.

use std::io::Read;
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use zenoh::Wait;

// The link's cut is the tests' business.
#[allow(dead_code)]
#[path = "../../tests/common/hosts.rs"]
mod hosts;

use crate::cpu::{children_of, Watch};
use crate::quiet::mark;
use crate::recording::Recording;
use crate::rounds;
use crate::stats::{median, pct};
use hosts::Hosts;

/// Control ticks the bare publisher sends (each one sample of every stream of [`MIX`]).
const BARE_TICKS: usize = 5000;

/// The traffic the bridge carries in a run at 1 kHz, which the bare baseline carries too: each
/// tick one sample of each of these streams, at its bridged size (header, CDR header, body),
/// at about the phase it has in the run (µs after the tick): the planner's target at the tick,
/// the decoupler's command soon after, the drives' state at their 0.4 ms sync shift and the
/// decoupler's estimate soon after that.
const MIX: [(bus::Stream, u64); 4] = [
    (bus::Stream::JointTarget, 0),
    (bus::Stream::CableCommand, 30),
    (bus::Stream::CableState, 400),
    (bus::Stream::JointEstimate, 430),
];

/// A Zenoh session to `e`, opened under `SCHED_FIFO` at `CABLEARM_ZENOH_FIFO` if that is set,
/// so every thread it starts takes that policy.
fn open_at_priority(e: &bridge::Endpoints) -> zenoh::Session {
    if let Some(p) = std::env::var("CABLEARM_ZENOH_FIFO")
        .ok()
        .and_then(|p| p.parse().ok())
    {
        realtime::enter_inherited("bare zenoh", p, false);
    }
    e.open().expect("session")
}

/// The bare Zenoh roles, run in a namespace by [`bare`]: `pub` listens on `endpoint`, waits
/// for a subscriber of every key and sends [`MIX`] for [`BARE_TICKS`] ticks; `sub` connects,
/// receives and prints the latencies (ns, one per line).
pub(crate) fn role(role: &str) {
    let endpoint = std::env::var("CABLEARM_ZENOH_ENDPOINT").expect("endpoint");
    let key = |s: bus::Stream| format!("cablearm/bare/arm/{}", s.name());
    match role {
        "zenoh-pub" => {
            let e = bridge::Endpoints {
                listen: vec![endpoint],
                ..Default::default()
            };
            // As a launched bridge runs: every thread, Zenoh's too, under SCHED_FIFO.
            let session = open_at_priority(&e);
            let publishers: Vec<_> = MIX
                .iter()
                .map(|&(s, phase)| {
                    let p = session
                        .declare_publisher(key(s))
                        .congestion_control(zenoh::qos::CongestionControl::Drop)
                        .express(true)
                        .wait()
                        .expect("publisher");
                    (p, bridge::wire::HEADER_LEN + 4 + s.size(), phase)
                })
                .collect();
            for (p, _, _) in &publishers {
                while !p.matching_status().wait().expect("matching").matching() {
                    std::thread::sleep(Duration::from_millis(10));
                }
            }
            std::thread::sleep(Duration::from_millis(200));
            let start = Instant::now();
            for k in 0..BARE_TICKS {
                for (p, size, phase) in &publishers {
                    let due = start + Duration::from_micros(k as u64 * 1000 + phase);
                    if let Some(d) = due.checked_duration_since(Instant::now()) {
                        std::thread::sleep(d);
                    }
                    let mut payload = vec![0u8; *size];
                    payload[..8].copy_from_slice(&bus::Time::now().as_nanos().to_le_bytes());
                    p.put(payload).wait().expect("put");
                }
            }
            std::thread::sleep(Duration::from_millis(500));
        }
        _ => {
            let e = bridge::Endpoints {
                connect: vec![endpoint],
                ..Default::default()
            };
            // As host B's monitor runs with `--realtime`: its mirror's threads under SCHED_FIFO.
            let session = open_at_priority(&e);
            // Stamped in Zenoh's callback, where the mirror stamps a bridged sample's arrival.
            let (tx, rx) = std::sync::mpsc::channel::<i64>();
            let _sub = session
                .declare_subscriber("cablearm/bare/arm/*")
                .callback(move |s| {
                    let now = bus::Time::now().as_nanos();
                    let b = s.payload().to_bytes();
                    let sent = i64::from_le_bytes(b[..8].try_into().expect("8 bytes"));
                    let _ = tx.send(now - sent);
                })
                .wait()
                .expect("subscriber");
            for _ in 0..BARE_TICKS * MIX.len() {
                let Ok(latency) = rx.recv_timeout(Duration::from_secs(20)) else {
                    break;
                };
                println!("{latency}");
            }
        }
    }
}

/// Publish → arrival of bare Zenoh over the hosts' veth, ns; fewer than sent if some were lost.
/// With `fifo`, the publisher and the subscriber run under `SCHED_FIFO` at `fifo`, as a
/// launched bridge and a `--realtime` remote monitor do.
fn bare(hosts: &Hosts, port: u16, fifo: Option<i32>) -> Vec<i64> {
    let exe = std::env::current_exe().expect("bench binary");
    let exe = exe.to_str().expect("path");
    let at = |ns: &str, role: &str, endpoint: String| {
        hosts
            .on(ns, exe, &[])
            .env("CABLEARM_ZENOH_ROLE", role)
            .env(
                "CABLEARM_ZENOH_FIFO",
                fifo.map_or(String::new(), |p| p.to_string()),
            )
            .env("CABLEARM_ZENOH_ENDPOINT", endpoint)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("bare zenoh")
    };
    let sub = at(
        &hosts.b,
        "zenoh-sub",
        format!("tcp/{}:{port}", hosts.addr_a),
    );
    let mut publisher = at(&hosts.a, "zenoh-pub", format!("tcp/0.0.0.0:{port}"));
    let out = sub.wait_with_output().expect("subscriber");
    let _ = publisher.wait();
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.parse().ok())
        .collect()
}

/// What one run measured.
struct Run {
    local: Recording,
    /// Host B's monitor summary (with a bridge).
    remote: Option<serde_json::Value>,
    /// The bridge's CPU per second of the run (ms/s).
    bridge_ms_per_s: f64,
    stopped: Option<String>,
}

/// What runs beside host A's real-time run.
#[derive(Clone, Copy, PartialEq)]
enum Remote {
    /// Nothing: no bridge, no host B.
    None,
    /// A bridge, and host B's recording monitor.
    Monitor,
    /// The same, and the link cut for [`CUT`] once host B has recorded a while.
    Cut,
}

/// The higher rates run, Hz: `CABLEARM_BENCH_RATES` (comma-separated, empty for none), else
/// 2, 2.5, 4 and 5 kHz.
fn rates() -> Vec<u32> {
    match std::env::var("CABLEARM_BENCH_RATES") {
        Ok(list) => list
            .split(',')
            .filter(|r| !r.trim().is_empty())
            .map(|r| r.trim().parse().expect("CABLEARM_BENCH_RATES: rates in Hz"))
            .collect(),
        Err(_) => vec![2000, 2500, 4000, 5000],
    }
}

/// How long [`Remote::Cut`] cuts the link.
const CUT: Duration = Duration::from_secs(3);

/// A real-time run of a 10 s mission at `rate` Hz on host A, with `remote` beside it; host B's
/// monitor under `SCHED_FIFO` at `b_fifo` (`--realtime`, which takes its mirror's threads too).
fn run(
    hosts: &Hosts,
    dir: &Path,
    tag: &str,
    rate: u32,
    (remote, b_fifo): (Remote, Option<i32>),
    scenario: &str,
) -> Run {
    let bridged = remote != Remote::None;
    let record = dir.join(format!("{tag}-local.mcap"));
    let remote_record = dir.join(format!("{tag}-remote.mcap"));
    let summary = dir.join(format!("{tag}-remote.json"));
    let scenario = dir.join(scenario);
    let run_id = format!("bb{}{tag}", std::process::id());
    let rate_s = rate.to_string();
    let monitor = bridged.then(|| {
        let mut m = hosts.remote_monitor(&remote_record, &summary);
        if let Some(p) = b_fifo {
            m.args(["--realtime", &p.to_string()]);
        }
        m.stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("remote monitor")
    });
    let mut args = vec![
        "launch",
        "--run",
        &run_id,
        "--rate",
        &rate_s,
        "--scenario",
        scenario.to_str().expect("path"),
        "--record",
        record.to_str().expect("path"),
    ];
    if bridged {
        args.extend([
            "--bridge-listen",
            "tcp/0.0.0.0:7447",
            "--bridge-wait-for-remote",
        ]);
    }
    let mut launch = hosts
        .cablearm(&hosts.a, &args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("launch");
    let launcher = launch.id();
    let watch = Watch::start(5, move || {
        children_of(launcher)
            .into_iter()
            .filter(|(n, _)| n == "bridge")
            .collect()
    });
    let t0 = Instant::now();
    let mut err = String::new();
    let status = std::thread::scope(|s| {
        if remote == Remote::Cut {
            s.spawn(|| {
                // Once host B has recorded about 2 s of the mission.
                while std::fs::metadata(&remote_record).map_or(0, |m| m.len()) < 2_000_000 {
                    if t0.elapsed() > Duration::from_secs(60) {
                        return;
                    }
                    std::thread::sleep(Duration::from_millis(50));
                }
                hosts.link(false);
                std::thread::sleep(CUT);
                hosts.link(true);
            });
        }
        if let Some(mut e) = launch.stderr.take() {
            let _ = e.read_to_string(&mut err);
        }
        launch.wait().expect("launch")
    });
    let seconds = t0.elapsed().as_secs_f64();
    let sched = watch.finish();
    let remote = monitor.map(|mut m| {
        let t = Instant::now();
        while m.try_wait().expect("monitor").is_none() && t.elapsed() < Duration::from_secs(30) {
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = m.kill();
        let _ = m.wait();
        std::fs::read(&summary)
            .ok()
            .and_then(|b| serde_json::from_slice(&b).ok())
            .unwrap_or(serde_json::Value::Null)
    });
    let stopped = (!status.success()).then(|| crate::realtime::last_line(err.as_bytes()));
    let local = match std::fs::read(&record) {
        Ok(bytes) if !bytes.is_empty() && stopped.is_none() => Recording::read(&bytes),
        _ => Recording::default(),
    };
    let _ = std::fs::remove_file(&record);
    let _ = std::fs::remove_file(&remote_record);
    Run {
        local,
        remote,
        bridge_ms_per_s: sched
            .get("bridge")
            .map_or(f64::NAN, |s| s.on_cpu_ns as f64 / 1e6 / seconds),
        stopped,
    }
}

fn gaps(v: &serde_json::Value) -> u64 {
    v["streams"].as_object().map_or(0, |o| {
        o.values().map(|s| s["gaps"].as_u64().unwrap_or(0)).sum()
    })
}

fn local_gaps(r: &Recording) -> u64 {
    r.streams.values().map(|s| s.gaps).sum()
}

/// `run` with bare Zenoh on `port` beside it (its publisher at `fifo`, see [`bare`]): the run
/// and the bare latencies (ns).
fn with_bare(
    hosts: &Hosts,
    port: u16,
    fifo: Option<i32>,
    run: impl FnOnce() -> Run + Send,
) -> (Run, Vec<i64>) {
    std::thread::scope(|s| {
        let bare = s.spawn(|| bare(hosts, port, fifo));
        let r = run();
        (r, bare.join().expect("bare beside"))
    })
}

/// Host B's link latency (A's bus → B) and the bridge's put → B share, p50 and p99 µs.
fn link_figures(r: &Run) -> [f64; 4] {
    let v = r.remote.clone().unwrap_or_default();
    let f = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    let (l, w) = (&v["link"]["link_latency_us"], &v["link"]["wire_latency_us"]);
    [f(&l["p50"]), f(&l["p99"]), f(&w[0]), f(&w[1])]
}

pub(crate) fn bridge() {
    println!("\n## The bridge between two hosts (two network namespaces, one veth)\n");
    let hosts = Hosts::new(3);
    // Not under /tmp, which each host has to itself.
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("bench-bridge-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("bench dir");
    let mission = "[[mission.segments]]\nkind = \"arc\"\nvia_mm = [1999.726, 14.808, 14.808]\n\
                   to_mm = [1998.904, 29.606, 29.606]\nduration_s = 10\n";
    std::fs::write(dir.join("mission.toml"), mission).expect("scenario");
    std::fs::write(
        dir.join("normal.toml"),
        format!("{mission}[realtime]\nbridge = false\n"),
    )
    .expect("scenario");
    // At 4 kHz the drives' default sync shift (0.4 ms) is longer than the period.
    std::fs::write(
        dir.join("fast.toml"),
        format!("{mission}[drives]\nsync_shift_ms = 0.1\n"),
    )
    .expect("scenario");
    // A launched bridge's priority in the default `[realtime]`.
    let fifo = scenario::RealtimeConfig::default().priority_of(scenario::RealtimeRole::Bridge);
    println!(
        "Latency, p50 / p99 µs (samples). Bare Zenoh beside the run without a bridge, its publisher and subscriber at the normal priority, and both under SCHED_FIFO {fifo}; the bridge under SCHED_FIFO {fifo} (the launch's default) with host B's monitor `--realtime {fifo}`, and both at the normal priority, in runs of their own:\n"
    );
    println!("| round | load avg | other work (cores) | bare Zenoh alone | bare beside the run | bare beside the run, FIFO | FIFO bridge: A's bus → B | put → B | normal bridge: A's bus → B | put → B |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let mut ratios: Vec<[f64; 8]> = Vec::new();
    let mut rounds_seen = Vec::new();
    for round in 1..=rounds() {
        let quiet = mark();
        let mut b = bare(&hosts, 7450, None);
        let bp = pct(&mut b);
        let scene = |tag: &str, remote: Remote, sc: &'static str| {
            let tag = format!("{round}{tag}");
            let hosts = &hosts;
            let dir = &dir;
            // Host B's monitor at the bridge's priority when the bridge has one.
            let b_fifo = (sc == "mission.toml").then_some(fifo);
            move || run(hosts, dir, &tag, 1000, (remote, b_fifo), sc)
        };
        let (plain, mut bare_normal) =
            with_bare(&hosts, 7451, None, scene("p", Remote::None, "mission.toml"));
        let (plain_fifo, mut bare_fifo) = with_bare(
            &hosts,
            7452,
            Some(fifo),
            scene("q", Remote::None, "mission.toml"),
        );
        let with_fifo = scene("f", Remote::Monitor, "mission.toml")();
        let with_normal = scene("n", Remote::Monitor, "normal.toml")();
        let cut = scene("c", Remote::Cut, "mission.toml")();
        let q = quiet.since();
        let (pn, pf) = (pct(&mut bare_normal), pct(&mut bare_fifo));
        let (lf, ln) = (link_figures(&with_fifo), link_figures(&with_normal));
        let note = [
            &plain.stopped,
            &plain_fifo.stopped,
            &with_fifo.stopped,
            &with_normal.stopped,
            &cut.stopped,
        ]
        .iter()
        .filter_map(|s| s.as_ref())
        .map(|s| format!(" (stopped: {s})"))
        .collect::<String>();
        let two = |p50: f64, p99: f64| format!("{p50:.1} / {p99:.1}");
        println!(
            "| {round} | {:.2} | {:.2} | {} ({}) | {} ({}) | {} ({}) | {} | {} | {} | {} |{note}",
            q.load,
            q.foreign,
            two(bp.p50, bp.p99),
            bp.n,
            two(pn.p50, pn.p99),
            pn.n,
            two(pf.p50, pf.p99),
            pf.n,
            two(lf[0], lf[1]),
            two(lf[2], lf[3]),
            two(ln[0], ln[1]),
            two(ln[2], ln[3]),
        );
        if note.is_empty() {
            ratios.push([
                lf[0] / pf.p50,
                lf[1] / pf.p99,
                lf[2] / pf.p50,
                lf[3] / pf.p99,
                ln[0] / pn.p50,
                ln[1] / pn.p99,
                ln[2] / pn.p50,
                ln[3] / pn.p99,
            ]);
        }
        rounds_seen.push((round, plain, with_fifo, with_normal, cut, note));
    }
    let m = |i: usize| median(ratios.iter().map(|r| r[i]).collect());
    println!(
        "\nMedians over the rounds that did not stop. The FIFO bridge against bare Zenoh under FIFO: A's bus → B p50 {:.2}x, p99 {:.2}x; put → B p50 {:.2}x, p99 {:.2}x. The normal-priority bridge against bare Zenoh at the normal priority: A's bus → B p50 {:.2}x, p99 {:.2}x; put → B p50 {:.2}x, p99 {:.2}x.",
        m(0),
        m(1),
        m(2),
        m(3),
        m(4),
        m(5),
        m(6),
        m(7)
    );
    println!("\nThroughput and cost:\n");
    println!("| round | B's monitor, estimates p50 / p99 µs (received): FIFO, normal | gaps A / B: FIFO, normal | bridge CPU ms/s: FIFO, normal |");
    println!("|---|---|---|---|");
    let f = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    let mut cpu = Vec::new();
    for (round, _, fifo, normal, _, note) in &rounds_seen {
        let est = |r: &Run| {
            let v = r.remote.clone().unwrap_or_default();
            let e = &v["streams"]["/arm/joint_estimate"];
            format!(
                "{:.1} / {:.1} ({})",
                f(&e["latency_us"]["p50"]),
                f(&e["latency_us"]["p99"]),
                e["received"]
            )
        };
        let g = |r: &Run| {
            format!(
                "{} / {}",
                local_gaps(&r.local),
                gaps(&r.remote.clone().unwrap_or_default())
            )
        };
        println!(
            "| {round} | {}, {} | {}, {} | {:.1}, {:.1} |{note}",
            est(fifo),
            est(normal),
            g(fifo),
            g(normal),
            fifo.bridge_ms_per_s,
            normal.bridge_ms_per_s
        );
        if note.is_empty() {
            cpu.push(fifo.bridge_ms_per_s);
        }
    }
    println!("\nThe FIFO bridge's CPU, median: {:.1} ms/s.", median(cpu));
    println!(
        "\nThe control path on host A (from its recording): no bridge; a FIFO bridge with host B's monitor; a normal one; the FIFO one with the link cut for {} s:\n",
        CUT.as_secs()
    );
    println!("| round | target → command p50 / p99 µs: none, FIFO, normal, cut | state → estimate p50 / p99 µs: none, FIFO, normal, cut | gaps on A: none / FIFO / normal / cut | cut run on B: outages, longest s, gaps |");
    println!("|---|---|---|---|---|");
    for (round, plain, fifo, normal, cut, note) in &rounds_seen {
        let runs = [plain, fifo, normal, cut];
        let hop = |pick: fn(&Recording) -> &Vec<i64>| {
            runs.iter()
                .map(|r| {
                    let mut v = pick(&r.local).clone();
                    let p = pct(&mut v);
                    format!("{:.1} / {:.1}", p.p50, p.p99)
                })
                .collect::<Vec<_>>()
                .join(", ")
        };
        let rc = cut.remote.clone().unwrap_or_default();
        println!(
            "| {round} | {} | {} | {} | {}, {:.1}, {} |{note}",
            hop(|r| &r.decoupler_hop),
            hop(|r| &r.estimate_hop),
            runs.iter()
                .map(|r| local_gaps(&r.local).to_string())
                .collect::<Vec<_>>()
                .join(" / "),
            rc["link"]["outages"],
            f(&rc["link"]["longest_outage_s"]),
            gaps(&rc),
        );
    }
    let rates = rates();
    if rates.is_empty() {
        return;
    }
    println!(
        "\nHigher rates, with a FIFO bridge and host B's monitor (every stream at the control rate), {} runs each:\n",
        rounds()
    );
    println!(
        "| rate Hz | run | load avg | estimates on B | gaps A / B | B's link p99 µs | ended |"
    );
    println!("|---|---|---|---|---|---|---|");
    let mut clean = Vec::new();
    for rate in rates {
        let mut all = true;
        for k in 1..=rounds() {
            let quiet = mark();
            let r = run(
                &hosts,
                &dir,
                &format!("r{rate}-{k}"),
                rate,
                (Remote::Monitor, Some(fifo)),
                "fast.toml",
            );
            let q = quiet.since();
            let remote = r.remote.clone().unwrap_or_default();
            let (ga, gb) = (local_gaps(&r.local), gaps(&remote));
            all &= r.stopped.is_none() && ga == 0 && gb == 0 && remote["link"].is_object();
            println!(
                "| {rate} | {k} | {:.2} | {} | {ga} / {gb} | {:.1} | {} |",
                q.load,
                remote["streams"]["/arm/joint_estimate"]["received"],
                f(&remote["link"]["link_latency_us"]["p99"]),
                r.stopped.as_deref().unwrap_or("ok"),
            );
        }
        clean.push((rate, all));
    }
    let best = clean
        .iter()
        .take_while(|(_, ok)| *ok)
        .last()
        .map(|(r, _)| *r);
    println!(
        "\nThe largest rate with 0 gaps on both hosts in every run: {}.",
        best.map_or("none above 1 kHz".to_string(), |r| format!("{r} Hz"))
    );
}
