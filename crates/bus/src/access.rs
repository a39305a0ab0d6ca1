//! Who may touch a run: each user's own bus root, the owner checks on the run's files, and the
//! per-run lock that keeps a run's tidy-up from meeting a node being created.

use std::fs::{self, File, OpenOptions};
use std::io;
use std::os::fd::AsRawFd;
use std::os::unix::fs::{DirBuilderExt, MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

/// Mode of a bus root and of its `runs` dir: others may look up a run they name (to be told
/// whose it is) but not list, create or change anything.
pub(crate) const DIR_MODE: u32 = 0o711;

/// The effective user id of this process.
pub(crate) fn euid() -> u32 {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() }
}

/// A user, as error messages name them: `user root (uid 0)`, or `uid 1234` when the password
/// database has no name for it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct User {
    /// The user id.
    pub uid: u32,
    /// The login name, when known.
    pub name: Option<String>,
}

impl User {
    /// The user `uid`, named from the password database.
    pub fn from_uid(uid: u32) -> User {
        User {
            uid,
            name: user_name(uid),
        }
    }
}

impl core::fmt::Display for User {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match &self.name {
            Some(name) => write!(f, "user {name} (uid {})", self.uid),
            None => write!(f, "uid {}", self.uid),
        }
    }
}

/// The login name of `uid` (`getpwuid_r`), if it has one.
fn user_name(uid: u32) -> Option<String> {
    let mut buf = vec![0u8; 1024];
    loop {
        // SAFETY: `passwd` is plain data; getpwuid_r fills it and points its strings into
        // `buf`, which outlives every use of them below.
        let mut pwd: libc::passwd = unsafe { core::mem::zeroed() };
        let mut found: *mut libc::passwd = core::ptr::null_mut();
        let rc = unsafe {
            libc::getpwuid_r(
                uid,
                &mut pwd,
                buf.as_mut_ptr().cast(),
                buf.len(),
                &mut found,
            )
        };
        if rc == libc::ERANGE && buf.len() < 1 << 20 {
            buf.resize(buf.len() * 2, 0);
            continue;
        }
        if rc != 0 || found.is_null() || pwd.pw_name.is_null() {
            return None;
        }
        // SAFETY: on success pw_name is a NUL-terminated string inside `buf`.
        let name = unsafe { core::ffi::CStr::from_ptr(pwd.pw_name) };
        return name.to_str().ok().map(str::to_string);
    }
}

/// Where shared memory lives where `/dev/shm` exists; else the temporary directory.
pub(crate) fn shm_base() -> PathBuf {
    if Path::new("/dev/shm").is_dir() {
        PathBuf::from("/dev/shm")
    } else {
        std::env::temp_dir()
    }
}

/// The bus root of user `uid`: `cablearm-<uid>` in `/dev/shm` (or in the temporary directory
/// where `/dev/shm` does not exist).
pub(crate) fn bus_root_of(uid: u32) -> PathBuf {
    shm_base().join(format!("cablearm-{uid}"))
}

/// Why a directory or file of the bus cannot be used.
#[derive(Debug)]
pub(crate) enum Refusal {
    /// It belongs to another user.
    Foreign(User),
    /// It is not what it should be (a symlink, a file instead of a dir, …), or the OS failed.
    Other(Unusable),
}

