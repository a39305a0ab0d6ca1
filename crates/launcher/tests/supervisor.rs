//! The supervisor with real child processes (shell commands): it names a child that died and how,
//! stops the rest in order, and leaves no process and no zombie behind.

use launcher::{describe, ChildSpec, Ending, StopSignal, Supervisor};
use std::time::Duration;

/// A child that runs until SIGTERM, then exits 0. It touches `<tmp>/<name>.ready` once its trap
/// is set, so a test never stops it before it can answer (see [`ready`]).
fn patient(name: &str) -> ChildSpec {
    let marker = marker(name);
    let _ = std::fs::remove_file(&marker);
    ChildSpec {
        name: name.into(),
        program: "sh".into(),
        args: vec![
            "-c".into(),
            format!(
                "trap 'exit 0' TERM; touch '{}'; while :; do sleep 0.05; done",
                marker.display()
            ),
        ],
        quiet: false,
    }
}

fn marker(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("supervisor-{}-{name}.ready", std::process::id()))
}

/// Waits (up to a generous bound, only against hanging) until these patients have set their trap.
fn ready(names: &[&str]) {
    for _ in 0..2000 {
        if names.iter().all(|n| marker(n).exists()) {
            for n in names {
                let _ = std::fs::remove_file(marker(n));
            }
            return;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    panic!("the children did not start");
}

/// Removes the markers of patients that are gone, whether or not they got to touch them.
fn forget(names: &[&str]) {
    for n in names {
        let _ = std::fs::remove_file(marker(n));
    }
}

/// Whether a process with this id exists (a zombie counts: it still has an entry).
fn exists(pid: u32) -> bool {
    std::path::Path::new(&format!("/proc/{pid}")).exists()
}

const LONG: Option<Duration> = Some(Duration::from_secs(20));

#[test]
fn a_child_killed_with_sigkill_is_named_and_the_rest_stop_in_order() {
    let mut sup = Supervisor::start(&[
        patient("planner"),
        patient("decoupler"),
        patient("driver-sim"),
    ])
    .unwrap();
    ready(&["planner", "decoupler", "driver-sim"]);
    let pids = sup.pids();
    let victim = pids[1].1 as i32;
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(victim),
        nix::sys::signal::Signal::SIGKILL,
    )
    .unwrap();
    match sup.watch(&StopSignal::manual(), LONG) {
        Ending::Exited { name, status } => {
            assert_eq!(name, "decoupler");
            assert_eq!(describe(&status), "was killed by SIGKILL");
        }
        other => panic!("expected the decoupler's death, got {other:?}"),
    }
    let ended = sup.shutdown(&["planner", "driver-sim"], Duration::from_secs(5));
    assert_eq!(ended.len(), 3);
    for (name, status) in &ended {
        if name != "decoupler" {
            assert_eq!(status.code(), Some(0), "{name} {}", describe(status));
        }
    }
    for (_, pid) in pids {
        assert!(!exists(pid), "process {pid} is still there");
    }
}

#[test]
fn a_stop_request_ends_the_watch_and_shutdown_reaps_everyone() {
    let mut sup = Supervisor::start(&[patient("a"), patient("b")]).unwrap();
    ready(&["a", "b"]);
    let pids = sup.pids();
    let stop = StopSignal::manual();
    stop.raise();
    assert_eq!(sup.watch(&stop, LONG), Ending::Stopped);
    let ended = sup.shutdown(&["a", "b"], Duration::from_secs(5));
    assert!(ended.iter().all(|(_, s)| s.code() == Some(0)));
    for (_, pid) in pids {
        assert!(!exists(pid));
    }
    forget(&["x", "y"]);
}

#[test]
fn a_child_that_ignores_sigterm_is_killed_after_the_grace_time() {
    let m = marker("stubborn");
    let _ = std::fs::remove_file(&m);
    let stubborn = ChildSpec {
        name: "stubborn".into(),
        program: "sh".into(),
        args: vec![
            "-c".into(),
            format!(
                "trap '' TERM; touch '{}'; while :; do sleep 0.05; done",
                m.display()
            ),
        ],
        quiet: false,
    };
    let mut sup = Supervisor::start(&[stubborn]).unwrap();
    let pid = sup.pids()[0].1;
    ready(&["stubborn"]);
    let ended = sup.shutdown(&[], Duration::from_millis(200));
    assert_eq!(describe(&ended[0].1), "was killed by SIGKILL");
    assert!(!exists(pid));
}

#[test]
fn a_child_exiting_by_itself_is_reported_with_its_code() {
    let quitter = ChildSpec {
        name: "quitter".into(),
        program: "sh".into(),
        args: vec!["-c".into(), "exit 3".into()],
        quiet: true,
    };
    let mut sup = Supervisor::start(&[patient("other"), quitter]).unwrap();
    match sup.watch(&StopSignal::manual(), LONG) {
        Ending::Exited { name, status } => {
            assert_eq!(name, "quitter");
            assert_eq!(describe(&status), "exited with code 3");
        }
        other => panic!("{other:?}"),
    }
    drop(sup);
    forget(&["other"]);
}

#[test]
fn dropping_the_supervisor_leaves_nothing_behind() {
    let pids = {
        let sup = Supervisor::start(&[patient("x"), patient("y")]).unwrap();
        sup.pids()
    };
    for (_, pid) in pids {
        assert!(!exists(pid));
    }
    forget(&["x", "y"]);
}

#[test]
fn a_program_that_cannot_start_is_named() {
    let missing = ChildSpec {
        name: "ghost".into(),
        program: "/nonexistent/cablearm-ghost".into(),
        args: vec![],
        quiet: false,
    };
    let err = Supervisor::start(&[patient("first"), missing])
        .err()
        .expect("refused");
    assert!(err.to_string().starts_with("cannot start ghost"), "{err}");
    forget(&["first"]);
}
