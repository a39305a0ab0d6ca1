//! Pub/sub over iceoryx2 in one test process: two nodes per run, unique run ids per test (so the
//! tests run in parallel), no timing assertions (timeouts only keep a failure from hanging).

use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread;
use std::time::Duration;

use bus::{
    run_prefix, wait_any, Bus, BusError, CableCommand, CableState, Ended, JointEstimate,
    JointTarget, Sample, Status, Stream, WaitOutcome, Waiter, Wake,
};

/// Generous bound on any wait that should succeed: only there to fail instead of hanging.
const PATIENCE: Duration = Duration::from_secs(60);

fn run_id(test: &str) -> String {
    format!("t{}-{test}", std::process::id())
}

/// Publishes three samples of `T` from `a`, receives them on `b`, checks every byte and the seq.
fn round_trip<T: Sample>(a: &Bus, b: &Bus, fill: impl Fn(&mut T, u64)) {
    let sub = b.subscriber::<T>(T::STREAM).unwrap();
    let mut publisher = a.publisher::<T>(T::STREAM).unwrap();
    for k in 0..3 {
        assert_eq!(publisher.publish(|s| fill(s, k)).unwrap(), k);
    }
    assert_eq!(publisher.next_seq(), 3);
    for k in 0..3 {
        let got = sub
            .try_recv()
            .unwrap_or_else(|| panic!("{}: sample {k}", T::STREAM));
        assert_eq!(got.seq(), k);
        assert!(got.publish_time().sec > 1_600_000_000, "wall clock stamped");
        let mut want = T::zeroed();
        fill(&mut want, k);
        want.set_header(k, got.publish_time());
        assert_eq!(
            bytemuck::bytes_of(&got),
            bytemuck::bytes_of(&want),
            "{}",
            T::STREAM
        );
    }
    assert!(sub.try_recv().is_none());
    assert_eq!((sub.received(), sub.gaps(), sub.errors()), (3, 0, 0));
}

#[test]
fn every_sample_type_round_trips_between_two_nodes() {
    let run = run_id("round_trip");
    let a = Bus::open(&run, "sender").unwrap();
    let b = Bus::open(&run, "receiver").unwrap();
    assert_eq!(a.run_id(), run);
    assert_eq!(b.node_name(), "receiver");

    round_trip::<JointTarget>(&a, &b, |s, k| {
        s.stamp_ns = 1_000_000 * k;
        s.q = core::array::from_fn(|j| 0.01 * j as f64 + k as f64);
        s.qd = core::array::from_fn(|j| -0.001 * j as f64);
        s.tip_target = [1.8, -0.3, k as f64];
    });
    round_trip::<CableCommand>(&a, &b, |s, k| {
        s.stamp_ns = k + 1;
        s.target_seq = 100 + k;
        s.dl = core::array::from_fn(|j| 1e-4 * j as f64 - 1e-3 * k as f64);
    });
    round_trip::<CableState>(&a, &b, |s, k| {
        s.command_seq = 200 + k;
        s.dl = core::array::from_fn(|j| 1e-5 * j as f64);
        s.rate = core::array::from_fn(|j| -1e-3 * j as f64);
        s.tension = core::array::from_fn(|j| 10.0 + j as f64);
        s.faults = bus::cable_fault::SLACK | bus::cable_fault::WATCHDOG;
    });
    round_trip::<JointEstimate>(&a, &b, |s, k| {
        s.state_seq = 300 + k;
        s.q = core::array::from_fn(|j| 0.02 * j as f64);
        s.tip = [1.0, 2.0, 3.0];
        s.tip_error = 1e-6 * k as f64;
        s.clearance = 0.01;
    });
    round_trip::<Status>(&a, &b, |s, k| {
        s.process = bus::Process::Planner.code();
        s.state = bus::ProcessState::Running.code();
        s.fault = bus::fault::NONE;
        s.value = 0.5;
        s.heartbeat = k;
    });
}

#[test]
fn gaps_are_counted_when_the_subscriber_falls_behind() {
    let run = run_id("gaps");
    let a = Bus::open(&run, "fast").unwrap();
    let b = Bus::open(&run, "slow").unwrap();
    let sub = b
        .subscriber_with_buffer::<CableState>(Stream::CableState, 4)
        .unwrap();
    assert_eq!(sub.buffer_size(), 4);
    let mut publisher = a.publisher::<CableState>(Stream::CableState).unwrap();

    publisher.publish(|_| {}).unwrap();
    assert_eq!(sub.try_recv().map(|s| s.seq), Some(0));
    // Ten more without reading: the buffer keeps the newest four (safe overflow).
    for _ in 0..10 {
        publisher.publish(|_| {}).unwrap();
    }
    let mut seqs = Vec::new();
    while let Some(s) = sub.try_recv() {
        seqs.push(s.seq);
    }
    assert_eq!(seqs, [7, 8, 9, 10]);
    assert_eq!(sub.received(), 5);
    assert_eq!(sub.gaps(), 6);
}

