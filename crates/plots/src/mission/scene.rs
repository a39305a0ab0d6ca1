//! What the mission figure shows, world frame, mm: the planned tip every few ticks and the arm
//! at a few instants, and the tank.

use kinematics::fk::forward;
use planner::plan::Plan;
use scenario::Scenario;

use crate::tank::TankOutline;
use crate::view::{project, View};
use crate::Pt;

/// How many arm poses are drawn.
const ARM_POSES: usize = 8;
/// At most this many tip points per panel (every ~20th tick of a 1 kHz plan).
const MAX_PATH_POINTS: usize = 4000;

/// What is drawn, world frame, mm.
pub(super) struct Scene {
    /// The tip, every few ticks.
    pub(super) path: Vec<[f64; 3]>,
    /// The arm's body (base, joint centres, tip) at a few instants, with the instant, s.
    pub(super) arms: Vec<(f64, Vec<[f64; 3]>)>,
    /// The tank, as drawn.
    pub(super) tank: TankOutline,
}

impl Scene {
    /// What to draw of `plan` (at least one tick) for the robot and tank of `sc`.
    pub(super) fn new(sc: &Scenario, plan: &Plan) -> Self {
        let mm = |v: &nalgebra::Vector3<f64>| [v.x * 1e3, v.y * 1e3, v.z * 1e3];
        let ticks = &plan.ticks;
        let step = ticks.len().div_ceil(MAX_PATH_POINTS).max(1);
        let mut path: Vec<_> = ticks.iter().step_by(step).map(|t| mm(&t.tip)).collect();
        if !(ticks.len() - 1).is_multiple_of(step) {
            path.push(mm(&ticks[ticks.len() - 1].tip));
        }
        // Evenly spread instants, first and last included, each at the nearest tick.
        let (t0, t1) = (ticks[0].t, ticks[ticks.len() - 1].t);
        let mut picked: Vec<usize> = (0..ARM_POSES)
            .map(|k| {
                let t = t0 + (t1 - t0) * k as f64 / (ARM_POSES - 1) as f64;
                ticks
                    .partition_point(|tick| tick.t < t)
                    .min(ticks.len() - 1)
            })
            .collect();
        picked.dedup();
        let arms = picked
            .into_iter()
            .map(|i| {
                let body = forward(&sc.robot, &ticks[i].q).body_polyline();
                (ticks[i].t, body.iter().map(mm).collect())
            })
            .collect();
        Self {
            path,
            arms,
            tank: TankOutline::new(&sc.tank),
        }
    }

    /// Least and greatest of everything drawn in a view: (h range, v range).
    pub(super) fn bounds(&self, view: &View) -> ((f64, f64), (f64, f64)) {
        let mut b = (
            (f64::INFINITY, f64::NEG_INFINITY),
            (f64::INFINITY, f64::NEG_INFINITY),
        );
        let mut add = |(x, y): Pt| {
            b.0 = (b.0 .0.min(x), b.0 .1.max(x));
            b.1 = (b.1 .0.min(y), b.1 .1.max(y));
        };
        for p in self.path.iter().chain(self.arms.iter().flat_map(|a| &a.1)) {
            add(project(view, p));
        }
        for p in self.tank.lines(view).into_iter().flatten() {
            add(p);
        }
        b
    }
}
