//! What a `kill -9`ed process leaves on the bus is removed: by the next open of the same run, or
//! by `sweep_dead_runs` for a run nobody opens again. The dying process is this test binary
//! re-executed (`child_process` does nothing unless the environment asks it to).

use std::os::unix::process::ExitStatusExt;
use std::process::Command;
use std::sync::Mutex;
use std::time::Duration;

mod common;
use common::leftovers;

use bus::{sweep_dead_runs, Bus, JointTarget, Status, Stream};

const CHILD_RUN: &str = "BUS_TEST_CHILD_RUN";

/// The sweep looks at every run: keep it from sweeping the other test's dead node first.
static SERIAL: Mutex<()> = Mutex::new(());

#[test]
fn child_process() {
    let Ok(run) = std::env::var(CHILD_RUN) else {
        return;
    };
    let bus = Bus::open(&run, "doomed").unwrap();
    let _sub = bus.subscriber::<Status>(Stream::Status).unwrap();
    let mut publisher = bus.publisher::<JointTarget>(Stream::JointTarget).unwrap();
    publisher.publish(|s| s.stamp_ns = 1).unwrap();
    let pid = std::process::id().to_string();
    let _ = Command::new("kill").args(["-KILL", &pid]).status();
    std::thread::sleep(Duration::from_secs(60));
    std::process::exit(3);
}

/// Runs `child_process` for `run` and checks it was killed by SIGKILL.
fn die_in_child(run: &str) {
    let status = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "child_process",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_RUN, run)
        .status()
        .unwrap();
    assert_eq!(status.signal(), Some(9), "child: {status:?}");
}

#[test]
fn reopening_a_run_removes_what_a_killed_process_left() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let run = format!("t{}-reopen", std::process::id());
    die_in_child(&run);
    assert!(!leftovers(&run).is_empty(), "a killed process leaves files");

    let bus = Bus::open(&run, "survivor").unwrap();
    assert_eq!(bus.cleaned_dead_nodes(), 1);
    // The stream is usable again (its dead publisher's slot was freed).
    let sub = bus.subscriber::<JointTarget>(Stream::JointTarget).unwrap();
    let mut publisher = bus.publisher::<JointTarget>(Stream::JointTarget).unwrap();
    publisher.publish(|s| s.stamp_ns = 2).unwrap();
    assert_eq!(sub.try_recv().map(|s| s.stamp_ns), Some(2));
    drop((sub, publisher, bus));
    assert_eq!(
        leftovers(&run),
        Vec::<String>::new(),
        "a clean exit leaves nothing"
    );
}

#[test]
fn sweeping_removes_what_a_dead_run_left() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let run = format!("t{}-sweep", std::process::id());
    die_in_child(&run);
    assert!(!leftovers(&run).is_empty());
    let sweep = sweep_dead_runs();
    assert!(sweep.runs >= 1 && sweep.dead_nodes >= 1, "{sweep:?}");
    assert_eq!(leftovers(&run), Vec::<String>::new());
}
