//! The run's node counter (iceoryx2's global management segment in `/dev/shm`): private to the
//! run's user, replaced when it no longer reads, refused when it belongs to someone else, and
//! never removed when it is not ours.

use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::PathBuf;

use bus::{run_prefix, sweep_dead_runs, Bus, BusError, JointTarget, Stream};

/// The run's node counter file, if it exists.
fn counter(run: &str) -> Option<PathBuf> {
    let prefix = run_prefix(run);
    std::fs::read_dir("/dev/shm").ok()?.flatten().find_map(|e| {
        let name = e.file_name().into_string().ok()?;
        (name.starts_with(&prefix) && name.ends_with(".global_mgmt")).then(|| e.path())
    })
}

/// Every file or directory under `/dev/shm` whose name holds the run's prefix.
fn leftovers(run: &str) -> Vec<PathBuf> {
    let prefix = run_prefix(run);
    let mut out = Vec::new();
    let mut dirs = vec![PathBuf::from("/dev/shm")];
    while let Some(dir) = dirs.pop() {
        for e in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
            if e.file_name().to_string_lossy().contains(&prefix) {
                out.push(e.path());
            }
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                dirs.push(e.path());
            }
        }
    }
    out
}

#[test]
fn the_counter_is_private_and_one_that_no_longer_reads_is_replaced() {
    let run = format!("t{}-counter", std::process::id());
    let first = Bus::open(&run, "first").unwrap();
    let path = counter(&run).expect("the run has a node counter");
    let meta = std::fs::metadata(&path).unwrap();
    assert_eq!(meta.mode() & 0o777, 0o600, "{}", path.display());
    let mut publisher = first.publisher::<JointTarget>(Stream::JointTarget).unwrap();
    // What a user who could open it wrote: 16 bytes of 0xff.
    std::fs::write(&path, [0xff; 16]).unwrap();
    let second = Bus::open(&run, "second").expect("a node opens after the counter broke");
    let replaced = counter(&run).expect("a new counter");
    let meta = std::fs::metadata(&replaced).unwrap();
    assert_eq!(meta.mode() & 0o777, 0o600);
    assert_eq!(meta.len(), 16);
    // The node that lived through it still works, and so does the new one.
    let sub = second
        .subscriber::<JointTarget>(Stream::JointTarget)
        .unwrap();
    publisher.publish(|t| t.stamp_ns = 5).unwrap();
    assert_eq!(sub.try_recv().map(|t| t.stamp_ns), Some(5));
    drop((sub, publisher, second, first));
    assert_eq!(leftovers(&run), Vec::<PathBuf>::new());
}

#[test]
fn a_counter_of_another_user_is_refused_and_left_alone() {
    if unsafe { libc::geteuid() } != 0 {
        eprintln!("skipped: only root can make a file another user's");
        return;
    }
    let run = format!("t{}-foreign", std::process::id());
    // Where the run's counter goes: learnt from an open, then the run is empty again.
    drop(Bus::open(&run, "probe").unwrap());
    let name = {
        let _bus = Bus::open(&run, "probe").unwrap();
        counter(&run).unwrap()
    };
    assert!(counter(&run).is_none());
    // Someone else made it first (uid 65534, whoever that is here).
    std::fs::write(&name, [0u8; 16]).unwrap();
    std::fs::set_permissions(&name, std::fs::Permissions::from_mode(0o666)).unwrap();
    std::os::unix::fs::chown(&name, Some(65534), Some(65534)).unwrap();
    let err = Bus::open(&run, "owner").unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, BusError::ForeignFile { .. }), "{msg}");
    assert!(!msg.contains('\n'), "{msg}");
    for needle in [run.as_str(), &name.display().to_string(), "uid 65534"] {
        assert!(msg.contains(needle), "{msg:?} does not name {needle:?}");
    }
    // The failed open leaves nothing of its own, and neither it nor a sweep removes what is
    // not ours.
    assert_eq!(leftovers(&run), vec![name.clone()]);
    sweep_dead_runs();
    let meta = std::fs::symlink_metadata(&name).expect("the other user's file is still there");
    assert_eq!(meta.uid(), 65534);
    std::fs::remove_file(&name).unwrap();
    assert_eq!(leftovers(&run), Vec::<PathBuf>::new());
}
