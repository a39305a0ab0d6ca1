//! The decoupler's two maps, without the bus: targets to cable commands, guarded, and measured
//! cables back to the arm's pose.

use kinematics::cables::{cables_to_joints_from, joints_to_cables, DecoupleOptions};
use kinematics::fk::forward;
use kinematics::scene::Tank;
use kinematics::{angle_name, cable_name, Angles, CableChanges, KinError, RobotParams};
use nalgebra::Vector3;

/// Why a joint target was not forwarded to the drives. One line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Rejection {
    #[error("target angle {0} is not a finite number")]
    NonFinite(usize),
    #[error("target {name} = {value_deg:.3}° is beyond the joint limit of ±{limit_deg}°")]
    BeyondLimit {
        name: String,
        value_deg: f64,
        limit_deg: f64,
    },
    #[error("target asks {name} to move at {speed_mm_s:.1} mm/s, faster than the drives' {limit_mm_s} mm/s")]
    TooFast {
        name: String,
        speed_mm_s: f64,
        limit_mm_s: f64,
    },
    #[error("target asks {name} for {value_mm:.3} mm, beyond the stroke of ±{stroke_mm} mm")]
    BeyondStroke {
        name: String,
        value_mm: f64,
        stroke_mm: f64,
    },
    #[error("target stamp {stamp_ns} ns does not come after the last one ({last_ns} ns)")]
    Stale { stamp_ns: u64, last_ns: u64 },
}

/// Joint targets → cable commands, refusing any target the drives must never see.
#[derive(Debug, Clone)]
pub struct Guard {
    robot: RobotParams,
    max_speed: f64,
    stroke: f64,
    last: Option<(u64, CableChanges)>,
}

impl Guard {
    /// `max_speed` (m/s) and `stroke` (m) of the drives. The drives start at rest at zero.
    pub fn new(robot: RobotParams, max_speed: f64, stroke: f64) -> Self {
        Self {
            robot,
            max_speed,
            stroke,
            last: None,
        }
    }

    /// The last command forwarded, m (zero before any).
    pub fn last_command(&self) -> CableChanges {
        self.last
            .map(|(_, c)| c)
            .unwrap_or_else(CableChanges::zeros)
    }

    /// Eq. 13 for the target `q` (rad) stamped `stamp_ns`, if it is finite, within the joint
    /// limits and the stroke, and no faster than the drives from the last forwarded command.
    /// A rejected target leaves the last good command in place.
    pub fn command(&mut self, q: &Angles, stamp_ns: u64) -> Result<CableChanges, Rejection> {
        if let Some(i) = q.iter().position(|v| !v.is_finite()) {
            return Err(Rejection::NonFinite(i + 1));
        }
        let limit = self.robot.joint_limit();
        if let Some(i) = q.iter().position(|v| v.abs() > limit) {
            return Err(Rejection::BeyondLimit {
                name: angle_name(i),
                value_deg: q[i].to_degrees(),
                limit_deg: self.robot.config().joint_limit_deg,
            });
        }
        let dl = joints_to_cables(&self.robot, q);
        if let Some(c) = dl.iter().position(|v| v.abs() > self.stroke) {
            return Err(Rejection::BeyondStroke {
                name: cable_name(c),
                value_mm: dl[c] * 1e3,
                stroke_mm: self.stroke * 1e3,
            });
        }
        if let Some((last_ns, last)) = self.last {
            if stamp_ns <= last_ns {
                return Err(Rejection::Stale { stamp_ns, last_ns });
            }
            let dt = (stamp_ns - last_ns) as f64 * 1e-9;
            let step = dl - last;
            let c = step.iamax();
            let speed = step[c].abs() / dt;
            if speed > self.max_speed {
                return Err(Rejection::TooFast {
                    name: cable_name(c),
                    speed_mm_s: speed * 1e3,
                    limit_mm_s: self.max_speed * 1e3,
                });
            }
        }
        self.last = Some((stamp_ns, dl));
        Ok(dl)
    }
}

/// The arm as the measured cables say it is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Joint angles from the decoupling solve, rad.
    pub q: Angles,
    /// Tip position by forward kinematics, m.
    pub tip: Vector3<f64>,
    /// Body clearance to the tank, m.
    pub clearance: f64,
    /// Misfit of the measured cables, m.
    pub residual: f64,
}

