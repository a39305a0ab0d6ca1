//! `bridge`: the bridge between two hosts, as two network namespaces on this machine (the
//! same veth for every figure). Each round, in turn:
//!
//! - bare Zenoh: a publisher on host A and a subscriber on host B (this binary again, in each
//!   namespace), a payload the size of a bridged joint estimate at 1 kHz, with the bridge's
//!   Zenoh settings (TCP, express, drop): publish to arrival;
//! - a real-time run on host A without a bridge: the control path's hops, the baseline;
//! - the same run with a bridge and a recording monitor on host B (`monitor --connect`):
//!   publish on host A's bus to arrival on host B (the link's latency the mirror measures), and
//!   on to host B's monitor; the gaps on both hosts; the bridge's CPU a second; the control
//!   path's hops beside the baseline's.
//!
//! Then the same run with a bridge at 2 and 4 kHz: the gaps at each rate. The host's clock is
//! one, so latencies across the namespaces need no offset.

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

/// Samples the bare publisher sends.
const BARE_SAMPLES: usize = 5000;

/// The bare Zenoh roles, run in a namespace by [`bare`]: `pub` listens on `endpoint`, waits
/// for a subscriber and sends; `sub` connects, receives and prints the latencies (ns, one per
/// line).
pub(crate) fn role(role: &str) {
    let endpoint = std::env::var("CABLEARM_ZENOH_ENDPOINT").expect("endpoint");
    let size = bridge::wire::HEADER_LEN + 4 + bus::Stream::JointEstimate.size();
    let key = "cablearm/bare/arm/joint_estimate";
    match role {
        "zenoh-pub" => {
            let e = bridge::Endpoints {
                listen: vec![endpoint],
                ..Default::default()
            };
            let session = e.open().expect("session");
            let p = session
                .declare_publisher(key)
                .congestion_control(zenoh::qos::CongestionControl::Drop)
                .express(true)
                .wait()
                .expect("publisher");
            while !p.matching_status().wait().expect("matching").matching() {
                std::thread::sleep(Duration::from_millis(10));
            }
            std::thread::sleep(Duration::from_millis(200));
            let start = Instant::now();
            for k in 0..BARE_SAMPLES {
                let due = start + Duration::from_millis(k as u64);
                if let Some(d) = due.checked_duration_since(Instant::now()) {
                    std::thread::sleep(d);
                }
                let mut payload = vec![0u8; size];
                payload[..8].copy_from_slice(&bus::Time::now().as_nanos().to_le_bytes());
                p.put(payload).wait().expect("put");
            }
            std::thread::sleep(Duration::from_millis(500));
        }
        _ => {
            let e = bridge::Endpoints {
                connect: vec![endpoint],
                ..Default::default()
            };
            let session = e.open().expect("session");
            let sub = session.declare_subscriber(key).wait().expect("subscriber");
            let mut got = 0;
            while got < BARE_SAMPLES {
                let Ok(Some(s)) = sub.recv_timeout(Duration::from_secs(20)) else {
                    break;
                };
                let now = bus::Time::now().as_nanos();
                let b = s.payload().to_bytes();
                let sent = i64::from_le_bytes(b[..8].try_into().expect("8 bytes"));
                println!("{}", now - sent);
                got += 1;
            }
        }
    }
}

