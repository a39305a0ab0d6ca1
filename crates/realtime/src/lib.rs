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
//! [`RaiseWhenLate`] is for a reader that need not preempt anyone while it keeps up (the
//! recorder): [`probe`] checks at its start that it may be raised, and it then runs at the
//! normal priority until a sample reaches it [`LATE`], and under `SCHED_FIFO` until a hold
//! ([`HOLD`], longer while it keeps falling behind) passes without another.
//!
//! [`hold_cpu_latency`] keeps the processors out of deep idle states for the process's life
//! (the PM QoS request `cyclictest` makes too): a thread woken on an idle processor then does
//! not wait for it to leave an idle state first.

use std::error::Error;
use std::fmt;
use std::time::{Duration, Instant};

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
    enter_with(who, priority, lock_memory, true)
}

/// [`enter`] for the calling thread and every thread it starts from now on, which take its
/// policy (without `SCHED_RESET_ON_FORK`, which [`enter`] sets so that a real-time thread's
/// helpers run at the normal priority): for a process whose threads a library starts, such as
/// the bridge's Zenoh runtime.
pub fn enter_inherited(who: &str, priority: i32, lock_memory: bool) -> Outcome {
    enter_with(who, priority, lock_memory, false)
}

fn enter_with(who: &str, priority: i32, lock_memory: bool, reset_on_fork: bool) -> Outcome {
    let memory = lock_memory.then(lock_all_memory);
    let scheduling = set_policy(priority, reset_on_fork);
    let outcome = said(who, priority, Outcome { scheduling, memory });
    if !refused(&outcome) {
        tracing::debug!("{who}: {outcome}");
    }
    outcome
}

/// For a thread that is to run at the normal priority until it falls behind
/// ([`RaiseWhenLate`]): checks that it may enter `SCHED_FIFO` at `priority` by entering it and
/// going back to the normal policy at once, and only then locks the process's memory. What was
/// refused is said once, as [`enter`] says it; refused scheduling leaves the memory unlocked,
/// so a locked process is one that may be raised.
pub fn probe(who: &str, priority: i32) -> Outcome {
    let scheduling = set_fifo(priority);
    let memory = match scheduling {
        Ok(_) => {
            leave(0);
            Some(lock_all_memory())
        }
        Err(_) => None,
    };
    let outcome = said(who, priority, Outcome { scheduling, memory });
    if !refused(&outcome) {
        tracing::debug!("{who}: may be raised to {outcome}");
    }
    outcome
}

/// Whether the system refused any part of `outcome`.
fn refused(outcome: &Outcome) -> bool {
    outcome.scheduling.is_err() || matches!(outcome.memory, Some(Err(_)))
}

/// Warns once of what `outcome` says was refused, and returns it.
fn said(who: &str, priority: i32, outcome: Outcome) -> Outcome {
    if refused(&outcome) {
        tracing::warn!(
            "{who}: real time not granted, running at {outcome}; it needs CAP_SYS_NICE and \
             CAP_IPC_LOCK (or `ulimit -r {priority}` and `ulimit -l unlimited`); \
             `[realtime] enabled = false` turns it off"
        );
    }
    outcome
}

/// How late a sample may reach a [`RaiseWhenLate`] thread before it is raised: a small share
/// of a 1 kHz stream's 128-sample buffers, and far more than a normal thread's wake-up takes on
/// a machine that is not overloaded.
pub const LATE: Duration = Duration::from_millis(2);
/// How long a [`RaiseWhenLate`] thread stays raised after the last late sample, the first
/// time; a raise within [`AGAIN`] of the last lowering doubles it, up to [`MAX_HOLD`].
pub const HOLD: Duration = Duration::from_secs(2);
/// The longest hold: a machine that keeps making the thread late keeps it raised, lowered
/// once a minute to see whether it may stay so.
pub const MAX_HOLD: Duration = Duration::from_secs(64);
/// A raise this soon after a lowering is taken for a machine still busy: the hold doubles.
/// A lowering that lasts longer starts again from [`HOLD`]. Two busy processes on two cores
/// made the thread late again 2 to 10 s after a lowering.
pub const AGAIN: Duration = Duration::from_secs(10);

/// When a thread that reads samples should run raised: from a sample that reached it
/// [`LATE`] or more after it was published until the hold has passed without another. The
/// hold is [`HOLD`], doubled for each raise that comes within [`AGAIN`] of the lowering before
/// it (up to [`MAX_HOLD`]), so on a busy machine the thread soon stays raised instead of
/// being late once every [`HOLD`]. The decision only; [`RaiseWhenLate`] acts on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LateHold {
    /// Until when the thread stays raised; `None`: it runs at the normal priority.
    pub until: Option<Instant>,
    /// The hold now.
    pub hold: Duration,
    /// When it was last lowered.
    pub lowered: Option<Instant>,
}

