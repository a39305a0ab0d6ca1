//! A recorder killed for real: `kill -9` of the launcher's recorder, and of an extra
//! `cablearm monitor --record` attached to a running set, each at random moments. Every time,
//! `cablearm recover` takes the file it left, the output opens in strict readers (mcap's own and,
//! when installed, Python's `mcap`), and it holds every message whose chunk was closed before
//! the kill, and more: what decompresses of the chunk the recorder still had open.
//!
//! The moments are drawn from a seed printed by the test (`CABLEARM_KILL_SEED` repeats one);
//! `CABLEARM_KILLS` sets how many kills of each kind (default 6 and 3).

mod common;

use common::{cablearm, children_named, in_closed_chunks};
use rand::{RngExt, SeedableRng};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The streams of the control path: one sample per tick each, seq counting up from 0.
const PIPELINE: [bus::Stream; 4] = [
    bus::Stream::JointTarget,
    bus::Stream::CableCommand,
    bus::Stream::CableState,
    bus::Stream::JointEstimate,
];

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cablearm-kill-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn kills(default: usize) -> usize {
    std::env::var("CABLEARM_KILLS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn rng(tag: &str) -> rand_pcg::Pcg64 {
    let seed = std::env::var("CABLEARM_KILL_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap()
                .as_nanos() as u64
        });
    eprintln!("{tag}: CABLEARM_KILL_SEED={seed}");
    rand_pcg::Pcg64::seed_from_u64(seed)
}

