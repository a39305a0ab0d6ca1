//! The damped least-squares IK step.
//!
//! `dq = J#·e + (I − J#·J)·z`, `J# = Jᵀ (J Jᵀ + λ² I)⁻¹`. With the SVD J = U Σ Vᵀ,
//! J# = V diag(σ_i / (σ_i² + λ²)) Uᵀ, and σ/(σ² + λ²) ≤ 1/(2λ) (since σ² + λ² ≥ 2σλ), so for
//! λ > 0 every step obeys |J# e| ≤ |e| / (2λ), however singular J is. At the straight pose the
//! tip cannot move along the arm (every joint's axis is ⟂ to the arm and the lever is along it,
//! so the x row of the position Jacobian is zero, σ_min = 0) and the damping is λmax.
//! Away from singularity (σ_min ≥ ε) λ = 0 and the step is the plain pseudo-inverse
//! Jᵀ(JJᵀ)⁻¹e, and the null-space term moves the joints without moving the tip to first order.

use kinematics::fk::{forward, forward_with_jacobian};
use kinematics::ik::{centring_motion, dls_step, position_step, DlsOptions};
use kinematics::{Angles, RobotParams, ANGLES};
use nalgebra::{DMatrix, DVector, SMatrix, SVector, Vector3};
use proptest::prelude::*;
use proptest::test_runner::Config as ProptestConfig;

type PosJacobian = SMatrix<f64, 3, ANGLES>;

fn position_jacobian(p: &RobotParams, q: &Angles) -> PosJacobian {
    forward_with_jacobian(p, q)
        .1
        .fixed_rows::<3>(0)
        .into_owned()
}

/// Jᵀ (J Jᵀ + λ² I)⁻¹ e, solved by LU, independently of the crate's Cholesky.
fn damped_step<const M: usize>(
    jac: &SMatrix<f64, M, ANGLES>,
    e: &SVector<f64, M>,
    lambda: f64,
) -> Angles {
    let j = DMatrix::from_column_slice(M, ANGLES, jac.as_slice());
    let a = &j * j.transpose() + DMatrix::identity(M, M) * (lambda * lambda);
    let y = a
        .lu()
        .solve(&DVector::from_column_slice(e.as_slice()))
        .expect("regular");
    Angles::from_column_slice((j.transpose() * y).as_slice())
}

/// A bent pose, away from the singularity: reference vector 1.
fn bent_pose() -> Angles {
    Angles::from_fn(|j, _| 0.3 * (0.7 * j as f64 + 0.2).sin())
}

fn straight_target(p: &RobotParams) -> Vector3<f64> {
    forward(p, &Angles::zeros()).tip.origin + Vector3::new(-5e-3, 20e-3, 10e-3)
}

#[test]
fn straight_pose_is_singular_along_the_arm() {
    let p = RobotParams::default();
    let jp = position_jacobian(&p, &Angles::zeros());
    assert_eq!(
        jp.row(0).abs().max(),
        0.0,
        "the tip moves along the straight arm"
    );
    let sigma = jp.svd(false, false).singular_values.min();
    assert!(sigma <= 1e-12, "σ_min = {sigma:e}");
}

/// The first DLS step at the straight pose: finite, damped by λmax, bounded by |e|/(2λ), and the
/// damped least-squares solution itself.
#[test]
fn straight_pose_step_is_finite_and_bounded() {
    let p = RobotParams::default();
    let opts = DlsOptions::default();
    let q = Angles::zeros();
    let target = straight_target(&p);
    let s = position_step(&p, &q, &target, &Angles::zeros(), &opts);
    assert!(s.step.dq.iter().all(|v| v.is_finite()), "{:?}", s.step.dq);
    assert!(s.q.iter().all(|v| v.is_finite()));
    assert!((s.error - Vector3::new(-5e-3, 20e-3, 10e-3)).norm() <= 1e-15);
    assert!(s.step.sigma_min <= 1e-9, "σ_min = {:e}", s.step.sigma_min);
    assert!(
        (s.step.damping - opts.max_damping).abs() <= 1e-9 * opts.max_damping,
        "damping {} at a singularity, λmax = {}",
        s.step.damping,
        opts.max_damping
    );
    let bound = s.error.norm() / (2.0 * s.step.damping);
    let size = s.step.dq.norm();
    assert!(
        size <= bound,
        "|dq| = {size} rad above |e|/(2λ) = {bound} rad"
    );
    let jp = position_jacobian(&p, &q);
    let expected = damped_step(&jp, &s.error, s.step.damping);
    assert!((s.step.dq - expected).abs().max() <= 1e-12);
    assert_eq!(s.q, q + s.step.dq);
}

/// Iterating the step from the straight pose reaches a target that needs the arm to bend.
#[test]
fn straight_pose_iteration_reaches_the_target() {
    let p = RobotParams::default();
    let opts = DlsOptions::default();
    let target = straight_target(&p);
    let mut q = Angles::zeros();
    for _ in 0..200 {
        let s = position_step(&p, &q, &target, &Angles::zeros(), &opts);
        assert!(s.q.iter().all(|v| v.is_finite()));
        if s.step.damping > 0.0 {
            let bound = s.error.norm() / (2.0 * s.step.damping);
            assert!(
                s.step.dq.norm() <= bound * (1.0 + 1e-12),
                "step above |e|/(2λ)"
            );
        }
        q = s.q;
    }
    let miss = (forward(&p, &q).tip.origin - target).norm();
    assert!(
        miss < 1e-9,
        "tip misses the target by {miss:e} m after 200 steps"
    );
    assert!(
        q.abs().max() <= p.joint_limit(),
        "the solution left the joint limits: {q:?}"
    );
}

