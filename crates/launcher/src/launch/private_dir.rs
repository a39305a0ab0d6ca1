//! Where the recorder leaves its summary for the launcher.

use std::path::{Path, PathBuf};

/// The recorder's summary, in the launcher's [`PrivateDir`].
pub(super) const SUMMARY: &str = "summary.json";

/// A directory of this user's alone, in the temporary directory, removed with what it holds
/// when dropped: where the recorder leaves its summary for the launcher. A fixed name in the
/// shared temporary directory could be taken first by another user, or be a link elsewhere.
pub(super) struct PrivateDir(PathBuf);

impl PrivateDir {
    /// Creates `cablearm-<tag>-<pid>-<n>` (mode 0700) with the first free `n`.
    pub fn create(tag: &str) -> std::io::Result<PrivateDir> {
        use std::os::unix::fs::DirBuilderExt;
        let base = std::env::temp_dir();
        let mut n = 0u32;
        loop {
            let dir = base.join(format!("cablearm-{tag}-{}-{n}", std::process::id()));
            match std::fs::DirBuilder::new().mode(0o700).create(&dir) {
                Ok(()) => return Ok(PrivateDir(dir)),
                // Taken (by anyone): another name.
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && n < 100 => n += 1,
                Err(e) => return Err(e),
            }
        }
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.0
    }

    /// Removes the directories like this one of launchers that were killed before they could
    /// (this user's, of a process that no longer exists).
    pub fn sweep_others(&self) {
        use std::os::unix::fs::MetadataExt;
        let me = std::fs::metadata(&self.0).map(|m| m.uid()).ok();
        let Ok(entries) = std::fs::read_dir(std::env::temp_dir()) else {
            return;
        };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            // "cablearm-<run id>-<pid>-<n>"
            let mut parts = name.rsplitn(3, '-');
            let (Some(n), Some(pid), Some(head)) = (parts.next(), parts.next(), parts.next())
            else {
                continue;
            };
            let ours = std::fs::symlink_metadata(e.path())
                .is_ok_and(|m| m.is_dir() && Some(m.uid()) == me && m.mode() & 0o777 == 0o700);
            // Nothing in it but a summary: it is one of these.
            let summary_only = || {
                std::fs::read_dir(e.path())
                    .is_ok_and(|mut d| d.all(|f| f.is_ok_and(|f| f.file_name() == SUMMARY)))
            };
            if head.starts_with("cablearm-")
                && n.parse::<u32>().is_ok()
                && pid.parse::<u32>().is_ok()
                && ours
                && !Path::new("/proc").join(pid).exists()
                && summary_only()
            {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
    }
}

impl Drop for PrivateDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
