//! A registry of the runs active on this machine, so a monitor can attach without being told
//! the run id.
//!
//! The launcher calls [`register_run`] when it starts a run: that writes one small file,
//! `<runs dir>/<run id>`, holding the launcher's process id (and, on Linux, the process start
//! time, so a reused pid is not taken for the launcher). Dropping the [`RunRegistration`]
//! removes the file. [`active_runs`] lists the runs whose registering process is still alive and
//! removes the entries a killed launcher left behind.
//!
//! The runs dir is [`RUNS_DIR_ENV`] if set, else `runs/` in this user's [`crate::bus_root`]; see
//! [`runs_dir`]. Registrations are readable by everyone, so [`other_users_run`] can tell a user
//! that the run they name is someone else's. Liveness is read from `/proc`: on a system without
//! it no run counts as active.

use std::fs;
use std::io::{self, Write};
use std::os::unix::fs::{MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

use crate::access::{ensure_own_dir, euid, shm_base, User};

/// Environment variable naming the runs dir instead of the default (tests and separate
/// installations use it to keep their registries apart).
pub const RUNS_DIR_ENV: &str = "CABLEARM_RUNS_DIR";

/// Longest run id accepted (characters).
pub const MAX_RUN_ID_LEN: usize = 64;

/// Where run registrations live: [`RUNS_DIR_ENV`] if set and not empty, else `runs` in
/// [`crate::bus_root`] (this user's).
pub fn runs_dir() -> PathBuf {
    match std::env::var_os(RUNS_DIR_ENV).filter(|d| !d.is_empty()) {
        Some(dir) => PathBuf::from(dir),
        None => crate::bus_root().join("runs"),
    }
}

/// Checks that `run_id` can name a run: 1 to [`MAX_RUN_ID_LEN`] ASCII letters, digits, `-`
/// and `_`. The error (kind `InvalidInput`) says what is wrong in one line.
pub fn validate_run_id(run_id: &str) -> io::Result<()> {
    let invalid = |reason: String| {
        Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("invalid run id {run_id:?}: {reason}"),
        ))
    };
    if run_id.is_empty() {
        return invalid("it is empty".into());
    }
    if run_id.chars().count() > MAX_RUN_ID_LEN {
        return invalid(format!("it is longer than {MAX_RUN_ID_LEN} characters"));
    }
    if let Some(c) = run_id
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '-' || *c == '_'))
    {
        return invalid(format!(
            "{c:?} is not allowed (only letters, digits, '-' and '_')"
        ));
    }
    Ok(())
}

/// [`validate_run_id`] as a command-line value parser: the id, or the one-line reason.
pub fn parse_run_id(s: &str) -> Result<String, String> {
    validate_run_id(s).map(|()| s.to_string()).map_err(|e| {
        let text = e.to_string();
        // clap names the flag and the value itself.
        match text.split_once(": ") {
            Some((_, reason)) => reason.to_string(),
            None => text,
        }
    })
}

/// A registered run; dropping it removes the registration (if it is still this one's).
#[derive(Debug)]
pub struct RunRegistration {
    run_id: String,
    path: PathBuf,
    content: String,
}

impl RunRegistration {
    /// The run id registered.
    pub fn run_id(&self) -> &str {
        &self.run_id
    }

    /// The registration file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for RunRegistration {
    fn drop(&mut self) {
        // Only remove our own entry: never one that replaced it.
        if fs::read_to_string(&self.path).is_ok_and(|c| c == self.content) {
            let _ = fs::remove_file(&self.path);
        }
    }
}

/// Registers run `run_id` as active, owned by this process, in [`runs_dir`]. Fails if the id is
/// invalid ([`validate_run_id`]) or the run is registered already by a live process.
/// The default runs dir and the bus root it is in are made (mode 0711) and checked to be this
/// user's.
pub fn register_run(run_id: &str) -> io::Result<RunRegistration> {
    let dir = runs_dir();
    if std::env::var_os(RUNS_DIR_ENV).is_none_or(|d| d.is_empty()) {
        for d in [crate::bus_root(), dir.clone()] {
            ensure_own_dir(&d).map_err(|r| r.into_io(&d))?;
        }
    }
    register_run_in(&dir, run_id)
}

