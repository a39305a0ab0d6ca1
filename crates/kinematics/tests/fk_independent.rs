//! Forward kinematics against a second, independent formulation: the product of exponentials.
//!
//! Everything here is built from the geometry of docs/model.md, not from the crate's chain walk:
//! - the base frame is Rot(Y, +90°), made here by Rodrigues' formula (local z → world x, local x →
//!   world −z, local y → world y);
//! - at the zero pose joint i (1-based) has its centre Q_i = (pitch·(i−1) + d/2, 0, 0);
//! - module i is Trans(d/2)·RotX(αi)·RotY(ψi)·Trans(d/2)·link: αi turns about the incoming local x,
//!   ψi about the local y after αi. In the product of exponentials every screw is taken at the zero
//!   pose, joints ordered from the base, so α before ψ within a joint:
//!   ω(αi) = R_base·x = world −z, ω(ψi) = R_base·y = world +y, both through Q_i, v = −ω × Q_i;
//! - home tip frame M = (R_base, (10·pitch, 0, 0)) = (Rot(Y, 90°), (2000, 0, 0) mm);
//! - T(q) = e^[S1]q1 ··· e^[S20]q20 · M, each exponential by Rodrigues' formula for twists.
//!
//! A point fixed to module i's disk A (before joint i) moves by the exponentials of joints
//! 1…i−1 only; Q_i is also fixed by joint i's own two rotations; disk B moves with joints 1…i.

use kinematics::fk::{base_rotation, forward, forward_with_jacobian};
use kinematics::{Angles, RobotParams, ANGLES, JOINTS};
use nalgebra::{Matrix3, Matrix4, Vector3};
use proptest::prelude::*;
use proptest::test_runner::Config as ProptestConfig;

const POS_TOL: f64 = 1e-12; // m
const ROT_TOL: f64 = 1e-12; // per matrix entry