/// A lockstep launch of the default mission recording to `record`, with its pid's children
/// running (waited for, bounded only against hanging).
fn launch(run: &str, record: &Path) -> Child {
    let child = Command::new(env!("CARGO_BIN_EXE_cablearm"))
        .args(["launch", "--lockstep", "--run", run, "--record"])
        .arg(record)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while children_named(child.id(), "monitor").is_empty() {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the set did not start"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child
}

/// Waits until the recording at `path` has closed a chunk of the mission's messages (the
/// recorder closes one at least twice a second), so every kill after it hits a recorder at
/// work.
fn until_recording(path: &Path) {
    let t0 = Instant::now();
    while in_closed_chunks(&std::fs::read(path).unwrap_or_default()) < 100 {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "{path:?} never had messages"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn kill9(pid: u32) {
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(pid as i32),
        nix::sys::signal::Signal::SIGKILL,
    )
    .unwrap();
}

/// Wall time now (ns since the epoch), as the recorder stamps log times.
fn wall_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64
}

/// Recovers `killed` and checks the output (see the module docs); its message count. With
/// `acked` (the launcher's recorder, which the lockstep planner waits for) it must hold every
/// sample up to its last, none missing; an extra monitor may drop samples at lockstep's pace.
fn recovered_whole(killed: &Path, what: &str, acked: bool, killed_at_ns: u64) -> usize {
    let bytes = std::fs::read(killed).unwrap();
    let closed = in_closed_chunks(&bytes);
    let out = killed.with_extension("recovered.mcap");
    let r = cablearm(&["recover", killed.to_str().unwrap(), out.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert!(
        r.status.success(),
        "{what}: recover failed: {}",
        String::from_utf8_lossy(&r.stderr)
    );
    let fixed = std::fs::read(&out).unwrap();
    // mcap's strict reader: every record, the summary, the end magic.
    let messages: Vec<_> = mcap::MessageStream::new(&fixed)
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap_or_else(|e| panic!("{what}: the recovered file does not read: {e}"));
    let summary = mcap::Summary::read(&fixed)
        .unwrap()
        .unwrap_or_else(|| panic!("{what}: no summary"));
    let n = messages.len();
    assert_eq!(
        summary.stats.map(|s| s.message_count),
        Some(n as u64),
        "{what}"
    );
    assert!(
        n >= closed,
        "{what}: {n} messages recovered, {closed} were in closed chunks"
    );
    // Each pipeline stream in order without a hole: what was kept is all that came before.
    let mut seqs: BTreeMap<&str, Vec<u32>> = BTreeMap::new();
    for m in &messages {
        seqs.entry(m.channel.topic.as_str())
            .or_default()
            .push(m.sequence);
    }
    let streams = if acked { &PIPELINE[..] } else { &[] };
    for s in streams {
        let seq = seqs.get(s.topic()).cloned().unwrap_or_default();
        assert!(
            seq.windows(2).all(|w| w[1] == w[0] + 1),
            "{what}: {} has a hole",
            s.topic()
        );
    }
    if let Some(py) = python_count(&out) {
        assert_eq!(py, (n, n), "{what}: Python's mcap reads another file");
    }
    // What the kill cost, as the receive times say (printed: it depends on the machine).
    let last = messages.iter().map(|m| m.log_time).max().unwrap_or(0);
    eprintln!(
        "{what}: {closed} messages in closed chunks, {n} recovered, the last received {:.0} ms \
         before the kill; {}",
        killed_at_ns.saturating_sub(last) as f64 * 1e-6,
        stdout.lines().last().unwrap_or_default()
    );
    n
}

/// Messages Python's `mcap` reads from `path` through its index, and its summary's count;
/// `None` when Python or `mcap` is not installed.
fn python_count(path: &Path) -> Option<(usize, usize)> {
    let script = "import sys\nfrom mcap.reader import make_reader\nwith open(sys.argv[1], 'rb') as f:\n    r = make_reader(f)\n    n = sum(1 for _ in r.iter_messages())\n    print(n, r.get_summary().statistics.message_count)\n";
    let out = Command::new("python3")
        .args(["-c", script])
        .arg(path)
        .output()
        .ok()?;
    let stderr = String::from_utf8_lossy(&out.stderr);
    if stderr.contains("ModuleNotFoundError") {
        eprintln!("Python's mcap is not installed: its check skipped");
        return None;
    }
    assert!(out.status.success(), "Python's mcap: {stderr}");
    let text = String::from_utf8_lossy(&out.stdout);
    let mut it = text.split_whitespace().map(|v| v.parse().unwrap());
    Some((it.next()?, it.next()?))
}

#[test]
fn a_killed_launch_recorder_leaves_a_file_recover_takes_whole() {
    let mut rng = rng("launcher's recorder");
    for i in 0..kills(6) {
        let dir = temp_dir(&format!("launch-{i}"));
        let record = dir.join("run.mcap");
        let mut set = launch(&format!("kill-{}-{i}", std::process::id()), &record);
        until_recording(&record);
        let after = Duration::from_millis(rng.random_range(0..2000));
        std::thread::sleep(after);
        let monitor = children_named(set.id(), "monitor");
        assert_eq!(monitor.len(), 1, "the launcher's recorder");
        let killed_at = wall_ns();
        kill9(monitor[0]);
        let status = set.wait().unwrap();
        assert!(
            !status.success(),
            "the launch ended well with its recorder killed"
        );
        recovered_whole(
            &record,
            &format!("recorder killed {} ms in", after.as_millis()),
            true,
            killed_at,
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn a_killed_extra_recorder_leaves_a_file_recover_takes_whole() {
    let mut rng = rng("extra recorder");
    for i in 0..kills(3) {
        let dir = temp_dir(&format!("monitor-{i}"));
        let run = format!("killm-{}-{i}", std::process::id());
        let mut set = launch(&run, &dir.join("run.mcap"));
        let record = dir.join("extra.mcap");
        let mut extra = Command::new(env!("CARGO_BIN_EXE_cablearm"))
            .args(["monitor", "--run", &run, "--headless", "--record"])
            .arg(&record)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        until_recording(&record);
        let after = Duration::from_millis(rng.random_range(0..2000));
        std::thread::sleep(after);
        let killed_at = wall_ns();
        kill9(extra.id());
        extra.wait().unwrap();
        // The set is not the extra monitor's: it runs on, and is stopped.
        nix::sys::signal::kill(
            nix::unistd::Pid::from_raw(set.id() as i32),
            nix::sys::signal::Signal::SIGINT,
        )
        .unwrap();
        set.wait().unwrap();
        recovered_whole(
            &record,
            &format!("extra recorder killed {} ms in", after.as_millis()),
            false,
            killed_at,
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