/// What is wrong with a bus directory or file that is this user's (or whose owner is unknown).
#[derive(Debug, thiserror::Error)]
pub(crate) enum Unusable {
    /// It could not be created.
    #[error("cannot create it")]
    Create(#[source] io::Error),
    /// Its metadata could not be read.
    #[error(transparent)]
    Stat(io::Error),
    /// It is not a directory.
    #[error("it is not a directory")]
    NotADirectory,
    /// Its mode could not be set.
    #[error("cannot set its mode")]
    SetMode(#[source] io::Error),
    /// It could not be opened.
    #[error("cannot open it")]
    Open(#[source] io::Error),
    /// It is not a regular file.
    #[error("it is not a regular file")]
    NotAFile,
    /// Its mode could not be made private.
    #[error("cannot make it private")]
    MakePrivate(#[source] io::Error),
}

impl Refusal {
    /// As an I/O error naming `path`.
    pub(crate) fn into_io(self, path: &Path) -> io::Error {
        match self {
            Refusal::Foreign(owner) => io::Error::new(
                io::ErrorKind::PermissionDenied,
                format!("{} belongs to {owner}, not to this user", path.display()),
            ),
            Refusal::Other(why) => io::Error::other(format!(
                "{}: {}",
                path.display(),
                crate::error::one_line(&why)
            )),
        }
    }
}

/// Creates `dir` (mode [`DIR_MODE`]) unless it exists, and checks it is a real directory of
/// this user that nobody else may write to (a mode of ours that allows that is corrected).
pub(crate) fn ensure_own_dir(dir: &Path) -> Result<(), Refusal> {
    match fs::DirBuilder::new().mode(DIR_MODE).create(dir) {
        Ok(()) => {}
        Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(Refusal::Other(Unusable::Create(e))),
    }
    let meta = fs::symlink_metadata(dir).map_err(|e| Refusal::Other(Unusable::Stat(e)))?;
    if meta.uid() != euid() {
        return Err(Refusal::Foreign(User::from_uid(meta.uid())));
    }
    if !meta.file_type().is_dir() {
        return Err(Refusal::Other(Unusable::NotADirectory));
    }
    // Exactly DIR_MODE: a umask may have taken more away, or an older layout left more.
    if meta.mode() & 0o7777 != DIR_MODE {
        fs::set_permissions(dir, fs::Permissions::from_mode(DIR_MODE))
            .map_err(|e| Refusal::Other(Unusable::SetMode(e)))?;
    }
    Ok(())
}

/// The iceoryx2 node counters ("global management segments") of prefix `prefix`:
/// `<prefix><40 chars>_node.<iceoryx2 version>.global_mgmt` in `/dev/shm`. iceoryx2 makes them
/// readable and writable by everyone and never removes them.
pub(crate) fn counter_files(prefix: &str) -> Vec<PathBuf> {
    let base = shm_base();
    let Ok(entries) = fs::read_dir(&base) else {
        return Vec::new();
    };
    entries
        .filter_map(|e| {
            let name = e.ok()?.file_name().into_string().ok()?;
            (counter_prefix(&name)? == prefix).then(|| base.join(name))
        })
        .collect()
}

/// The prefix of a node counter's file name (see [`counter_files`]), if it is one.
pub(crate) fn counter_prefix(name: &str) -> Option<&str> {
    if !name.ends_with(".global_mgmt") {
        return None;
    }
    let p = name.rfind("_node.")?;
    (p >= 40 && name.is_char_boundary(p - 40)).then(|| &name[..p - 40])
}

/// Checks that the node counter at `path` is this user's and makes it private (0600): iceoryx2
/// creates it writable by everyone, and a counter that others can write lets them make every
/// later node creation of the run fail. `Ok(false)` if it does not exist.
pub(crate) fn secure_counter(path: &Path) -> Result<bool, Refusal> {
    let file = match OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NOFOLLOW)
        .open(path)
    {
        Ok(f) => f,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(false),
        Err(e) => {
            // Unreadable to us: whose is it?
            return Err(match fs::symlink_metadata(path) {
                Ok(m) if m.uid() != euid() => Refusal::Foreign(User::from_uid(m.uid())),
                _ => Refusal::Other(Unusable::Open(e)),
            });
        }
    };
    let meta = file
        .metadata()
        .map_err(|e| Refusal::Other(Unusable::Stat(e)))?;
    if meta.uid() != euid() {
        return Err(Refusal::Foreign(User::from_uid(meta.uid())));
    }
    if !meta.file_type().is_file() {
        return Err(Refusal::Other(Unusable::NotAFile));
    }
    if meta.mode() & 0o077 != 0 {
        file.set_permissions(fs::Permissions::from_mode(0o600))
            .map_err(|e| Refusal::Other(Unusable::MakePrivate(e)))?;
    }
    Ok(true)
}

/// The owner of `path` (not following a symlink), if it exists.
pub(crate) fn owner_of(path: &Path) -> Option<u32> {
    fs::symlink_metadata(path).ok().map(|m| m.uid())
}

/// Removes `path` if it is this user's (never another user's file, even where we may).
pub(crate) fn remove_own(path: &Path) {
    if owner_of(path) == Some(euid()) {
        let _ = fs::remove_file(path);
    }
}

/// An advisory lock (`flock`) on a run's lock file. Node creation holds it shared; the
/// tidy-up, which removes the run's node counter once no node is left, holds it exclusively, so
/// it never sees a run as empty while one of its nodes is being created.
///
/// The lock file goes with the run: the holder of the exclusive lock may remove it
/// ([`RunLock::remove_file`]). A lock taken on a file that was removed or replaced meanwhile
/// is dropped and taken again on the file now at the path, so all holders lock the same file.
#[derive(Debug)]
pub(crate) struct RunLock {
    /// Holds the lock until dropped (closed).
    _file: File,
    path: PathBuf,
}

/// How long [`RunLock`] waits for the lock before giving up: far longer than any node creation
/// or tidy-up holds it, short enough that a holder stopped with SIGSTOP hangs nobody for long.
const LOCK_WAIT: std::time::Duration = std::time::Duration::from_secs(2);

impl RunLock {
    /// The shared lock, once no exclusive holder has it; `None` if it was held for longer than
    /// [`LOCK_WAIT`].
    pub(crate) fn shared(path: &Path) -> io::Result<Option<RunLock>> {
        Self::take(path, libc::LOCK_SH)
    }

    /// The exclusive lock, once nobody else holds it; `None` if it was held for longer than
    /// [`LOCK_WAIT`].
    pub(crate) fn exclusive(path: &Path) -> io::Result<Option<RunLock>> {
        Self::take(path, libc::LOCK_EX)
    }

    fn take(path: &Path, op: libc::c_int) -> io::Result<Option<RunLock>> {
        let start = std::time::Instant::now();
        loop {
            let file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .mode(0o600)
                .custom_flags(libc::O_NOFOLLOW)
                .open(path)?;
            // SAFETY: flock on a descriptor this function owns.
            while unsafe { libc::flock(file.as_raw_fd(), op | libc::LOCK_NB) } != 0 {
                let e = io::Error::last_os_error();
                match e.kind() {
                    io::ErrorKind::Interrupted => {}
                    io::ErrorKind::WouldBlock if start.elapsed() < LOCK_WAIT => {
                        std::thread::sleep(std::time::Duration::from_millis(1));
                    }
                    io::ErrorKind::WouldBlock => return Ok(None),
                    _ => return Err(e),
                }
            }
            // Locked; but is it still the file at `path`?
            let held = file.metadata()?;
            match fs::symlink_metadata(path) {
                Ok(now) if now.dev() == held.dev() && now.ino() == held.ino() => {
                    return Ok(Some(RunLock {
                        _file: file,
                        path: path.to_path_buf(),
                    }))
                }
                Ok(_) => {}
                Err(e) if e.kind() == io::ErrorKind::NotFound => {}
                Err(e) => return Err(e),
            }
        }
    }

    /// Removes the lock file, still holding the lock: whoever waits on the old file takes the
    /// lock on the new one. Only for the exclusive holder.
    pub(crate) fn remove_file(self) {
        let _ = fs::remove_file(&self.path);
    }
}

/// The lock file of the run with prefix `prefix`, in `root`.
pub(crate) fn lock_path(root: &Path, prefix: &str) -> PathBuf {
    root.join(format!("{prefix}{LOCK_SUFFIX}"))
}

/// How a run's lock file name ends, after the run's prefix.
pub(crate) const LOCK_SUFFIX: &str = "run.lock";