#[test]
fn a_late_subscriber_gets_the_latest_sample() {
    let run = run_id("history");
    let a = Bus::open(&run, "early").unwrap();
    let b = Bus::open(&run, "late").unwrap();
    let mut publisher = a.publisher::<JointTarget>(Stream::JointTarget).unwrap();
    for k in 0..3 {
        publisher.publish(|s| s.stamp_ns = 10 * k).unwrap();
    }

    // Delivered on the publisher's next update_connections() (or send), not before.
    let late = b.subscriber::<JointTarget>(Stream::JointTarget).unwrap();
    assert!(
        late.try_recv().is_none(),
        "history arrives only from the publisher's side"
    );
    publisher.update_connections().unwrap();
    let got = late.try_recv().expect("history sample");
    assert_eq!((got.seq, got.stamp_ns), (2, 20));
    assert!(late.try_recv().is_none(), "history is 1");

    // Another late one, served by the next send: the history sample, then the new one.
    let later = b.subscriber::<JointTarget>(Stream::JointTarget).unwrap();
    publisher.publish(|s| s.stamp_ns = 30).unwrap();
    let seqs: Vec<u64> = std::iter::from_fn(|| later.try_recv().map(|s| s.seq)).collect();
    assert_eq!(seqs, [2, 3]);
    assert_eq!(later.gaps(), 0, "joining late is not a gap");
    assert_eq!(late.latest().map(|s| s.seq), Some(3));
}

#[test]
fn two_runs_do_not_see_each_other() {
    let (run_a, run_b) = (run_id("isolation_a"), run_id("isolation_b"));
    assert_ne!(run_prefix(&run_a), run_prefix(&run_b));
    let a = Bus::open(&run_a, "node").unwrap();
    let a2 = Bus::open(&run_a, "node2").unwrap();
    let b = Bus::open(&run_b, "node").unwrap();

    let sub_a = a2.subscriber::<Status>(Stream::Status).unwrap();
    let sub_b = b.subscriber::<Status>(Stream::Status).unwrap();
    let mut pub_a = a.publisher::<Status>(Stream::Status).unwrap();
    pub_a.publish(|s| s.heartbeat = 77).unwrap();
    pub_a.update_connections().unwrap();

    assert_eq!(sub_a.try_recv().map(|s| s.heartbeat), Some(77));
    assert!(sub_b.try_recv().is_none());
    // Run b's listener was not woken either (the short timeout is the expected outcome).
    let outcome = wait_any(&[&sub_b], Duration::from_millis(20)).unwrap();
    assert_eq!(outcome, WaitOutcome::Timeout);
    // Run b has its own service: its publisher starts at seq 0 and reaches only run b.
    let mut pub_b = b.publisher::<Status>(Stream::Status).unwrap();
    assert_eq!(pub_b.publish(|s| s.heartbeat = 88).unwrap(), 0);
    assert_eq!(sub_b.try_recv().map(|s| s.heartbeat), Some(88));
    assert!(sub_a.try_recv().is_none());
}

#[test]
fn a_type_on_the_wrong_stream_is_refused() {
    let bus = Bus::open(&run_id("wrong_stream"), "node").unwrap();
    let err = bus.publisher::<JointTarget>(Stream::Status).unwrap_err();
    assert!(matches!(err, BusError::WrongStream { .. }), "{err}");
    assert!(err.to_string().contains("/arm/joint_target"), "{err}");
    assert!(Bus::open("", "node").is_err());
}

#[test]
fn a_publish_wakes_the_waitset() {
    let run = run_id("wake_same_thread");
    let a = Bus::open(&run, "talker").unwrap();
    let b = Bus::open(&run, "listener").unwrap();
    let targets = b.subscriber::<JointTarget>(Stream::JointTarget).unwrap();
    let commands = b.subscriber::<CableCommand>(Stream::CableCommand).unwrap();
    let mut publisher = a.publisher::<CableCommand>(Stream::CableCommand).unwrap();
    publisher.publish(|s| s.target_seq = 5).unwrap();

    let mut waiter = Waiter::new().unwrap();
    let t = waiter.watch(&targets);
    let c = waiter.watch(&commands);
    let mut seen = Vec::new();
    let ended = waiter
        .run(|wake| {
            assert_ne!(wake, Wake::Data(t), "nothing was published on the targets");
            if wake == Wake::Data(c) {
                while let Some(s) = commands.try_recv() {
                    seen.push(s.target_seq);
                }
                return ControlFlow::Break(());
            }
            ControlFlow::Continue(())
        })
        .unwrap();
    assert_eq!(ended, Ended::Stopped);
    assert_eq!(seen, [5]);
    // The notifications were consumed: nothing is pending any more.
    assert_eq!(commands.clear_wakeups(), 0);
}