/// Away from singularity, with no null motion, the step is Jᵀ(JJᵀ)⁻¹e.
#[test]
fn bent_pose_step_is_the_pseudo_inverse() {
    let p = RobotParams::default();
    let opts = DlsOptions::default();
    let q = bent_pose();
    let target = forward(&p, &q).tip.origin + Vector3::new(10e-3, -20e-3, 15e-3);
    let s = position_step(&p, &q, &target, &Angles::zeros(), &opts);
    assert!(
        s.step.sigma_min >= opts.singular_threshold,
        "pose too close to singular"
    );
    assert_eq!(s.step.damping, 0.0);
    let jp = position_jacobian(&p, &q);
    let expected = damped_step(&jp, &s.error, 0.0);
    let err = (s.step.dq - expected).abs().max();
    assert!(
        err <= 1e-12,
        "DLS step differs from the pseudo-inverse by {err:e} rad"
    );
    // The same through nalgebra's SVD pseudo-inverse.
    let pinv = jp.pseudo_inverse(1e-12).unwrap();
    assert!((s.step.dq - pinv * s.error).abs().max() <= 1e-12);
    // An undamped step achieves the task to first order.
    assert!((jp * s.step.dq - s.error).norm() <= 1e-14);
}

/// With λ = 0 the null-space term does not change the tip to first order, and it is the
/// projection (I − J⁺J) z of the requested motion.
#[test]
fn null_motion_does_not_move_the_tip() {
    let p = RobotParams::default();
    let opts = DlsOptions::default();
    let q = bent_pose();
    let target = forward(&p, &q).tip.origin + Vector3::new(-3e-3, 4e-3, 2e-3);
    let zero = Angles::zeros();
    for z in [
        centring_motion(&p, &q, 0.5),
        Angles::from_fn(|j, _| 0.05 * (1.9 * j as f64).cos()),
    ] {
        let plain = position_step(&p, &q, &target, &zero, &opts);
        let with = position_step(&p, &q, &target, &z, &opts);
        assert_eq!(with.step.damping, 0.0);
        let jp = position_jacobian(&p, &q);
        let diff = with.step.dq - plain.step.dq;
        let tip_motion = (jp * diff).norm();
        assert!(
            tip_motion <= 1e-14,
            "null motion moves the tip by {tip_motion:e} m/step"
        );
        let pinv = jp.pseudo_inverse(1e-12).unwrap();
        let projected = z - pinv * (jp * z);
        assert!((diff - projected).abs().max() <= 1e-12);
        // The projection removes at most a 3-D part of z; most of it is left.
        assert!(diff.norm() > 0.1 * z.norm(), "the null motion was dropped");
    }
}

/// Centring pulls toward zero with gradient of −½Σ(q/limit)², scaled by the gain.
#[test]
fn centring_motion_points_home() {
    let p = RobotParams::default();
    let q = bent_pose();
    let z = centring_motion(&p, &q, 2.0);
    let l = p.joint_limit();
    for j in 0..ANGLES {
        assert!((z[j] + 2.0 * q[j] / (l * l)).abs() <= 1e-15);
    }
}

fn poses() -> impl Strategy<Value = Angles> {
    let l = RobotParams::default().joint_limit();
    proptest::array::uniform20(-l..=l).prop_map(|a| Angles::from_column_slice(&a))
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 300,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// At any pose, for the 3-D position task and the 6-D full task: σ_min is the smallest
    /// singular value, λ follows the documented law, the step is the damped least-squares
    /// solution plus the projected null motion, and it obeys |J#(e − Jz)| ≤ |e − Jz|/(2λ).
    #[test]
    fn dls_step_is_the_damped_solution(
        q in poses(),
        e3 in proptest::array::uniform3(-0.05..0.05f64),
        w3 in proptest::array::uniform3(-0.1..0.1f64),
        zs in proptest::array::uniform20(-0.1..0.1f64),
    ) {
        let p = RobotParams::default();
        let opts = DlsOptions::default();
        let z = Angles::from_column_slice(&zs);
        let (_, jac) = forward_with_jacobian(&p, &q);
        let jp = jac.fixed_rows::<3>(0).into_owned();
        let e = Vector3::from(e3);
        let e6 = SVector::<f64, 6>::from_iterator(e3.into_iter().chain(w3));

        let s3 = dls_step(&jp, &e, &z, &opts);
        let s6 = dls_step(&jac, &e6, &z, &opts);
        let sig3 = jp.svd(false, false).singular_values.min();
        let sig6 = jac.svd(false, false).singular_values.min();
        prop_assert!((s3.sigma_min - sig3).abs() <= 1e-9, "σ_min {} vs SVD {}", s3.sigma_min, sig3);
        prop_assert!((s6.sigma_min - sig6).abs() <= 1e-9, "σ_min {} vs SVD {}", s6.sigma_min, sig6);
        for (s, sig) in [(&s3, sig3), (&s6, sig6)] {
            let eps = opts.singular_threshold;
            let lam = if sig < eps { opts.max_damping * (1.0 - (sig / eps).powi(2)).sqrt() } else { 0.0 };
            prop_assert!((s.damping - lam).abs() <= 1e-6 * opts.max_damping, "λ {} vs {}", s.damping, lam);
        }
        let expected3 = z + damped_step(&jp, &(e - jp * z), s3.damping);
        let expected6 = z + damped_step(&jac, &(e6 - jac * z), s6.damping);
        prop_assert!((s3.dq - expected3).abs().max() <= 1e-10);
        prop_assert!((s6.dq - expected6).abs().max() <= 1e-10);
        if s3.damping > 0.0 {
            let r = e - jp * z;
            prop_assert!((s3.dq - z).norm() <= r.norm() / (2.0 * s3.damping) * (1.0 + 1e-12));
        }
    }
}
