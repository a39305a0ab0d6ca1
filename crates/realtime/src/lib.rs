//! Real-time scheduling for the threads that must keep time under load: the control path
//! (planner, decoupler, drives) and the recorder's reader.
//!
//! [`enter`] puts the calling thread under `SCHED_FIFO` at a given priority (with
//! `SCHED_RESET_ON_FORK`, so nothing it starts inherits it) and locks the process's memory, so
//! a page fault never stalls a tick. Where the system refuses either (no `CAP_SYS_NICE` and an
//! `RLIMIT_RTPRIO` below the priority; no `CAP_IPC_LOCK` and too small an `RLIMIT_MEMLOCK`),
//! the thread goes on at the normal priority and [`enter`] says why, once, as a warning: a run
//! is never refused for it. Priorities are 1 (lowest) to 99; the kernel's own real-time
//! threads sit at 99 and its real-time throttling keeps a share of every second for the rest.
//!
//! [`hold_cpu_latency`] keeps the processors out of deep idle states for the process's life
//! (the PM QoS request `cyclictest` makes too): a thread woken on an idle processor then does
//! not wait for it to leave an idle state first.

use std::error::Error;
use std::fmt;

/// The highest `SCHED_FIFO` priority [`enter`] accepts; the kernel's watchdog and migration
/// threads run above it.
pub const MAX_PRIORITY: i32 = 98;

/// What [`enter`] could not do.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RealtimeError {
    /// The priority is outside 1..=[`MAX_PRIORITY`].
    #[error("real-time priority {0} is outside 1..={MAX_PRIORITY}")]
    Priority(i32),
    /// `sched_setscheduler` failed; the system's error is the source. [`Outcome`] words it as
    /// `SCHED_FIFO 80 not permitted`.
    #[error("SCHED_FIFO {priority}")]
    Scheduling {
        /// The priority asked for.
        priority: i32,
        /// Why the system refused.
        #[source]
        source: Errno,
    },
    /// `mlockall` failed: the system's error, as it is.
    #[error(transparent)]
    Memory(Errno),
    /// Not available on this operating system.
    #[error("real-time scheduling is not supported on this system")]
    Unsupported,
}

/// An error number of the system, in words: `not permitted` (`EPERM`), `over the lock limit`
/// (`ENOMEM`), otherwise the system's own message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Errno(pub i32);

impl Errno {
    /// The calling thread's last error number.
    pub fn last() -> Errno {
        Errno(std::io::Error::last_os_error().raw_os_error().unwrap_or(0))
    }
}

impl fmt::Display for Errno {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            libc::EPERM => f.write_str("not permitted"),
            libc::ENOMEM => f.write_str("over the lock limit"),
            n => write!(f, "{}", std::io::Error::from_raw_os_error(n)),
        }
    }
}

impl Error for Errno {}

/// How [`enter`] left the thread.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Outcome {
    /// The `SCHED_FIFO` priority granted, or why it was not.
    pub scheduling: Result<i32, RealtimeError>,
    /// Whether the memory is locked (current and future pages, or current pages only where
    /// the lock limit would make future allocations fail), or why not. `None`: not asked.
    pub memory: Option<Result<MemoryLock, RealtimeError>>,
}

/// Which pages [`enter`] locked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MemoryLock {
    /// Every page mapped now and later (`MCL_CURRENT | MCL_FUTURE`).
    CurrentAndFuture,
    /// The pages mapped now (`MCL_CURRENT`): with a bounded lock limit and no `CAP_IPC_LOCK`,
    /// locking future pages too would make allocations past the limit fail.
    Current,
}

impl Outcome {
    /// Whether the thread runs under `SCHED_FIFO`.
    pub fn is_realtime(&self) -> bool {
        self.scheduling.is_ok()
    }
}

