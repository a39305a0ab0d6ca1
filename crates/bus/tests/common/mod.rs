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

/// How long a [`read_until`] waiter may stall before the test calls it stuck: only a bound, far
/// above the waiter's own recovery period, so a slow machine does not fail a test.
pub const STUCK_AFTER: std::time::Duration = std::time::Duration::from_secs(60);

/// Runs a [`bus::Waiter`] on `sub` alone, reading it on every wake-up, until `expected` samples
/// have been read; a watchdog ends a wait stalled for [`STUCK_AFTER`] with SIGTERM (which every
/// later wait of the process sees, so a test using this needs a binary of its own). Returns how
/// the waiter ended and the samples read.
pub fn read_until<T: bus::Sample>(
    sub: &bus::Subscriber<T>,
    expected: usize,
) -> (bus::Ended, usize) {
    // SAFETY: the id of this, the waiting, thread.
    let waiting = unsafe { libc::pthread_self() };
    std::thread::spawn(move || {
        std::thread::sleep(STUCK_AFTER);
        // SAFETY: signals the waiting thread (alive: the process is), whose wait then ends.
        unsafe { libc::pthread_kill(waiting, libc::SIGTERM) };
    });
    let mut waiter = bus::Waiter::new().unwrap();
    let watched = waiter.watch(sub);
    let mut received = 0;
    let ended = waiter
        .run(|wake| {
            if wake == bus::Wake::Data(watched) {
                while sub.try_recv().is_some() {
                    received += 1;
                }
            }
            match received >= expected {
                true => core::ops::ControlFlow::Break(()),
                false => core::ops::ControlFlow::Continue(()),
            }
        })
        .unwrap();
    (ended, received)
}
