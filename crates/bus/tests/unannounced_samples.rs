//! Samples whose notification never reached a listener (the listener came up after the
//! notify, or an earlier wake-up consumed it and its reader stopped short) still wake a
//! [`Waiter`]: a lockstep decoupler handed its whole mission at once otherwise never starts.
//!
//! Its own test binary: the watchdog that ends a stalled wait does so with SIGTERM, which every
//! wait of the process then sees.

mod common;

use bus::{Bus, Ended, JointTarget, Stream};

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

    let (ended, received) = common::read_until(&sub, 3);
    assert_eq!(
        ended,
        Ended::Stopped,
        "the waiter stalled: {received} samples read"
    );
    assert!(!sub.has_unread());
}
