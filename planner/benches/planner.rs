//! Per-tick planning cost of the resolver at three moments of the default mission, beside a
//! plain DLS step (the kinematics crate's, tip task only) at the same pose, in the same run.
//!
//! `cargo bench -p planner --bench planner`, summarised by `python3 scripts/bench_report.py`.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use kinematics::ik::{position_step, DlsOptions};
use planner::mission::Mission;
use planner::resolver::{Resolver, ResolverGains};
use planner::scenario::Scenario;
use std::hint::black_box;

const RATE: f64 = 1000.0;

/// The resolver as it stands at mission time `t` (s).
fn resolver_at(sc: &Scenario, mission: &Mission, t: f64) -> Resolver {
    let mut r = Resolver::new(
        sc.robot.clone(),
        sc.tank.clone(),
        ResolverGains::default(),
        mission.start_q,
    );
    for k in 1..=(t * RATE) as usize {
        let now = mission.reference((k - 1) as f64 / RATE).pos;
        let next = mission.reference(k as f64 / RATE).pos;
        r.step(&now, &next, 1.0 / RATE);
    }
    r
}

fn benches(c: &mut Criterion) {
    let sc = Scenario::default();
    let mission = Mission::new(&sc).unwrap();
    for (name, t) in [("approach", 8.0), ("insert", 28.0), ("circle", 50.0)] {
        let r = resolver_at(&sc, &mission, t);
        let k = (t * RATE) as usize;
        let now = mission.reference(k as f64 / RATE).pos;
        let next = mission.reference((k + 1) as f64 / RATE).pos;
        c.bench_function(&format!("resolver_tick_{name}"), |b| {
            b.iter_batched_ref(
                || r.clone(),
                |r| r.step(black_box(&now), black_box(&next), 1.0 / RATE),
                BatchSize::SmallInput,
            )
        });
        let q = *r.q();
        c.bench_function(&format!("baseline_plain_dls_step_{name}"), |b| {
            b.iter(|| {
                position_step(
                    black_box(&sc.robot),
                    black_box(&q),
                    black_box(&next),
                    black_box(&kinematics::Angles::zeros()),
                    &DlsOptions::default(),
                )
            })
        });
    }
}

criterion_group!(planner_benches, benches);
criterion_main!(planner_benches);
