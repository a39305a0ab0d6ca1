//! Kinematics of the cable-driven hyper-redundant arm (Zhang, Ouyang & Du, Mech. Sci. 12, 2021).
//!
//! Pure math: no I/O, no bus, no allocation on the hot paths. Everything is SI (metres, radians,
//! seconds); conversion to millimetres and degrees happens only at the edges (CLI, reports).
//!
//! Conventions (docs/model.md has them all, with the defaults and the reference vectors):
//! - joint angles `q = [α1, ψ1, α2, ψ2, …, α10, ψ10]`, the paper's `Theta1 … Theta20`;
//! - cable changes `ΔL1 … ΔL30`, joint k owning `ΔL(3k−2) … ΔL(3k)` at azimuths
//!   `βk, βk + 2π/3, βk + 4π/3`, positive when the cable got longer;
//! - the base frame is `Rot(Y, +90°)`: the arm's local +z is world +x.
//!
//! Parts:
//! - [`params`]: the robot's numbers, loaded from TOML and validated;
//! - [`joint`]: the single universal joint (Eq. 1–3) and one cable's length (Eq. 6/10);
//! - [`cables`]: joints → 30 cable changes (Eq. 13), its Jacobian, and the decoupling solve back;
//! - [`fk`]: forward kinematics of every frame and the tip's 6×20 geometric Jacobian;
//! - [`ik`]: a damped least-squares IK step with a null-space term;
//! - [`trajectory`]: quintic time scaling, spatial linear and circular interpolation;
//! - [`scene`]: the oil tank and the clearance of the arm's body to it;
//! - [`body`]: the clearance of the body to itself;
//! - [`pose`]: one pose in millimetres and degrees, as the kinematics calculator reports it.

pub mod body;
pub mod cables;
mod error;
pub mod fk;
pub mod ik;
pub mod joint;
pub mod params;
pub mod pose;
pub mod scene;
pub mod trajectory;

pub use error::KinError;
pub use params::{RobotConfig, RobotParams};

use nalgebra::{SMatrix, SVector};

/// Number of universal joints in the chain.
pub const JOINTS: usize = 10;
/// Number of revolute angles (two per universal joint).
pub const ANGLES: usize = 2 * JOINTS;
/// Number of driving cables (three per joint).
pub const CABLES: usize = 3 * JOINTS;

/// Joint angles in rad, ordered `α1, ψ1, …, α10, ψ10`.
pub type Angles = SVector<f64, ANGLES>;
/// Cable length changes in m, ordered `ΔL1 … ΔL30`.
pub type CableChanges = SVector<f64, CABLES>;
/// ∂ΔL/∂q, 30×20, in m/rad.
pub type CableJacobian = SMatrix<f64, CABLES, ANGLES>;
/// The tip's geometric Jacobian, 6×20: rows 0–2 linear velocity (m/rad), rows 3–5 angular (1).
pub type TipJacobian = SMatrix<f64, 6, ANGLES>;

/// The paper's name of angle `i` (0-based): `Theta1 … Theta20`.
pub fn angle_name(i: usize) -> String {
    format!("Theta{}", i + 1)
}

/// The name of cable `i` (0-based): `DeltaL1 … DeltaL30`.
pub fn cable_name(i: usize) -> String {
    format!("DeltaL{}", i + 1)
}
