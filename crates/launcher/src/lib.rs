//! Process supervision for the launcher: start children in order, watch them, and stop them in
//! order, reaping every one whatever happens.
//!
//! - [`Supervisor::start`] spawns the children one after another; if one cannot start, those
//!   already running are stopped before the error is returned.
//! - [`Supervisor::watch`] returns as soon as a child ends or a stop is asked for (SIGINT or
//!   SIGTERM to this process, see [`StopSignal`]), polling every few milliseconds.
//! - [`Supervisor::shutdown`] sends SIGTERM to each remaining child in the given order, waits for
//!   it up to a grace time, then SIGKILL, and reaps it. Dropping a supervisor does the same, so
//!   no child outlives it and none is left a zombie.
//!
//! [`launch`] launches a whole run with these: the arm's process set, recorded and watched to
//! its end.

pub mod launch;

use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use std::os::unix::process::ExitStatusExt;
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// One process to start.
#[derive(Debug, Clone, PartialEq)]
pub struct ChildSpec {
    /// What the process is called in messages, e.g. "decoupler".
    pub name: String,
    pub program: PathBuf,
    pub args: Vec<String>,
    /// Discard the child's standard output (its standard error is always kept).
    pub quiet: bool,
}

/// Why supervision failed.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    #[error("cannot start {name}")]
    Spawn {
        name: String,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot watch the signals: {0}")]
    Signals(std::io::Error),
}

/// How a child ended, in words: "exited with code 3", "was killed by SIGKILL".
pub fn describe(status: &ExitStatus) -> String {
    if let Some(code) = status.code() {
        format!("exited with code {code}")
    } else if let Some(sig) = status.signal() {
        match Signal::try_from(sig) {
            Ok(s) => format!("was killed by {}", s.as_str()),
            Err(_) => format!("was killed by signal {sig}"),
        }
    } else {
        format!("ended ({status})")
    }
}

/// Set when this process receives SIGINT or SIGTERM.
#[derive(Debug, Clone)]
pub struct StopSignal(Arc<AtomicBool>);

impl StopSignal {
    /// Registers for SIGINT and SIGTERM.
    pub fn register() -> Result<Self, LaunchError> {
        let flag = Arc::new(AtomicBool::new(false));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register(sig, Arc::clone(&flag)).map_err(LaunchError::Signals)?;
        }
        Ok(Self(flag))
    }

    /// A flag nobody raises but the caller, for tests and embedding.
    pub fn manual() -> Self {
        Self(Arc::new(AtomicBool::new(false)))
    }

    /// Asks for a stop.
    pub fn raise(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    /// Whether a stop was asked for.
    pub fn raised(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }
}

/// What ended a [`Supervisor::watch`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Ending {
    /// A child ended by itself: its name and how.
    Exited { name: String, status: ExitStatus },
    /// A stop was asked for.
    Stopped,
    /// Nothing happened within the timeout.
    TimedOut,
}

struct Running {
    name: String,
    child: Child,
    status: Option<ExitStatus>,
}

