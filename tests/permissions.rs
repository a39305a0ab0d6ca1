//! Nothing of a run is writable by other users, and another user can neither attach to nor
//! disturb it, while they can launch runs of their own.
//!
//! The second user is `cablearm-perm-test`, created here (as a system user without a home) the
//! first time the test runs as root; it stays on the machine afterwards. Without root that test
//! is skipped, saying why. It runs the binaries as that user from a copy in a temporary
//! directory every user can reach; the attacks are this test binary re-executed as that user
//! (`attack_child` does nothing unless the environment asks it to).

mod common;

use std::fs::Metadata;
use std::io::{BufRead, BufReader, Write};
use std::os::unix::fs::{FileTypeExt, MetadataExt, PermissionsExt};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;

use common::{children_named, in_closed_chunks, SHORT};

/// The second user.
const OTHER_USER: &str = "cablearm-perm-test";
/// The file listing what `attack_child` attacks, one path a line.
const TARGETS: &str = "CABLEARM_PERM_TARGETS";

/// Two real-time runs at once would compete for this machine's cores: one at a time.
static SERIAL: Mutex<()> = Mutex::new(());

fn euid() -> u32 {
    nix::unistd::geteuid().as_raw()
}

/// A fresh temporary directory, removed with what it holds when dropped (a failed test too).
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> TempDir {
        let dir = std::env::temp_dir().join(format!("cablearm-perm-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }
}

impl AsRef<Path> for TempDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl std::ops::Deref for TempDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A running launch; stopped (SIGTERM, and waited for) when dropped, so a failed test leaves
/// no run going.
struct Launch(Option<Child>);

impl Launch {
    fn id(&self) -> u32 {
        self.0.as_ref().map_or(0, Child::id)
    }

    /// Stops the launch with SIGTERM; it must still have been running (saying so) and end
    /// cleanly.
    fn stop(mut self) {
        let out = self.0.take().map(terminate).unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            stderr.contains("stopped by signal"),
            "the run had ended before it was stopped: {stderr}"
        );
    }
}

impl Drop for Launch {
    fn drop(&mut self) {
        if let Some(child) = self.0.take() {
            terminate(child);
        }
    }
}

/// SIGTERM to `child`, and how it ended.
fn terminate(child: Child) -> std::process::Output {
    let _ = nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(child.id() as i32),
        nix::sys::signal::Signal::SIGTERM,
    );
    child.wait_with_output().unwrap()
}

