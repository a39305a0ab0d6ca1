//! The tip's reference: Cartesian segments (spatial lines and arcs) with quintic time scaling,
//! one after another, each starting and ending at rest.

use crate::scenario::{Scenario, SegmentConfig};
use kinematics::trajectory::{ArcPath, LinearPath, Path3, Sample3, Segment};
use kinematics::{Angles, KinError};
use nalgebra::Vector3;

/// A line or an arc.
#[derive(Debug, Clone)]
pub enum AnyPath {
    Line(LinearPath),
    Arc(ArcPath),
}

impl Path3 for AnyPath {
    fn point(&self, s: f64) -> Vector3<f64> {
        match self {
            AnyPath::Line(p) => p.point(s),
            AnyPath::Arc(p) => p.point(s),
        }
    }
    fn tangent(&self, s: f64) -> Vector3<f64> {
        match self {
            AnyPath::Line(p) => p.tangent(s),
            AnyPath::Arc(p) => p.tangent(s),
        }
    }
    fn curvature_vec(&self, s: f64) -> Vector3<f64> {
        match self {
            AnyPath::Line(p) => p.curvature_vec(s),
            AnyPath::Arc(p) => p.curvature_vec(s),
        }
    }
    fn length(&self) -> f64 {
        match self {
            AnyPath::Line(p) => p.length(),
            AnyPath::Arc(p) => p.length(),
        }
    }
}

/// One named segment of the mission and when it starts.
#[derive(Debug, Clone)]
pub struct MissionSegment {
    /// What the segment does, e.g. "insert".
    pub name: String,
    /// Mission time at which it starts, s.
    pub start: f64,
    pub segment: Segment<AnyPath>,
}

/// The whole reference path of the tip.
#[derive(Debug, Clone)]
pub struct Mission {
    pub segments: Vec<MissionSegment>,
    /// The joint angles the mission starts from (the straight arm), rad.
    pub start_q: Angles,
}

impl Mission {
    /// Builds the scenario's mission: its own segments, or the paper's oil-tank task.
    pub fn new(sc: &Scenario) -> Result<Self, KinError> {
        let start_q = Angles::zeros();
        let mut b = Builder {
            segments: Vec::new(),
            t: 0.0,
            at: kinematics::fk::tip(&sc.robot, &start_q).origin,
        };
        if sc.config.mission.segments.is_empty() {
            b.oil_tank_task(sc)?;
        } else {
            b.own_segments(&sc.config.mission.segments)?;
        }
        Ok(Self {
            segments: b.segments,
            start_q,
        })
    }

    /// Total duration, s.
    pub fn duration(&self) -> f64 {
        self.segments
            .last()
            .map(|s| s.start + s.segment.duration())
            .unwrap_or(0.0)
    }

    /// Index of the segment running at time `t` (the last one after the end).
    pub fn segment_at(&self, t: f64) -> usize {
        self.segments
            .iter()
            .rposition(|s| s.start <= t)
            .unwrap_or(0)
    }

    /// The tip's reference position, velocity and acceleration at mission time `t` (s).
    pub fn reference(&self, t: f64) -> Sample3 {
        let s = &self.segments[self.segment_at(t)];
        s.segment.eval(t - s.start)
    }
}

/// The mission as it is built: the segments so far, when the next one starts (s) and where
/// (the last one's end, m).
struct Builder {
    segments: Vec<MissionSegment>,
    t: f64,
    at: Vector3<f64>,
}

impl Builder {
    /// Appends a segment along `path` taking `duration` (s).
    fn push(&mut self, name: String, path: AnyPath, duration: f64) -> Result<(), KinError> {
        let seg = Segment::new(path, duration)?;
        self.at = seg.path().point(1.0);
        self.segments.push(MissionSegment {
            name,
            start: self.t,
            segment: seg,
        });
        self.t += duration;
        Ok(())
    }

