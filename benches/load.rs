//! Real time under load, judged from the recordings as a user would: does a real-time run keep
//! every sample and its recording whole while other work shares the machine?
//!
//! `cargo bench --bench load [-- quiet busy build]` (all three by default) prints Markdown for
//! BENCHMARKS.md. Each load is measured twice, with real-time scheduling (the default,
//! `[realtime]`) and with `--no-realtime`; every run is a real-time `cablearm launch` of the
//! default mission at 1 kHz with its recording, then `cablearm analyze --json` of that file;
//! `CABLEARM_BENCH_SCENARIO=FILE.toml` launches that scenario instead.
//!
//! - `quiet`: nothing else running (the baseline of the same sitting);
//! - `busy`: two CPU-bound processes at normal priority (`python3 -c 'while 1: pass'`, twice),
//!   one per core of a 2-core machine;
//! - `build`: a parallel `cargo build --release` of this workspace into a fresh target dir
//!   (`--offline`, so it needs the dependencies fetched already), restarted if it ends early.
//!
//! Per run: how the launch ended, whether the file is complete, the targets recorded against the
//! plan's ticks, the gaps of the worst stream (from the file), the worst data stream's delivery
//! latency p99 and max (publish to the recorder, as the launcher's table gives it), the
//! decoupler's target → command p99 (from the file), the measured tip against
//! the plan and the least measured clearance, and whether the supervisor stopped the arm. The
//! load average is printed beside each. `CABLEARM_LOAD_ROUNDS` (default 1) repeats each pair.

mod common;
use common::{load_average, machine};

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const CABLEARM: &str = env!("CARGO_BIN_EXE_cablearm");

fn rounds() -> usize {
    common::rounds("CABLEARM_LOAD_ROUNDS", 1)
}

fn temp_dir(tag: &str) -> PathBuf {
    common::scratch_dir("load", tag)
}

/// Other work on the machine, each process in a group of its own so it can be stopped whole.
struct Load {
    kind: &'static str,
    children: Vec<Child>,
    scratch: Option<PathBuf>,
}

impl Load {
    fn start(kind: &'static str) -> Load {
        let mut load = Load {
            kind,
            children: Vec::new(),
            scratch: None,
        };
        match kind {
            "quiet" => {}
            "busy" => {
                for _ in 0..2 {
                    load.children.push(common::busy_process());
                }
            }
            "build" => {
                let dir = temp_dir("build");
                load.children.push(build(&dir));
                load.scratch = Some(dir);
            }
            other => panic!("unknown load {other:?} (quiet, busy, build)"),
        }
        // Let it take hold before the run starts.
        std::thread::sleep(Duration::from_secs(if kind == "quiet" { 0 } else { 3 }));
        load
    }

    /// Keeps the build going for as long as the run lasts.
    fn keep_up(&mut self) {
        if self.kind != "build" {
            return;
        }
        let dir = self.scratch.clone().expect("build dir");
        for c in &mut self.children {
            if matches!(c.try_wait(), Ok(Some(_))) {
                let _ = std::fs::remove_dir_all(dir.join("target"));
                *c = build(&dir);
            }
        }
    }
}

fn build(dir: &Path) -> Child {
    Command::new(env!("CARGO"))
        .args([
            "build",
            "--release",
            "--offline",
            "--quiet",
            "--manifest-path",
        ])
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("Cargo.toml"))
        .arg("--target-dir")
        .arg(dir.join("target"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .process_group(0)
        .spawn()
        .expect("cargo build")
}

impl Drop for Load {
    fn drop(&mut self) {
        for c in &mut self.children {
            // The whole group this load started: a build's rustc processes too.
            let group = nix::unistd::Pid::from_raw(c.id() as i32);
            let _ = nix::sys::signal::killpg(group, nix::sys::signal::Signal::SIGKILL);
            let _ = c.wait();
        }
        if let Some(d) = &self.scratch {
            let _ = std::fs::remove_dir_all(d);
        }
    }
}

/// What one run gave, from its exit and `cablearm analyze --json`.
struct Outcome {
    exit: String,
    scheduling: String,
    complete: bool,
    targets: u64,
    worst_gaps: u64,
    latency_p99_us: f64,
    latency_max_us: f64,
    decoupler_p99_us: f64,
    tip_max_mm: f64,
    clearance_mm: f64,
    stop: String,
    wall_s: f64,
}

fn run(load: &mut Load, realtime: bool) -> Outcome {
    let dir = temp_dir(&format!("{}-{realtime}", load.kind));
    let record = dir.join("run.mcap");
    let launched = launch(load, realtime, &record);
    let analysis = Command::new(CABLEARM)
        .args(["analyze", "--json"])
        .arg(&record)
        .output()
        .expect("analyze");
    let _ = std::fs::remove_dir_all(&dir);
    let v: serde_json::Value = serde_json::from_slice(&analysis.stdout).unwrap_or_default();
    judged(&launched, &v)
}

/// How a launch went: its exit, its output (the launcher's table) and error output, and its
/// wall time until it exited.
struct Launched {
    status: std::process::ExitStatus,
    table: String,
    stderr: String,
    wall_s: f64,
}

/// A real-time launch of the default mission recording to `record`, the load kept up while
/// it runs.
fn launch(load: &mut Load, realtime: bool, record: &Path) -> Launched {
    let mut cmd = Command::new(CABLEARM);
    cmd.arg("launch").arg("--record").arg(record);
    if !realtime {
        cmd.arg("--no-realtime");
    }
    // Another scenario (e.g. another `[realtime]` table), for a like-for-like comparison.
    if let Some(scenario) = std::env::var_os("CABLEARM_BENCH_SCENARIO") {
        cmd.arg("--scenario").arg(scenario);
    }
    let started = Instant::now();
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("launch");
    let stdout = child.stdout.take().expect("stdout");
    let stderr = child.stderr.take().expect("stderr");
    let table = std::thread::spawn(move || std::io::read_to_string(stdout).unwrap_or_default());
    let reader = std::thread::spawn(move || std::io::read_to_string(stderr).unwrap_or_default());
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        load.keep_up();
        std::thread::sleep(Duration::from_millis(200));
    };
    let wall_s = started.elapsed().as_secs_f64();
    let stderr = reader.join().unwrap_or_default();
    let table = table.join().unwrap_or_default();
    Launched {
        status,
        table,
        stderr,
        wall_s,
    }
}

