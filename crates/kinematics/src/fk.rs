//! Forward kinematics: every disk frame, every joint centre and the tip, and the tip's 6×20
//! geometric Jacobian.
//!
//! The world has the base at the origin and the chain's local +z along world +x (base frame
//! `Rot(Y, +90°)`). Module i is `Trans(0,0,d/2) · Rot(X, αi) · Rot(Y, ψi) · Trans(0,0,d/2) ·
//! Trans(0,0, pitch − d)`: disk A of joint i, the joint centre Q_i, disk B, then the rigid link.

use crate::joint::JointTrig;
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
        let mut pts = [Vector3::zeros(); JOINTS + 2];
        pts[1..=JOINTS].copy_from_slice(&self.joint_centres);
        pts[JOINTS + 1] = self.tip.origin;
        pts
    }
}

/// Forward kinematics of every frame.
pub fn forward(p: &RobotParams, q: &Angles) -> ArmFrames {
    walk(p, q, |_, _, _, _| {})
}

/// Forward kinematics and the tip's geometric Jacobian (rows: linear velocity, then angular
/// velocity, both in world coordinates, per rad of each angle).
pub fn forward_with_jacobian(p: &RobotParams, q: &Angles) -> (ArmFrames, TipJacobian) {
    let mut axes = [Vector3::zeros(); 2 * JOINTS];
    let frames = walk(p, q, |i, _, ax_alpha, ax_psi| {
        axes[2 * i] = ax_alpha;
        axes[2 * i + 1] = ax_psi;
    });
    let mut jac = TipJacobian::zeros();
    let tip = frames.tip.origin;
    for (j, axis) in axes.iter().enumerate() {
        let lever = tip - frames.joint_centres[j / 2];
        let lin = axis.cross(&lever);
        jac.fixed_view_mut::<3, 1>(0, j).copy_from(&lin);
        jac.fixed_view_mut::<3, 1>(3, j).copy_from(axis);
    }
    (frames, jac)
}

/// The tip frame alone.
pub fn tip(p: &RobotParams, q: &Angles) -> Frame {
    forward(p, q).tip
}

/// Walks the chain, calling `visit(i, Q_i, axis of αi, axis of ψi)` for every joint.
#[inline]
fn walk(
    p: &RobotParams,
    q: &Angles,
    mut visit: impl FnMut(usize, Vector3<f64>, Vector3<f64>, Vector3<f64>),
) -> ArmFrames {
    let half = 0.5 * p.disk_gap();
    let link = p.pitch() - p.disk_gap();
    let mut rot = base_rotation();
    let mut origin = Vector3::zeros();
    let blank = Frame {
        rotation: rot,
        origin,
    };
    let mut disks = [blank; 2 * JOINTS];
    let mut centres = [Vector3::zeros(); JOINTS];
    for i in 0..JOINTS {
        disks[2 * i] = Frame {
            rotation: rot,
            origin,
        };
        let centre = origin + rot.column(2) * half;
        let t = JointTrig::new(q[2 * i], q[2 * i + 1]);
        // Rot(X, α) first: its axis is the incoming x; then Rot(Y, ψ) about the new y.
        let ax_alpha = rot.column(0).into_owned();
        let ax_psi = rot * Vector3::new(0.0, t.ca, t.sa);
        visit(i, centre, ax_alpha, ax_psi);
        rot *= t.rotation();
        let z = rot.column(2).into_owned();
        let disk_b = centre + z * half;
        disks[2 * i + 1] = Frame {
            rotation: rot,
            origin: disk_b,
        };
        centres[i] = centre;
        origin = disk_b + z * link;
    }
    ArmFrames {
        disks,
        joint_centres: centres,
        tip: Frame {
            rotation: rot,
            origin,
        },
    }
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
