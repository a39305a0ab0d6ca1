//! SIGINT ends a `Waiter::run` loop (its own test binary: the stop is latched process-wide).

use std::ops::ControlFlow;
use std::process::Command;
use std::time::Duration;

use bus::{Bus, Ended, Status, Stream, WaitOutcome, Waiter, Wake};

#[test]
fn sigint_ends_the_wait_loop() {
    let run = format!("t{}-signal_waiter", std::process::id());
    let bus = Bus::open(&run, "waiter").unwrap();
    let sub = bus.subscriber::<Status>(Stream::Status).unwrap();
    let mut waiter = Waiter::new().unwrap();
    waiter.watch(&sub);
    waiter.set_interval(Duration::from_millis(5));

    let mut ticks = 0u32;
    let ended = waiter
        .run(|wake| {
            assert_eq!(wake, Wake::Tick);
            ticks += 1;
            if ticks == 1 {
                // The loop is running, iceoryx2's capture is installed: interrupt ourselves.
                let pid = std::process::id().to_string();
                let status = Command::new("kill").args(["-INT", &pid]).status().unwrap();
                assert!(status.success());
            }
            // A guard only, so a failure does not hang.
            if ticks > 20_000 {
                return ControlFlow::Break(());
            }
            ControlFlow::Continue(())
        })
        .unwrap();
    assert_eq!(ended, Ended::Signal, "after {ticks} ticks");
    assert!(bus::stop_requested());
    // Latched: every later wait ends at once.
    assert_eq!(
        waiter.run(|_| ControlFlow::Continue(())).unwrap(),
        Ended::Signal
    );
    assert_eq!(
        waiter.wait(Duration::from_secs(60)).unwrap(),
        WaitOutcome::Signal
    );
    assert!(!bus.sleep(Duration::from_secs(60)));
}