impl fmt::Display for Outcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.scheduling {
            Ok(p) => write!(f, "SCHED_FIFO {p}")?,
            Err(e) => write!(f, "normal priority ({})", in_words(e))?,
        }
        match &self.memory {
            None => Ok(()),
            Some(Ok(MemoryLock::CurrentAndFuture)) => write!(f, ", memory locked"),
            Some(Ok(MemoryLock::Current)) => write!(f, ", memory mapped so far locked"),
            Some(Err(e)) => write!(f, ", memory not locked ({})", in_words(e)),
        }
    }
}

/// A refusal as the warning words it: the error, then each cause after a space
/// (`SCHED_FIFO 80 not permitted`).
fn in_words(e: &RealtimeError) -> String {
    let mut words = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        words.push(' ');
        words.push_str(&c.to_string());
        cause = c.source();
    }
    words
}

/// Puts the calling thread under `SCHED_FIFO` at `priority` and, if `lock_memory`, locks the
/// process's memory. Never fails the caller: what was refused is in the [`Outcome`] and, with
/// `who` (e.g. "decoupler") naming the thread, in one warning.
pub fn enter(who: &str, priority: i32, lock_memory: bool) -> Outcome {
    let memory = lock_memory.then(lock_all_memory);
    let scheduling = set_fifo(priority);
    let outcome = Outcome { scheduling, memory };
    let refused = outcome.scheduling.is_err() || matches!(outcome.memory, Some(Err(_)));
    if refused {
        tracing::warn!(
            "{who}: real time not granted, running at {outcome}; it needs CAP_SYS_NICE and \
             CAP_IPC_LOCK (or `ulimit -r {priority}` and `ulimit -l unlimited`); \
             `[realtime] enabled = false` turns it off"
        );
    } else {
        tracing::debug!("{who}: {outcome}");
    }
    outcome
}

/// The file through which a process asks the kernel to bound the processors' wake-up
/// latency (PM QoS): the request holds while the file is open.
pub const CPU_LATENCY_FILE: &str = "/dev/cpu_dma_latency";

/// This process's open request on [`CPU_LATENCY_FILE`], if any, with the bound it asked for.
static CPU_LATENCY: std::sync::Mutex<Option<(std::fs::File, u32)>> = std::sync::Mutex::new(None);

/// Why [`hold_cpu_latency`] could not hold the bound.
#[derive(Debug, thiserror::Error)]
#[error("cannot hold {CPU_LATENCY_FILE} at {max_us} µs: {source}")]
pub struct CpuLatencyError {
    /// The bound asked for, µs.
    pub max_us: u32,
    /// The system's error.
    #[source]
    pub source: std::io::Error,
}

/// Keeps every processor out of idle states whose exit takes longer than `max_us` (µs) for
/// the rest of the process's life: 0 keeps an idle processor polling, so waking a thread on
/// it costs no idle exit (on a virtual machine, no exit to the host). The kernel drops the
/// request when the process ends, however it ends. A lower bound asked later replaces a
/// higher one; a higher one changes nothing. Needs root (the file is the superuser's).
pub fn hold_cpu_latency(max_us: u32) -> Result<u32, CpuLatencyError> {
    use std::io::Write;
    let err = |source| CpuLatencyError { max_us, source };
    let mut held = CPU_LATENCY.lock().unwrap_or_else(|p| p.into_inner());
    match held.as_mut() {
        Some((_, now)) if *now <= max_us => Ok(*now),
        Some((file, now)) => {
            file.write_all(&bound_bytes(max_us)).map_err(err)?;
            *now = max_us;
            Ok(max_us)
        }
        None => {
            let mut file = std::fs::OpenOptions::new()
                .write(true)
                .open(CPU_LATENCY_FILE)
                .map_err(err)?;
            file.write_all(&bound_bytes(max_us)).map_err(err)?;
            *held = Some((file, max_us));
            Ok(max_us)
        }
    }
}

/// A bound as the kernel takes it: a binary 32-bit signed integer, µs.
fn bound_bytes(max_us: u32) -> [u8; 4] {
    (max_us.min(i32::MAX as u32) as i32).to_ne_bytes()
}

