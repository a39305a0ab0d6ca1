//! The decoupler's own work per tick, warm and on cold caches: a target through the guard
//! (Eq. 13 and its cable rates, checked), and a measured cable state through the estimator
//! (the solve from the last tick's pose, or its tangent prepared after the last estimate; the
//! body line, the clearance). `cargo bench -p decoupler --bench tick`.
//!
//! "Cold" writes 2 MiB of other memory before each call, more than this core's L2 and less
//! than the L3: what the other processes of a run leave between two wake-ups of the decoupler.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use decoupler::maps::{Estimator, Guard};
use kinematics::cables::joints_to_cables;
use kinematics::scene::Tank;
use kinematics::{Angles, RobotParams};
use std::cell::RefCell;
use std::hint::black_box;

/// The control period, ns (1 kHz).
const TICK_NS: u64 = 1_000_000;
/// Memory written between two calls of the cold variants, bytes.
const OTHER_WORK: usize = 2 << 20;

/// The pose at tick `k`: every joint bent and moving slowly, as on the mission.
fn pose(k: u64) -> (Angles, Angles) {
    let t = k as f64 * 1e-3;
    let q = Angles::from_fn(|j, _| 0.15 * (0.7 * j as f64 + 0.2 + 0.1 * t).sin());
    let qd = Angles::from_fn(|j, _| 0.015 * (0.7 * j as f64 + 0.2 + 0.1 * t).cos());
    (q, qd)
}

/// Writes every cache line of `buf` once.
fn other_work(buf: &mut [u8]) {
    for line in buf.chunks_mut(64) {
        line[0] = line[0].wrapping_add(1);
    }
    black_box(buf);
}

fn benches(c: &mut Criterion) {
    let robot = RobotParams::default();
    let mut buf = vec![0u8; OTHER_WORK];
    for cold in [false, true] {
        let tag = if cold { "cold" } else { "warm" };
        let mut guard = Guard::new(robot.clone(), 0.020, 0.060);
        let mut k = 0u64;
        c.bench_function(&format!("guard_command_{tag}"), |b| {
            b.iter_batched(
                || {
                    if cold {
                        other_work(&mut buf);
                    }
                    k += 1;
                    let (q, qd) = pose(k);
                    (q, qd, k * TICK_NS)
                },
                |(q, qd, stamp)| guard.command(&q, &qd, stamp).expect("a good target"),
                BatchSize::PerIteration,
            )
        });
        let mut estimator = Estimator::new(robot.clone(), Tank::default(), 0.3e-3);
        let mut k = 0u64;
        c.bench_function(&format!("estimator_estimate_{tag}"), |b| {
            b.iter_batched(
                || {
                    if cold {
                        other_work(&mut buf);
                    }
                    k += 1;
                    joints_to_cables(&robot, &pose(k).0)
                },
                |dl| estimator.estimate(&dl).expect("a consistent state"),
                BatchSize::PerIteration,
            )
        });
        // As the decoupler runs it: the tangent prepared after the last estimate, untimed.
        let estimator = RefCell::new(Estimator::new(robot.clone(), Tank::default(), 0.3e-3));
        let mut k = 0u64;
        c.bench_function(&format!("estimator_estimate_prepared_{tag}"), |b| {
            b.iter_batched(
                || {
                    estimator.borrow_mut().prepare();
                    if cold {
                        other_work(&mut buf);
                    }
                    k += 1;
                    joints_to_cables(&robot, &pose(k).0)
                },
                |dl| {
                    estimator
                        .borrow_mut()
                        .estimate(&dl)
                        .expect("a consistent state")
                },
                BatchSize::PerIteration,
            )
        });
        assert!(
            estimator.borrow().from_tangent() > 0,
            "the prepared estimator never used its tangent"
        );
    }
}

criterion_group!(tick, benches);
criterion_main!(tick);
