//! The decoupler's two maps, without the bus: targets to cable commands, guarded, and measured
//! cables back to the arm's pose.

use kinematics::cables::{
    cables_to_joints_from, joints_to_cables_with_rates, DecoupleOptions, Tangent,
};
use kinematics::fk::body_polyline;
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

    /// Eq. 13 for the target `q` (rad) stamped `stamp_ns`, and the cable rates of its joint
    /// rates `qd` (rad/s), if both are finite, within the joint limits and the stroke, and no
    /// faster than the drives, in its rates and from the last forwarded target.
    /// A rejected target leaves the last good one in place.
    pub fn command(
        &mut self,
        q: &Angles,
        qd: &Angles,
        stamp_ns: u64,
    ) -> Result<(CableChanges, CableChanges), Rejection> {
        if let Some(i) = q.iter().chain(qd.iter()).position(|v| !v.is_finite()) {
            return Err(Rejection::NonFinite(i % q.len() + 1));
        }
        let limit = self.robot.joint_limit();
        if let Some(i) = q.iter().position(|v| v.abs() > limit) {
            return Err(Rejection::BeyondLimit {
                name: angle_name(i),
                value_deg: q[i].to_degrees(),
                limit_deg: self.robot.config().joint_limit_deg,
            });
        }
        let (dl, rate) = joints_to_cables_with_rates(&self.robot, q, qd);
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
            let step = (dl - last) / dt;
            let c = step.abs().zip_map(&rate.abs(), f64::max).imax();
            let speed = step[c].abs().max(rate[c].abs());
            if speed > self.max_speed {
                return Err(Rejection::TooFast {
                    name: cable_name(c),
                    speed_mm_s: speed * 1e3,
                    limit_mm_s: self.max_speed * 1e3,
                });
            }
        }
        self.last = Some((stamp_ns, dl));
        Ok((dl, rate))
    }
}

/// Largest surprise of a reading that the filter smooths, m: beyond it (a slipped cable, a
/// restart) the cable is taken as read.
const FILTER_SNAP: f64 = 20e-6;

/// Each cable as its encoder and its measured rate say together: the last estimate moved on by
/// the rate, then a share of the reading's surprise taken (a steady-state Kalman filter of
/// position and a known velocity). Encoder noise averages out over the time constant, and so
/// does the grid's rounding while a cable moves; a reading off by more than [`FILTER_SNAP`] is
/// taken as it is, so the estimate never trails a real jump.
#[derive(Debug, Clone)]
pub struct CableFilter {
    gain: f64,
    dt: f64,
    last: Option<(u64, CableChanges)>,
}

impl CableFilter {
    /// A filter of time constant `time_constant` (s, 0 for none) for readings every `dt` (s).
    pub fn new(time_constant: f64, dt: f64) -> Self {
        let gain = if time_constant > 0.0 {
            (dt / time_constant).min(1.0)
        } else {
            1.0
        };
        Self {
            gain,
            dt,
            last: None,
        }
    }

