//! Forward kinematics: every disk frame, every joint centre and the tip, and the tip's 6×20
//! geometric Jacobian.
//!
//! The world has the base at the origin and the chain's local +z along world +x (base frame
//! `Rot(Y, +90°)`). Module i is `Trans(0,0,d/2) · Rot(X, αi) · Rot(Y, ψi) · Trans(0,0,d/2) ·
//! Trans(0,0, pitch − d)`: disk A of joint i, the joint centre Q_i, disk B, then the rigid link.
//! See docs/model.md.

use crate::joint::all_trig;
use crate::{Angles, RobotParams, TipJacobian, JOINTS};
use nalgebra::{Isometry3, Matrix3, Matrix4, Rotation3, Translation3, UnitQuaternion, Vector3};

/// A rigid frame in the world: rotation (columns are the frame's axes) and origin (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    pub rotation: Matrix3<f64>,
    pub origin: Vector3<f64>,
}

impl Frame {
    /// The 4×4 homogeneous matrix of this frame.
    pub fn to_homogeneous(&self) -> Matrix4<f64> {
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.rotation);
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.origin);
        m
    }

    /// This frame as an nalgebra isometry.
    pub fn to_isometry(&self) -> Isometry3<f64> {
        let rot =
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(self.rotation));
        Isometry3::from_parts(Translation3::from(self.origin), rot)
    }
}

/// The base frame's rotation in the world, `Rot(Y, +90°)`: local z → world x, local x → world −z.
pub fn base_rotation() -> Matrix3<f64> {
    Matrix3::new(0.0, 0.0, 1.0, 0.0, 1.0, 0.0, -1.0, 0.0, 0.0)
}

/// Every frame of the arm for one pose, world coordinates, m.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmFrames {
    /// Disk frames in chain order: `disks[2i]` is disk A before joint i+1, `disks[2i+1]` disk B
    /// after it (0-based i).
    pub disks: [Frame; 2 * JOINTS],
    /// Joint centres Q_1 … Q_10.
    pub joint_centres: [Vector3<f64>; JOINTS],
    /// The tip frame (end of the last link).
    pub tip: Frame,
}

impl ArmFrames {
    /// The body's centre line for clearance: base origin, Q_1 … Q_10, tip (12 points, m).
    pub fn body_polyline(&self) -> [Vector3<f64>; JOINTS + 2] {
        polyline(&self.joint_centres, &self.tip.origin)
    }
}

/// Forward kinematics of every frame.
pub fn forward(p: &RobotParams, q: &Angles) -> ArmFrames {
    let mut disks = [BLANK; 2 * JOINTS];
    let mut joint_centres = [Vector3::zeros(); JOINTS];
    let tip = walk(p, q, Some(&mut disks), &mut joint_centres, None);
    ArmFrames {
        disks,
        joint_centres,
        tip,
    }
}

/// Forward kinematics of every frame and the tip's geometric Jacobian (rows: linear velocity,
/// then angular velocity, both in world coordinates, per rad of each angle).
pub fn forward_with_jacobian(p: &RobotParams, q: &Angles) -> (ArmFrames, TipJacobian) {
    let mut disks = [BLANK; 2 * JOINTS];
    let mut joint_centres = [Vector3::zeros(); JOINTS];
    let mut axes = [Vector3::zeros(); 2 * JOINTS];
    let tip = walk(p, q, Some(&mut disks), &mut joint_centres, Some(&mut axes));
    let jac = jacobian(&joint_centres, &axes, &tip.origin);
    let frames = ArmFrames {
        disks,
        joint_centres,
        tip,
    };
    (frames, jac)
}

/// What a control tick needs: the body's joint centres, the tip frame and the tip Jacobian.
#[derive(Debug, Clone, PartialEq)]
pub struct TipState {
    /// Joint centres Q_1 … Q_10, m.
    pub joint_centres: [Vector3<f64>; JOINTS],
    /// The tip frame.
    pub tip: Frame,
    /// The tip's geometric Jacobian, as in [`forward_with_jacobian`].
    pub jacobian: TipJacobian,
}

impl TipState {
    /// The body's centre line: base origin, Q_1 … Q_10, tip (12 points, m).
    pub fn body_polyline(&self) -> [Vector3<f64>; JOINTS + 2] {
        polyline(&self.joint_centres, &self.tip.origin)
    }
}

/// The lean forward kinematics of the control loop: joint centres, tip and tip Jacobian, without
/// the disk frames.
pub fn tip_state(p: &RobotParams, q: &Angles) -> TipState {
    let mut joint_centres = [Vector3::zeros(); JOINTS];
    let mut axes = [Vector3::zeros(); 2 * JOINTS];
    let tip = walk(p, q, None, &mut joint_centres, Some(&mut axes));
    let jacobian = jacobian(&joint_centres, &axes, &tip.origin);
    TipState {
        joint_centres,
        tip,
        jacobian,
    }
}

/// The body's centre line alone (base origin, Q_1 … Q_10, tip; 12 points, m), as
/// [`ArmFrames::body_polyline`] without the disk frames.
pub fn body_polyline(p: &RobotParams, q: &Angles) -> [Vector3<f64>; JOINTS + 2] {
    let mut joint_centres = [Vector3::zeros(); JOINTS];
    let tip = walk(p, q, None, &mut joint_centres, None);
    polyline(&joint_centres, &tip.origin)
}