fn skew(w: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

/// Rodrigues: rotation by `theta` about the unit axis `w`.
fn rodrigues(w: &Vector3<f64>, theta: f64) -> Matrix3<f64> {
    let k = skew(w);
    Matrix3::identity() + k * theta.sin() + k * k * (1.0 - theta.cos())
}

/// A unit screw of a revolute joint: axis ω (unit), v = −ω × q for a point q on the axis.
#[derive(Clone, Copy, Debug)]
struct Screw {
    w: Vector3<f64>,
    v: Vector3<f64>,
}

impl Screw {
    fn revolute(w: Vector3<f64>, point: Vector3<f64>) -> Self {
        Self {
            w,
            v: -w.cross(&point),
        }
    }

    /// e^[S]θ as a 4×4 matrix: R = Rodrigues, p = (Iθ + (1 − cos θ)[ω] + (θ − sin θ)[ω]²) v.
    fn exp(&self, theta: f64) -> Matrix4<f64> {
        let k = skew(&self.w);
        let r = rodrigues(&self.w, theta);
        let g =
            Matrix3::identity() * theta + k * (1.0 - theta.cos()) + k * k * (theta - theta.sin());
        homogeneous(&r, &(g * self.v))
    }
}

fn homogeneous(r: &Matrix3<f64>, p: &Vector3<f64>) -> Matrix4<f64> {
    let mut m = Matrix4::identity();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(r);
    m.fixed_view_mut::<3, 1>(0, 3).copy_from(p);
    m
}

fn rot(m: &Matrix4<f64>) -> Matrix3<f64> {
    m.fixed_view::<3, 3>(0, 0).into_owned()
}

fn pos(m: &Matrix4<f64>) -> Vector3<f64> {
    m.fixed_view::<3, 1>(0, 3).into_owned()
}

fn apply(m: &Matrix4<f64>, p: &Vector3<f64>) -> Vector3<f64> {
    rot(m) * p + pos(m)
}

/// The arm as screws at the zero pose, from the geometry alone.
struct Poe {
    base: Matrix3<f64>,
    screws: [Screw; ANGLES],
    /// Q_i at the zero pose, m.
    centres: [Vector3<f64>; JOINTS],
    /// Disk A (before joint i) and disk B (after it) origins at the zero pose, m.
    disk_a: [Vector3<f64>; JOINTS],
    disk_b: [Vector3<f64>; JOINTS],
    /// Home tip frame M.
    home: Matrix4<f64>,
}

impl Poe {
    fn new(p: &RobotParams) -> Self {
        let (pitch, d) = (p.pitch(), p.disk_gap());
        let base = rodrigues(&Vector3::y(), std::f64::consts::FRAC_PI_2);
        // The chain's local axes in the world at the zero pose.
        let (local_x, local_y, local_z) = (
            base * Vector3::x(),
            base * Vector3::y(),
            base * Vector3::z(),
        );
        let mut screws = [Screw::revolute(Vector3::zeros(), Vector3::zeros()); ANGLES];
        let mut centres = [Vector3::zeros(); JOINTS];
        let mut disk_a = [Vector3::zeros(); JOINTS];
        let mut disk_b = [Vector3::zeros(); JOINTS];
        for i in 0..JOINTS {
            let a = local_z * (pitch * i as f64);
            let q = a + local_z * (d / 2.0);
            disk_a[i] = a;
            centres[i] = q;
            disk_b[i] = a + local_z * d;
            screws[2 * i] = Screw::revolute(local_x, q);
            screws[2 * i + 1] = Screw::revolute(local_y, q);
        }
        let home = homogeneous(&base, &(local_z * (pitch * JOINTS as f64)));
        Self {
            base,
            screws,
            centres,
            disk_a,
            disk_b,
            home,
        }
    }

    /// e^[S1]q1 ··· e^[Sn]qn for the first `n` angles.
    fn product(&self, q: &Angles, n: usize) -> Matrix4<f64> {
        (0..n).fold(Matrix4::identity(), |t, j| t * self.screws[j].exp(q[j]))
    }

    fn tip(&self, q: &Angles) -> Matrix4<f64> {
        self.product(q, ANGLES) * self.home
    }
}

fn poses() -> impl Strategy<Value = Angles> {
    let l = RobotParams::default().joint_limit();
    proptest::array::uniform20(-l..=l).prop_map(|a| Angles::from_column_slice(&a))
}

fn max_abs3(m: &Matrix3<f64>) -> f64 {
    m.abs().max()
}

/// The screws come out as docs/model.md describes them in words.
#[test]
fn the_screws_are_the_described_axes() {
    let p = RobotParams::default();
    let poe = Poe::new(&p);
    assert!(max_abs3(&(poe.base - base_rotation())) < 1e-15);
    assert!((poe.base * Vector3::z() - Vector3::x()).norm() < 1e-15);
    for i in 0..JOINTS {
        let q = Vector3::new(0.2 * i as f64 + 0.02, 0.0, 0.0);
        assert!((poe.centres[i] - q).norm() < 1e-15);
        assert!((poe.screws[2 * i].w - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-15);
        assert!((poe.screws[2 * i + 1].w - Vector3::y()).norm() < 1e-15);
    }
    assert!((pos(&poe.home) - Vector3::new(2.0, 0.0, 0.0)).norm() < 1e-15);
}

/// The independent formulation reproduces the reference vectors' tips (given to 1e-9 mm), so it
/// is a fair referee for the crate.
#[test]
fn poe_gives_the_reference_tips() {
    let p = RobotParams::default();
    let poe = Poe::new(&p);
    let v1 = Angles::from_fn(|j, _| 0.3 * (0.7 * j as f64 + 0.2).sin());
    let deg = [
        10.0, -5.0, 20.0, 15.0, -30.0, 25.0, 5.0, -10.0, 0.0, 0.0, 40.0, -40.0, 12.0, 3.0, -7.0,
        8.0, 30.0, -20.0, 1.0, 2.0,
    ];
    let v2 = Angles::from_fn(|j, _| f64::to_radians(deg[j]));
    for (q, mm) in [
        (
            v1,
            Vector3::new(1865.078700593, -363.275335157, -434.489887153),
        ),
        (
            v2,
            Vector3::new(1423.254931026, -848.641640868, 71.096025499),
        ),
    ] {
        let tip = pos(&poe.tip(&q)) * 1e3;
        assert!(
            (tip - mm).abs().max() < 2e-9,
            "PoE tip {tip:?} mm vs reference {mm:?}"
        );
    }
}

/// One pose: tip frame, every joint centre and every disk frame, crate vs PoE. Returns the worst
/// position and rotation misfits.
fn compare(p: &RobotParams, poe: &Poe, q: &Angles) -> (f64, f64) {
    let f = forward(p, q);
    let t = poe.tip(q);
    let mut dpos = (f.tip.origin - pos(&t)).abs().max();
    let mut drot = max_abs3(&(f.tip.rotation - rot(&t)));
    for i in 0..JOINTS {
        let before = poe.product(q, 2 * i);
        let after = poe.product(q, 2 * i + 2);
        dpos = dpos.max(
            (f.joint_centres[i] - apply(&before, &poe.centres[i]))
                .abs()
                .max(),
        );
        // Q_i is a fixed point of joint i's own rotations.
        dpos = dpos.max(
            (f.joint_centres[i] - apply(&after, &poe.centres[i]))
                .abs()
                .max(),
        );
        let a = &f.disks[2 * i];
        dpos = dpos.max((a.origin - apply(&before, &poe.disk_a[i])).abs().max());
        drot = drot.max(max_abs3(&(a.rotation - rot(&before) * poe.base)));
        let b = &f.disks[2 * i + 1];
        dpos = dpos.max((b.origin - apply(&after, &poe.disk_b[i])).abs().max());
        drot = drot.max(max_abs3(&(b.rotation - rot(&after) * poe.base)));
    }
    (dpos, drot)
}

#[test]
fn straight_pose_matches_poe() {
    let p = RobotParams::default();
    let (dpos, drot) = compare(&p, &Poe::new(&p), &Angles::zeros());
    assert!(dpos <= POS_TOL && drot <= ROT_TOL, "{dpos:e} m, {drot:e}");
}

/// Each angle alone, at ±30°: a swapped axis, a wrong sign or a wrong centre shows up here
/// with the angle named.
#[test]
fn single_angles_match_poe() {
    let p = RobotParams::default();
    let poe = Poe::new(&p);
    for j in 0..ANGLES {
        for a in [-30f64, 30.0] {
            let mut q = Angles::zeros();
            q[j] = a.to_radians();
            let (dpos, drot) = compare(&p, &poe, &q);
            assert!(
                dpos <= POS_TOL && drot <= ROT_TOL,
                "Theta{} = {a}°: {dpos:e} m, {drot:e}",
                j + 1
            );
        }
    }
}

/// The tip Jacobian from the PoE: joint j's spatial twist is Ad(e^[S1]q1 ··· e^[S(j−1)]q(j−1))·Sj
/// = (ω_s, v_s) with ω_s = R ω, v_s = R v + p × R ω; the tip point moves at v_s + ω_s × p_tip.
fn poe_tip_jacobian(poe: &Poe, q: &Angles) -> kinematics::TipJacobian {
    let tip = pos(&poe.tip(q));
    let mut jac = kinematics::TipJacobian::zeros();
    let mut t = Matrix4::identity();
    for j in 0..ANGLES {
        let (r, p) = (rot(&t), pos(&t));
        let ws = r * poe.screws[j].w;
        let vs = r * poe.screws[j].v + p.cross(&ws);
        let lin = vs + ws.cross(&tip);
        jac.fixed_view_mut::<3, 1>(0, j).copy_from(&lin);
        jac.fixed_view_mut::<3, 1>(3, j).copy_from(&ws);
        t *= poe.screws[j].exp(q[j]);
    }
    jac
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 1_000,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// Tip frame, joint centres and disk frames of `forward` equal the PoE's.
    #[test]
    fn forward_matches_poe(q in poses()) {
        let p = RobotParams::default();
        let (dpos, drot) = compare(&p, &Poe::new(&p), &q);
        prop_assert!(dpos <= POS_TOL, "position misfit {:e} m at {:?}", dpos, q);
        prop_assert!(drot <= ROT_TOL, "rotation misfit {:e} at {:?}", drot, q);
    }

    /// The crate's tip Jacobian equals the PoE spatial twists converted to the tip point.
    #[test]
    fn tip_jacobian_matches_poe_twists(q in poses()) {
        let p = RobotParams::default();
        let poe = Poe::new(&p);
        let (_, jac) = forward_with_jacobian(&p, &q);
        let reference = poe_tip_jacobian(&poe, &q);
        let lin = (jac.fixed_rows::<3>(0) - reference.fixed_rows::<3>(0)).abs().max();
        let ang = (jac.fixed_rows::<3>(3) - reference.fixed_rows::<3>(3)).abs().max();
        prop_assert!(lin <= POS_TOL, "linear columns misfit {:e} m/rad at {:?}", lin, q);
        prop_assert!(ang <= ROT_TOL, "angular columns misfit {:e} at {:?}", ang, q);
    }
}
