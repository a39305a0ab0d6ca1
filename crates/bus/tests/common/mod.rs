//! What the bus's integration tests share.

#![allow(dead_code)] // each test binary uses its own part of this

use bus::run_prefix;
use std::path::Path;

/// Every file or directory under `/dev/shm` whose name holds the run's prefix.
pub fn leftovers(run: &str) -> Vec<String> {
    fn walk(dir: &Path, prefix: &str, out: &mut Vec<String>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            let path = e.path();
            if e.file_name().to_string_lossy().contains(prefix) {
                out.push(path.display().to_string());
            }
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                walk(&path, prefix, out);
            }
        }
    }
    let mut out = Vec::new();
    walk(Path::new("/dev/shm"), &run_prefix(run), &mut out);
    out
}