/// How the launch ended: its exit code, with its last error line if not 0.
fn exit_of(status: std::process::ExitStatus, stderr: &str) -> String {
    match status.code() {
        Some(0) => "0".to_string(),
        Some(c) => format!(
            "{c}: {}",
            stderr
                .lines()
                .rfind(|l| l.starts_with("error"))
                .unwrap_or("")
        ),
        None => "killed".into(),
    }
}

/// The run as the launch went and as its file judges it (`cablearm analyze --json` gave `v`).
fn judged(launched: &Launched, v: &serde_json::Value) -> Outcome {
    let scheduling = launched
        .stderr
        .lines()
        .find_map(|l| l.trim().strip_prefix("scheduling: "))
        .unwrap_or("?")
        .to_string();
    let streams = v["streams"].as_array().cloned().unwrap_or_default();
    let worst =
        |f: &dyn Fn(&serde_json::Value) -> f64| streams.iter().map(f).fold(0.0_f64, f64::max);
    let gaps = |s: &serde_json::Value| {
        // Skipped seqs in the file, or what the recorder counted on the bus if more.
        s["gaps"]["from_seq"]
            .as_u64()
            .unwrap_or(0)
            .max(s["gaps"]["recorder"].as_u64().unwrap_or(0)) as f64
    };
    Outcome {
        exit: exit_of(launched.status, &launched.stderr),
        scheduling,
        complete: v["complete"].as_bool().unwrap_or(false),
        targets: streams
            .iter()
            .find(|s| s["topic"] == "/arm/joint_target")
            .and_then(|s| s["messages"].as_u64())
            .unwrap_or(0),
        worst_gaps: worst(&gaps) as u64,
        latency_p99_us: live_latency(&launched.table, 3),
        latency_max_us: live_latency(&launched.table, 4),
        decoupler_p99_us: v["decoupler_latency_us"]["latency_us"]["p99"]
            .as_f64()
            .unwrap_or(f64::NAN),
        tip_max_mm: v["tracking_error_mm"]["max"]["value"]
            .as_f64()
            .unwrap_or(f64::NAN),
        clearance_mm: v["min_clearance_mm"]["value"].as_f64().unwrap_or(f64::NAN),
        stop: v["protective_stop"]["reason"]
            .as_str()
            .unwrap_or("none")
            .to_string(),
        wall_s: launched.wall_s,
    }
}

/// The worst of the four data streams in column `col` (0: samples … 3: p99, 4: max, µs) of the
/// launcher's table: the recorder's own delivery latency, publish to receipt, of the samples
/// published after it attached (what was queued before it subscribed, or a process's first
/// status, is history, not delivery).
fn live_latency(table: &str, col: usize) -> f64 {
    table
        .lines()
        .filter_map(|l| {
            let mut f = l.split_whitespace();
            let topic = f.next()?;
            (topic.starts_with("/arm/") && topic != "/arm/status").then_some(())?;
            f.nth(col)?.parse::<f64>().ok()
        })
        .fold(f64::NAN, f64::max)
}

fn plan_ticks() -> u64 {
    let out = Command::new(CABLEARM).arg("plan").output().expect("plan");
    let text = String::from_utf8_lossy(&out.stdout);
    let v: serde_json::Value =
        serde_json::from_str(text.lines().next().unwrap_or("{}")).unwrap_or_default();
    v["ticks"].as_u64().unwrap_or(0)
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let kinds: Vec<&'static str> = ["quiet", "busy", "build"]
        .into_iter()
        .filter(|k| args.is_empty() || args.iter().any(|a| a == k))
        .collect();
    let ticks = plan_ticks();
    println!(
        "Real time under load, `cargo bench --bench load`, {}, {}",
        machine(),
        std::process::Command::new("date")
            .arg("-u")
            .arg("+%Y-%m-%d")
            .output()
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
            .unwrap_or_default()
    );
    println!("The default mission, {ticks} planned targets, real time at 1 kHz.\n");
    println!("| load | scheduling | load avg | exit | file | targets | worst gaps | latency p99 / max µs | target → command p99 µs | tip max mm | clearance mm | stop | wall s |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for _ in 0..rounds() {
        for kind in &kinds {
            for realtime in [true, false] {
                let mut load = Load::start(kind);
                let avg = load_average();
                let o = run(&mut load, realtime);
                drop(load);
                println!(
                    "| {kind} | {} | {avg} | {} | {} | {}/{ticks} | {} | {:.0} / {:.0} | {:.0} | {:.4} | {:.3} | {} | {:.1} |",
                    if realtime { o.scheduling.as_str() } else { "normal (--no-realtime)" },
                    o.exit,
                    if o.complete { "complete" } else { "unfinished" },
                    o.targets,
                    o.worst_gaps,
                    o.latency_p99_us,
                    o.latency_max_us,
                    o.decoupler_p99_us,
                    o.tip_max_mm,
                    o.clearance_mm,
                    o.stop,
                    o.wall_s,
                );
            }
        }
    }
}
