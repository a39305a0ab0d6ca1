//! The whole mission, planned tick by tick and checked before anything moves.
//!
//! Every tick is checked, and so is the midpoint between every two ticks (joint angles
//! interpolated linearly, the reference at the mid time): body clearance to the tank and to
//! itself, tip error, joint limits and cable stroke. The cables' speed and acceleration, from
//! tick to tick, must stay within the drives' limits less the share `[control] headroom` keeps
//! for the feedback. A plan that breaks a limit anywhere is refused with the segment and the
//! reason.
//!
//! What passed is what the planner process sends: each tick carries the reference it was
//! checked against (its tip target), and [`Plan::sent_rates`] gives its joint rates from the
//! ticks themselves, so nothing is resolved a second time.

use crate::mission::Mission;
use crate::resolver::{Resolver, ResolverGains};
use crate::scenario::Scenario;
use kinematics::body::self_clearance;
use kinematics::cables::joints_to_cables;
use kinematics::fk::forward;
use kinematics::trajectory::Path3;
use kinematics::{angle_name, cable_name, Angles, CableChanges, KinError, CABLES};
use nalgebra::Vector3;
use serde::Serialize;
use std::io::Write;
use std::time::Instant;

/// One control tick of the plan.
#[derive(Debug, Clone, Copy)]
pub struct PlanTick {
    /// Mission time, s.
    pub t: f64,
    /// Joint targets, rad.
    pub q: Angles,
    /// Joint velocities, rad/s.
    pub qd: Angles,
    /// Tip position of `q`, m.
    pub tip: Vector3<f64>,
    /// The tip's reference at `t`, m: what `tip` was checked against, and the tip target the
    /// planner process sends with the tick.
    pub reference: Vector3<f64>,
    /// Index of the mission segment running then.
    pub segment: usize,
}

/// A planned mission and what it measured.
#[derive(Debug, Clone)]
pub struct Plan {
    pub ticks: Vec<PlanTick>,
    pub summary: Summary,
}

impl Plan {
    /// The joint rates sent with tick `k`, rad/s: the central difference of the ticks around
    /// it (second order at the tick's time, where the resolver's own `qd` is the tick's
    /// backward difference); the plan starts and ends at rest.
    pub fn sent_rates(&self, k: usize) -> Angles {
        let (ticks, rate) = (&self.ticks, self.summary.rate_hz);
        match (k.checked_sub(1), ticks.get(k + 1)) {
            (Some(b), Some(a)) => (a.q - ticks[b].q) * (rate / 2.0),
            (Some(b), None) => (ticks[k].q - ticks[b].q) * rate,
            _ => Angles::zeros(),
        }
    }

    /// Writes one CSV row per tick after a header: `t_s`, `q1_rad` … `q20_rad`, `tip_x_mm`,
    /// `tip_y_mm`, `tip_z_mm` (the table of `cablearm plan --csv`, a stable interface).
    pub fn write_csv(&self, mut w: impl Write) -> std::io::Result<()> {
        let mut header = String::from("t_s");
        for i in 1..=kinematics::ANGLES {
            header.push_str(&format!(",q{i}_rad"));
        }
        header.push_str(",tip_x_mm,tip_y_mm,tip_z_mm");
        writeln!(w, "{header}")?;
        for t in &self.ticks {
            write!(w, "{:.6}", t.t)?;
            for v in t.q.iter() {
                write!(w, ",{v:.15e}")?;
            }
            writeln!(
                w,
                ",{:.9},{:.9},{:.9}",
                t.tip.x * 1e3,
                t.tip.y * 1e3,
                t.tip.z * 1e3
            )?;
        }
        w.flush()
    }
}

/// An extreme value: where and when.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Extreme {
    pub value: f64,
    /// `Theta1`…`Theta20` or `DeltaL1`…`DeltaL30`.
    pub name: String,
    pub t_s: f64,
}

/// Least and greatest of a quantity.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Range {
    pub min: Extreme,
    pub max: Extreme,
}