/// [`register_run`] in the runs dir `dir` (created if missing).
pub fn register_run_in(dir: &Path, run_id: &str) -> io::Result<RunRegistration> {
    validate_run_id(run_id)?;
    fs::create_dir_all(dir)?;
    let path = dir.join(run_id);
    if let Some(owner) = read_owner(&path) {
        if owner.is_alive() {
            return Err(io::Error::new(
                io::ErrorKind::AlreadyExists,
                format!(
                    "run {run_id:?} is already active (registered by pid {})",
                    owner.pid
                ),
            ));
        }
    }
    let me = Owner::this_process();
    let content = me.to_line();
    // Write then rename, so a reader never sees a half-written entry.
    let tmp = dir.join(format!(".{run_id}.{}.tmp", me.pid));
    // Readable by everyone (whatever the umask), writable by nobody else.
    let written = fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o644)
        .custom_flags(libc::O_NOFOLLOW)
        .open(&tmp)
        .and_then(|mut f| {
            f.set_permissions(fs::Permissions::from_mode(0o644))?;
            f.write_all(content.as_bytes())
        })
        .and_then(|()| fs::rename(&tmp, &path));
    if let Err(e) = written {
        let _ = fs::remove_file(&tmp);
        return Err(e);
    }
    Ok(RunRegistration {
        run_id: run_id.into(),
        path,
        content,
    })
}

/// The ids of the registered runs whose registering process is alive, sorted. Entries of dead
/// processes (and unreadable ones) are removed.
pub fn active_runs() -> Vec<String> {
    active_runs_in(&runs_dir())
}

/// [`active_runs`] in the runs dir `dir` (none if it does not exist).
pub fn active_runs_in(dir: &Path) -> Vec<String> {
    let Ok(entries) = fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut runs: Vec<String> = entries
        .filter_map(|entry| {
            let name = entry.ok()?.file_name().into_string().ok()?;
            // Temporary files start with '.', which no run id does.
            validate_run_id(&name).ok()?;
            let path = dir.join(&name);
            if read_owner(&path).is_some_and(|o| o.is_alive()) {
                Some(name)
            } else {
                let _ = fs::remove_file(&path);
                None
            }
        })
        .collect();
    runs.sort();
    runs
}

/// Another user whose run `run_id` is active: registered, by a process still alive, in the
/// default runs dir of that user's bus root. `None` if no other user has such a run.
pub fn other_users_run(run_id: &str) -> Option<User> {
    validate_run_id(run_id).ok()?;
    let me = euid();
    let entries = fs::read_dir(shm_base()).ok()?;
    entries.flatten().find_map(|entry| {
        let name = entry.file_name().into_string().ok()?;
        let uid: u32 = name.strip_prefix("cablearm-")?.parse().ok()?;
        // Only a user's own root counts: anyone may create a directory of any name here.
        let root = fs::symlink_metadata(entry.path()).ok()?;
        if uid == me || root.uid() != uid || !root.file_type().is_dir() {
            return None;
        }
        let path = entry.path().join("runs").join(run_id);
        let registration = fs::symlink_metadata(&path).ok()?;
        (registration.uid() == uid && read_owner(&path)?.is_alive()).then(|| User::from_uid(uid))
    })
}

/// Why no run could be chosen to attach to ([`attach_to`]); each message is one line.
#[derive(Debug, thiserror::Error)]
pub enum AttachError {
    /// No run id was given and no run is registered.
    #[error("no cablearm run is active (--wait waits for one)")]
    NoActiveRun,
    /// The run named is not active.
    #[error(
        "run {run:?} is not active ({}); --wait waits for it",
        match active.is_empty() {
            true => "no run is".to_string(),
            false => format!("active: {}", active.join(", ")),
        }
    )]
    RunNotActive {
        /// The run named.
        run: String,
        /// The runs that are active.
        active: Vec<String>,
    },
    /// No run id was given and several runs are registered.
    #[error("{} runs are active ({}): choose one with --run ID", .0.len(), .0.join(", "))]
    SeveralRuns(Vec<String>),
    /// The run named is another user's.
    #[error(transparent)]
    NotOwner(crate::BusError),
}

