//! A process's status reports: heartbeats every 100 ms of mission time, whatever the tick rate.

use bus::report::{Reporter, HEARTBEAT_NS};
use bus::{Bus, Process, ProcessState, Status, Stream, MAX_BUFFER};

#[test]
fn heartbeats_follow_mission_time() {
    let run = format!("t{}-heartbeat", std::process::id());
    let a = Bus::open(&run, "reporter").unwrap();
    let b = Bus::open(&run, "reader").unwrap();
    let sub = b
        .subscriber_with_buffer::<Status>(Stream::Status, MAX_BUFFER)
        .unwrap();
    let mut r = Reporter::new(&a, Process::Decoupler).unwrap();
    r.state(ProcessState::Running, 0).unwrap();
    let mut got: Vec<Status> = Vec::new();
    let mut beats = 0;
    // One second of mission time at 1 kHz; drained as it goes (the buffer holds `MAX_BUFFER`).
    for k in 0..=1000u64 {
        if r.beat_due(k * 1_000_000).unwrap() {
            beats += 1;
        }
        while let Some(s) = sub.try_recv() {
            got.push(s);
        }
    }
    assert_eq!(beats, 10, "one beat per 100 ms after the start");
    // Starting and running at 0, then the beats.
    assert_eq!(got.len(), 12);
    assert_eq!(got[0].state, ProcessState::Starting.code());
    for (i, s) in got.iter().enumerate().skip(2) {
        assert_eq!(s.stamp_ns, (i as u64 - 1) * HEARTBEAT_NS);
        assert_eq!(s.heartbeat, i as u64);
        assert_eq!(s.state, ProcessState::Running.code());
        assert_eq!(s.process, Process::Decoupler.code());
        assert_eq!(s.fault, 0);
    }
    // A fault is a report too: the next beat is due 100 ms after it.
    r.fault(1_050_000_000, bus::fault::WATCHDOG, 0, 0.05)
        .unwrap();
    assert!(!r.beat_due(1_100_000_000).unwrap());
    assert!(r.beat_due(1_150_000_000).unwrap());
    // A report stamped 0 at the end does not make the next beat due early.
    r.state(ProcessState::Stopped, 0).unwrap();
    assert!(!r.beat_due(1_200_000_000).unwrap());
}
