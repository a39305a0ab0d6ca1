//! The analytic Jacobians against central differences of the maps they differentiate.
//!
//! - Cable Jacobian (30×20, m/rad) against `joints_to_cables`; the cable rates of joint rates
//!   against it.
//! - Tip geometric Jacobian (6×20): linear rows against the tip position, angular rows against
//!   the rotation, `ω_j ≈ vee(log(R(q + h e_j) · R(q − h e_j)ᵀ)) / (2h)` (world frame: Ṙ Rᵀ = [ω]).
//!
//! On the rotation: `Rotation3::scaled_axis()` takes the angle from `acos((tr R − 1)/2)`, which for
//! the tiny rotation 2h = 2e-6 rad loses about ε_machine/θ ≈ 1e-10 rad, i.e. a relative error
//! 1e-10/2e-6 ≈ 5e-5 in ω: far too coarse. So the angular rows are checked twice: at h = 1e-6
//! with a log that takes the angle from `atan2(|vee(R − Rᵀ)|/2, (tr R − 1)/2)` (exact to rounding
//! for small angles; itself checked against `scaled_axis` at moderate angles), and with
//! `scaled_axis` at h = 1e-3. A larger step costs nothing here: moving one angle alone turns the
//! tip frame about a fixed world axis, R(q + t e_j) = exp(t[ω_j]) R(q), so the quotient
//! R(q + h e_j) R(q − h e_j)ᵀ is exactly exp(2h[ω_j]) and the difference has no truncation error.
//!
//! Step h = 1e-6 rad. The central difference errs by O(h²)·|third derivative| (about 1e-13 here)
//! plus rounding, about ε_machine·|value|/h (≈ 2e-16 · 2 m / 1e-6 ≈ 5e-10 for the tip, less for the
//! cables); the tolerance 1e-8 × scale (scale = max(1, largest entry)) leaves a wide margin while
//! a wrong sign, a swapped column or a missing term (all ≥ 1e-4 here) is caught at once.

use kinematics::cables::{
    cable_jacobian, joints_to_cables, joints_to_cables_with_jacobian, joints_to_cables_with_rates,
};
use kinematics::fk::{forward, forward_with_jacobian};
use kinematics::{Angles, RobotParams, ANGLES, CABLES};
use nalgebra::{Matrix3, Rotation3, Vector3};
use proptest::prelude::*;
use proptest::test_runner::Config as ProptestConfig;

const H: f64 = 1e-6;
const REL_TOL: f64 = 1e-8;

fn poses() -> impl Strategy<Value = Angles> {
    let l = RobotParams::default().joint_limit();
    proptest::array::uniform20(-l..=l).prop_map(|a| Angles::from_column_slice(&a))
}

fn bump(q: &Angles, j: usize, h: f64) -> Angles {
    let mut x = *q;
    x[j] += h;
    x
}

/// Largest |analytic − central difference| of the cable Jacobian and the tolerance for it.
fn cable_jacobian_misfit(p: &RobotParams, q: &Angles) -> (f64, f64) {
    let (_, jac) = joints_to_cables_with_jacobian(p, q);
    let mut worst = 0.0f64;
    let mut scale = 1.0f64;
    for j in 0..ANGLES {
        let fd = (joints_to_cables(p, &bump(q, j, H)) - joints_to_cables(p, &bump(q, j, -H)))
            / (2.0 * H);
        for c in 0..CABLES {
            worst = worst.max((jac[(c, j)] - fd[c]).abs());
            scale = scale.max(fd[c].abs());
        }
    }
    (worst, REL_TOL * scale)
}

/// The rotation vector of a rotation matrix (angle < π), precise for small angles.
fn log_so3(r: &Matrix3<f64>) -> Vector3<f64> {
    let s = 0.5
        * Vector3::new(
            r[(2, 1)] - r[(1, 2)],
            r[(0, 2)] - r[(2, 0)],
            r[(1, 0)] - r[(0, 1)],
        );
    let sin = s.norm();
    if sin == 0.0 {
        return Vector3::zeros();
    }
    let cos = 0.5 * (r.trace() - 1.0);
    s * (sin.atan2(cos) / sin)
}

/// Central-difference angular velocity of the tip frame for angle j, step `h`, with `log` the
/// rotation vector of a rotation matrix.
fn fd_omega_with(
    p: &RobotParams,
    q: &Angles,
    j: usize,
    h: f64,
    log: impl Fn(Matrix3<f64>) -> Vector3<f64>,
) -> Vector3<f64> {
    let rp: Matrix3<f64> = forward(p, &bump(q, j, h)).tip.rotation;
    let rm: Matrix3<f64> = forward(p, &bump(q, j, -h)).tip.rotation;
    log(rp * rm.transpose()) / (2.0 * h)
}

fn fd_omega(p: &RobotParams, q: &Angles, j: usize) -> Vector3<f64> {
    fd_omega_with(p, q, j, H, |r| log_so3(&r))
}

/// ω from nalgebra's `scaled_axis`, at the step where its acos is precise enough.
fn fd_omega_nalgebra(p: &RobotParams, q: &Angles, j: usize) -> Vector3<f64> {
    fd_omega_with(p, q, j, 1e-3, |r| {
        Rotation3::from_matrix_unchecked(r).scaled_axis()
    })
}

