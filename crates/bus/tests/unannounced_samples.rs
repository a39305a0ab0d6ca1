//! Samples whose notification never reached a listener (the listener came up after the
//! notify, or an earlier wake-up consumed it and its reader stopped short) still wake a
//! [`Waiter`]: a lockstep decoupler handed its whole mission at once otherwise never starts.
//!
//! Its own test binary: the watchdog that ends a stalled wait does so with SIGTERM, which every
//! wait of the process then sees.

use core::ops::ControlFlow;
use std::time::Duration;

use bus::{Bus, Ended, JointTarget, Stream, Waiter, Wake};

/// How long the waiter may stall before the test calls it stuck: far above its recovery period.
const STUCK_AFTER: Duration = Duration::from_secs(60);

#[test]
fn a_waiter_wakes_for_samples_no_notification_announced() {
    let run = format!("unannounced-{}", std::process::id());
    let bus = Bus::open(&run, "test").unwrap_or_else(|e| panic!("{}", bus::one_line(&e)));
    let mut targets = bus.publisher::<JointTarget>(Stream::JointTarget).unwrap();
    let sub = bus.subscriber::<JointTarget>(Stream::JointTarget).unwrap();
    for _ in 0..3 {
        targets.publish(|_| {}).unwrap();
    }
    // The notifications are taken, the samples left: nothing more is published.
    assert!(sub.listener().try_wait(|_| {}).unwrap() > 0);
    assert!(sub.has_unread());

    // SAFETY: the id of this, the waiting, thread.
    let waiting = unsafe { libc::pthread_self() };
    std::thread::spawn(move || {
        std::thread::sleep(STUCK_AFTER);
        // SAFETY: signals the waiting thread (alive: the process is), whose wait then ends.
        unsafe { libc::pthread_kill(waiting, libc::SIGTERM) };
    });
    let mut waiter = Waiter::new().unwrap();
    let watched = waiter.watch(&sub);
    let mut received = 0;
    let ended = waiter
        .run(|wake| {
            if wake == Wake::Data(watched) {
                while sub.try_recv().is_some() {
                    received += 1;
                }
            }
            match received {
                3 => ControlFlow::Break(()),
                _ => ControlFlow::Continue(()),
            }
        })
        .unwrap();
    assert_eq!(
        ended,
        Ended::Stopped,
        "the waiter stalled: {received} samples read"
    );
    assert!(!sub.has_unread());
}
