//! What the benchmarks share.

#![allow(dead_code)] // each benchmark uses its own part of this

use std::path::Path;

/// The machine a figure was measured on, as BENCHMARKS.md names it: `nproc = N, CPU model`.
pub fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!("nproc = {cores}, {cpu}")
}

/// The children of `parent`, with the subcommand each runs (`planner`, `monitor`, …).
pub fn children(parent: u32) -> Vec<(u32, String)> {
    let list = std::fs::read_to_string(format!("/proc/{parent}/task/{parent}/children"))
        .unwrap_or_default();
    list.split_whitespace()
        .filter_map(|p| p.parse::<u32>().ok())
        .filter_map(|p| {
            let cmd = std::fs::read(format!("/proc/{p}/cmdline")).ok()?;
            let name = cmd.split(|b| *b == 0).nth(1)?;
            Some((p, String::from_utf8_lossy(name).into_owned()))
        })
        .collect()
}

/// Whether process `pid` is gone (a zombie not yet reaped still counts as there).
pub fn gone(pid: u32) -> bool {
    !Path::new(&format!("/proc/{pid}")).exists()
}

/// `var` parsed, `default` when unset or unreadable.
pub fn env_or<T: std::str::FromStr>(var: &str, default: T) -> T {
    std::env::var(var)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// `var` as a count of rounds (at least 1), `default` when unset or unreadable.
pub fn rounds(var: &str, default: usize) -> usize {
    env_or(var, default).max(1)
}

/// The wall clock, in ns since the Unix epoch (0 before it).
pub fn wall_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// The 1, 5 and 15 minute load averages, as `/proc/loadavg` gives them.
pub fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|l| l.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "?".into())
}

/// A CPU-bound process at normal priority, in a process group of its own
/// (`python3 -c 'while 1: pass'`): the unit of the benchmarks' busy load.
pub fn busy_process() -> std::process::Child {
    use std::os::unix::process::CommandExt;
    std::process::Command::new("python3")
        .args(["-c", "while 1: pass"])
        .process_group(0)
        .spawn()
        .expect("python3 for the load")
}

/// A fresh, empty directory `cablearm-<bench>-<tag>-<pid>` in the temporary directory.
pub fn scratch_dir(bench: &str, tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("cablearm-{bench}-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}