/// The least body clearance of the plan.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ClearanceReport {
    pub value_mm: f64,
    pub t_s: f64,
    /// The mission segment running then.
    pub segment: String,
    /// The body link: 0 is base to Q1, i is Qi to Qi+1, 10 is Q10 to the tip.
    pub link: usize,
    pub surface: String,
    /// The nearest body point, mm.
    pub point_mm: [f64; 3],
}

/// Per-tick planning cost, µs.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Cost {
    pub median_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
}

/// What `cablearm plan` prints.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Summary {
    pub duration_s: f64,
    pub ticks: usize,
    pub rate_hz: f64,
    pub max_tip_error_mm: f64,
    pub max_tip_error_t_s: f64,
    pub min_clearance: ClearanceReport,
    /// Least clearance of the body to itself (links at least two apart), mm, and when.
    pub min_self_clearance_mm: f64,
    pub min_self_clearance_t_s: f64,
    pub joint_range_deg: Range,
    pub cable_range_mm: Range,
    /// The largest joint angle's share of `limits.max_angle_deg`, % (the margin allows
    /// `limits.max_joint_use_pct`).
    pub joint_use_pct: f64,
    /// The largest cable change's share of `limits.cable_stroke_mm`, % (the margin allows
    /// `limits.max_stroke_use_pct`).
    pub stroke_use_pct: f64,
    pub max_joint_speed_deg_s: f64,
    /// Fastest cable change between two ticks, mm/s (the drives' limit is 20 mm/s by default).
    pub max_cable_speed_mm_s: f64,
    /// Largest cable acceleration, from three ticks in a row, mm/s² (the drives' limit is
    /// 100 mm/s² by default).
    pub max_cable_accel_mm_s2: f64,
    pub planning_cost: Cost,
}

/// Why a scenario cannot be done. Said before anything moves.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error("the mission cannot be built: {0}")]
    Mission(#[from] KinError),
    #[error("segment \"{segment}\" cannot be done: {reason}")]
    Infeasible { segment: String, reason: String },
    #[error("{0}")]
    Rate(String),
    #[error(
        "the mission lasts {seconds} s: at {rate_hz} Hz that is {ticks} ticks, more than the \
         {max} a plan may hold; lower --rate or shorten the mission's durations",
        max = scenario::MAX_TICKS
    )]
    TooLong {
        seconds: f64,
        rate_hz: f64,
        ticks: f64,
    },
}

/// Plans the scenario's mission at `rate_hz` and checks it.
pub fn plan(sc: &Scenario, rate_hz: f64) -> Result<Plan, PlanError> {
    let gains = ResolverGains {
        cable_stroke: sc.config.limits.cable_stroke_mm * 1e-3,
        ..ResolverGains::default()
    };
    plan_with(sc, rate_hz, gains)
}

/// [`plan`] with resolver gains of one's own.
pub fn plan_with(sc: &Scenario, rate_hz: f64, gains: ResolverGains) -> Result<Plan, PlanError> {
    scenario::check_rate("--rate", rate_hz).map_err(PlanError::Rate)?;
    let mission = Mission::new(sc)?;
    check_length(&mission, rate_hz)?;
    check_reach(sc, &mission)?;
    let robot = &sc.robot;
    let max_tip_error_mm = sc.config.limits.max_tip_error_mm;
    let dt = 1.0 / rate_hz;
    let n = (mission.duration() * rate_hz).round() as usize;
    let mut resolver = Resolver::new(robot.clone(), sc.tank.clone(), gains, mission.start_q);
    let mut ticks = Vec::with_capacity(n + 1);
    let mut costs = Vec::with_capacity(n);
    ticks.push(PlanTick {
        t: 0.0,
        q: mission.start_q,
        qd: Angles::zeros(),
        tip: forward(robot, &mission.start_q).tip.origin,
        reference: mission.reference(0.0).pos,
        segment: 0,
    });
    let mut checker = Checker::new(sc, &mission);
    let mut cables = CableRates::new(sc, rate_hz, joints_to_cables(robot, &mission.start_q));
    checker.check(&ticks[0], 0.0)?;
    for k in 1..=n {
        // Times from the tick count, not accumulated: no drift, exact at whole milliseconds.
        let t = k as f64 / rate_hz;
        let prev = ticks[k - 1];
        let next = mission.reference(t).pos;
        let started = Instant::now();
        let tick = resolver.step(&prev.reference, &next, dt);
        costs.push(started.elapsed().as_secs_f64() * 1e6);
        let pt = PlanTick {
            t,
            q: tick.q,
            qd: tick.qd,
            tip: kinematics::fk::tip(robot, &tick.q).origin,
            reference: next,
            segment: mission.segment_at(t),
        };
        // The instant half way to this tick, then the tick itself.
        let mid_t = (k as f64 - 0.5) / rate_hz;
        let mid_q = (prev.q + pt.q) * 0.5;
        let mid = PlanTick {
            t: mid_t,
            q: mid_q,
            qd: pt.qd,
            tip: kinematics::fk::tip(robot, &mid_q).origin,
            reference: mission.reference(mid_t).pos,
            segment: pt.segment,
        };
        checker.check(&mid, max_tip_error_mm)?;
        checker.check(&pt, max_tip_error_mm)?;
        cables
            .step(k, &joints_to_cables(robot, &pt.q))
            .map_err(|reason| checker.fail(t, reason))?;
        ticks.push(pt);
    }
    let summary = summary(&mission, rate_hz, ticks.len(), &checker, &cables, costs);
    Ok(Plan { ticks, summary })
}