/// The wake-up latency bound in force on the machine now, µs (the least of every process's
/// request, or the kernel's default without one); `None` where it cannot be read.
pub fn cpu_latency_bound() -> Option<u32> {
    let bytes = std::fs::read(CPU_LATENCY_FILE).ok()?;
    let raw: [u8; 4] = bytes.get(..4)?.try_into().ok()?;
    u32::try_from(i32::from_ne_bytes(raw)).ok()
}

/// The calling thread's scheduling policy and priority, read back: `Some(priority)` under
/// `SCHED_FIFO` or `SCHED_RR`, `None` under a normal policy.
pub fn current_priority() -> Option<i32> {
    #[cfg(target_os = "linux")]
    // SAFETY: plain system calls on the calling thread; `param` is a valid out-pointer.
    unsafe {
        let policy = libc::sched_getscheduler(0) & !libc::SCHED_RESET_ON_FORK;
        if policy == libc::SCHED_FIFO || policy == libc::SCHED_RR {
            let mut param: libc::sched_param = std::mem::zeroed();
            if libc::sched_getparam(0, &mut param) == 0 {
                return Some(param.sched_priority);
            }
        }
        None
    }
    #[cfg(not(target_os = "linux"))]
    None
}

/// Moves the calling thread back to the normal policy (nice 0 unless `nice` says otherwise):
/// for a helper thread started from a real-time one, which would otherwise inherit its policy.
pub fn leave(nice: i32) {
    #[cfg(target_os = "linux")]
    // SAFETY: plain system calls on the calling thread, taking and returning integers and a
    // valid pointer to a local.
    unsafe {
        let param: libc::sched_param = std::mem::zeroed();
        let _ = libc::sched_setscheduler(0, libc::SCHED_OTHER, &param);
        let tid = libc::gettid();
        let _ = libc::setpriority(libc::PRIO_PROCESS, tid as libc::id_t, nice);
    }
    #[cfg(not(target_os = "linux"))]
    let _ = nice;
}

fn set_fifo(priority: i32) -> Result<i32, RealtimeError> {
    if !(1..=MAX_PRIORITY).contains(&priority) {
        return Err(RealtimeError::Priority(priority));
    }
    #[cfg(target_os = "linux")]
    {
        // SAFETY: `param` is a valid sched_param; pid 0 is the calling thread.
        let rc = unsafe {
            let mut param: libc::sched_param = std::mem::zeroed();
            param.sched_priority = priority;
            libc::sched_setscheduler(0, libc::SCHED_FIFO | libc::SCHED_RESET_ON_FORK, &param)
        };
        if rc == 0 {
            Ok(priority)
        } else {
            Err(RealtimeError::Scheduling {
                priority,
                source: Errno::last(),
            })
        }
    }
    #[cfg(not(target_os = "linux"))]
    Err(RealtimeError::Unsupported)
}

fn lock_all_memory() -> Result<MemoryLock, RealtimeError> {
    #[cfg(target_os = "linux")]
    {
        let future = may_lock_without_bound();
        let flags = if future {
            libc::MCL_CURRENT | libc::MCL_FUTURE
        } else {
            libc::MCL_CURRENT
        };
        // SAFETY: mlockall takes flags only.
        if unsafe { libc::mlockall(flags) } == 0 {
            Ok(if future {
                MemoryLock::CurrentAndFuture
            } else {
                MemoryLock::Current
            })
        } else {
            Err(RealtimeError::Memory(Errno::last()))
        }
    }
    #[cfg(not(target_os = "linux"))]
    Err(RealtimeError::Unsupported)
}

