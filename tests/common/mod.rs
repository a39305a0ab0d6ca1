//! What the integration tests share: running the real binary and judging its answers.

#![allow(dead_code)] // each test binary uses its own part of this

pub mod hosts;
pub mod ws;

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs the `cablearm` binary with `args`.
pub fn cablearm(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cablearm"))
        .args(args)
        .output()
        .expect("the cablearm binary runs")
}

/// The one JSON object a successful run printed.
pub fn json(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "exit {:?}, stderr: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is one JSON object")
}

/// Numbers as a comma-separated list that parses back to the same values.
pub fn list(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:.17e}"))
        .collect::<Vec<_>>()
        .join(",")
}

/// Runs `args`, expects exit code 2, nothing on stdout and one stderr line containing every one
/// of `needles`.
pub fn refused(args: &[&str], needles: &[&str]) {
    let out = cablearm(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: stderr {stderr}");
    assert!(
        out.stdout.is_empty(),
        "{args:?} printed to stdout: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert_eq!(
        stderr.trim_end().lines().count(),
        1,
        "{args:?}: not one line: {stderr}"
    );
    for needle in needles {
        assert!(
            stderr.contains(needle),
            "{args:?}: {stderr:?} does not name {needle:?}"
        );
    }
}

/// A short mission (2 s, 2001 ticks): the tip leaves the straight arm sideways along 42 mm of
/// an 800 mm arc (3°), as the default mission's lift-off does. A straight line from the straight
/// arm would ask for motion it does not have there, and the cables' acceleration would go beyond
/// what the drives may be asked for.
pub const SHORT: &str = "[[mission.segments]]\nkind = \"arc\"\nvia_mm = [1999.726, 14.808, 14.808]\nto_mm = [1998.904, 29.606, 29.606]\nduration_s = 2\n";

/// Records a lockstep run of [`SHORT`] to `dir/run.mcap` (run id unique to this test process
/// and `tag`); the file's path.
pub fn record_short(dir: &Path, tag: &str) -> PathBuf {
    let (path, out) = record_lockstep(dir, tag, SHORT);
    assert!(
        out.status.success(),
        "launch failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    path
}

/// Records a lockstep run of the scenario `text` (TOML) to `dir/run.mcap`, with a run id unique
/// to this test process and `tag`; the file's path and how the launch ended.
pub fn record_lockstep(dir: &Path, tag: &str, text: &str) -> (PathBuf, Output) {
    let scenario = dir.join(format!("{tag}.toml"));
    std::fs::write(&scenario, text).unwrap();
    let path = dir.join("run.mcap");
    let run = format!("rec-{}-{tag}", std::process::id());
    let out = cablearm(&[
        "launch",
        "--lockstep",
        "--run",
        &run,
        "--scenario",
        scenario.to_str().unwrap(),
        "--record",
        path.to_str().unwrap(),
    ]);
    (path, out)
}

/// Waits (bounded only against hanging) until `writer` has a reader, watching `sup`'s children
/// meanwhile; fails naming `who` if none subscribes.
pub fn until_read<T: bus::Sample>(
    writer: &bus::Publisher<T>,
    sup: &mut launcher::Supervisor,
    who: &str,
) {
    for _ in 0..3000 {
        if writer.subscribers() >= 1 {
            return;
        }
        let _ = sup.watch(
            &launcher::StopSignal::manual(),
            Some(std::time::Duration::from_millis(10)),
        );
    }
    panic!("the {who} never subscribed");
}

/// The process ids of `parent`'s children whose command line names `what`.
pub fn children_named(parent: u32, what: &str) -> Vec<u32> {
    let list = std::fs::read_to_string(format!("/proc/{parent}/task/{parent}/children"))
        .unwrap_or_default();
    list.split_whitespace()
        .filter_map(|p| p.parse::<u32>().ok())
        .filter(|p| {
            let cmd = std::fs::read(format!("/proc/{p}/cmdline")).unwrap_or_default();
            cmd.split(|b| *b == 0)
                .nth(1)
                .is_some_and(|arg| arg == what.as_bytes())
        })
        .collect()
}

/// Messages of a recording that mcap's own reader yields, reading linearly up to any damage:
/// those of every chunk that was closed (a recorder killed mid-chunk leaves its last one open,
/// which stops the reader).
pub fn in_closed_chunks(bytes: &[u8]) -> usize {
    if bytes.is_empty() {
        return 0;
    }
    mcap::io::MessageReader::new_with_options(
        bytes,
        mcap::sans_io::LinearReaderOptions::default().with_skip_end_magic(true),
    )
    .map_while(Result::ok)
    .count()
}

/// Waits for `child` to end, bounded only against hanging (then it is killed and the test fails
/// naming `who`).
pub fn ended(child: &mut std::process::Child, who: &str) -> std::process::ExitStatus {
    let t0 = std::time::Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        if t0.elapsed() > std::time::Duration::from_secs(120) {
            let _ = child.kill();
            panic!("{who} never ended");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// Sends `signal` to `child`.
pub fn signal(child: &std::process::Child, signal: nix::sys::signal::Signal) {
    nix::sys::signal::kill(nix::unistd::Pid::from_raw(child.id() as i32), signal).unwrap();
}

/// [`SHORT`] for the tests that need a real-time run only as a source of samples: its drives'
/// watchdog and the supervisor's stale, tracking and cable limits wide enough that a stall of a
/// shared host (100 ms and more, now and then) does not end it in a protective stop.
pub fn short_live() -> String {
    format!(
        "{SHORT}[drives]\nwatchdog_ms = 1000\n[limits]\nstale_ms = 1000\n\
         max_tracking_error_mm = 20\nmax_cable_error_mm = 5\n"
    )
}

/// A real-time `cablearm launch` of the scenario file `scenario` as run `run`, recording to
/// `record`, its standard error piped (for the launch's report) and its standard output
/// dropped.
pub fn launch_live(run: &str, scenario: &Path, record: &Path) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_cablearm"))
        .args(["launch", "--run", run, "--scenario"])
        .arg(scenario)
        .arg("--record")
        .arg(record)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

/// A child process killed and waited for when dropped, so a test that fails leaves nothing of
/// it running; it derefs to the child.
pub struct Reaped(pub std::process::Child);

impl std::ops::Deref for Reaped {
    type Target = std::process::Child;
    fn deref(&self) -> &std::process::Child {
        &self.0
    }
}

impl std::ops::DerefMut for Reaped {
    fn deref_mut(&mut self) -> &mut std::process::Child {
        &mut self.0
    }
}

impl Drop for Reaped {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}