    /// Appends a straight segment from the last end to `to` (m).
    fn line_to(&mut self, name: &str, to: Vector3<f64>, duration: f64) -> Result<(), KinError> {
        let path = AnyPath::Line(LinearPath::new(self.at, to)?);
        self.push(name.into(), path, duration)
    }

    /// The paper's oil-tank task: lift off, approach, line up, insert, go round the circle
    /// before the far wall, come back and withdraw.
    fn oil_tank_task(&mut self, sc: &Scenario) -> Result<(), KinError> {
        let m = &sc.config.mission;
        let tank = &sc.tank;
        let axis = tank.axis_point();
        let entry = Vector3::new(
            tank.near_x() - m.approach_standoff_mm * 1e-3,
            axis.y,
            axis.z,
        );
        let centre = Vector3::new(tank.far_x() - m.circle_standoff_mm * 1e-3, axis.y, axis.z);
        // The circle starts on the side of the axis that faces the base line (the world x
        // axis), where the arm comes from.
        let radial = Vector3::new(0.0, -axis.y, -axis.z).normalize();
        let on_circle = centre + radial * (m.circle_radius_mm * 1e-3);
        let lined_up = entry - Vector3::x() * (m.line_up_mm * 1e-3);
        // Lift-off: the straight arm cannot move its tip along itself, so the path leaves
        // sideways (tangent across the arm, toward the tank) and curves back, which the
        // arm's bending follows without asking for motion it does not have.
        let side = Vector3::new(0.0, axis.y, axis.z).normalize();
        let lift_radius = m.lift_off_radius_mm * 1e-3;
        let lift = ArcPath::from_centre_normal_radius(
            self.at - Vector3::x() * lift_radius,
            Vector3::x().cross(&side),
            lift_radius,
            self.at,
            m.lift_off_deg.to_radians(),
        )?;
        self.push("lift off".into(), AnyPath::Arc(lift), m.lift_off_s)?;
        self.line_to("approach", lined_up, m.approach_s)?;
        self.line_to("line up", entry, m.line_up_s)?;
        self.line_to("insert", centre, m.insert_s)?;
        self.line_to("to circle", on_circle, m.to_circle_s)?;
        let circle = ArcPath::from_centre_normal_radius(
            centre,
            Vector3::x(),
            m.circle_radius_mm * 1e-3,
            on_circle,
            2.0 * std::f64::consts::PI,
        )?;
        self.push("circle".into(), AnyPath::Arc(circle), m.circle_s)?;
        self.line_to("from circle", centre, m.from_circle_s)?;
        self.line_to("withdraw", entry, m.withdraw_s)
    }

    /// The scenario's own segments, named "segment 1", "segment 2", ….
    fn own_segments(&mut self, segments: &[SegmentConfig]) -> Result<(), KinError> {
        let mm = |p: &[f64; 3]| Vector3::new(p[0], p[1], p[2]) * 1e-3;
        for (i, s) in segments.iter().enumerate() {
            let name = format!("segment {}", i + 1);
            match s {
                SegmentConfig::Line { to_mm, duration_s } => {
                    let p = AnyPath::Line(LinearPath::new(self.at, mm(to_mm))?);
                    self.push(name, p, *duration_s)?;
                }
                SegmentConfig::Arc {
                    via_mm,
                    to_mm,
                    duration_s,
                } => {
                    let p = ArcPath::through_three_points(self.at, mm(via_mm), mm(to_mm))?;
                    self.push(name, AnyPath::Arc(p), *duration_s)?;
                }
                SegmentConfig::Circle {
                    centre_mm,
                    normal,
                    duration_s,
                } => {
                    let n = Vector3::new(normal[0], normal[1], normal[2]);
                    let c = mm(centre_mm);
                    let r = (self.at - c).norm();
                    let p = ArcPath::from_centre_normal_radius(
                        c,
                        n,
                        r,
                        self.at,
                        2.0 * std::f64::consts::PI,
                    )?;
                    self.push(name, AnyPath::Arc(p), *duration_s)?;
                }
            }
        }
        Ok(())
    }
}