/// Bounded before anything is held: the whole plan lives in memory.
fn check_length(mission: &Mission, rate_hz: f64) -> Result<(), PlanError> {
    let seconds = mission.duration();
    let ticks = (seconds * rate_hz).ceil() + 1.0;
    if ticks > scenario::MAX_TICKS as f64 {
        return Err(PlanError::TooLong {
            seconds,
            rate_hz,
            ticks,
        });
    }
    Ok(())
}

/// Reach: a point farther from the base than the arm is long cannot be touched.
fn check_reach(sc: &Scenario, mission: &Mission) -> Result<(), PlanError> {
    let robot = &sc.robot;
    for s in &mission.segments {
        for k in 0..=16 {
            let p = s.segment.path().point(k as f64 / 16.0);
            if p.norm() > robot.length() {
                return Err(PlanError::Infeasible {
                    segment: s.name.clone(),
                    reason: format!(
                        "the point ({:.1}, {:.1}, {:.1}) mm is {:.1} mm from the base, beyond the arm's reach of {:.1} mm",
                        p.x * 1e3,
                        p.y * 1e3,
                        p.z * 1e3,
                        p.norm() * 1e3,
                        robot.length() * 1e3
                    ),
                });
            }
        }
    }
    Ok(())
}

/// The summary of a plan of `ticks` ticks that passed every check.
fn summary(
    mission: &Mission,
    rate_hz: f64,
    ticks: usize,
    checker: &Checker<'_>,
    cables: &CableRates<'_>,
    mut costs: Vec<f64>,
) -> Summary {
    costs.sort_by(f64::total_cmp);
    let pick = |q: f64| costs[((costs.len() - 1) as f64 * q).round() as usize];
    let (joints, cables_mm) = (checker.joints.range(), checker.cables.range());
    let use_pct = |r: &Range, limit: f64| r.min.value.abs().max(r.max.value.abs()) / limit * 100.0;
    Summary {
        duration_s: mission.duration(),
        ticks,
        rate_hz,
        max_tip_error_mm: checker.max_tip_error * 1e3,
        max_tip_error_t_s: checker.max_tip_error_t,
        min_clearance: checker.min_clearance.clone(),
        min_self_clearance_mm: checker.min_self.0 * 1e3,
        min_self_clearance_t_s: checker.min_self.1,
        joint_use_pct: use_pct(&joints, checker.sc.config.limits.max_angle_deg),
        stroke_use_pct: use_pct(&cables_mm, checker.sc.config.limits.cable_stroke_mm),
        joint_range_deg: joints,
        cable_range_mm: cables_mm,
        max_joint_speed_deg_s: checker.max_speed.to_degrees(),
        max_cable_speed_mm_s: cables.max_speed * 1e3,
        max_cable_accel_mm_s2: cables.max_accel * 1e3,
        planning_cost: Cost {
            median_us: pick(0.5),
            p99_us: pick(0.99),
            max_us: pick(1.0),
        },
    }
}