/// A real-time launch of `scenario` (the default mission without) as run `run`, recording to
/// `record`, started with umask 000 so that no file of the run can lean on the umask; returned
/// once all four children run and the recording holds samples (waited for, bounded only
/// against hanging).
fn launch_running(run: &str, record: &Path, scenario: Option<&Path>) -> Launch {
    let mut args = vec![
        "launch".to_string(),
        "--run".into(),
        run.into(),
        "--record".into(),
        record.display().to_string(),
    ];
    if let Some(s) = scenario {
        args.push("--scenario".into());
        args.push(s.display().to_string());
    }
    let mut launch = Command::new("sh")
        .arg("-c")
        .arg("umask 000; exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_cablearm"))
        .args(&args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = launch.id();
    for _ in 0..6000 {
        let up = ["planner", "decoupler", "driver-sim", "monitor"]
            .iter()
            .all(|n| !children_named(pid, n).is_empty());
        if up && in_closed_chunks(&std::fs::read(record).unwrap_or_default()) > 0 {
            return Launch(Some(launch));
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let _ = launch.kill();
    let out = launch.wait_with_output().unwrap();
    panic!(
        "the run {run} did not start: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Every file, socket and directory of run `run` (launched by `launcher`): everything in this
/// user's bus root, the run's files in `/dev/shm`, and the launcher's temporary files.
fn files_of_run(run: &str, launcher: u32) -> Vec<(PathBuf, Metadata)> {
    let prefix = bus::run_prefix(run);
    let mut out = Vec::new();
    let mut dirs = vec![bus::bus_root()];
    out.push((
        bus::bus_root(),
        std::fs::symlink_metadata(bus::bus_root()).unwrap(),
    ));
    while let Some(dir) = dirs.pop() {
        for e in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
            // Another run's file may go meanwhile.
            let Ok(meta) = std::fs::symlink_metadata(e.path()) else {
                continue;
            };
            if meta.is_dir() {
                dirs.push(e.path());
            }
            out.push((e.path(), meta));
        }
    }
    for e in std::fs::read_dir("/dev/shm").unwrap().flatten() {
        if e.file_name().to_string_lossy().starts_with(&prefix) {
            out.push((e.path(), std::fs::symlink_metadata(e.path()).unwrap()));
        }
    }
    // The launcher's private directory for the recorder's summary, and what is in it.
    let summary = format!("cablearm-{run}-{launcher}-");
    for e in std::fs::read_dir(std::env::temp_dir()).unwrap().flatten() {
        if e.file_name().to_string_lossy().starts_with(&summary) {
            out.push((e.path(), std::fs::symlink_metadata(e.path()).unwrap()));
            for inner in std::fs::read_dir(e.path()).into_iter().flatten().flatten() {
                out.push((inner.path(), inner.metadata().unwrap()));
            }
        }
    }
    out
}

/// What of run `run` is left after it: its files anywhere under `/dev/shm`, its temporary ones.
fn left_of_run(run: &str) -> Vec<PathBuf> {
    let prefix = bus::run_prefix(run);
    let mut out = Vec::new();
    let mut dirs = vec![PathBuf::from("/dev/shm")];
    while let Some(dir) = dirs.pop() {
        for e in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.contains(&prefix) || name == run {
                out.push(e.path());
            }
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                dirs.push(e.path());
            }
        }
    }
    let tmp = format!("cablearm-{run}-");
    for e in std::fs::read_dir(std::env::temp_dir()).unwrap().flatten() {
        if e.file_name().to_string_lossy().starts_with(&tmp) {
            out.push(e.path());
        }
    }
    out
}

/// Fails naming every file that is not this user's or that group or others may write.
fn none_writable_by_others(files: &[(PathBuf, Metadata)]) {
    let bad: Vec<String> = files
        .iter()
        .filter(|(_, m)| m.uid() != euid() || m.mode() & 0o022 != 0 || m.is_symlink())
        .map(|(p, m)| format!("{} (uid {}, mode {:o})", p.display(), m.uid(), m.mode()))
        .collect();
    assert!(bad.is_empty(), "writable by others, or not ours: {bad:#?}");
}

/// Asserts the walk found what a run must have, so it looked in the right places.
fn covers_the_run(files: &[(PathBuf, Metadata)], run: &str) {
    let named =
        |p: &Path, f: &dyn Fn(&str) -> bool| p.file_name().is_some_and(|n| f(&n.to_string_lossy()));
    let has = |what: &str, f: &dyn Fn(&(PathBuf, Metadata)) -> bool| {
        assert!(files.iter().any(f), "the walk found no {what}");
    };
    has("node counter", &|(p, _)| {
        named(p, &|n| n.ends_with(".global_mgmt"))
    });
    has("shared-memory data segment", &|(p, _)| {
        named(p, &|n| n.ends_with(".data"))
    });
    has("event socket", &|(_, m)| m.file_type().is_socket());
    has("lock file", &|(p, _)| {
        named(p, &|n| n.ends_with("run.lock"))
    });
    has("node file", &|(p, _)| {
        named(p, &|n| n.ends_with(".node_monitor"))
    });
    has("service file", &|(p, _)| {
        named(p, &|n| n.ends_with(".service"))
    });
    has("registration", &|(p, _)| named(p, &|n| n == run));
    has("summary directory", &|(p, m)| {
        m.is_dir() && named(p, &|n| n.starts_with(&format!("cablearm-{run}-")))
    });
}

#[test]
fn a_running_run_has_no_file_or_socket_that_others_may_write() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let dir = TempDir::new("walk");
    let run = format!("perm-{}-walk", std::process::id());
    let launch = launch_running(&run, &dir.join("run.mcap"), None);
    let files = files_of_run(&run, launch.id());
    covers_the_run(&files, &run);
    none_writable_by_others(&files);
    launch.stop();
    assert_eq!(
        left_of_run(&run),
        Vec::<PathBuf>::new(),
        "left after the run"
    );
}