/// The tip frame alone.
pub fn tip(p: &RobotParams, q: &Angles) -> Frame {
    let mut joint_centres = [Vector3::zeros(); JOINTS];
    walk(p, q, None, &mut joint_centres, None)
}

const BLANK: Frame = Frame {
    rotation: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
    origin: Vector3::new(0.0, 0.0, 0.0),
};

fn polyline(centres: &[Vector3<f64>; JOINTS], tip: &Vector3<f64>) -> [Vector3<f64>; JOINTS + 2] {
    let mut pts = [Vector3::zeros(); JOINTS + 2];
    pts[1..=JOINTS].copy_from_slice(centres);
    pts[JOINTS + 1] = *tip;
    pts
}

/// Column j of a revolute axis ω through Q: (ω × (tip − Q), ω).
#[inline(always)]
fn jacobian(
    centres: &[Vector3<f64>; JOINTS],
    axes: &[Vector3<f64>; 2 * JOINTS],
    tip: &Vector3<f64>,
) -> TipJacobian {
    let mut jac = TipJacobian::zeros();
    for (j, axis) in axes.iter().enumerate() {
        let lever = tip - centres[j / 2];
        let lin = axis.cross(&lever);
        let col = [lin.x, lin.y, lin.z, axis.x, axis.y, axis.z];
        jac.column_mut(j).copy_from_slice(&col);
    }
    jac
}

/// Walks the chain once: fills the joint centres, and if asked the disk frames and each joint's
/// two rotation axes (world); returns the tip frame.
#[inline(always)]
fn walk(
    p: &RobotParams,
    q: &Angles,
    mut disks: Option<&mut [Frame; 2 * JOINTS]>,
    centres: &mut [Vector3<f64>; JOINTS],
    mut axes: Option<&mut [Vector3<f64>; 2 * JOINTS]>,
) -> Frame {
    let half = 0.5 * p.disk_gap();
    let link = p.pitch() - p.disk_gap();
    let mut rot = base_rotation();
    let mut origin = Vector3::zeros();
    let trig = all_trig(q);
    for (i, t) in trig.iter().enumerate() {
        if let Some(d) = disks.as_deref_mut() {
            d[2 * i] = Frame {
                rotation: rot,
                origin,
            };
        }
        let centre = origin + rot.column(2) * half;
        if let Some(a) = axes.as_deref_mut() {
            // Rot(X, α) first: its axis is the incoming x; then Rot(Y, ψ) about the new y.
            a[2 * i] = rot.column(0).into_owned();
            a[2 * i + 1] = rot * Vector3::new(0.0, t.ca, t.sa);
        }
        rot = compose(&rot, t);
        let z = rot.column(2).into_owned();
        let disk_b = centre + z * half;
        if let Some(d) = disks.as_deref_mut() {
            d[2 * i + 1] = Frame {
                rotation: rot,
                origin: disk_b,
            };
        }
        centres[i] = centre;
        origin = disk_b + z * link;
    }
    Frame {
        rotation: rot,
        origin,
    }
}

/// `rot · Rot(X, α) · Rot(Y, ψ)`, written out: the joint rotation has a zero entry and shared
/// products, which a general 3×3 product does not know.
#[inline(always)]
fn compose(rot: &Matrix3<f64>, t: &crate::joint::JointTrig) -> Matrix3<f64> {
    let (ca, sa, cp, sp) = (t.ca, t.sa, t.cp, t.sp);
    let c0 = rot.column(0);
    let c1 = rot.column(1);
    let c2 = rot.column(2);
    // Rot(X,α): y' = cα·y + sα·z, z' = −sα·y + cα·z (as columns).
    let y1 = c1 * ca + c2 * sa;
    let z1 = c2 * ca - c1 * sa;
    // Rot(Y,ψ): x'' = cψ·x − sψ·z', z'' = sψ·x + cψ·z'.
    let x2 = c0 * cp - z1 * sp;
    let z2 = c0 * sp + z1 * cp;
    Matrix3::from_columns(&[x2, y1, z2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_arm_points_along_x() {
        let p = RobotParams::default();
        let f = forward(&p, &Angles::zeros());
        assert!((f.tip.origin - Vector3::new(2.0, 0.0, 0.0)).norm() < 1e-15);
        for (i, c) in f.joint_centres.iter().enumerate() {
            let x = 0.2 * i as f64 + 0.02;
            assert!((c - Vector3::new(x, 0.0, 0.0)).norm() < 1e-15);
        }
    }

    #[test]
    fn the_lean_state_is_the_full_one() {
        let p = RobotParams::default();
        let q = Angles::from_fn(|j, _| 0.5 * (1.1 * j as f64).cos());
        let (frames, jac) = forward_with_jacobian(&p, &q);
        let state = tip_state(&p, &q);
        assert_eq!(state.jacobian, jac);
        assert_eq!(state.tip, frames.tip);
        assert_eq!(state.body_polyline(), frames.body_polyline());
        assert_eq!(tip(&p, &q), frames.tip);
    }

    #[test]
    fn positive_alpha_bends_toward_minus_y_and_psi_toward_minus_z() {
        let p = RobotParams::default();
        let mut q = Angles::zeros();
        q[0] = 0.1;
        assert!(tip(&p, &q).origin.y < -0.1);
        let mut q = Angles::zeros();
        q[1] = 0.1;
        assert!(tip(&p, &q).origin.z < -0.1);
    }
}