/// Every cable's speed and acceleration from tick to tick, against the drives' limits less
/// what the feedback keeps.
struct CableRates<'a> {
    drives: &'a scenario::DriveConfig,
    rate_hz: f64,
    /// The share of the drives' limits the plan may use.
    share: f64,
    /// m/s and m/s².
    speed_limit: f64,
    accel_limit: f64,
    last_cables: CableChanges,
    last_speed: CableChanges,
    max_speed: f64,
    max_accel: f64,
}

impl<'a> CableRates<'a> {
    fn new(sc: &'a Scenario, rate_hz: f64, start: CableChanges) -> Self {
        let share = 1.0 - sc.config.control.headroom;
        let drives = &sc.config.drives;
        Self {
            drives,
            rate_hz,
            share,
            speed_limit: drives.max_speed_mm_s * 1e-3 * share,
            accel_limit: drives.max_accel_mm_s2 * 1e-3 * share,
            last_cables: start,
            last_speed: CableChanges::zeros(),
            max_speed: 0.0,
            max_accel: 0.0,
        }
    }

    /// Tick `k`'s cables: the reason, if they move too fast or accelerate too hard.
    fn step(&mut self, k: usize, cables: &CableChanges) -> Result<(), String> {
        let (rate_hz, share) = (self.rate_hz, self.share);
        let speed = (cables - self.last_cables) * rate_hz;
        let accel = (speed - self.last_speed) * rate_hz;
        let (fast, hard) = (speed.iamax(), accel.iamax());
        self.max_speed = self.max_speed.max(speed[fast].abs());
        if speed[fast].abs() > self.speed_limit {
            return Err(format!(
                "{} moves at {:.2} mm/s, beyond {:.0} % of the drives' {} mm/s (the rest is kept for feedback)",
                cable_name(fast),
                speed[fast].abs() * 1e3,
                share * 1e2,
                self.drives.max_speed_mm_s
            ));
        }
        // From the second tick on: the first speed starts from rest.
        if k >= 2 {
            self.max_accel = self.max_accel.max(accel[hard].abs());
            if accel[hard].abs() > self.accel_limit {
                return Err(format!(
                    "{} accelerates at {:.1} mm/s², beyond {:.0} % of the drives' {} mm/s² (the rest is kept for feedback)",
                    cable_name(hard),
                    accel[hard].abs() * 1e3,
                    share * 1e2,
                    self.drives.max_accel_mm_s2
                ));
            }
        }
        self.last_speed = speed;
        self.last_cables = *cables;
        Ok(())
    }
}

/// Running extremes of a family of named values.
struct Extremes {
    min: Extreme,
    max: Extreme,
}

impl Extremes {
    fn new() -> Self {
        let e = |v| Extreme {
            value: v,
            name: String::new(),
            t_s: 0.0,
        };
        Self {
            min: e(f64::INFINITY),
            max: e(f64::NEG_INFINITY),
        }
    }
    fn add(&mut self, value: f64, name: impl Fn() -> String, t: f64) {
        if value < self.min.value {
            self.min = Extreme {
                value,
                name: name(),
                t_s: t,
            };
        }
        if value > self.max.value {
            self.max = Extreme {
                value,
                name: name(),
                t_s: t,
            };
        }
    }
    fn range(&self) -> Range {
        Range {
            min: self.min.clone(),
            max: self.max.clone(),
        }
    }
}

/// Checks every instant it is shown against the scenario's limits and keeps the extremes.
struct Checker<'a> {
    sc: &'a Scenario,
    mission: &'a Mission,
    max_tip_error: f64,
    max_tip_error_t: f64,
    min_clearance: ClearanceReport,
    joints: Extremes,
    cables: Extremes,
    max_speed: f64,
    min_self: (f64, f64),
}

impl<'a> Checker<'a> {
    fn new(sc: &'a Scenario, mission: &'a Mission) -> Self {
        Self {
            sc,
            mission,
            max_tip_error: 0.0,
            max_tip_error_t: 0.0,
            min_clearance: ClearanceReport {
                value_mm: f64::INFINITY,
                t_s: 0.0,
                segment: String::new(),
                link: 0,
                surface: String::new(),
                point_mm: [0.0; 3],
            },
            joints: Extremes::new(),
            cables: Extremes::new(),
            max_speed: 0.0,
            min_self: (f64::INFINITY, 0.0),
        }
    }

