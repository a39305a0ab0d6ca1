//! A listener that iceoryx2 0.10 leaves marked "notified" with nothing in its socket gets no
//! wake-up from later notifications: a notifier that finds the mark set sends no datagram. The
//! race that leaves it so (a notification landing between the listener clearing the mark and
//! emptying its socket) stalled lockstep runs under load. This test puts a listener into that
//! state on purpose, by taking the datagram out of its socket behind iceoryx2's back, and checks
//! that a [`Waiter`] still wakes for the samples that follow.
//!
//! Its own test binary: the watchdog that ends a stalled wait does so with SIGTERM, which every
//! wait of the process then sees.

mod common;

use bus::{Bus, Ended, JointTarget, Stream};
use iceoryx2::prelude::FileDescriptorBased;

#[test]
fn a_waiter_wakes_for_samples_whose_notification_was_lost() {
    let run = format!("lost-wakeup-{}", std::process::id());
    let bus = Bus::open(&run, "test").unwrap_or_else(|e| panic!("{}", bus::one_line(&e)));
    let mut targets = bus.publisher::<JointTarget>(Stream::JointTarget).unwrap();
    let sub = bus.subscriber::<JointTarget>(Stream::JointTarget).unwrap();

    // The first sample's notification: the listener is marked notified, one datagram queued.
    targets.publish(|_| {}).unwrap();
    let fd = unsafe { sub.listener().file_descriptor().native_handle() };
    let mut byte = [0u8; 64];
    // SAFETY: a non-blocking read into a buffer of ours from the listener's own socket.
    let got = unsafe { libc::recv(fd, byte.as_mut_ptr().cast(), byte.len(), libc::MSG_DONTWAIT) };
    assert!(got > 0, "the first notification left no datagram to take");
    // Marked notified, socket empty: this notification sends nothing.
    targets.publish(|_| {}).unwrap();

    let (ended, received) = common::read_until(&sub, 2);
    assert_eq!(
        ended,
        Ended::Stopped,
        "the waiter stalled: {received} samples read"
    );
    assert_eq!(received, 2);
}