/// Makes the child get SIGTERM when the thread that starts it ends (Linux: the parent-death
/// signal), so a launcher killed with SIGKILL leaves no process of its set behind: each stops
/// as on a normal stop, the recorder closing its file. A launcher that died before the child
/// could ask for the signal fails the spawn.
fn stop_with_parent(command: &mut Command) {
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::process::CommandExt;
        let parent = std::process::id();
        // SAFETY: between fork and exec only async-signal-safe system calls (prctl, getppid)
        // run, on plain integers; nothing is allocated and no lock is taken.
        unsafe {
            command.pre_exec(move || {
                use nix::libc;
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                // The launcher died before the request: no such (parent) process.
                if libc::getppid() as u32 != parent {
                    return Err(std::io::Error::from_raw_os_error(libc::ESRCH));
                }
                Ok(())
            });
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = command;
}

/// A running set of children.
pub struct Supervisor {
    children: Vec<Running>,
    poll: Duration,
}

impl Supervisor {
    /// Starts the children in order. Their stdin is closed; stdout (unless `quiet`) and stderr
    /// are inherited.
    pub fn start(specs: &[ChildSpec]) -> Result<Self, LaunchError> {
        let mut sup = Self {
            children: Vec::new(),
            poll: Duration::from_millis(5),
        };
        for spec in specs {
            // On error `sup` drops here: the children already started are stopped and reaped.
            sup.spawn(spec)?;
        }
        Ok(sup)
    }

    /// Starts one more child after the others.
    pub fn spawn(&mut self, spec: &ChildSpec) -> Result<(), LaunchError> {
        let mut command = Command::new(&spec.program);
        stop_with_parent(&mut command);
        let child = command
            .args(&spec.args)
            .stdin(Stdio::null())
            .stdout(if spec.quiet {
                Stdio::null()
            } else {
                Stdio::inherit()
            })
            .spawn()
            .map_err(|source| LaunchError::Spawn {
                name: spec.name.clone(),
                source,
            })?;
        self.children.push(Running {
            name: spec.name.clone(),
            child,
            status: None,
        });
        Ok(())
    }

    /// Process ids of the children, in start order.
    pub fn pids(&self) -> Vec<(String, u32)> {
        self.children
            .iter()
            .map(|c| (c.name.clone(), c.child.id()))
            .collect()
    }

    /// Waits until a child ends (it is reaped and reported), `stop` is raised, or `timeout`.
    pub fn watch(&mut self, stop: &StopSignal, timeout: Option<Duration>) -> Ending {
        let started = Instant::now();
        loop {
            for c in &mut self.children {
                if c.status.is_none() {
                    if let Ok(Some(status)) = c.child.try_wait() {
                        c.status = Some(status);
                        return Ending::Exited {
                            name: c.name.clone(),
                            status,
                        };
                    }
                }
            }
            if stop.raised() {
                return Ending::Stopped;
            }
            if timeout.is_some_and(|t| started.elapsed() >= t) {
                return Ending::TimedOut;
            }
            std::thread::sleep(self.poll);
        }
    }

    /// Whether the named child is still running (not yet seen to end).
    pub fn running(&mut self, name: &str) -> bool {
        self.children.iter_mut().any(|c| {
            if c.name == name && c.status.is_none() {
                if let Ok(Some(s)) = c.child.try_wait() {
                    c.status = Some(s);
                }
            }
            c.name == name && c.status.is_none()
        })
    }

    /// Stops every child still running, in the order of `names` (then any others in reverse
    /// start order): SIGTERM, up to `grace` to end, then SIGKILL. Reaps all of them and returns
    /// how each ended, in start order.
    pub fn shutdown(&mut self, names: &[&str], grace: Duration) -> Vec<(String, ExitStatus)> {
        let mut order: Vec<usize> = names
            .iter()
            .filter_map(|n| self.children.iter().position(|c| c.name == *n))
            .collect();
        for i in (0..self.children.len()).rev() {
            if !order.contains(&i) {
                order.push(i);
            }
        }
        for i in order {
            self.stop_index(i, grace, || 0);
        }
        self.children
            .iter()
            .filter_map(|c| c.status.map(|s| (c.name.clone(), s)))
            .collect()
    }

    /// Stops the named child (if it still runs) with SIGTERM and waits for it for as long as it
    /// makes progress: `progress` (e.g. the size of the file it is writing) changed within the
    /// last `stall`. Then SIGKILL. For a recorder that is writing out what it queued on a
    /// loaded machine: killing it while it writes would cut its file, waiting on one that is
    /// stuck would hang the stop.
    pub fn stop_while_progressing(
        &mut self,
        name: &str,
        stall: Duration,
        progress: impl FnMut() -> u64,
    ) {
        if let Some(i) = self.children.iter().position(|c| c.name == name) {
            self.stop_index(i, stall, progress);
        }
    }

    /// SIGTERM to child `i`, then waits until it ends or `progress` has not changed for
    /// `stall`, then SIGKILL; reaps it.
    fn stop_index(&mut self, i: usize, stall: Duration, mut progress: impl FnMut() -> u64) {
        let poll = self.poll;
        let c = &mut self.children[i];
        if c.status.is_some() {
            return;
        }
        if let Ok(Some(s)) = c.child.try_wait() {
            c.status = Some(s);
            return;
        }
        let pid = Pid::from_raw(c.child.id() as i32);
        let _ = kill(pid, Signal::SIGTERM);
        let mut seen = progress();
        let mut deadline = Instant::now() + stall;
        while c.status.is_none() && Instant::now() < deadline {
            if let Ok(Some(s)) = c.child.try_wait() {
                c.status = Some(s);
            } else {
                std::thread::sleep(poll);
                let now = progress();
                if now != seen {
                    seen = now;
                    deadline = Instant::now() + stall;
                }
            }
        }
        if c.status.is_none() {
            let _ = c.child.kill();
            c.status = c.child.wait().ok();
        }
    }
}

impl Drop for Supervisor {
    fn drop(&mut self) {
        self.shutdown(&[], Duration::from_millis(500));
    }
}