    fn fail(&self, t: f64, reason: String) -> PlanError {
        PlanError::Infeasible {
            segment: self.mission.segments[self.mission.segment_at(t)]
                .name
                .clone(),
            reason: format!("at t = {t:.4} s {reason}"),
        }
    }

    /// Checks one instant of the plan (a tick, or half way between two): its tip against the
    /// reference within `max_tip_error_mm` (from the first tick on), its joints, its cables,
    /// its clearance to the tank and to itself.
    fn check(&mut self, tick: &PlanTick, max_tip_error_mm: f64) -> Result<(), PlanError> {
        if tick.q.iter().any(|v| !v.is_finite()) {
            return Err(self.fail(tick.t, "the joint targets are not finite".into()));
        }
        self.check_tip(tick, max_tip_error_mm)?;
        self.check_joints(tick)?;
        self.max_speed = self.max_speed.max(tick.qd.abs().max());
        self.check_cables(tick)?;
        let frames = forward(&self.sc.robot, &tick.q);
        let body = frames.body_polyline();
        self.check_tank(tick.t, &body)?;
        self.check_self(tick.t, &body)
    }

    fn check_tip(&mut self, tick: &PlanTick, max_tip_error_mm: f64) -> Result<(), PlanError> {
        let t = tick.t;
        let err = (tick.tip - tick.reference).norm();
        if err > self.max_tip_error {
            self.max_tip_error = err;
            self.max_tip_error_t = t;
        }
        if t > 0.0 && err * 1e3 > max_tip_error_mm {
            return Err(self.fail(
                t,
                format!(
                    "the tip is {:.4} mm off its path (limit {max_tip_error_mm} mm)",
                    err * 1e3
                ),
            ));
        }
        Ok(())
    }

    /// Joints within the limit, and within the share of it the margin allows.
    fn check_joints(&mut self, tick: &PlanTick) -> Result<(), PlanError> {
        let limits = &self.sc.config.limits;
        let (max_angle_deg, pct) = (limits.max_angle_deg, limits.max_joint_use_pct);
        for (j, v) in tick.q.iter().enumerate() {
            let deg = v.to_degrees();
            self.joints.add(deg, || angle_name(j), tick.t);
            if deg.abs() > max_angle_deg {
                return Err(self.fail(
                    tick.t,
                    format!(
                        "{} reaches {deg:.3}°, beyond ±{max_angle_deg}°",
                        angle_name(j)
                    ),
                ));
            }
            let used = deg.abs() / max_angle_deg * 100.0;
            if used > pct {
                return Err(self.fail(
                    tick.t,
                    format!(
                        "{} reaches {deg:.3}°, {used:.1} % of the ±{max_angle_deg}° limit, \
                         beyond the margin `limits.max_joint_use_pct` = {pct} %",
                        angle_name(j)
                    ),
                ));
            }
        }
        Ok(())
    }

