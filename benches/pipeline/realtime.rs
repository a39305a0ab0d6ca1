//! The real-time run: `cablearm launch` with its recording and extra monitors, judged from the
//! monitors' summaries and the recording.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use bus::Stream;
use launcher::launch::STOP_EXIT_CODE;

use crate::cpu::{children_of, print_sched, Sched, Watch};
use crate::quiet::{mark, Quiet};
use crate::recording::Recording;
use crate::stats::{pct, Pct};
use crate::{lead_ms, observer_priority, temp_dir, CABLEARM, MONITORS, PERIOD};

/// What one monitor saw, by topic: received, gaps, latency.
type Reader = BTreeMap<String, (u64, u64, Pct)>;

pub(crate) struct Ours {
    /// Per-stream p50/p99 of every monitor (recorder included), on the [`HOP_STREAMS`].
    pub(crate) hop_p50: Vec<f64>,
    pub(crate) hop_p99: Vec<f64>,
    /// The decoupler's hops: a target's publish to its cable command's, and a cable state's
    /// to its joint estimate's.
    pub(crate) decoupler: Pct,
    pub(crate) estimate: Pct,
    /// A cable command's publish to that of the first cable state that answers it.
    pub(crate) drive: Pct,
    /// What each process cost the processors: the run's (planner, decoupler, driver-sim,
    /// recorder), then the extra monitors (`monitor 1`, …).
    pub(crate) sched: BTreeMap<String, Sched>,
    /// The machine meanwhile.
    pub(crate) quiet: Quiet,
    /// Why the supervisor stopped the arm, if it did (the launcher's last line): the round is
    /// then left out of the medians.
    pub(crate) stopped: Option<String>,
}

/// The last line of a process's output that is not blank.
pub(crate) fn last_line(bytes: &[u8]) -> String {
    let text = String::from_utf8_lossy(bytes);
    text.lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("(no output)")
        .trim()
        .to_string()
}

pub(crate) fn realtime(round: usize) -> Ours {
    let dir = temp_dir("realtime");
    let record = dir.join("run.mcap");
    let run = format!("bench-{}", std::process::id());
    let start = mark();
    let t0 = Instant::now();
    let (out, summaries, sched, _) = launch_watched(&run, &dir, &record, MONITORS, false);
    let seconds = t0.elapsed().as_secs_f64();
    let quiet = start.since();

    let bytes = std::fs::read(&record).expect("recording");
    let rec = Recording::read(&bytes);
    let _ = std::fs::remove_dir_all(&dir);

    println!(
        "\n## Real time, round {round}: the whole mission at 1 kHz, recorded, {MONITORS} extra monitors\n"
    );
    println!("{quiet}\n");
    // A stop on a quiet machine is the supervisor answering a stall it saw (a stage silent for
    // longer than `stale_ms`): what it measured up to the stop is shown, not counted.
    let stopped = (out.status.code() == Some(STOP_EXIT_CODE.into())).then(|| {
        let line = last_line(&out.stderr);
        line.strip_prefix("error: ").unwrap_or(&line).to_string()
    });
    if let Some(why) = &stopped {
        println!("**The run ended in a protective stop**: {why}\n");
    }
    let (hop_p50, hop_p99) = print_readers(&readers(&rec, &summaries));
    print_stages(&rec);
    print_ticks(&rec);
    print_sched(sched.iter().map(|(n, s)| (n.as_str(), s)), seconds);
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
        sched,
        quiet,
        stopped,
    }
}