/// Largest misfit of the linear and of the angular rows of the tip Jacobian, and the tolerances.
fn tip_jacobian_misfit(p: &RobotParams, q: &Angles) -> ((f64, f64), (f64, f64)) {
    let (_, jac) = forward_with_jacobian(p, q);
    let (mut lin, mut ang) = (0.0f64, 0.0f64);
    let (mut lin_scale, mut ang_scale) = (1.0f64, 1.0f64);
    for j in 0..ANGLES {
        let v = (forward(p, &bump(q, j, H)).tip.origin - forward(p, &bump(q, j, -H)).tip.origin)
            / (2.0 * H);
        let w = fd_omega(p, q, j);
        let wn = fd_omega_nalgebra(p, q, j);
        for k in 0..3 {
            lin = lin.max((jac[(k, j)] - v[k]).abs());
            ang = ang
                .max((jac[(3 + k, j)] - w[k]).abs())
                .max((jac[(3 + k, j)] - wn[k]).abs());
            lin_scale = lin_scale.max(v[k].abs());
            ang_scale = ang_scale.max(w[k].abs());
        }
    }
    ((lin, REL_TOL * lin_scale), (ang, REL_TOL * ang_scale))
}

#[test]
fn cable_jacobian_at_the_straight_pose() {
    let p = RobotParams::default();
    let (err, tol) = cable_jacobian_misfit(&p, &Angles::zeros());
    assert!(err <= tol, "cable Jacobian misfit {err:e} m/rad > {tol:e}");
}

#[test]
fn tip_jacobian_at_the_straight_pose() {
    let p = RobotParams::default();
    let ((lin, lt), (ang, at)) = tip_jacobian_misfit(&p, &Angles::zeros());
    assert!(lin <= lt, "linear rows misfit {lin:e} m/rad > {lt:e}");
    assert!(ang <= at, "angular rows misfit {ang:e} > {at:e}");
}

/// The hand-written log agrees with nalgebra's where nalgebra's is precise (moderate angles), and
/// with the exact rotation vector of small rotations built from it.
#[test]
fn the_small_angle_log_is_right() {
    for (axis, angle) in [
        (Vector3::new(1.0, 2.0, -0.5), 0.3),
        (Vector3::new(-0.2, 0.1, 1.0), 2.5),
        (Vector3::new(0.0, 1.0, 0.0), 1.0),
        (Vector3::new(0.6, -0.8, 0.1), 2e-6),
    ] {
        let w = axis.normalize() * angle;
        let r = *Rotation3::new(w).matrix();
        let mine = log_so3(&r);
        assert!(
            (mine - w).norm() <= 1e-15 * (1.0 + angle) + 1e-12 * angle,
            "{mine:?} vs {w:?}"
        );
        if angle > 0.1 {
            let theirs = Rotation3::from_matrix_unchecked(r).scaled_axis();
            assert!((mine - theirs).norm() <= 1e-13, "{mine:?} vs {theirs:?}");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 300,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// ∂ΔL/∂q from `joints_to_cables_with_jacobian` is the derivative of `joints_to_cables`.
    #[test]
    fn cable_jacobian_matches_central_differences(q in poses()) {
        let p = RobotParams::default();
        let (err, tol) = cable_jacobian_misfit(&p, &q);
        prop_assert!(err <= tol, "cable Jacobian misfit {:e} m/rad > {:e} at {:?}", err, tol, q);
    }

    /// The values that come with the Jacobian are the plain map's, and `cable_jacobian` is the
    /// same matrix; cables of joint k do not depend on later joints (lower block-triangular).
    #[test]
    fn cable_jacobian_companions_agree(q in poses()) {
        let p = RobotParams::default();
        let (dl, jac) = joints_to_cables_with_jacobian(&p, &q);
        prop_assert!((dl - joints_to_cables(&p, &q)).abs().max() <= 1e-15);
        prop_assert_eq!(jac, cable_jacobian(&p, &q));
        for c in 0..CABLES {
            for j in 2 * (c / 3 + 1)..ANGLES {
                prop_assert_eq!(jac[(c, j)], 0.0, "cable {} depends on angle {}", c + 1, j + 1);
            }
        }
    }

    /// The cable rates that come without the Jacobian are the Jacobian's times the joint rates,
    /// and the lengths with them the plain map's.
    #[test]
    fn cable_rates_are_the_jacobian_times_the_joint_rates(q in poses(), qd in poses()) {
        let p = RobotParams::default();
        let (dl, rate) = joints_to_cables_with_rates(&p, &q, &qd);
        prop_assert!((dl - joints_to_cables(&p, &q)).abs().max() <= 1e-15);
        let expected = cable_jacobian(&p, &q) * qd;
        let err = (rate - expected).abs().max();
        let tol = 1e-14 * expected.abs().max().max(1.0);
        prop_assert!(err <= tol, "cable rates misfit {:e} m/s > {:e} at {:?}, {:?}", err, tol, q, qd);
    }

    /// Linear rows: d(tip)/dq; angular rows: the world angular velocity of the tip frame.
    #[test]
    fn tip_jacobian_matches_central_differences(q in poses()) {
        let p = RobotParams::default();
        let ((lin, lt), (ang, at)) = tip_jacobian_misfit(&p, &q);
        prop_assert!(lin <= lt, "linear rows misfit {:e} m/rad > {:e} at {:?}", lin, lt, q);
        prop_assert!(ang <= at, "angular rows misfit {:e} > {:e} at {:?}", ang, at, q);
    }

    /// `forward_with_jacobian` returns the same frames as `forward`.
    #[test]
    fn frames_with_the_jacobian_are_the_plain_ones(q in poses()) {
        let p = RobotParams::default();
        prop_assert_eq!(forward_with_jacobian(&p, &q).0, forward(&p, &q));
    }
}
