//! One pose as the kinematics calculator gives it: the tip, the joint centres and the cables in
//! millimetres, the angles in degrees.

use crate::cables::joints_to_cables;
use crate::{Angles, RobotParams};
use nalgebra::Vector3;
use serde::Serialize;

/// One pose in millimetres and degrees (the JSON object of `cablearm kin`, a stable interface).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PoseReport {
    /// The 20 joint angles, degrees.
    pub angles_deg: Vec<f64>,
    /// The tip's position, mm.
    pub tip_mm: [f64; 3],
    /// The tip frame's rotation, row by row.
    pub tip_rotation: [[f64; 3]; 3],
    /// The 30 cable length changes, mm.
    pub cables_mm: Vec<f64>,
    /// The 10 joint centres, mm.
    pub joint_centres_mm: Vec<[f64; 3]>,
    /// The misfit of the cables solved back to this pose, mm (only for a solve).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub residual_mm: Option<f64>,
}

impl PoseReport {
    /// The pose `q` (rad): `angles_deg` are its angles as given (degrees → radians → degrees is
    /// not exact), `residual` the misfit of a cable solve that gave it, m.
    pub fn new(
        params: &RobotParams,
        q: &Angles,
        angles_deg: Vec<f64>,
        residual: Option<f64>,
    ) -> Self {
        let frames = crate::fk::forward(params, q);
        let dl = joints_to_cables(params, q);
        let mm = |v: &Vector3<f64>| [v.x * 1e3, v.y * 1e3, v.z * 1e3];
        let r = frames.tip.rotation;
        Self {
            angles_deg,
            tip_mm: mm(&frames.tip.origin),
            tip_rotation: [0, 1, 2].map(|i| [r[(i, 0)], r[(i, 1)], r[(i, 2)]]),
            cables_mm: dl.iter().map(|v| v * 1e3).collect(),
            joint_centres_mm: frames.joint_centres.iter().map(mm).collect(),
            residual_mm: residual.map(|v| v * 1e3),
        }
    }
}

/// The first angle of `q` (rad) beyond the joint limit, if any (0-based). The limit is
/// configured in degrees: an angle is beyond it only in degrees too, so ±45° itself is allowed.
pub fn beyond_limit(params: &RobotParams, q: &Angles) -> Option<usize> {
    let limit = params.joint_limit();
    let limit_deg = params.config().joint_limit_deg;
    q.iter()
        .position(|v| v.to_degrees().abs() > limit_deg && v.abs() > limit)
}
