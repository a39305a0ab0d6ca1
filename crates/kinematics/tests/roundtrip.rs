//! Joints → cables → joints round trip of the decoupling solve (docs/model.md: the solve goes joint by
//! joint, three cables for two angles, least squares), over poses drawn uniformly within the ±45°
//! joint limits: from the solver's own small-angle start and from arbitrary starts within the
//! limits. A consistent cable set must give the pose back to 1e-12 rad with a residual ≤ 1e-12 m.

use kinematics::cables::{
    cables_to_joints, cables_to_joints_from, joints_to_cables, DecoupleOptions, Tangent,
};
use kinematics::{Angles, RobotParams, ANGLES};
use proptest::prelude::*;
use proptest::test_runner::Config as ProptestConfig;

/// Largest angle error accepted after the round trip, rad.
const ANGLE_TOL: f64 = 1e-12;
/// Largest residual accepted for a consistent cable set, m.
const RESIDUAL_TOL: f64 = 1e-12;

fn limit() -> f64 {
    RobotParams::default().joint_limit()
}

/// Poses uniformly within the joint limits (both ends included).
fn poses() -> impl Strategy<Value = Angles> {
    let l = limit();
    proptest::array::uniform20(-l..=l).prop_map(|a| Angles::from_column_slice(&a))
}

fn max_abs_diff(a: &Angles, b: &Angles) -> f64 {
    (a - b).abs().max()
}

/// The default is ±45°: the strategy above really covers the whole range.
#[test]
fn the_limits_are_the_model_defaults() {
    assert!((limit() - 45f64.to_radians()).abs() < 1e-15);
}