/// The second user's uid and gid, created if missing.
fn other_user() -> (u32, u32) {
    let id = |flag: &str| {
        let out = Command::new("id")
            .args([flag, OTHER_USER])
            .output()
            .unwrap();
        out.status.success().then(|| {
            String::from_utf8_lossy(&out.stdout)
                .trim()
                .parse::<u32>()
                .unwrap()
        })
    };
    if id("-u").is_none() {
        let out = Command::new("useradd")
            .args([
                "--system",
                "--no-create-home",
                "--shell",
                "/usr/sbin/nologin",
            ])
            .arg(OTHER_USER)
            .output()
            .expect("useradd runs");
        // 9: it exists (made meanwhile by another run of this test).
        assert!(
            out.status.success() || out.status.code() == Some(9),
            "useradd {OTHER_USER}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    (id("-u").unwrap(), id("-g").unwrap())
}

/// Copies `from` into `dir` as `name`, executable by everyone.
fn copy_exe(from: &Path, dir: &Path, name: &str) -> PathBuf {
    let to = dir.join(name);
    std::fs::copy(from, &to).unwrap();
    std::fs::set_permissions(&to, std::fs::Permissions::from_mode(0o755)).unwrap();
    to
}

/// `program` with `args`, to run as user `uid`/`gid` in `dir`.
fn as_other(program: &Path, (uid, gid): (u32, u32), dir: &Path) -> Command {
    let mut cmd = Command::new(program);
    // As root, std drops the supplementary groups before it changes user.
    cmd.uid(uid).gid(gid).current_dir(dir);
    cmd.env_remove(bus::runs::RUNS_DIR_ENV);
    cmd
}

/// What the other user tries on every file of the run: write (the `0xff` that locked owners out
/// of their run), send to a socket, create in a directory. Prints each attempt that succeeded
/// and fails if any did.
#[test]
fn attack_child() {
    let Ok(list) = std::env::var(TARGETS) else {
        return;
    };
    let mut allowed = Vec::new();
    for line in std::fs::read_to_string(list).unwrap().lines() {
        let (kind, path) = line.split_once(' ').unwrap();
        let path = Path::new(path);
        let done = match kind {
            "dir" => std::fs::File::create(path.join("intruder")).map(drop),
            "socket" => std::os::unix::net::UnixDatagram::unbound()
                .and_then(|s| s.send_to(&[0xff; 16], path))
                .map(drop),
            _ => std::fs::OpenOptions::new()
                .write(true)
                .open(path)
                .and_then(|mut f| f.write_all(&[0xff; 16])),
        };
        if done.is_ok() {
            allowed.push(format!("{kind} {}", path.display()));
        }
    }
    assert!(allowed.is_empty(), "allowed to another user: {allowed:#?}");
}

/// A monitor of run `run` attached as this user (the owner) sees live estimates, then
/// detaches cleanly.
fn owner_attaches(run: &str) {
    let mut m = Command::new(env!("CARGO_BIN_EXE_cablearm"))
        .args(["monitor", "--run", run, "--headless"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(m.stdout.take().unwrap()).lines();
    let first = lines.next().map(Result::unwrap).unwrap_or_default();
    assert!(
        first.contains("\"attached\""),
        "the owner's monitor: {first}"
    );
    let saw = lines.any(|l| {
        let v: serde_json::Value = serde_json::from_str(&l.unwrap()).unwrap();
        v["streams"]["/arm/joint_estimate"]["received"]
            .as_u64()
            .unwrap_or(0)
            > 0
    });
    assert!(saw, "the owner's monitor saw no estimates");
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(m.id() as i32),
        nix::sys::signal::Signal::SIGTERM,
    )
    .unwrap();
    assert!(m.wait().unwrap().success(), "the owner's monitor failed");
}

#[test]
fn another_user_can_neither_attach_to_nor_disturb_a_run_but_can_launch_their_own() {
    if euid() != 0 {
        eprintln!("skipped: creating and becoming a second user needs root");
        return;
    }
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let other = other_user();
    let (uid, gid) = other;
    // The binaries, where the other user can run them; and a directory of theirs.
    let bin = TempDir::new("bin");
    std::fs::set_permissions(&bin, std::fs::Permissions::from_mode(0o755)).unwrap();
    let cablearm = copy_exe(Path::new(env!("CARGO_BIN_EXE_cablearm")), &bin, "cablearm");
    let attacker = copy_exe(&std::env::current_exe().unwrap(), &bin, "attacker");
    let theirs = TempDir::new("other");
    std::os::unix::fs::chown(&theirs, Some(uid), Some(gid)).unwrap();
    let owners = TempDir::new("owner");
    // A mission long enough to outlast all of this by far; the run is stopped at the end.
    let long = owners.join("long.toml");
    std::fs::write(&long, SHORT.replace("duration_s = 2", "duration_s = 300")).unwrap();
    let run = format!("perm-{}-owned", std::process::id());
    let record = owners.join("run.mcap");
    let launch = launch_running(&run, &record, Some(&long));

    // 1. Attaching is refused, in one line that says whose the run is.
    let out = as_other(&cablearm, other, &theirs)
        .args(["monitor", "--run", &run, "--headless"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        out.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert_eq!(
        stderr.trim_end().lines().count(),
        1,
        "not one line: {stderr}"
    );
    let owner = bus::User::from_uid(euid());
    let expected = format!("run {run:?} belongs to {owner}; only its owner can attach");
    assert!(
        stderr.contains(&expected),
        "{stderr:?} does not say {expected:?}"
    );

    // 2. No file, socket or directory of the run can be written, sent to or added to.
    let files = files_of_run(&run, launch.id());
    covers_the_run(&files, &run);
    let list = theirs.join("targets");
    let text: String = files
        .iter()
        .map(|(p, m)| {
            let kind = match m.file_type() {
                t if t.is_dir() => "dir",
                t if t.is_socket() => "socket",
                _ => "file",
            };
            format!("{kind} {}\n", p.display())
        })
        .collect();
    std::fs::write(&list, text).unwrap();
    let out = as_other(&attacker, other, &theirs)
        .args(["--exact", "attack_child", "--nocapture", "--test-threads=1"])
        .env(TARGETS, &list)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "another user could write to the run: {}",
        String::from_utf8_lossy(&out.stderr)
    );

    // 3. They launch a run of their own, with the same run id, beside the owner's.
    let scenario = theirs.join("short.toml");
    std::fs::write(&scenario, SHORT).unwrap();
    std::os::unix::fs::chown(&scenario, Some(uid), Some(gid)).unwrap();
    let out = as_other(&cablearm, other, &theirs)
        .args(["launch", "--lockstep", "--run", &run, "--scenario"])
        .arg(&scenario)
        .arg("--record")
        .arg(theirs.join("theirs.mcap"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "the other user's own launch failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bytes = std::fs::read(theirs.join("theirs.mcap")).unwrap();
    assert!(
        mcap::Summary::read(&bytes).unwrap().is_some(),
        "their recording is not closed"
    );
    // It left nothing in /dev/shm but their (emptied) bus root, which stays as every user's
    // does; the test removes it.
    let _their_root = TempDir(Path::new("/dev/shm").join(format!("cablearm-{uid}")));
    let mut left = Vec::new();
    let mut dirs = vec![PathBuf::from("/dev/shm")];
    while let Some(dir) = dirs.pop() {
        for e in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
            // Others' files come and go meanwhile.
            let Ok(meta) = std::fs::symlink_metadata(e.path()) else {
                continue;
            };
            if meta.is_dir() {
                dirs.push(e.path());
            } else if meta.uid() == uid {
                left.push(e.path());
            }
        }
    }
    assert_eq!(left, Vec::<PathBuf>::new(), "left by the other user's run");

    // 4. The owner's run went on: a later attach sees it live, and it records to the end.
    owner_attaches(&run);
    launch.stop();
    // Closed in order, with the run in it.
    let bytes = std::fs::read(&record).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("the recording is closed");
    assert!(summary.stats.is_some_and(|s| s.message_count > 0));
    assert_eq!(
        left_of_run(&run),
        Vec::<PathBuf>::new(),
        "left after the run"
    );
}