impl Default for LateHold {
    fn default() -> Self {
        LateHold {
            until: None,
            hold: HOLD,
            lowered: None,
        }
    }
}

/// What [`LateHold`] asks of the thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Change {
    /// Enter `SCHED_FIFO`.
    Raise,
    /// Go back to the normal policy.
    Lower,
    /// Stay as it is.
    Keep,
}

impl LateHold {
    /// A sample reached the thread `age` after its publish time, at `now`.
    pub fn arrived(&mut self, age: Duration, now: Instant) -> Change {
        if age < LATE {
            return Change::Keep;
        }
        let change = match self.until {
            Some(_) => Change::Keep,
            None => {
                let soon = self.lowered.is_some_and(|t| now.duration_since(t) < AGAIN);
                self.hold = match soon {
                    true => (self.hold * 2).min(MAX_HOLD),
                    false => HOLD,
                };
                Change::Raise
            }
        };
        self.until = Some(now + self.hold);
        change
    }

    /// The thread is awake at `now`: lowered once the hold has passed since the last late
    /// sample.
    pub fn awake(&mut self, now: Instant) -> Change {
        match self.until {
            Some(until) if now >= until => {
                self.until = None;
                self.lowered = Some(now);
                Change::Lower
            }
            _ => Change::Keep,
        }
    }
}

/// A reading thread that runs at the normal priority while its samples reach it in time and
/// under `SCHED_FIFO` while they do not ([`LateHold`]): a recorder that keeps up does not
/// preempt the other readers, and one that falls behind on a busy machine is raised before its
/// buffers overflow.
#[derive(Debug)]
pub struct RaiseWhenLate {
    priority: i32,
    /// `None` once raising was refused.
    hold: Option<LateHold>,
    raises: u64,
    /// Time spent raised, up to the last lowering.
    raised_for: Duration,
    /// Since when it runs raised.
    raised_at: Option<Instant>,
    who: String,
}

impl RaiseWhenLate {
    /// For the calling thread, raised to `priority` when late; [`probe`]s it first (and says
    /// once if the system refuses, after which the thread is never raised).
    pub fn new(who: &str, priority: i32) -> (RaiseWhenLate, Outcome) {
        let outcome = probe(who, priority);
        let hold = outcome.is_realtime().then(LateHold::default);
        let me = RaiseWhenLate {
            priority,
            hold,
            raises: 0,
            raised_for: Duration::ZERO,
            raised_at: None,
            who: who.into(),
        };
        (me, outcome)
    }

    /// The `SCHED_FIFO` priority it is raised to.
    pub fn priority(&self) -> i32 {
        self.priority
    }

    /// Whether the thread may be raised (the system permitted it).
    pub fn permitted(&self) -> bool {
        self.hold.is_some()
    }

    /// Whether the thread runs raised now.
    pub fn raised(&self) -> bool {
        self.hold.is_some_and(|h| h.until.is_some())
    }

    /// How many times the thread was raised.
    pub fn raises(&self) -> u64 {
        self.raises
    }

    /// How long the thread has run raised, in all, up to `now`.
    pub fn raised_for(&self, now: Instant) -> Duration {
        self.raised_for
            + self
                .raised_at
                .map_or(Duration::ZERO, |t| now.duration_since(t))
    }

    /// A sample reached the calling thread `age` after its publish time, at `now`.
    pub fn arrived(&mut self, age: Duration, now: Instant) {
        if let Some(h) = &mut self.hold {
            let change = h.arrived(age, now);
            self.apply(change, age, now);
        }
    }

    /// The calling thread is awake at `now`.
    pub fn awake(&mut self, now: Instant) {
        if let Some(h) = &mut self.hold {
            let change = h.awake(now);
            self.apply(change, Duration::ZERO, now);
        }
    }

    fn apply(&mut self, change: Change, age: Duration, now: Instant) {
        match change {
            Change::Raise => match set_fifo(self.priority) {
                Ok(_) => {
                    self.raises += 1;
                    self.raised_at = Some(now);
                    tracing::debug!(
                        "{}: a sample {:.1} ms late, raised to SCHED_FIFO {} for {} s in time",
                        self.who,
                        age.as_secs_f64() * 1e3,
                        self.priority,
                        self.hold.map_or(0, |h| h.hold.as_secs())
                    );
                }
                Err(e) => {
                    tracing::warn!("{}: cannot be raised when behind: {e}", self.who);
                    self.hold = None;
                }
            },
            Change::Lower => {
                leave(0);
                if let Some(t) = self.raised_at.take() {
                    self.raised_for += now.duration_since(t);
                }
                tracing::debug!("{}: in time again, back to the normal priority", self.who);
            }
            Change::Keep => {}
        }
    }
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
    set_policy(priority, true)
}