#[test]
fn a_publish_from_another_thread_wakes_a_blocked_wait() {
    let run = run_id("wake_thread");
    let bus = Bus::open(&run, "listener").unwrap();
    let sub = bus
        .subscriber::<JointEstimate>(Stream::JointEstimate)
        .unwrap();
    let done = Arc::new(AtomicBool::new(false));
    let talker = {
        let (run, done) = (run.clone(), done.clone());
        thread::spawn(move || {
            let bus = Bus::open(&run, "talker").unwrap();
            let mut publisher = bus
                .publisher::<JointEstimate>(Stream::JointEstimate)
                .unwrap();
            // Keep publishing until the listener has woken: no assumption on who runs first.
            while !done.load(Ordering::SeqCst) {
                publisher.publish(|s| s.clearance = 0.25).unwrap();
                thread::sleep(Duration::from_millis(2));
            }
        })
    };
    let outcome = wait_any(&[&sub], PATIENCE).unwrap();
    // Read before the talker ends: samples of a publisher that is gone before this subscriber
    // ever received from it are lost with its data segment.
    let got = sub.try_recv().map(|s| s.clearance);
    done.store(true, Ordering::SeqCst);
    talker.join().unwrap();
    assert_eq!(outcome, WaitOutcome::Woke(vec![Wake::Data(0)]));
    assert_eq!(got, Some(0.25));
}

#[test]
fn a_silent_stream_misses_its_deadline_between_ticks() {
    let bus = Bus::open(&run_id("deadline"), "watchdog").unwrap();
    let sub = bus
        .subscriber::<CableCommand>(Stream::CableCommand)
        .unwrap();
    let mut waiter = Waiter::new().unwrap();
    let i = waiter.watch_with_deadline(&sub, Duration::from_millis(20));
    waiter.set_interval(Duration::from_millis(5));
    let (mut ticks, mut missed) = (0u32, false);
    let ended = waiter
        .run(|wake| {
            match wake {
                Wake::Missed(j) if j == i => {
                    missed = true;
                    return ControlFlow::Break(());
                }
                Wake::Tick => ticks += 1,
                other => panic!("unexpected {other:?}"),
            }
            // A guard only: at 5 ms a tick this is minutes.
            if ticks > 20_000 {
                return ControlFlow::Break(());
            }
            ControlFlow::Continue(())
        })
        .unwrap();
    assert_eq!(ended, Ended::Stopped);
    assert!(missed, "the deadline was never reported ({ticks} ticks)");
}

#[test]
fn wait_times_out_when_nothing_arrives() {
    let bus = Bus::open(&run_id("timeout"), "node").unwrap();
    let sub = bus.subscriber::<Status>(Stream::Status).unwrap();
    assert_eq!(
        wait_any(&[&sub], Duration::ZERO).unwrap(),
        WaitOutcome::Timeout
    );
    let waiter = Waiter::new().unwrap();
    assert!(waiter.wait(Duration::ZERO).is_err(), "nothing to wait on");
}

#[test]
fn ports_outlive_their_bus() {
    let run = run_id("outlive");
    let bus = Bus::open(&run, "short_lived").unwrap();
    let sub = bus.subscriber::<Status>(Stream::Status).unwrap();
    let mut publisher = bus.publisher::<Status>(Stream::Status).unwrap();
    drop(bus);
    publisher.publish(|s| s.detail = 9).unwrap();
    assert_eq!(sub.try_recv().map(|s| s.detail), Some(9));
}

#[test]
fn an_observer_is_woken_after_the_control_path_even_when_it_subscribed_first() {
    let run = run_id("observers-last");
    let early = Bus::open(&run, "early-monitor").unwrap();
    let _early = early
        .observer_with_buffer::<JointTarget>(Stream::JointTarget, 4)
        .unwrap();
    let control = Bus::open(&run, "decoupler").unwrap();
    let reader = control
        .subscriber_with_buffer::<JointTarget>(Stream::JointTarget, 4)
        .unwrap();
    let late = Bus::open(&run, "late-monitor").unwrap();
    let watcher = late
        .observer_with_buffer::<JointTarget>(Stream::JointTarget, 4)
        .unwrap();
    assert_eq!(
        early.wake_order(Stream::JointTarget).unwrap(),
        ["decoupler", "early-monitor", "late-monitor"]
    );
    // Both groups are woken by a publish, and both read the same sample.
    let mut publisher = early.publisher::<JointTarget>(Stream::JointTarget).unwrap();
    publisher.publish(|t| t.stamp_ns = 7).unwrap();
    for sub in [&reader, &watcher] {
        assert_eq!(
            wait_any(&[sub], PATIENCE).unwrap(),
            WaitOutcome::Woke(vec![Wake::Data(0)])
        );
        assert_eq!(sub.try_recv().map(|t| t.stamp_ns), Some(7));
    }
}
