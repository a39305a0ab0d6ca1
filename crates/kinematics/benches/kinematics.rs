//! Speed of the kinematics hot paths, with a naive baseline measured in the same run.
//!
//! `cargo bench -p kinematics`; `python3 scripts/bench_report.py` turns the results into the
//! median and percentile table of BENCHMARKS.md.

use criterion::{criterion_group, criterion_main, Criterion};
use kinematics::cables::{
    cables_to_joints, cables_to_joints_from, joints_to_cables, joints_to_cables_with_jacobian,
    joints_to_cables_with_rates, DecoupleOptions, Tangent,
};
use kinematics::fk::{base_rotation, forward_with_jacobian, tip_state};
use kinematics::ik::{centring_motion, position_step, DlsOptions};
use kinematics::scene::Tank;
use kinematics::{Angles, RobotParams};
use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};
use std::hint::black_box;

/// A bent pose well inside the limits: reference vector 1 (docs/model.md).
fn pose() -> Angles {
    Angles::from_fn(|j, _| 0.3 * (0.7 * j as f64 + 0.2).sin())
}

/// The textbook chain: twenty generic isometries multiplied in turn, tip position only.
fn naive_tip(q: &Angles) -> Vector3<f64> {
    let mut t = Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(base_rotation())),
    );
    let half = Translation3::new(0.0, 0.0, 0.02);
    for i in 0..10 {
        t *= half;
        t *= UnitQuaternion::from_axis_angle(&Vector3::x_axis(), q[2 * i]);
        t *= UnitQuaternion::from_axis_angle(&Vector3::y_axis(), q[2 * i + 1]);
        t *= half;
        t *= Translation3::new(0.0, 0.0, 0.16);
    }
    t.translation.vector
}

fn benches(c: &mut Criterion) {
    let p = RobotParams::default();
    let q = pose();
    let dl = joints_to_cables(&p, &q);
    let opts = DecoupleOptions::default();
    let target = forward_with_jacobian(&p, &q).0.tip.origin + Vector3::new(0.001, -0.002, 0.001);
    let null = centring_motion(&p, &q, 1e-3);
    let tank = Tank::default();
    let body = forward_with_jacobian(&p, &q).0.body_polyline();

    c.bench_function("baseline_naive_tip_isometry_chain", |b| {
        b.iter(|| naive_tip(black_box(&q)))
    });
    c.bench_function("fk_and_tip_jacobian", |b| {
        b.iter(|| tip_state(black_box(&p), black_box(&q)))
    });
    c.bench_function("fk_all_frames_and_tip_jacobian", |b| {
        b.iter(|| forward_with_jacobian(black_box(&p), black_box(&q)))
    });
    c.bench_function("dls_position_step", |b| {
        b.iter(|| {
            position_step(
                black_box(&p),
                black_box(&q),
                black_box(&target),
                black_box(&null),
                &DlsOptions::default(),
            )
        })
    });
    c.bench_function("joints_to_cables", |b| {
        b.iter(|| joints_to_cables(black_box(&p), black_box(&q)))
    });
    c.bench_function("joints_to_cables_with_jacobian", |b| {
        b.iter(|| joints_to_cables_with_jacobian(black_box(&p), black_box(&q)))
    });
    // The guard's case: the cable rates of the joint rates, without the matrix.
    let qd = q.map(|v| 0.1 * v);
    c.bench_function("joints_to_cables_with_rates", |b| {
        b.iter(|| joints_to_cables_with_rates(black_box(&p), black_box(&q), black_box(&qd)))
    });
    c.bench_function("cables_to_joints", |b| {
        b.iter(|| cables_to_joints(black_box(&p), black_box(&dl), &opts))
    });
    c.bench_function("cables_to_joints_warm_start", |b| {
        b.iter(|| cables_to_joints_from(black_box(&p), black_box(&dl), black_box(&q), &opts))
    });
    // The live decoupler's case: started from the last tick's pose, 1 ms behind a joint
    // motion of up to 0.1 rad/s.
    let behind = q - Angles::from_fn(|j, _| 1e-4 * (1.3 * j as f64).cos());
    c.bench_function("cables_to_joints_from_last_tick", |b| {
        b.iter(|| cables_to_joints_from(black_box(&p), black_box(&dl), black_box(&behind), &opts))
    });
    // As the decoupler's estimator solves it: the first step from there taken unevaluated.
    let coarse = DecoupleOptions {
        final_step: 1e-3,
        ..opts
    };
    c.bench_function("cables_to_joints_from_last_tick_final_step_1e-3", |b| {
        b.iter(|| cables_to_joints_from(black_box(&p), black_box(&dl), black_box(&behind), &coarse))
    });
    // The live decoupler's case since: the solve linearised at the last tick's pose ahead of
    // time, then the next cables through that tangent.
    c.bench_function("tangent_at_last_tick", |b| {
        b.iter(|| Tangent::at(black_box(&p), black_box(&behind)))
    });
    let tangent = Tangent::at(&p, &behind);
    c.bench_function("tangent_solve_from_last_tick", |b| {
        b.iter(|| {
            black_box(&tangent)
                .solve(black_box(&p), black_box(&dl), &coarse)
                .unwrap()
        })
    });
    c.bench_function("body_clearance_to_tank", |b| {
        b.iter(|| tank.clearance(black_box(&body), p.body_radius()).unwrap())
    });
}

criterion_group!(kinematics, benches);
criterion_main!(kinematics);
