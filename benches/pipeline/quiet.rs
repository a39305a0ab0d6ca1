//! How quiet the machine was during a measurement: the load average at its start and the CPU
//! time the rest of the machine used meanwhile, so a ratio against a floor says how much that
//! floor can be trusted. Each measurement first waits for the load average to settle.

use std::time::{Duration, Instant};

/// The 1-minute load average a measurement waits for before it starts: below it, what ran
/// before (the last round's own processes included) has mostly left the machine's queues.
const SETTLED: f64 = 0.5;
/// The longest a measurement waits for [`SETTLED`], s; `CABLEARM_BENCH_SETTLE_S` overrides it
/// (0: no wait). The average falls by e⁻¹ a minute: from a round's 1.5, 66 s.
const SETTLE_S: u64 = 120;

/// Marks the start of a measurement.
pub(crate) struct Mark {
    at: Instant,
    load: f64,
    waited: f64,
    cpu: Cpu,
    ours: f64,
}

/// What the machine did during one measurement.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Quiet {
    /// The 1-minute load average at the start.
    pub(crate) load: f64,
    /// How long the start waited for the load average to settle, s.
    pub(crate) waited: f64,
    /// Cores the rest of the machine kept busy on average (this benchmark's processes, all
    /// waited for, and the load it adds left out).
    pub(crate) foreign: f64,
    /// Cores' worth of time the hypervisor gave to others (steal).
    pub(crate) steal: f64,
}

/// Idle and stolen CPU time of the whole machine, s. Busy time is what is left of the wall
/// time: the kernel's user and system counters are sampled on its tick and, on this kind of
/// virtual machine, miss most of the run's short wake-ups (0.02 cores counted where the
/// processes' own times add up to 0.35), while idle time is measured.
#[derive(Clone, Copy)]
struct Cpu {
    idle: f64,
    steal: f64,
}

/// The kernel's clock ticks per second, the unit of `/proc/stat` and `/proc/PID/stat` times.
fn clock_ticks() -> f64 {
    // SAFETY: a plain query of a constant.
    unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as f64
}

fn machine_cpu() -> Cpu {
    let hz = clock_ticks();
    let text = std::fs::read_to_string("/proc/stat").unwrap_or_default();
    let f: Vec<f64> = text
        .lines()
        .next()
        .unwrap_or_default()
        .split_whitespace()
        .skip(1)
        .filter_map(|x| x.parse().ok())
        .collect();
    let at = |i: usize| f.get(i).copied().unwrap_or(0.0) / hz;
    // user nice system idle iowait irq softirq steal
    Cpu {
        idle: at(3) + at(4),
        steal: at(7),
    }
}

/// The processes of the load the benchmark adds on purpose (`CABLEARM_BENCH_LOAD`): their CPU
/// time is the benchmark's, not other work.
pub(crate) static ADDED_LOAD: std::sync::OnceLock<Vec<u32>> = std::sync::OnceLock::new();

/// CPU time of running process `pid` (user and system), s; 0 once it is gone.
fn cpu_of(pid: u32, hz: f64) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    // The fields after the command's closing parenthesis, from the state on: utime and stime
    // are the 12th and 13th.
    let after = stat.rsplit_once(')').map_or("", |(_, rest)| rest);
    let field = |k: usize| {
        after
            .split_whitespace()
            .nth(k)
            .and_then(|x| x.parse::<f64>().ok())
            .unwrap_or(0.0)
    };
    (field(11) + field(12)) / hz
}

/// CPU time of this process, of every child it has waited for, and of the added load, s.
fn our_cpu() -> f64 {
    let hz = clock_ticks();
    let load: f64 = ADDED_LOAD
        .get()
        .map_or(0.0, |pids| pids.iter().map(|&p| cpu_of(p, hz)).sum());
    let of = |who| {
        // SAFETY: getrusage fills the zeroed struct it is given.
        let mut u: libc::rusage = unsafe { std::mem::zeroed() };
        unsafe { libc::getrusage(who, &mut u) };
        let s = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
        s(u.ru_utime) + s(u.ru_stime)
    };
    of(libc::RUSAGE_SELF) + of(libc::RUSAGE_CHILDREN) + load
}

fn load_1min() -> f64 {
    let averages = crate::common::load_average();
    let one = averages.split_whitespace().next();
    one.and_then(|x| x.parse().ok()).unwrap_or(f64::NAN)
}

/// Waits until the load average is below [`SETTLED`] or [`SETTLE_S`] have passed, and says how
/// long it waited, s. Not under an added load, which keeps the average above its own count.
fn settle() -> f64 {
    let loaded = ADDED_LOAD.get().is_some_and(|pids| !pids.is_empty());
    let limit = Duration::from_secs(crate::common::env_or("CABLEARM_BENCH_SETTLE_S", SETTLE_S));
    let start = Instant::now();
    while !loaded && load_1min() >= SETTLED && start.elapsed() < limit {
        std::thread::sleep(Duration::from_secs(1));
    }
    start.elapsed().as_secs_f64()
}

/// Marks now as a measurement's start, once the load average has settled.
pub(crate) fn mark() -> Mark {
    let waited = settle();
    Mark {
        at: Instant::now(),
        load: load_1min(),
        waited,
        cpu: machine_cpu(),
        ours: our_cpu(),
    }
}

impl Mark {
    /// The machine since the mark; call it once the measurement's processes are waited for.
    pub(crate) fn since(&self) -> Quiet {
        let wall = self.at.elapsed().as_secs_f64().max(1e-9);
        let now = machine_cpu();
        let ours = our_cpu() - self.ours;
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get()) as f64;
        let steal = now.steal - self.cpu.steal;
        let busy = wall * cores - (now.idle - self.cpu.idle) - steal;
        Quiet {
            load: self.load,
            waited: self.waited,
            foreign: ((busy - ours) / wall).max(0.0),
            steal: steal / wall,
        }
    }
}

impl std::fmt::Display for Quiet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "load average {:.2} at the start", self.load)?;
        if self.waited >= 1.0 {
            write!(
                f,
                " (after {:.0} s waiting for it to fall below {SETTLED})",
                self.waited
            )?;
        }
        write!(
            f,
            "; other work {:.2} cores, stolen {:.2}",
            self.foreign, self.steal
        )
    }
}
