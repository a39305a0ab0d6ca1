//! After `Bus::open`, SIGTERM no longer kills the process but is reported (its own test binary:
//! the stop is latched process-wide).

use std::process::Command;
use std::time::Duration;

#[test]
fn sigterm_after_open_is_reported_not_fatal() {
    let run = format!("t{}-signal_bus", std::process::id());
    let bus = bus::Bus::open(&run, "sleeper").unwrap();
    assert!(!bus::stop_requested());
    assert!(!bus.stop_requested());

    let pid = std::process::id().to_string();
    let status = Command::new("kill").args(["-TERM", &pid]).status().unwrap();
    assert!(status.success());
    // The signal may be taken by any thread: sleep in short steps until it is seen.
    let mut naps = 0;
    while bus.sleep(Duration::from_millis(5)) {
        naps += 1;
        assert!(naps < 12_000, "SIGTERM never reported");
    }
    assert!(bus.stop_requested());
    assert!(bus::stop_requested());
}