/// Whether locking future pages cannot make an allocation fail: `CAP_IPC_LOCK` in the
/// effective set, or no bound on `RLIMIT_MEMLOCK`.
#[cfg(target_os = "linux")]
fn may_lock_without_bound() -> bool {
    const CAP_IPC_LOCK: u32 = 14;
    let cap = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("CapEff:"))
                .and_then(|hex| u64::from_str_radix(hex.trim(), 16).ok())
        })
        .is_some_and(|eff| eff & (1 << CAP_IPC_LOCK) != 0);
    if cap {
        return true;
    }
    // SAFETY: `limit` is a valid out-pointer.
    unsafe {
        let mut limit: libc::rlimit = std::mem::zeroed();
        libc::getrlimit(libc::RLIMIT_MEMLOCK, &mut limit) == 0
            && limit.rlim_cur == libc::RLIM_INFINITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_priority_out_of_range_is_refused_before_any_system_call() {
        for p in [0, -1, MAX_PRIORITY + 1, 1000] {
            let out = std::thread::spawn(move || enter("test", p, false))
                .join()
                .unwrap();
            assert_eq!(out.scheduling, Err(RealtimeError::Priority(p)));
            assert_eq!(out.memory, None);
        }
    }

    /// Where permitted, the thread runs SCHED_FIFO afterwards and `leave` undoes it; where not,
    /// the thread is left as it was and the outcome says "not permitted".
    #[test]
    fn enter_sets_the_policy_or_says_why_not_and_leave_restores_it() {
        std::thread::spawn(|| {
            assert_eq!(current_priority(), None);
            let out = enter("test", 10, false);
            match &out.scheduling {
                Ok(p) => {
                    assert_eq!(*p, 10);
                    assert_eq!(current_priority(), Some(10));
                    assert_eq!(out.to_string(), "SCHED_FIFO 10");
                    leave(0);
                    assert_eq!(current_priority(), None);
                }
                Err(RealtimeError::Scheduling { source, .. }) => {
                    assert_eq!(source.to_string(), "not permitted");
                    assert_eq!(
                        out.to_string(),
                        "normal priority (SCHED_FIFO 10 not permitted)"
                    );
                    assert_eq!(current_priority(), None);
                }
                Err(e) => panic!("unexpected {e}"),
            }
        })
        .join()
        .unwrap();
    }

    /// Where the file may be written (as root), the bound reads back as held, a higher request
    /// leaves it and a lower one replaces it; elsewhere the error names the file.
    #[test]
    fn the_cpu_latency_bound_is_held_at_the_lowest_request() {
        match hold_cpu_latency(5) {
            Ok(held) => {
                assert_eq!(held, 5);
                assert!(cpu_latency_bound().is_some_and(|b| b <= 5));
                assert_eq!(hold_cpu_latency(50).unwrap(), 5);
                assert_eq!(hold_cpu_latency(0).unwrap(), 0);
                assert_eq!(cpu_latency_bound(), Some(0));
            }
            Err(e) => {
                assert!(e
                    .to_string()
                    .starts_with("cannot hold /dev/cpu_dma_latency at 5 µs: "));
            }
        }
    }

    /// The warning reads as it did when the system's error was spelt into the message: the
    /// refusal, then its cause after a space.
    #[test]
    fn a_refusal_is_worded_with_its_cause() {
        let out = Outcome {
            scheduling: Err(RealtimeError::Scheduling {
                priority: 80,
                source: Errno(libc::EPERM),
            }),
            memory: Some(Err(RealtimeError::Memory(Errno(libc::ENOMEM)))),
        };
        assert_eq!(
            out.to_string(),
            "normal priority (SCHED_FIFO 80 not permitted), memory not locked (over the lock limit)"
        );
        let other = std::io::Error::from_raw_os_error(libc::EINVAL).to_string();
        assert_eq!(Errno(libc::EINVAL).to_string(), other);
        let e = RealtimeError::Scheduling {
            priority: 80,
            source: Errno(libc::EINVAL),
        };
        assert_eq!(in_words(&e), format!("SCHED_FIFO 80 {other}"));
    }
}