/// How often [`attach_to`] told to wait looks for its run.
const WAIT_POLL: std::time::Duration = std::time::Duration::from_millis(50);

/// The run to attach to, and whether it was chosen through the registry (none named): the
/// one `named` once it is live ([`crate::run_is_live`]), or the only active one. With `wait`
/// it waits for either (calling `waiting` once when it starts to wait for a named run);
/// without, it refuses at once, saying whose the run is when it is another user's.
pub fn attach_to(
    named: Option<&str>,
    wait: bool,
    mut waiting: impl FnMut(&str),
) -> Result<(String, bool), AttachError> {
    let Some(run) = named else {
        return loop {
            match choose_run(active_runs()) {
                Err(AttachError::NoActiveRun) if wait => std::thread::sleep(WAIT_POLL),
                chosen => break Ok((chosen?, true)),
            }
        };
    };
    let mut said = false;
    while !crate::run_is_live(run) {
        if !wait {
            if let Some(owner) = other_users_run(run) {
                return Err(AttachError::NotOwner(crate::BusError::NotOwner {
                    run_id: run.to_string(),
                    owner,
                }));
            }
            return Err(AttachError::RunNotActive {
                run: run.to_string(),
                active: active_runs(),
            });
        }
        if !said {
            waiting(run);
            said = true;
        }
        std::thread::sleep(WAIT_POLL);
    }
    Ok((run.to_string(), false))
}

/// The run to attach to when none is named: the only active one.
fn choose_run(mut active: Vec<String>) -> Result<String, AttachError> {
    match active.len() {
        0 => Err(AttachError::NoActiveRun),
        1 => Ok(active.remove(0)),
        _ => Err(AttachError::SeveralRuns(active)),
    }
}

/// The process a registration belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Owner {
    pid: u32,
    /// Start time of the process in clock ticks since boot (`/proc/<pid>/stat` field 22), when
    /// known: tells a reused pid from the registering process.
    start: Option<u64>,
}

impl Owner {
    fn this_process() -> Owner {
        let pid = std::process::id();
        Owner {
            pid,
            start: proc_stat(pid).map(|(_, start)| start),
        }
    }

    /// `"<pid> <start>\n"`, or `"<pid>\n"` when the start time is unknown.
    fn to_line(self) -> String {
        match self.start {
            Some(start) => format!("{} {start}\n", self.pid),
            None => format!("{}\n", self.pid),
        }
    }

    fn parse(text: &str) -> Option<Owner> {
        let mut fields = text.split_whitespace();
        let pid = fields.next()?.parse().ok()?;
        let start = match fields.next() {
            Some(s) => Some(s.parse().ok()?),
            None => None,
        };
        fields.next().is_none().then_some(Owner { pid, start })
    }

    /// Whether the process exists, is not a zombie, and (if recorded) started when it did.
    fn is_alive(self) -> bool {
        match proc_stat(self.pid) {
            Some((state, start)) => {
                !matches!(state, 'Z' | 'X' | 'x') && self.start.is_none_or(|s| s == start)
            }
            None => false,
        }
    }
}

fn read_owner(path: &Path) -> Option<Owner> {
    Owner::parse(&fs::read_to_string(path).ok()?)
}

