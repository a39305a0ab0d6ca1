//! What each process of a measurement cost the processors, from the kernel's scheduler
//! statistics (`/proc/PID/task/*/schedstat`, summed over the threads): time on a CPU, time
//! runnable but waiting for one, and the times it was run (about its wake-ups).

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// How often a [`Watch`] reads the statistics: what it misses of a process that ends.
const POLL: Duration = Duration::from_millis(50);

/// A process's scheduler statistics, summed over its threads.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct Sched {
    /// Time on a CPU, ns.
    pub(crate) on_cpu_ns: u64,
    /// Time runnable on a run queue, ns.
    pub(crate) waited_ns: u64,
    /// Times it was put on a CPU.
    pub(crate) runs: u64,
}

impl Sched {
    /// Process `pid`'s statistics now, or `None` once it has ended.
    pub(crate) fn of(pid: u32) -> Option<Sched> {
        let tasks = std::fs::read_dir(format!("/proc/{pid}/task")).ok()?;
        let mut total = Sched::default();
        for t in tasks.flatten() {
            if let Some(s) = Sched::read(&t.path().join("schedstat")) {
                total.on_cpu_ns += s.on_cpu_ns;
                total.waited_ns += s.waited_ns;
                total.runs += s.runs;
            }
        }
        Some(total)
    }

    /// One task's statistics from its `schedstat` file, `None` if it cannot be read.
    fn read(path: &std::path::Path) -> Option<Sched> {
        let text = std::fs::read_to_string(path).ok()?;
        let v: Vec<u64> = text
            .split_whitespace()
            .filter_map(|x| x.parse().ok())
            .collect();
        match v[..] {
            [on_cpu_ns, waited_ns, runs] => Some(Sched {
                on_cpu_ns,
                waited_ns,
                runs,
            }),
            _ => None,
        }
    }

    /// The calling thread's statistics (the origin's, which runs on the benchmark's own
    /// thread).
    pub(crate) fn this_thread() -> Sched {
        Sched::read("/proc/thread-self/schedstat".as_ref()).unwrap_or_default()
    }

    /// What was spent between `earlier` and this reading.
    pub(crate) fn since(&self, earlier: &Sched) -> Sched {
        Sched {
            on_cpu_ns: self.on_cpu_ns.saturating_sub(earlier.on_cpu_ns),
            waited_ns: self.waited_ns.saturating_sub(earlier.waited_ns),
            runs: self.runs.saturating_sub(earlier.runs),
        }
    }

    /// This process's own statistics (for the ping processes to print before they end).
    pub(crate) fn own() -> Sched {
        Sched::of(std::process::id()).unwrap_or_default()
    }

    /// On-CPU µs per run and waiting µs per run.
    pub(crate) fn per_run_us(&self) -> (f64, f64) {
        let runs = self.runs.max(1) as f64;
        (
            self.on_cpu_ns as f64 / runs / 1e3,
            self.waited_ns as f64 / runs / 1e3,
        )
    }

    pub(crate) fn json(&self) -> serde_json::Value {
        serde_json::json!([self.on_cpu_ns, self.waited_ns, self.runs])
    }

    pub(crate) fn from_json(v: &serde_json::Value) -> Sched {
        let f = |i: usize| v[i].as_u64().unwrap_or(0);
        Sched {
            on_cpu_ns: f(0),
            waited_ns: f(1),
            runs: f(2),
        }
    }
}

/// Reads the statistics of the processes `find` names (name, pid), every [`POLL`] on a thread
/// of its own, keeping each one's last reading, until [`Watch::finish`]. `find` is asked
/// again on every round until it has named `expected` processes.
pub(crate) struct Watch {
    stop: Arc<AtomicBool>,
    thread: JoinHandle<BTreeMap<String, Sched>>,
}

impl Watch {
    pub(crate) fn start(
        expected: usize,
        find: impl Fn() -> Vec<(String, u32)> + Send + 'static,
    ) -> Watch {
        let stop = Arc::new(AtomicBool::new(false));
        let stopped = stop.clone();
        let thread = std::thread::spawn(move || {
            let mut procs: Vec<(String, u32)> = Vec::new();
            let mut last = BTreeMap::new();
            while !stopped.load(Ordering::Relaxed) {
                if procs.len() < expected {
                    procs = find();
                }
                for (name, pid) in &procs {
                    if let Some(s) = Sched::of(*pid) {
                        last.insert(name.clone(), s);
                    }
                }
                std::thread::sleep(POLL);
            }
            last
        });
        Watch { stop, thread }
    }

    /// Each process's last reading, by name.
    pub(crate) fn finish(self) -> BTreeMap<String, Sched> {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.join().expect("sched watch")
    }
}

/// The children of `parent`, each named by its first argument (the subcommand of
/// `cablearm`), with pid.
pub(crate) fn children_of(parent: u32) -> Vec<(String, u32)> {
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    let mut found = Vec::new();
    for e in entries.flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
            continue;
        };
        // pid (comm) state ppid …: the name in parentheses may hold spaces.
        let ppid = stat
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.split_whitespace().nth(1))
            .and_then(|p| p.parse::<u32>().ok());
        if ppid != Some(parent) {
            continue;
        }
        let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
        let name = cmdline
            .split(|b| *b == 0)
            .nth(1)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .unwrap_or_default();
        found.push((name, pid));
    }
    found
}

/// Our processes and the floor's in their places (the extra monitors and the other readers
/// aside).
const COUNTERPARTS: [(&str, &str); 4] = [
    ("planner", "origin"),
    ("decoupler", "relay"),
    ("driver-sim", "drive"),
    ("recorder", "reader 1"),
];

/// The floor's process in the place of ours named `name`, or ours in the place of the floor's.
fn counterpart(name: &str) -> &'static str {
    for (ours, floor) in COUNTERPARTS {
        if name == ours {
            return floor;
        }
        if name == floor {
            return ours;
        }
    }
    match name.starts_with("monitor ") {
        true => "readers 2–4",
        false => "monitors",
    }
}

/// Prints one row per process (name, statistics) with its counterpart, the rates over
/// `seconds`.
pub(crate) fn print_sched<'a>(rows: impl Iterator<Item = (&'a str, &'a Sched)>, seconds: f64) {
    println!("\nCPU per process (scheduler statistics over its life; a run is about a wake-up):\n");
    println!("| process | counterpart | runs/s | on CPU µs per run | waiting µs per run | CPU % |");
    println!("|---|---|---|---|---|---|");
    for (name, s) in rows {
        let (on, waited) = s.per_run_us();
        println!(
            "| {name} | {} | {:.0} | {on:.1} | {waited:.1} | {:.1} |",
            counterpart(name),
            s.runs as f64 / seconds,
            s.on_cpu_ns as f64 / seconds / 1e7
        );
    }
}