    fn check_cables(&mut self, tick: &PlanTick) -> Result<(), PlanError> {
        let (stroke_mm, pct) = (
            self.sc.config.limits.cable_stroke_mm,
            self.sc.config.limits.max_stroke_use_pct,
        );
        let dl = joints_to_cables(&self.sc.robot, &tick.q);
        for c in 0..CABLES {
            let mm = dl[c] * 1e3;
            self.cables.add(mm, || cable_name(c), tick.t);
            if mm.abs() > stroke_mm {
                return Err(self.fail(
                    tick.t,
                    format!(
                        "{} reaches {mm:.3} mm, beyond the stroke of ±{stroke_mm} mm",
                        cable_name(c)
                    ),
                ));
            }
            let used = mm.abs() / stroke_mm * 100.0;
            if used > pct {
                return Err(self.fail(
                    tick.t,
                    format!(
                        "{} reaches {mm:.3} mm, {used:.1} % of the ±{stroke_mm} mm stroke, \
                         beyond the margin `limits.max_stroke_use_pct` = {pct} %",
                        cable_name(c)
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The body's clearance to the tank at `t`.
    fn check_tank(&mut self, t: f64, body: &[Vector3<f64>]) -> Result<(), PlanError> {
        let sc = self.sc;
        let min_mm = sc.config.limits.min_clearance_mm;
        let c = sc
            .tank
            .clearance(body, sc.robot.body_radius())
            .map_err(|e| self.fail(t, e.to_string()))?;
        let point_mm = c.body_point * 1e3;
        if c.value * 1e3 < self.min_clearance.value_mm {
            self.min_clearance = ClearanceReport {
                value_mm: c.value * 1e3,
                t_s: t,
                segment: self.mission.segments[self.mission.segment_at(t)]
                    .name
                    .clone(),
                link: c.segment,
                surface: c.surface.name().to_string(),
                point_mm: [point_mm.x, point_mm.y, point_mm.z],
            };
        }
        if c.value * 1e3 < min_mm {
            return Err(self.fail(
                t,
                format!(
                    "the body comes within {:.3} mm of the {} (link {}, at ({:.1}, {:.1}, {:.1}) mm), less than {min_mm} mm",
                    c.value * 1e3,
                    c.surface.name(),
                    c.segment,
                    point_mm.x,
                    point_mm.y,
                    point_mm.z,
                ),
            ));
        }
        Ok(())
    }

    /// The body's clearance to itself at `t`.
    fn check_self(&mut self, t: f64, body: &[Vector3<f64>]) -> Result<(), PlanError> {
        let min_mm = self.sc.config.limits.min_clearance_mm;
        let own = self_clearance(body, self.sc.robot.body_radius());
        if own.value < self.min_self.0 {
            self.min_self = (own.value, t);
        }
        if own.value * 1e3 < min_mm {
            return Err(self.fail(
                t,
                format!(
                    "the body comes within {:.3} mm of itself (links {} and {}), less than {min_mm} mm",
                    own.value * 1e3,
                    own.links.0,
                    own.links.1,
                ),
            ));
        }
        Ok(())
    }
}

/// What the encoder's grid alone leaves of the tip: the plan's cables rounded to the grid and
/// solved back to a pose, against the plan's own tip, mm.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct EncoderFloor {
    /// The grid, µm.
    pub grid_um: f64,
    /// Largest tip error over the plan's ticks, mm, and when.
    pub max_mm: f64,
    pub max_t_s: f64,
    /// RMS over the plan's ticks, mm.
    pub rms_mm: f64,
    /// Ticks looked at.
    pub ticks: usize,
}

/// The floor a tracking error measured through the encoders cannot go below: at every
/// `every`-th tick of `plan`, the cables of its pose read on a grid of `grid` (m) and solved
/// back, the tip of that pose against the plan's.
pub fn encoder_floor(
    robot: &kinematics::RobotParams,
    plan: &Plan,
    grid: f64,
    every: usize,
) -> Result<EncoderFloor, KinError> {
    let opts = kinematics::cables::DecoupleOptions {
        limit_margin: 1e-3,
        ..kinematics::cables::DecoupleOptions::default()
    };
    let (mut max, mut max_t, mut sum, mut n) = (0.0f64, 0.0, 0.0, 0usize);
    let mut start = plan.ticks.first().map_or(Angles::zeros(), |t| t.q);
    for tick in plan.ticks.iter().step_by(every.max(1)) {
        let read = joints_to_cables(robot, &tick.q).map(|v| (v / grid).round() * grid);
        let solved = kinematics::cables::cables_to_joints_from(robot, &read, &start, &opts)?;
        start = solved.q;
        let err = (kinematics::fk::tip(robot, &solved.q).origin - tick.tip).norm();
        if err > max {
            (max, max_t) = (err, tick.t);
        }
        sum += err * err;
        n += 1;
    }
    Ok(EncoderFloor {
        grid_um: grid * 1e6,
        max_mm: max * 1e3,
        max_t_s: max_t,
        rms_mm: (sum / n.max(1) as f64).sqrt() * 1e3,
        ticks: n,
    })
}