/// The poses at the corners of the joint box (every angle at ±45°) are the hardest for the
/// per-joint solve: the cable Jacobian of one joint is the least well conditioned there.
#[test]
fn corner_poses_round_trip() {
    let p = RobotParams::default();
    let l = p.joint_limit();
    let opts = DecoupleOptions::default();
    for signs in 0u32..(1 << 4) {
        // Four sign patterns for (α, ψ) per joint, cycled along the chain.
        let q = Angles::from_fn(|j, _| {
            let bit = (signs >> (j % 4)) & 1;
            if bit == 1 {
                l
            } else {
                -l
            }
        });
        let sol = cables_to_joints(&p, &joints_to_cables(&p, &q), &opts)
            .unwrap_or_else(|e| panic!("corner pose {signs:04b} refused: {e}"));
        let err = max_abs_diff(&sol.q, &q);
        assert!(
            err <= ANGLE_TOL,
            "corner {signs:04b}: angle error {err:e} rad"
        );
        assert!(
            sol.residual <= RESIDUAL_TOL,
            "residual {:e} m",
            sol.residual
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 10_000,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// cables_to_joints(joints_to_cables(q)) = q to 1e-12 rad, residual ≤ 1e-12 m.
    #[test]
    fn round_trip_from_the_default_start(q in poses()) {
        let p = RobotParams::default();
        let dl = joints_to_cables(&p, &q);
        let sol = cables_to_joints(&p, &dl, &DecoupleOptions::default());
        prop_assert!(sol.is_ok(), "consistent cables of {:?} refused: {:?}", q, sol);
        let sol = sol.unwrap();
        let err = max_abs_diff(&sol.q, &q);
        prop_assert!(err <= ANGLE_TOL, "angle error {:e} rad at {:?}", err, q);
        prop_assert!(sol.residual <= RESIDUAL_TOL, "residual {:e} m at {:?}", sol.residual, q);
        for (k, r) in sol.joint_residuals.iter().enumerate() {
            prop_assert!(*r <= RESIDUAL_TOL, "joint {} residual {:e} m", k + 1, r);
        }
        // The total residual is the Euclidean combination of the per-joint ones.
        let total = sol.joint_residuals.iter().map(|r| r * r).sum::<f64>().sqrt();
        prop_assert!((sol.residual - total).abs() <= 1e-15 + 1e-12 * total);
    }

    /// The same from an arbitrary start within the limits: the solve converges from any start.
    #[test]
    fn round_trip_from_any_start_within_the_limits(q in poses(), start in poses()) {
        let p = RobotParams::default();
        let dl = joints_to_cables(&p, &q);
        let sol = cables_to_joints_from(&p, &dl, &start, &DecoupleOptions::default());
        prop_assert!(sol.is_ok(), "consistent cables of {:?} from {:?} refused: {:?}", q, start, sol);
        let sol = sol.unwrap();
        let err = max_abs_diff(&sol.q, &q);
        prop_assert!(err <= ANGLE_TOL, "angle error {:e} rad at {:?} from {:?}", err, q, start);
        prop_assert!(sol.residual <= RESIDUAL_TOL, "residual {:e} m", sol.residual);
    }

    /// The solve linearised a tick behind (every angle up to 2e-4 rad off, a joint at 0.2
    /// rad/s for 1 ms) answers anywhere within the limits. What it leaves grows with the
    /// square of the largest offset h: at most 10·h² rad (about 8·h² at worst over 20,000
    /// poses, as the full solve's own unevaluated first step).
    #[test]
    fn the_tangent_a_tick_behind_leaves_the_square_of_the_offset(
        q in poses(),
        off in proptest::array::uniform20(-2e-4..=2e-4f64),
    ) {
        let p = RobotParams::default();
        let l = p.joint_limit();
        let start = (q - Angles::from_column_slice(&off)).map(|v| v.clamp(-l, l));
        let opts = DecoupleOptions { final_step: 1e-3, ..DecoupleOptions::default() };
        let sol = Tangent::at(&p, &start).solve(&p, &joints_to_cables(&p, &q), &opts);
        prop_assert!(sol.is_some(), "declined at {:?} from {:?}", q, start);
        let sol = sol.unwrap();
        let err = max_abs_diff(&sol.q, &q);
        let h = max_abs_diff(&start, &q);
        prop_assert!(err <= 10.0 * h * h + 1e-14, "angle error {:e} rad, h {:e}, at {:?} from {:?}", err, h, q, start);
        prop_assert!(sol.residual <= 1e-8, "misfit {:e} m", sol.residual);
    }
}

/// The smallest case the property above found: joint 10 alone bent to (−25.4°, −34.3°), its
/// solve started at (30.3°, 41.6°), both inside the limits. Gauss–Newton must not stop in the
/// spurious local minimum of the three-cable misfit near (−65°, −57°), outside the limits.
#[test]
fn far_start_on_the_last_joint_converges() {
    let p = RobotParams::default();
    let mut q = Angles::zeros();
    q[18] = -0.4441255007742597;
    q[19] = -0.5988983764302181;
    let mut start = Angles::zeros();
    start[18] = 0.529222912461941;
    start[19] = 0.7268055299172541;
    assert!(start.abs().max() <= p.joint_limit() && q.abs().max() <= p.joint_limit());
    let dl = joints_to_cables(&p, &q);
    let sol =
        cables_to_joints_from(&p, &dl, &start, &DecoupleOptions::default()).unwrap_or_else(|e| {
            panic!("consistent cables refused from a start within the limits: {e}")
        });
    let err = max_abs_diff(&sol.q, &q);
    assert!(err <= ANGLE_TOL, "angle error {err:e} rad");
    assert!(
        sol.residual <= RESIDUAL_TOL,
        "residual {:e} m",
        sol.residual
    );
}

/// The same on joint 1 with round numbers: bent to (40°, 35°), started at (41°, −41°). A
/// Gauss–Newton run that wanders off stops near (54.9°, 67.5°), 13.6 mm from the cables, and the
/// consistent, reachable set is then refused as out of reach.
#[test]
fn far_start_on_the_first_joint_converges() {
    let p = RobotParams::default();
    let mut q = Angles::zeros();
    q[0] = 40f64.to_radians();
    q[1] = 35f64.to_radians();
    let mut start = Angles::zeros();
    start[0] = 41f64.to_radians();
    start[1] = -41f64.to_radians();
    let dl = joints_to_cables(&p, &q);
    let sol =
        cables_to_joints_from(&p, &dl, &start, &DecoupleOptions::default()).unwrap_or_else(|e| {
            panic!("consistent cables refused from a start within the limits: {e}")
        });
    let err = max_abs_diff(&sol.q, &q);
    assert!(err <= ANGLE_TOL, "angle error {err:e} rad");
}

/// Starting at the answer itself must not drift away from it.
#[test]
fn starting_at_the_answer_stays_there() {
    let p = RobotParams::default();
    let q = Angles::from_fn(|j, _| 0.7 * ((j as f64) * 1.3).sin() * p.joint_limit());
    let sol = cables_to_joints_from(
        &p,
        &joints_to_cables(&p, &q),
        &q,
        &DecoupleOptions::default(),
    )
    .unwrap();
    assert!(max_abs_diff(&sol.q, &q) <= ANGLE_TOL);
    assert_eq!(sol.q.len(), ANGLES);
}

/// A far start that once stopped 8e-6 rad short: within the tolerance but not converged.
#[test]
fn a_far_start_that_creeps_is_finished_to_full_precision() {
    let p = RobotParams::default();
    let mut q = Angles::zeros();
    q[4] = 0.546849478041846;
    q[5] = 0.7371100404776929;
    let mut start = Angles::zeros();
    start[4] = -0.6833934976064102;
    start[5] = -0.6224422777562909;
    let dl = joints_to_cables(&p, &q);
    let sol = cables_to_joints_from(&p, &dl, &start, &DecoupleOptions::default()).unwrap();
    assert!(
        (sol.q - q).abs().max() <= 1e-12,
        "{:e}",
        (sol.q - q).abs().max()
    );
}
