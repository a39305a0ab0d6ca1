//! The scene drawn from the kinematics, as Foxglove messages: the arm's frames, its body as
//! capsules of the body radius, the tank, the tip's paths and the clearance. Pure functions of
//! a pose and the scenario; world frame, metres.

use foxglove::messages::{
    Color, CylinderPrimitive, FrameTransform, FrameTransforms, LinePrimitive, Point3, Pose,
    Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, Vector3 as FxVector3,
};
use kinematics::scene::Tank;
use kinematics::{Angles, RobotParams};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// The frame everything is drawn in.
pub const WORLD: &str = "world";
/// The tip's frame id.
pub const TIP: &str = "tip";

/// A Foxglove timestamp from nanoseconds since the Unix epoch (0 before it).
pub fn timestamp(ns: i64) -> Timestamp {
    let ns = ns.max(0) as u64;
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

fn point(v: &Vector3<f64>) -> Point3 {
    Point3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

fn quaternion(q: &UnitQuaternion<f64>) -> Quaternion {
    Quaternion {
        x: q.i,
        y: q.j,
        z: q.k,
        w: q.w,
    }
}

fn pose(at: &Vector3<f64>, q: &UnitQuaternion<f64>) -> Pose {
    Pose {
        position: Some(FxVector3 {
            x: at.x,
            y: at.y,
            z: at.z,
        }),
        orientation: Some(quaternion(q)),
    }
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

/// The rotation that takes the z axis to `dir` (any unit vector).
fn z_to(dir: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(&Vector3::z(), dir).unwrap_or_else(|| {
        // Opposite to z: half a turn about x.
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    })
}

fn rotation(m: &Matrix3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*m))
}

/// The arm's frames at pose `q`, each from the world: `disk1` … `disk20` (disk A before
/// joint i, disk B after it, in chain order) and `tip`, stamped `stamp_ns`.
pub fn frames(p: &RobotParams, q: &Angles, stamp_ns: i64) -> FrameTransforms {
    let f = kinematics::fk::forward(p, q);
    let t = timestamp(stamp_ns);
    let one = |child: String, frame: &kinematics::fk::Frame| FrameTransform {
        timestamp: Some(t),
        parent_frame_id: WORLD.into(),
        child_frame_id: child,
        translation: Some(FxVector3 {
            x: frame.origin.x,
            y: frame.origin.y,
            z: frame.origin.z,
        }),
        rotation: Some(quaternion(&rotation(&frame.rotation))),
    };
    let mut transforms: Vec<FrameTransform> = f
        .disks
        .iter()
        .enumerate()
        .map(|(i, d)| one(format!("disk{}", i + 1), d))
        .collect();
    transforms.push(one(TIP.into(), &f.tip));
    FrameTransforms { transforms }
}

/// The body at pose `q`: its centre line (base, joint centres, tip) as capsules of the body
/// radius, one cylinder per link and a sphere at each point.
pub fn arm(p: &RobotParams, q: &Angles, stamp_ns: i64) -> SceneEntity {
    let line = kinematics::fk::body_polyline(p, q);
    let d = 2.0 * p.body_radius();
    let body = color(0.85, 0.55, 0.15, 1.0);
    let cylinders = line
        .windows(2)
        .filter_map(|w| {
            let axis = w[1] - w[0];
            let len = axis.norm();
            (len > 0.0).then(|| CylinderPrimitive {
                pose: Some(pose(&((w[0] + w[1]) / 2.0), &z_to(&(axis / len)))),
                size: Some(FxVector3 { x: d, y: d, z: len }),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: Some(body),
            })
        })
        .collect();
    let spheres = line
        .iter()
        .map(|c| SpherePrimitive {
            pose: Some(pose(c, &UnitQuaternion::identity())),
            size: Some(FxVector3 { x: d, y: d, z: d }),
            color: Some(body),
        })
        .collect();
    SceneEntity {
        timestamp: Some(timestamp(stamp_ns)),
        frame_id: WORLD.into(),
        id: "arm".into(),
        cylinders,
        spheres,
        ..Default::default()
    }
}

/// A circle of `radius` about `centre` in the plane x = centre.x, as a closed line strip.
fn ring(centre: &Vector3<f64>, radius: f64, c: Color, thickness: f64) -> LinePrimitive {
    let n = 72;
    let points = (0..=n)
        .map(|k| {
            let a = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
            point(&(centre + Vector3::new(0.0, radius * a.cos(), radius * a.sin())))
        })
        .collect();
    LinePrimitive {
        r#type: foxglove::messages::line_primitive::Type::LineStrip as i32,
        pose: Some(pose(&Vector3::zeros(), &UnitQuaternion::identity())),
        thickness,
        scale_invariant: true,
        points,
        color: Some(c),
        ..Default::default()
    }
}

/// The tank: its shell as a translucent cylinder along x, the rims of its walls and of the two
/// openings.
pub fn tank(tank: &Tank) -> SceneEntity {
    let axis = tank.axis_point();
    let (near, far) = (tank.near_x(), tank.far_x());
    let centre = Vector3::new((near + far) / 2.0, axis.y, axis.z);
    let d = 2.0 * tank.radius();
    let shell = CylinderPrimitive {
        pose: Some(pose(&centre, &z_to(&Vector3::x()))),
        size: Some(FxVector3 {
            x: d,
            y: d,
            z: far - near,
        }),
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: Some(color(0.5, 0.6, 0.7, 0.15)),
    };
    let wall = color(0.4, 0.5, 0.6, 1.0);
    let opening = color(0.1, 0.7, 0.9, 1.0);
    let lines = vec![
        ring(
            &Vector3::new(near, axis.y, axis.z),
            tank.radius(),
            wall,
            2.0,
        ),
        ring(&Vector3::new(far, axis.y, axis.z), tank.radius(), wall, 2.0),
        ring(
            &tank.near_opening_centre(),
            tank.near_opening_radius(),
            opening,
            3.0,
        ),
        ring(
            &tank.far_opening_centre(),
            tank.far_opening_radius(),
            opening,
            3.0,
        ),
    ];
    SceneEntity {
        frame_id: WORLD.into(),
        id: "tank".into(),
        cylinders: vec![shell],
        lines,
        ..Default::default()
    }
}

/// A path through `points` (m) as a line strip of colour `c`, entity `id`.
pub fn path(id: &str, points: &[Vector3<f64>], c: Color, stamp_ns: i64) -> SceneEntity {
    SceneEntity {
        timestamp: Some(timestamp(stamp_ns)),
        frame_id: WORLD.into(),
        id: id.into(),
        lines: vec![LinePrimitive {
            r#type: foxglove::messages::line_primitive::Type::LineStrip as i32,
            pose: Some(pose(&Vector3::zeros(), &UnitQuaternion::identity())),
            thickness: 2.0,
            scale_invariant: true,
            points: points.iter().map(point).collect(),
            color: Some(c),
            ..Default::default()
        }],
        ..Default::default()
    }
}

/// The planned tip path's colour.
pub fn planned() -> Color {
    color(0.2, 0.5, 1.0, 1.0)
}

/// The measured tip trail's colour.
pub fn measured() -> Color {
    color(1.0, 0.3, 0.3, 1.0)
}

/// The clearance colour: green from 20 mm, amber from 5 mm (the planner's margin), red below.
pub fn clearance_color(clearance: f64) -> Color {
    match clearance {
        c if c >= 0.020 => color(0.1, 0.8, 0.2, 1.0),
        c if c >= 0.005 => color(1.0, 0.7, 0.0, 1.0),
        _ => color(1.0, 0.0, 0.0, 1.0),
    }
}

/// The clearance of the body at pose `q`: a sphere on the tank's surface at the nearest point,
/// coloured by the distance, and the line from the body's axis to it. `None` if it cannot be
/// computed (a pose that is not finite).
pub fn clearance(p: &RobotParams, t: &Tank, q: &Angles, stamp_ns: i64) -> Option<SceneEntity> {
    let line = kinematics::fk::body_polyline(p, q);
    let c = t.clearance(&line, p.body_radius()).ok()?;
    let col = clearance_color(c.value);
    let s = 0.012;
    Some(SceneEntity {
        timestamp: Some(timestamp(stamp_ns)),
        frame_id: WORLD.into(),
        id: "clearance".into(),
        spheres: vec![SpherePrimitive {
            pose: Some(pose(&c.surface_point, &UnitQuaternion::identity())),
            size: Some(FxVector3 { x: s, y: s, z: s }),
            color: Some(col),
        }],
        lines: vec![LinePrimitive {
            r#type: foxglove::messages::line_primitive::Type::LineList as i32,
            pose: Some(pose(&Vector3::zeros(), &UnitQuaternion::identity())),
            thickness: 2.0,
            scale_invariant: true,
            points: vec![point(&c.body_point), point(&c.surface_point)],
            color: Some(col),
            ..Default::default()
        }],
        metadata: vec![foxglove::messages::KeyValuePair {
            key: "clearance_mm".into(),
            value: format!("{:.3}", c.value * 1e3),
        }],
        ..Default::default()
    })
}

/// A scene update of `entities`.
pub fn update(entities: Vec<SceneEntity>) -> SceneUpdate {
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose_of(k: f64) -> Angles {
        Angles::from_fn(|i, _| 0.2 * (0.7 * i as f64 + k).sin())
    }

    #[test]
    fn the_tip_frame_is_the_kinematics_tip() {
        let p = RobotParams::default();
        let q = pose_of(0.2);
        let f = frames(&p, &q, 1_500_000_000);
        assert_eq!(f.transforms.len(), 21);
        let tip = f
            .transforms
            .iter()
            .find(|t| t.child_frame_id == TIP)
            .unwrap();
        let want = kinematics::fk::tip(&p, &q);
        let tr = tip.translation.as_ref().unwrap();
        assert!((tr.x - want.origin.x).abs() < 1e-12 && (tr.z - want.origin.z).abs() < 1e-12);
        let r = tip.rotation.as_ref().unwrap();
        let back = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(r.w, r.x, r.y, r.z));
        let diff = back.to_rotation_matrix().matrix() - want.rotation;
        assert!(diff.abs().max() < 1e-12, "{diff}");
        assert_eq!(tip.timestamp, Some(Timestamp::new(1, 500_000_000)));
    }

    #[test]
    fn the_body_is_a_capsule_per_link_of_the_body_radius() {
        let p = RobotParams::default();
        let q = pose_of(1.0);
        let e = arm(&p, &q, 0);
        let line = kinematics::fk::body_polyline(&p, &q);
        assert_eq!(e.spheres.len(), line.len());
        assert_eq!(e.cylinders.len(), line.len() - 1);
        for (c, w) in e.cylinders.iter().zip(line.windows(2)) {
            let size = c.size.as_ref().unwrap();
            assert!((size.x - 2.0 * p.body_radius()).abs() < 1e-15);
            assert!((size.z - (w[1] - w[0]).norm()).abs() < 1e-12);
            // The cylinder's axis (its z) runs along the link.
            let o = c.pose.as_ref().unwrap().orientation.as_ref().unwrap();
            let rot =
                UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(o.w, o.x, o.y, o.z));
            let axis = rot * Vector3::z();
            assert!((axis - (w[1] - w[0]).normalize()).norm() < 1e-12);
        }
    }

    #[test]
    fn the_clearance_marker_sits_on_the_tank_at_the_nearest_point() {
        let p = RobotParams::default();
        let t = Tank::default();
        let q = Angles::zeros();
        let e = clearance(&p, &t, &q, 0).unwrap();
        let c = t
            .clearance(&kinematics::fk::body_polyline(&p, &q), p.body_radius())
            .unwrap();
        let at = e.spheres[0]
            .pose
            .as_ref()
            .unwrap()
            .position
            .as_ref()
            .unwrap();
        assert!((at.x - c.surface_point.x).abs() < 1e-12);
        assert_eq!(e.metadata[0].value, format!("{:.3}", c.value * 1e3));
        assert_eq!(clearance_color(0.004).r, 1.0);
        assert_eq!(clearance_color(0.010).g, 0.7);
    }
}