/// Measured cables → joint angles (warm-started from the last estimate) → tip and clearance.
#[derive(Debug, Clone)]
pub struct Estimator {
    robot: RobotParams,
    tank: Tank,
    opts: DecoupleOptions,
    last: Angles,
}

impl Estimator {
    /// `tolerance` (m): the largest misfit of a joint's three measured cables still accepted.
    pub fn new(robot: RobotParams, tank: Tank, tolerance: f64) -> Self {
        Self {
            robot,
            tank,
            opts: DecoupleOptions {
                tolerance,
                // Measured cables carry encoder noise: allow the solved angles that much past
                // the limits (0.01°) before calling the set out of reach.
                limit_margin: 2e-4,
                ..DecoupleOptions::default()
            },
            last: Angles::zeros(),
        }
    }

    /// The pose the measured cable changes `dl` (m) put the arm in.
    pub fn estimate(&mut self, dl: &CableChanges) -> Result<Estimate, KinError> {
        let sol = cables_to_joints_from(&self.robot, dl, &self.last, &self.opts)?;
        self.last = sol.q;
        let frames = forward(&self.robot, &sol.q);
        let clearance = self
            .tank
            .clearance(&frames.body_polyline(), self.robot.body_radius())?
            .value;
        Ok(Estimate {
            q: sol.q,
            tip: frames.tip.origin,
            clearance,
            residual: sol.residual,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn guard() -> Guard {
        Guard::new(RobotParams::default(), 0.020, 0.060)
    }

    const MS: u64 = 1_000_000;

    #[test]
    fn a_good_target_becomes_eq13() {
        let mut g = guard();
        let mut q = Angles::zeros();
        q[0] = 1e-4;
        let dl = g.command(&q, MS).unwrap();
        assert_eq!(dl, joints_to_cables(&RobotParams::default(), &q));
        assert_eq!(g.last_command(), dl);
    }

    #[test]
    fn bad_targets_are_refused_and_the_last_good_command_stays() {
        let mut g = guard();
        let mut q = Angles::zeros();
        q[0] = 1e-4;
        let good = g.command(&q, MS).unwrap();
        let mut nan = q;
        nan[5] = f64::NAN;
        assert_eq!(g.command(&nan, 2 * MS), Err(Rejection::NonFinite(6)));
        let mut far = q;
        far[7] = 50f64.to_radians();
        assert!(
            matches!(g.command(&far, 2 * MS), Err(Rejection::BeyondLimit { name, .. }) if name == "Theta8")
        );
        // 1° on joint 1 in one millisecond: its cables would move at about 500 mm/s.
        let mut jump = q;
        jump[0] += 1f64.to_radians();
        assert!(matches!(
            g.command(&jump, 2 * MS),
            Err(Rejection::TooFast { .. })
        ));
        assert!(matches!(g.command(&q, MS), Err(Rejection::Stale { .. })));
        assert_eq!(g.last_command(), good);
        // The same jump spread over a second is fine (about 0.5 mm/s).
        assert!(g.command(&jump, 1000 * MS).is_ok());
    }

    #[test]
    fn the_estimate_recovers_the_pose() {
        let robot = RobotParams::default();
        let mut e = Estimator::new(robot.clone(), Tank::default(), 1e-5);
        let q = Angles::from_fn(|j, _| 0.2 * (0.9 * j as f64).sin());
        let dl = joints_to_cables(&robot, &q);
        let est = e.estimate(&dl).unwrap();
        assert!((est.q - q).abs().max() < 1e-12);
        assert!((est.tip - forward(&robot, &q).tip.origin).norm() < 1e-12);
        // A quantised reading (1 µm grid) still solves, within the noise bound.
        let grid = dl.map(|v| (v / 1e-6).round() * 1e-6);
        let est = e.estimate(&grid).unwrap();
        assert!((est.q - q).abs().max() < 2e-4);
        // A broken cable (one reading 2 mm off) is refused.
        let mut broken = dl;
        broken[10] += 2e-3;
        assert!(matches!(
            e.estimate(&broken),
            Err(KinError::Inconsistent { joint: 4, .. })
        ));
    }
}
