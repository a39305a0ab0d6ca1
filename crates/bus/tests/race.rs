//! The tidy-up of a run (its node counter and lock file removed once no node of it is left)
//! raced against node creation: threads and processes open and drop nodes of one run, sweeps
//! run in a loop, and a keeper holds a node of the run, publishing and receiving through it.
//! Every open must succeed, the keeper's node must stay usable, and the run's node counter must
//! stay the same file for as long as any node of the run is alive: a counter removed under a
//! live node is what iceoryx2 forbids. Afterwards nothing of the run is left, and the run opens
//! again. The counts are iterations, not durations. The churning processes are this test binary
//! re-executed (`churn_child` does nothing unless the environment asks it to).

use std::os::unix::fs::MetadataExt;
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};

mod common;
use common::leftovers;

use bus::{run_prefix, sweep_dead_runs, Bus, JointTarget, Stream};

const CHILD_RUN: &str = "BUS_RACE_CHILD_RUN";
/// Nodes each churner opens and drops.
const CHURNS: usize = 400;
/// Keeper rounds (a node held, then dropped), and samples sent and received in each.
const KEEPS: usize = 40;
const SAMPLES: u64 = 20;

/// The run's node counter in `/dev/shm` (device and inode), if it exists.
fn counter(run: &str) -> Option<(u64, u64)> {
    let prefix = run_prefix(run);
    std::fs::read_dir("/dev/shm").ok()?.flatten().find_map(|e| {
        let name = e.file_name().into_string().ok()?;
        if !(name.starts_with(&prefix) && name.ends_with(".global_mgmt")) {
            return None;
        }
        let meta = std::fs::symlink_metadata(e.path()).ok()?;
        Some((meta.dev(), meta.ino()))
    })
}

/// Opens and drops `n` nodes of `run`; each must open, and the run's counter must exist and be
/// the same file from just after its open to just before its drop.
fn churn(run: &str, who: &str, n: usize) {
    for i in 0..n {
        let bus = Bus::open(run, who)
            .unwrap_or_else(|e| panic!("{who}, open {i}: {}", bus::one_line(&e)));
        let at_open = counter(run);
        assert!(at_open.is_some(), "{who}, open {i}: no node counter");
        if i % 4 == 0 {
            // Some nodes also open a stream, so creations meet service files too.
            let _sub = bus
                .subscriber::<JointTarget>(Stream::JointTarget)
                .unwrap_or_else(|e| panic!("{who}, subscriber {i}: {}", bus::one_line(&e)));
        }
        assert_eq!(
            counter(run),
            at_open,
            "{who}, node {i}: the run's node counter was removed while the node was alive"
        );
        drop(bus);
    }
}

#[test]
fn churn_child() {
    let Ok(run) = std::env::var(CHILD_RUN) else {
        return;
    };
    churn(&run, &format!("child-{}", std::process::id()), CHURNS);
}

#[test]
fn tidying_a_run_never_meets_a_node_being_created() {
    let run = format!("t{}-race", std::process::id());
    let children: Vec<_> = (0..2)
        .map(|_| {
            Command::new(std::env::current_exe().unwrap())
                .args(["--exact", "churn_child", "--nocapture", "--test-threads=1"])
                .env(CHILD_RUN, &run)
                .spawn()
                .unwrap()
        })
        .collect();
    let done = AtomicBool::new(false);
    std::thread::scope(|s| {
        let churners: Vec<_> = (0..2)
            .map(|k| {
                let run = &run;
                s.spawn(move || churn(run, &format!("thread-{k}"), CHURNS))
            })
            .collect();
        let sweeper = s.spawn(|| {
            let mut sweeps = 0u64;
            while !done.load(Ordering::Relaxed) {
                sweep_dead_runs();
                sweeps += 1;
            }
            sweeps
        });
        // The keeper: a node that publishes and receives through the run while it churns.
        let keeper = s.spawn(|| {
            for round in 0..KEEPS {
                let bus = Bus::open(&run, "keeper")
                    .unwrap_or_else(|e| panic!("keeper, round {round}: {}", bus::one_line(&e)));
                let at_open = counter(&run);
                let sub = bus.subscriber::<JointTarget>(Stream::JointTarget).unwrap();
                let mut publisher = bus.publisher::<JointTarget>(Stream::JointTarget).unwrap();
                for k in 0..SAMPLES {
                    publisher.publish(|t| t.stamp_ns = k).unwrap();
                    // Other churners' subscribers are not ours; our own receives every sample.
                    assert_eq!(
                        sub.try_recv().map(|t| t.stamp_ns),
                        Some(k),
                        "keeper, round {round}: sample {k} lost"
                    );
                }
                assert_eq!(
                    counter(&run),
                    at_open,
                    "keeper, round {round}: counter removed"
                );
            }
        });
        let mut failed = Vec::new();
        for (k, c) in churners.into_iter().enumerate() {
            if c.join().is_err() {
                failed.push(format!("thread-{k}"));
            }
        }
        if keeper.join().is_err() {
            failed.push("keeper".into());
        }
        done.store(true, Ordering::Relaxed);
        let sweeps = sweeper.join().expect("the sweeper");
        eprintln!("{sweeps} sweeps ran meanwhile");
        assert!(failed.is_empty(), "failed: {failed:?}");
    });
    for mut c in children {
        let status = c.wait().unwrap();
        assert!(status.success(), "a churning process failed: {status:?}");
    }
    // Nothing of the run is left, and it opens again.
    assert_eq!(leftovers(&run), Vec::<String>::new());
    let bus = Bus::open(&run, "after").unwrap();
    assert!(counter(&run).is_some());
    drop(bus);
    assert_eq!(leftovers(&run), Vec::<String>::new());
}