/// Launches run `run` recording to `record`, attaches `monitors` extra monitors (and, with
/// `viewer`, a `cablearm view` with a client subscribed to all it serves) once it is up, waits
/// for it to end and stops them: the launcher's output, each monitor's summary, what each
/// process cost the processors (the viewer's as `viewer`) and what the viewer served.
pub(crate) fn launch_watched(
    run: &str,
    dir: &Path,
    record: &Path,
    monitors: usize,
    viewer: bool,
) -> (
    std::process::Output,
    Vec<serde_json::Value>,
    BTreeMap<String, Sched>,
    Option<crate::viewer::Served>,
) {
    let t0 = Instant::now();
    let mut launch = Command::new(CABLEARM);
    launch
        .args(["launch", "--run", run, "--record"])
        .arg(record);
    if let Ok(scenario) = std::env::var("CABLEARM_BENCH_SCENARIO") {
        launch.arg("--scenario").arg(scenario);
    }
    let launch = launch
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("launch");
    let launcher = launch.id();
    let run_procs = Watch::start(4, move || {
        children_of(launcher)
            .into_iter()
            .map(|(name, pid)| match name.as_str() {
                "monitor" => ("recorder".to_string(), pid),
                _ => (name, pid),
            })
            .collect()
    });
    while !bus::runs::active_runs().iter().any(|r| r == run) {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "the run did not start"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    let attached = viewer.then(|| crate::viewer::Attached::start(run));
    let count = monitors;
    let monitors: Vec<(Child, PathBuf)> = (1..=count)
        .map(|k| {
            let summary = dir.join(format!("monitor{k}.json"));
            let mut monitor = Command::new(CABLEARM);
            monitor
                .args(["monitor", "--run", run, "--headless", "--node-name"])
                .arg(format!("bench-monitor-{k}"))
                .arg("--summary")
                .arg(&summary);
            if let Some(p) = observer_priority() {
                monitor.arg("--realtime").arg(p.to_string());
            }
            let child = monitor.stdout(Stdio::null()).spawn().expect("monitor");
            (child, summary)
        })
        .collect();
    let mut ids: Vec<(String, u32)> = (1..=count)
        .map(|k| format!("monitor {k}"))
        .zip(monitors.iter().map(|(c, _)| c.id()))
        .collect();
    ids.extend(attached.as_ref().map(|a| ("viewer".to_string(), a.pid())));
    let expected = ids.len();
    let monitor_procs = Watch::start(expected, move || ids.clone());
    let out = launch.wait_with_output().expect("launch output");
    if !out.status.success() && out.status.code() != Some(STOP_EXIT_CODE.into()) {
        // Attached by run id, the monitors would wait for it for ever: stopped first.
        for (mut child, _) in monitors {
            stop_monitor(&mut child);
        }
        drop(attached);
        panic!(
            "the launch failed ({}): {}",
            out.status,
            last_line(&out.stderr)
        );
    }
    // The viewer ends with the run's registration, and its client with it.
    let served = attached.map(|a| a.finish());
    let mut sched = run_procs.finish();
    sched.extend(monitor_procs.finish());
    let mut summaries = Vec::new();
    for (mut child, summary) in monitors {
        stop_monitor(&mut child);
        let text = std::fs::read_to_string(&summary).expect("monitor summary");
        summaries.push(serde_json::from_str::<serde_json::Value>(&text).expect("summary json"));
    }
    (out, summaries, sched, served)
}

/// Stops an extra monitor as Ctrl-C would (it writes its summary) and waits for it.
fn stop_monitor(child: &mut Child) {
    let pid = nix::unistd::Pid::from_raw(child.id() as i32);
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM).expect("stop monitor");
    child.wait().expect("monitor");
}

/// Every reader of the run: the recorder (from the recording), then the monitors in turn
/// (from their summaries).
fn readers(rec: &Recording, summaries: &[serde_json::Value]) -> Vec<(String, Reader)> {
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
        readers.push((format!("monitor {}", k + 1), monitor_reader(s)));
    }
    readers
}

/// What a monitor's summary says it saw of each stream.
fn monitor_reader(summary: &serde_json::Value) -> Reader {
    let mut m = BTreeMap::new();
    for (topic, v) in summary["streams"].as_object().expect("streams") {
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
    m
}

/// Prints the table of every stream by reader; returns the p50s and p99s of the data streams
/// (status left out), every reader's.
/// The streams the floor's four pings stand for, whose readers' latencies make the monitors'
/// hop: not the statuses, nor the recorder's announcement (one sample, published before the
/// monitors attach).
const HOP_STREAMS: [Stream; 4] = [
    Stream::JointTarget,
    Stream::CableCommand,
    Stream::CableState,
    Stream::JointEstimate,
];

fn print_readers(readers: &[(String, Reader)]) -> (Vec<f64>, Vec<f64>) {
    println!("| stream | reader | samples | gaps | p50 µs | p99 µs | max µs |");
    println!("|---|---|---|---|---|---|---|");
    let mut hop_p50 = Vec::new();
    let mut hop_p99 = Vec::new();
    for s in Stream::ALL {
        for (reader, m) in readers {
            if let Some((n, gaps, p)) = m.get(s.topic()) {
                println!(
                    "| {} | {reader} | {n} | {gaps} | {:.1} | {:.1} | {:.1} |",
                    s.topic(),
                    p.p50,
                    p.p99,
                    p.max
                );
                if HOP_STREAMS.contains(&s) {
                    hop_p50.push(p.p50);
                    hop_p99.push(p.p99);
                }
            }
        }
    }
    (hop_p50, hop_p99)
}

/// Prints the pipeline's stages as the recording has them, publish to publish.
fn print_stages(rec: &Recording) {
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
}

/// Prints the planner's tick jitter: each period's deviation from 1 ms, and each target's
/// lateness against the schedule of the first.
fn print_ticks(rec: &Recording) {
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
}