/// Publish → arrival of bare Zenoh over the hosts' veth, ns; fewer than sent if some were lost.
fn bare(hosts: &Hosts, port: u16) -> Vec<i64> {
    let exe = std::env::current_exe().expect("bench binary");
    let exe = exe.to_str().expect("path");
    let at = |ns: &str, role: &str, endpoint: String| {
        hosts
            .on(ns, exe, &[])
            .env("CABLEARM_ZENOH_ROLE", role)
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

/// A real-time run of a 10 s mission at `rate` Hz on host A, with a bridge and host B's
/// monitor when `bridged`.
fn run(hosts: &Hosts, dir: &Path, tag: &str, rate: u32, bridged: bool, scenario: &str) -> Run {
    let record = dir.join(format!("{tag}-local.mcap"));
    let remote_record = dir.join(format!("{tag}-remote.mcap"));
    let summary = dir.join(format!("{tag}-remote.json"));
    let scenario = dir.join(scenario);
    let run_id = format!("bb{}{tag}", std::process::id());
    let rate_s = rate.to_string();
    let monitor = bridged.then(|| {
        hosts
            .remote_monitor(&remote_record, &summary)
            .stdout(Stdio::null())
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
    if let Some(mut e) = launch.stderr.take() {
        let _ = e.read_to_string(&mut err);
    }
    let status = launch.wait().expect("launch");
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
    // At 4 kHz the drives' default sync shift (0.4 ms) is longer than the period.
    std::fs::write(
        dir.join("fast.toml"),
        format!("{mission}[drives]\nsync_shift_ms = 0.1\n"),
    )
    .expect("scenario");
    println!(
        "| round | load avg | other work (cores) | bare Zenoh p50 / p99 µs: alone, beside the run (received) | bridge: A's bus → B p50 / p99 µs | of which the bridge's put → B | → B's monitor p50 / p99 µs (estimates) | gaps A / B | bridge CPU ms/s | target → command p50 / p99 µs without / with | state → estimate p50 / p99 µs without / with |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let (mut ratios50, mut ratios99) = (Vec::new(), Vec::new());
    let mut cpu = Vec::new();
    for round in 1..=rounds() {
        let quiet = mark();
        let mut b = bare(&hosts, 7450);
        let bare_n = b.len();
        let bp = pct(&mut b);
        // Bare Zenoh again, beside the same real-time run without a bridge: the conditions the
        // bridge works in.
        let (plain, mut beside) = std::thread::scope(|s| {
            let beside = s.spawn(|| bare(&hosts, 7451));
            let plain = run(
                &hosts,
                &dir,
                &format!("{round}p"),
                1000,
                false,
                "mission.toml",
            );
            (plain, beside.join().expect("bare beside"))
        });
        let beside_n = beside.len();
        let bb = pct(&mut beside);
        let with = run(
            &hosts,
            &dir,
            &format!("{round}b"),
            1000,
            true,
            "mission.toml",
        );
        let q = quiet.since();
        let remote = with.remote.clone().unwrap_or_default();
        let link = &remote["link"]["link_latency_us"];
        let est = &remote["streams"]["/arm/joint_estimate"]["latency_us"];
        let f = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
        let (l50, l99) = (f(&link["p50"]), f(&link["p99"]));
        let wire = &remote["link"]["wire_latency_us"];
        let hops = |r: &Recording| {
            let mut d = r.decoupler_hop.clone();
            let mut e = r.estimate_hop.clone();
            (pct(&mut d), pct(&mut e))
        };
        let (pd, pe) = hops(&plain.local);
        let (wd, we) = hops(&with.local);
        let note = [&plain.stopped, &with.stopped]
            .iter()
            .filter_map(|s| s.as_ref())
            .map(|s| format!(" (stopped: {s})"))
            .collect::<String>();
        println!(
            "| {round} | {:.2} | {:.2} | {:.1} / {:.1} ({bare_n}), {:.1} / {:.1} ({beside_n}) | {l50:.1} / {l99:.1} | {:.1} / {:.1} | {:.1} / {:.1} ({}) | {} / {} | {:.1} | {:.1} / {:.1} vs {:.1} / {:.1} | {:.1} / {:.1} vs {:.1} / {:.1} |{note}",
            q.load,
            q.foreign,
            bp.p50,
            bp.p99,
            bb.p50,
            bb.p99,
            f(&wire[0]),
            f(&wire[1]),
            f(&est["p50"]),
            f(&est["p99"]),
            remote["streams"]["/arm/joint_estimate"]["received"],
            local_gaps(&with.local),
            gaps(&remote),
            with.bridge_ms_per_s,
            pd.p50,
            pd.p99,
            wd.p50,
            wd.p99,
            pe.p50,
            pe.p99,
            we.p50,
            we.p99,
        );
        if with.stopped.is_none() {
            ratios50.push([l50 / bp.p50, l50 / bb.p50]);
            ratios99.push([l99 / bp.p99, l99 / bb.p99]);
            cpu.push(with.bridge_ms_per_s);
        }
    }
    let m = |v: &[[f64; 2]], i: usize| median(v.iter().map(|r| r[i]).collect());
    println!(
        "\nMedians over the rounds that did not stop: bridge / bare Zenoh alone p50 {:.2}x, p99 {:.2}x; bridge / bare Zenoh beside the run p50 {:.2}x, p99 {:.2}x; bridge CPU {:.1} ms/s.",
        m(&ratios50, 0),
        m(&ratios99, 0),
        m(&ratios50, 1),
        m(&ratios99, 1),
        median(cpu)
    );
    println!("\nHigher rates, with a bridge (every stream at the control rate):\n");
    println!("| rate Hz | load avg | estimates on B | gaps A / B | B's link p99 µs | ended |");
    println!("|---|---|---|---|---|---|");
    for rate in [2000, 4000] {
        let quiet = mark();
        let r = run(&hosts, &dir, &format!("r{rate}"), rate, true, "fast.toml");
        let q = quiet.since();
        let remote = r.remote.clone().unwrap_or_default();
        println!(
            "| {rate} | {:.2} | {} | {} / {} | {:.1} | {} |",
            q.load,
            remote["streams"]["/arm/joint_estimate"]["received"],
            local_gaps(&r.local),
            gaps(&remote),
            remote["link"]["link_latency_us"]["p99"]
                .as_f64()
                .unwrap_or(f64::NAN),
            r.stopped.as_deref().unwrap_or("ok"),
        );
    }
}