/// `SCHED_FIFO` at `priority` for the calling thread; with `reset_on_fork`, the threads it
/// starts begin at the normal policy.
fn set_policy(priority: i32, reset_on_fork: bool) -> Result<i32, RealtimeError> {
    if !(1..=MAX_PRIORITY).contains(&priority) {
        return Err(RealtimeError::Priority(priority));
    }
    #[cfg(target_os = "linux")]
    {
        // SAFETY: `param` is a valid sched_param; pid 0 is the calling thread.
        let rc = unsafe {
            let mut param: libc::sched_param = std::mem::zeroed();
            param.sched_priority = priority;
            let reset = if reset_on_fork {
                libc::SCHED_RESET_ON_FORK
            } else {
                0
            };
            libc::sched_setscheduler(0, libc::SCHED_FIFO | reset, &param)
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
    {
        let _ = reset_on_fork;
        Err(RealtimeError::Unsupported)
    }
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

    #[test]
    fn a_late_sample_raises_and_the_hold_lowers_only_after_a_quiet_spell() {
        let t0 = Instant::now();
        let mut h = LateHold::default();
        assert_eq!(h.arrived(LATE - Duration::from_nanos(1), t0), Change::Keep);
        assert_eq!(h.awake(t0 + 10 * HOLD), Change::Keep, "never raised");
        assert_eq!(h.arrived(LATE, t0), Change::Raise);
        assert_eq!(h.until, Some(t0 + HOLD));
        // Another late sample while raised keeps it raised, for longer.
        let t1 = t0 + HOLD / 2;
        assert_eq!(h.arrived(3 * LATE, t1), Change::Keep);
        assert_eq!(
            h.awake(t0 + HOLD),
            Change::Keep,
            "held from the last late one"
        );
        assert_eq!(h.arrived(Duration::ZERO, t1 + HOLD / 2), Change::Keep);
        assert_eq!(h.awake(t1 + HOLD), Change::Lower);
        assert_eq!(h.until, None);
        assert_eq!(h.awake(t1 + 2 * HOLD), Change::Keep);
    }

    #[test]
    fn raises_soon_after_a_lowering_double_the_hold_and_a_quiet_spell_resets_it() {
        let mut now = Instant::now();
        let mut h = LateHold::default();
        let mut holds = Vec::new();
        // A busy machine: late again at once after each lowering.
        for _ in 0..8 {
            assert_eq!(h.arrived(LATE, now), Change::Raise);
            holds.push(h.hold.as_secs());
            now += h.hold;
            assert_eq!(h.awake(now), Change::Lower);
            now += Duration::from_millis(1);
        }
        assert_eq!(holds, [2, 4, 8, 16, 32, 64, 64, 64]);
        // Late again only after a quiet spell: the first hold again.
        now += AGAIN;
        assert_eq!(h.arrived(LATE, now), Change::Raise);
        assert_eq!(h.hold, HOLD);
    }

    /// Where permitted, a late sample puts the thread under SCHED_FIFO and the end of the hold
    /// takes it back; where not, the thread is never raised.
    #[test]
    fn a_thread_raised_when_late_runs_under_sched_fifo_only_while_held() {
        std::thread::spawn(|| {
            let (mut r, outcome) = RaiseWhenLate::new("test", 1);
            assert_eq!(current_priority(), None, "the probe leaves it normal");
            assert_eq!(r.permitted(), outcome.is_realtime());
            let t0 = Instant::now();
            r.arrived(LATE, t0);
            match r.permitted() {
                true => {
                    assert!(r.raised());
                    assert_eq!(current_priority(), Some(1));
                    assert_eq!(r.raises(), 1);
                }
                false => {
                    assert!(!r.raised());
                    assert_eq!(current_priority(), None);
                    assert_eq!(r.raises(), 0);
                }
            }
            r.awake(t0 + HOLD);
            assert!(!r.raised());
            assert_eq!(current_priority(), None);
            let raised = if r.permitted() { HOLD } else { Duration::ZERO };
            assert_eq!(r.raised_for(t0 + 3 * HOLD), raised);
        })
        .join()
        .unwrap();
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