    /// The cables at `tick` from the readings `dl` (m) and the rates `rate` (m/s) measured over
    /// the step that ended there.
    pub fn update(&mut self, tick: u64, dl: &CableChanges, rate: &CableChanges) -> CableChanges {
        let x = match self.last {
            Some((t, last)) if tick > t => {
                let predicted = last + rate * ((tick - t) as f64 * self.dt);
                CableChanges::from_fn(|c, _| {
                    let surprise = dl[c] - predicted[c];
                    if surprise.abs() > FILTER_SNAP {
                        dl[c]
                    } else {
                        predicted[c] + self.gain * surprise
                    }
                })
            }
            _ => *dl,
        };
        self.last = Some((tick, x));
        x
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
    /// The body link nearest the tank: 0 is base to Q1, i is Qi to Qi+1, 10 is Q10 to the tip.
    pub link: usize,
    /// Misfit of the measured cables, m.
    pub residual: f64,
}

/// Measured cables → joint angles (from the last estimate) → tip and clearance.
///
/// The solve from the last pose is linearised ahead of time ([`Estimator::prepare`], after the
/// estimate is out): a tick later, that tangent gives the angles in a few hundred multiply-adds
/// where the full solve would take its first step as its last. Anything farther goes to the full
/// solve.
#[derive(Debug, Clone)]
pub struct Estimator {
    robot: RobotParams,
    tank: Tank,
    opts: DecoupleOptions,
    last: Angles,
    /// The solve linearised at `last`, when prepared since `last` changed.
    tangent: Option<Tangent>,
    /// Estimates the tangent answered.
    from_tangent: u64,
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
                // The angles need no more than the encoder resolves. From the last tick's pose
                // (1e-4 rad away at 0.1 rad/s) the first step is the last: a step of h rad
                // leaves at most about 8·h² rad, 1e-7 rad (3e-9 m of cable, a three-hundredth
                // of the encoder's micrometre) at a tick's 1e-4 rad; 1e-5 rad at the largest
                // step taken so, 1e-3 rad. It saves an evaluation of every joint at every tick,
                // and lets the tangent answer.
                final_step: 1e-3,
                ..DecoupleOptions::default()
            },
            last: Angles::zeros(),
            tangent: None,
            from_tangent: 0,
        }
    }

    /// How many estimates the prepared tangent answered (the rest took the full solve).
    pub fn from_tangent(&self) -> u64 {
        self.from_tangent
    }

    /// The pose the measured cable changes `dl` (m) put the arm in.
    pub fn estimate(&mut self, dl: &CableChanges) -> Result<Estimate, KinError> {
        let near = self
            .tangent
            .as_ref()
            .and_then(|t| t.solve(&self.robot, dl, &self.opts));
        let sol = match near {
            Some(sol) => {
                self.from_tangent += 1;
                sol
            }
            None => cables_to_joints_from(&self.robot, dl, &self.last, &self.opts)?,
        };
        self.last = sol.q;
        self.tangent = None;
        let body = body_polyline(&self.robot, &sol.q);
        let clearance = self.tank.clearance(&body, self.robot.body_radius())?;
        Ok(Estimate {
            q: sol.q,
            tip: body[body.len() - 1],
            clearance: clearance.value,
            link: clearance.segment,
            residual: sol.residual,
        })
    }

    /// Linearises the solve at the last pose for the next estimate, unless done already: about
    /// as costly as Eq. 13 with its Jacobian, and best spent once the estimate is out.
    pub fn prepare(&mut self) {
        if self.tangent.is_none() {
            self.tangent = Some(Tangent::at(&self.robot, &self.last));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kinematics::cables::joints_to_cables;
    use kinematics::fk::forward;

    fn guard() -> Guard {
        Guard::new(RobotParams::default(), 0.020, 0.060)
    }

    const MS: u64 = 1_000_000;

    #[test]
    fn a_good_target_becomes_eq13() {
        let mut g = guard();
        let mut q = Angles::zeros();
        q[0] = 1e-4;
        let mut qd = Angles::zeros();
        qd[0] = 0.01;
        let (dl, rate) = g.command(&q, &qd, MS).unwrap();
        let robot = RobotParams::default();
        assert_eq!(dl, joints_to_cables(&robot, &q));
        assert_eq!(g.last_command(), dl);
        // The rates are the cable Jacobian's: a central difference agrees.
        let h = 1e-7;
        let ahead = joints_to_cables(&robot, &(q + qd * h));
        let behind = joints_to_cables(&robot, &(q - qd * h));
        assert!(((ahead - behind) / (2.0 * h) - rate).abs().max() < 1e-9);
    }

    #[test]
    fn bad_targets_are_refused_and_the_last_good_command_stays() {
        let mut g = guard();
        let mut q = Angles::zeros();
        q[0] = 1e-4;
        let still = Angles::zeros();
        let (good, _) = g.command(&q, &still, MS).unwrap();
        let mut nan = q;
        nan[5] = f64::NAN;
        assert_eq!(
            g.command(&nan, &still, 2 * MS),
            Err(Rejection::NonFinite(6))
        );
        let mut nan_rate = still;
        nan_rate[2] = f64::INFINITY;
        assert_eq!(
            g.command(&q, &nan_rate, 2 * MS),
            Err(Rejection::NonFinite(3))
        );
        let mut far = q;
        far[7] = 50f64.to_radians();
        assert!(
            matches!(g.command(&far, &still, 2 * MS), Err(Rejection::BeyondLimit { name, .. }) if name == "Theta8")
        );
        // 1° on joint 1 in one millisecond: its cables would move at about 500 mm/s.
        let mut jump = q;
        jump[0] += 1f64.to_radians();
        assert!(matches!(
            g.command(&jump, &still, 2 * MS),
            Err(Rejection::TooFast { .. })
        ));
        // So would a joint rate of 1 rad/s, in place.
        let mut fast = still;
        fast[0] = 1.0;
        assert!(matches!(
            g.command(&q, &fast, 2 * MS),
            Err(Rejection::TooFast { .. })
        ));
        assert!(matches!(
            g.command(&q, &still, MS),
            Err(Rejection::Stale { .. })
        ));
        assert_eq!(g.last_command(), good);
        // The same jump spread over a second is fine (about 0.5 mm/s).
        assert!(g.command(&jump, &still, 1000 * MS).is_ok());
    }

    #[test]
    fn the_estimate_recovers_the_pose() {
        let robot = RobotParams::default();
        let mut e = Estimator::new(robot.clone(), Tank::default(), 1e-5);
        let q = Angles::from_fn(|j, _| 0.2 * (0.9 * j as f64).sin());
        let dl = joints_to_cables(&robot, &q);
        let est = e.estimate(&dl).unwrap();
        // Within what its last, unevaluated steps leave (`DecoupleOptions::final_step`).
        let angles = (est.q - q).abs().max();
        assert!(angles < 1e-8, "{angles}");
        let tip = (est.tip - forward(&robot, &q).tip.origin).norm();
        assert!(tip < 1e-8, "{tip}");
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

    /// Prepared every tick along a motion of 1e-4 rad a tick, the tangent answers every estimate
    /// after the first, as exactly as the full solve; a jump past its reach goes to the full solve.
    #[test]
    fn the_prepared_tangent_answers_along_a_motion() {
        let robot = RobotParams::default();
        let pose = |t: f64| Angles::from_fn(|j, _| 0.2 * (0.9 * j as f64 + 0.1 * t).sin());
        let mut e = Estimator::new(robot.clone(), Tank::default(), 1e-5);
        let mut full = Estimator::new(robot.clone(), Tank::default(), 1e-5);
        for tick in 0..100 {
            // Each angle moves by at most 0.2 · 0.1 · 5e-3 = 1e-4 rad a tick.
            let q = pose(5e-3 * tick as f64);
            let dl = joints_to_cables(&robot, &q);
            let est = e.estimate(&dl).unwrap();
            let reference = full.estimate(&dl).unwrap();
            e.prepare();
            assert!((est.q - q).abs().max() < 1e-7, "tick {tick}");
            assert!((est.q - reference.q).abs().max() < 1e-7, "tick {tick}");
            assert!((est.tip - reference.tip).norm() < 1e-8, "tick {tick}");
            assert!(
                (est.clearance - reference.clearance).abs() < 1e-8,
                "tick {tick}"
            );
        }
        assert_eq!(e.from_tangent(), 99);
        assert_eq!(full.from_tangent(), 0);
        // A jump of 0.05 rad: the tangent declines, the full solve answers.
        let q = pose(0.5) + Angles::from_element(0.05);
        let est = e.estimate(&joints_to_cables(&robot, &q)).unwrap();
        assert!((est.q - q).abs().max() < 1e-6);
        assert_eq!(e.from_tangent(), 99);
    }
}