/// The state letter and start time of process `pid`, from `/proc/<pid>/stat`.
fn proc_stat(pid: u32) -> Option<(char, u64)> {
    let stat = fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // "pid (comm) state ppid …": comm may hold spaces and parentheses, so split after the last ')'.
    let rest = &stat[stat.rfind(')')? + 1..];
    let mut fields = rest.split_whitespace();
    let state = fields.next()?.chars().next()?;
    // Field 22 (starttime) is the 20th after the state (field 3).
    let start = fields.nth(18)?.parse().ok()?;
    Some((state, start))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_only_active_run_is_chosen() {
        assert_eq!(choose_run(vec!["a".into()]).unwrap(), "a");
        assert_eq!(
            choose_run(vec![]).unwrap_err().to_string(),
            "no cablearm run is active (--wait waits for one)"
        );
        assert_eq!(
            choose_run(vec!["a".into(), "b".into()])
                .unwrap_err()
                .to_string(),
            "2 runs are active (a, b): choose one with --run ID"
        );
    }

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("bus-runs-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn run_ids_are_validated() {
        for ok in ["a", "run-1_B", &"x".repeat(MAX_RUN_ID_LEN)] {
            validate_run_id(ok).unwrap();
        }
        for (bad, why) in [
            ("", "empty"),
            ("a b", "' '"),
            ("../x", "'.'"),
            ("é", "'é'"),
            (&"x".repeat(MAX_RUN_ID_LEN + 1), "longer"),
        ] {
            let e = validate_run_id(bad).unwrap_err();
            assert_eq!(e.kind(), io::ErrorKind::InvalidInput);
            let msg = e.to_string();
            assert!(msg.starts_with("invalid run id"), "{msg}");
            assert!(msg.contains(why), "{msg}");
            assert!(!msg.contains('\n'));
        }
        assert!(register_run_in(&scratch("invalid"), "a/b").is_err());
    }

    #[test]
    fn registration_lists_the_run_until_dropped() {
        let dir = scratch("lifecycle");
        assert!(active_runs_in(&dir).is_empty(), "missing dir: no runs");
        let b = register_run_in(&dir, "beta").unwrap();
        let a = register_run_in(&dir, "alpha").unwrap();
        assert_eq!(a.run_id(), "alpha");
        assert_eq!(a.path(), dir.join("alpha"));
        assert_eq!(active_runs_in(&dir), ["alpha", "beta"]);
        let again = register_run_in(&dir, "alpha").unwrap_err();
        assert_eq!(again.kind(), io::ErrorKind::AlreadyExists);
        assert!(again.to_string().contains("already active"), "{again}");
        drop(a);
        assert_eq!(active_runs_in(&dir), ["beta"]);
        drop(b);
        assert!(active_runs_in(&dir).is_empty());
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn stale_entries_are_removed() {
        let dir = scratch("stale");
        fs::create_dir_all(&dir).unwrap();
        // A process that has ended (and been reaped) for sure.
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        fs::write(dir.join("dead"), format!("{dead}\n")).unwrap();
        // This process, but with another start time: a reused pid.
        let me = Owner::this_process();
        let reused = Owner {
            start: me.start.map(|s| s + 1),
            ..me
        };
        fs::write(dir.join("reused"), reused.to_line()).unwrap();
        fs::write(dir.join("garbage"), "not a pid").unwrap();
        fs::write(dir.join("live"), me.to_line()).unwrap();
        assert_eq!(active_runs_in(&dir), ["live"]);
        for gone in ["dead", "garbage"] {
            assert!(!dir.join(gone).exists(), "{gone}");
        }
        assert_eq!(dir.join("reused").exists(), me.start.is_none());
        // A stale entry does not block a new registration of the same id.
        fs::write(dir.join("dead"), format!("{dead}\n")).unwrap();
        let r = register_run_in(&dir, "dead").unwrap();
        assert!(active_runs_in(&dir).contains(&"dead".to_string()));
        drop(r);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn owner_lines_round_trip() {
        for o in [
            Owner {
                pid: 42,
                start: Some(7),
            },
            Owner {
                pid: 1,
                start: None,
            },
        ] {
            assert_eq!(Owner::parse(&o.to_line()), Some(o));
        }
        assert_eq!(Owner::parse("1 2 3"), None);
        assert_eq!(Owner::parse(""), None);
        assert!(Owner::this_process().is_alive());
    }
}
