//! A still of the scene as a PNG: the very primitives the viewer serves (its `SceneEntity`s:
//! cylinders, spheres and lines) drawn with plotters through a perspective camera, over a
//! ground grid, as Foxglove's 3D panel shows them. Farther primitives are drawn first (each
//! line segment on its own), and the image is drawn at twice its size and averaged down, so
//! edges are smooth.

use foxglove::messages::{line_primitive, Color as FxColor, LinePrimitive, Pose, SceneEntity};
use kinematics::scene::Tank;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use plotters::prelude::*;

/// How much larger than the output the image is drawn, each way.
const SUPERSAMPLE: u32 = 2;
/// The background (Foxglove's dark 3D panel).
const BACKGROUND: RGBColor = RGBColor(21, 21, 27);

/// Why a still could not be made.
#[derive(Debug, thiserror::Error)]
pub enum SnapshotError {
    /// The size is not one an image can have.
    #[error("--size {0}x{1}: each side must be 16 to 8192 pixels")]
    Size(u32, u32),
    /// Drawing or encoding failed.
    #[error(transparent)]
    Plot(#[from] plots::PlotError),
}

/// A perspective camera: world points (m) to pixels (x right, y down) of a `w` × `h` image.
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    eye: Vector3<f64>,
    right: Vector3<f64>,
    up: Vector3<f64>,
    forward: Vector3<f64>,
    /// Pixels per metre at a depth of 1 m.
    focal: f64,
    size: (u32, u32),
}

impl Camera {
    /// A camera at `eye` looking at `target`, the world's z up on the image, with a vertical
    /// field of view of `fov_y_deg` degrees.
    pub fn looking_at(
        eye: Vector3<f64>,
        target: Vector3<f64>,
        size: (u32, u32),
        fov_y_deg: f64,
    ) -> Camera {
        let forward = (target - eye).normalize();
        let right = forward.cross(&Vector3::z()).normalize();
        let up = right.cross(&forward);
        let focal = size.1 as f64 / 2.0 / (fov_y_deg.to_radians() / 2.0).tan();
        Camera {
            eye,
            right,
            up,
            forward,
            focal,
            size,
        }
    }

    /// A camera from the side, a little behind the base and above, far enough back that the
    /// arm's base and the whole tank are in the picture.
    pub fn for_scene(tank: &Tank, size: (u32, u32)) -> Camera {
        let a = tank.axis_point();
        let r = tank.radius();
        let mut corners = vec![Vector3::zeros()];
        for x in [tank.near_x(), tank.far_x()] {
            for (dy, dz) in [(-r, -r), (-r, r), (r, -r), (r, r)] {
                corners.push(Vector3::new(x, a.y + dy, a.z + dz));
            }
        }
        let (lo, hi) = corners.iter().fold(
            (Vector3::repeat(f64::MAX), Vector3::repeat(f64::MIN)),
            |(lo, hi), c| (lo.inf(c), hi.sup(c)),
        );
        let target = (lo + hi) / 2.0;
        let dir = Vector3::new(-0.45, -1.0, 0.55).normalize();
        // From near, back until it all fits.
        let mut dist = 0.3 * (hi - lo).norm();
        loop {
            let cam = Camera::looking_at(target + dir * dist, target, size, 40.0);
            let inside = corners.iter().all(|c| {
                cam.project(c).is_some_and(|(x, y, _)| {
                    let (w, h) = (size.0 as f64, size.1 as f64);
                    (0.05 * w..0.95 * w).contains(&x) && (0.1 * h..0.9 * h).contains(&y)
                })
            });
            if inside || dist > 100.0 {
                return cam;
            }
            dist *= 1.03;
        }
    }

    /// The image's size (pixels).
    pub fn size(&self) -> (u32, u32) {
        self.size
    }

    /// Where world point `p` (m) falls on the image: pixel x, pixel y and its depth (m), or
    /// `None` behind the camera.
    pub fn project(&self, p: &Vector3<f64>) -> Option<(f64, f64, f64)> {
        let d = p - self.eye;
        let z = d.dot(&self.forward);
        (z > 1e-6).then(|| {
            (
                self.size.0 as f64 / 2.0 + self.focal * d.dot(&self.right) / z,
                self.size.1 as f64 / 2.0 - self.focal * d.dot(&self.up) / z,
                z,
            )
        })
    }
}

/// One thing to draw, in supersampled pixels.
enum Op {
    Polygon(Vec<(i32, i32)>, RGBAColor),
    Disc((i32, i32), u32, RGBAColor),
    Line([(i32, i32); 2], RGBAColor, u32),
}

fn rgba(c: &Option<FxColor>, alpha_at_least: f64) -> RGBAColor {
    let c = c.unwrap_or(FxColor {
        r: 1.0,
        g: 1.0,
        b: 1.0,
        a: 1.0,
    });
    let byte = |v: f64| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    RGBAColor(
        byte(c.r),
        byte(c.g),
        byte(c.b),
        c.a.max(alpha_at_least).min(1.0),
    )
}

fn placement(pose: &Option<Pose>) -> (Vector3<f64>, UnitQuaternion<f64>) {
    let p = pose.unwrap_or_default();
    let at = p
        .position
        .map_or(Vector3::zeros(), |v| Vector3::new(v.x, v.y, v.z));
    let q = p.orientation.map_or(UnitQuaternion::identity(), |q| {
        UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.x, q.y, q.z))
    });
    (at, q)
}

/// The draw list: each primitive (or line segment) with its depth.
struct Painter<'a> {
    cam: &'a Camera,
    ops: Vec<(f64, Op)>,
}

impl Painter<'_> {
    fn px(&self, p: &Vector3<f64>) -> Option<((i32, i32), f64)> {
        let s = SUPERSAMPLE as f64;
        self.cam
            .project(p)
            .map(|(x, y, z)| (((x * s).round() as i32, (y * s).round() as i32), z))
    }

    fn segment(&mut self, a: &Vector3<f64>, b: &Vector3<f64>, c: RGBAColor, width_px: f64) {
        if let (Some((pa, za)), Some((pb, zb))) = (self.px(a), self.px(b)) {
            let w = (width_px * SUPERSAMPLE as f64).round().max(1.0) as u32;
            self.ops.push(((za + zb) / 2.0, Op::Line([pa, pb], c, w)));
        }
    }

    fn line(&mut self, l: &LinePrimitive) {
        let (at, q) = placement(&l.pose);
        let pts: Vec<Vector3<f64>> = l
            .points
            .iter()
            .map(|p| at + q * Vector3::new(p.x, p.y, p.z))
            .collect();
        let c = rgba(&l.color, 0.0);
        let pairs: Vec<(usize, usize)> = match line_primitive::Type::try_from(l.r#type) {
            Ok(line_primitive::Type::LineList) => {
                (0..pts.len() / 2).map(|i| (2 * i, 2 * i + 1)).collect()
            }
            Ok(line_primitive::Type::LineLoop) if pts.len() > 2 => {
                (0..pts.len()).map(|i| (i, (i + 1) % pts.len())).collect()
            }
            _ => (1..pts.len()).map(|i| (i - 1, i)).collect(),
        };
        for (i, j) in pairs {
            let width = match l.scale_invariant {
                true => l.thickness,
                false => self
                    .cam
                    .project(&pts[i])
                    .map_or(1.0, |(_, _, z)| l.thickness * self.cam.focal / z),
            };
            self.segment(&pts[i], &pts[j], c, width);
        }
    }

    fn entity(&mut self, e: &SceneEntity) {
        for cyl in &e.cylinders {
            let (at, q) = placement(&cyl.pose);
            let size = cyl.size.unwrap_or_default();
            let (axis, half, r) = (q * Vector3::z(), size.z / 2.0, size.x / 2.0);
            let (a, b) = (at - axis * half, at + axis * half);
            let c = rgba(&cyl.color, 0.0);
            if c.3 < 0.5 {
                // A translucent shell: its rims and a few of its lines, faint.
                let faint = RGBAColor(c.0, c.1, c.2, (c.3 * 2.0).min(0.45));
                let (u, v) = (q * Vector3::x(), q * Vector3::y());
                let ring = |k: usize| {
                    let t = std::f64::consts::TAU * k as f64 / 48.0;
                    u * (r * t.cos()) + v * (r * t.sin())
                };
                for k in 0..48 {
                    for end in [a, b] {
                        self.segment(&(end + ring(k)), &(end + ring(k + 1)), faint, 1.0);
                    }
                    if k % 4 == 0 {
                        self.segment(&(a + ring(k)), &(b + ring(k)), faint, 1.0);
                    }
                }
                continue;
            }
            if let (Some((pa, za)), Some((pb, zb))) = (self.px(&a), self.px(&b)) {
                let s = SUPERSAMPLE as f64;
                let (wa, wb) = (r * self.cam.focal * s / za, r * self.cam.focal * s / zb);
                let d = ((pb.0 - pa.0) as f64, (pb.1 - pa.1) as f64);
                let len = d.0.hypot(d.1).max(1e-9);
                let n = (-d.1 / len, d.0 / len);
                let off = |p: (i32, i32), w: f64, sign: f64| {
                    (
                        (p.0 as f64 + sign * n.0 * w).round() as i32,
                        (p.1 as f64 + sign * n.1 * w).round() as i32,
                    )
                };
                let quad = vec![
                    off(pa, wa, 1.0),
                    off(pb, wb, 1.0),
                    off(pb, wb, -1.0),
                    off(pa, wa, -1.0),
                ];
                self.ops.push(((za + zb) / 2.0, Op::Polygon(quad, c)));
            }
        }
        for sph in &e.spheres {
            let (at, _) = placement(&sph.pose);
            let r = sph.size.unwrap_or_default().x / 2.0;
            if let Some((p, z)) = self.px(&at) {
                let rad = (r * self.cam.focal * SUPERSAMPLE as f64 / z)
                    .round()
                    .max(1.0) as u32;
                self.ops.push((z, Op::Disc(p, rad, rgba(&sph.color, 0.0))));
            }
        }
        for l in &e.lines {
            self.line(l);
        }
    }

    /// A grid of 0.1 m squares on the plane `z = at_z` under `x0..x1`, `y0..y1`, drawn first.
    fn grid(&mut self, (x0, x1): (f64, f64), (y0, y1): (f64, f64), at_z: f64) {
        let c = RGBAColor(120, 120, 140, 0.35);
        let steps = |lo: f64, hi: f64| {
            let (a, b) = ((lo * 10.0).floor() as i64, (hi * 10.0).ceil() as i64);
            (a..=b).map(|k| k as f64 / 10.0).collect::<Vec<_>>()
        };
        let (xs, ys) = (steps(x0, x1), steps(y0, y1));
        let mut far = Vec::new();
        for &x in &xs {
            far.push((
                Vector3::new(x, ys[0], at_z),
                Vector3::new(x, ys[ys.len() - 1], at_z),
            ));
        }
        for &y in &ys {
            far.push((
                Vector3::new(xs[0], y, at_z),
                Vector3::new(xs[xs.len() - 1], y, at_z),
            ));
        }
        for (a, b) in far {
            if let (Some((pa, _)), Some((pb, _))) = (self.px(&a), self.px(&b)) {
                self.ops
                    .push((f64::MAX, Op::Line([pa, pb], c, SUPERSAMPLE)));
            }
        }
    }

    /// The world frame's axes at the origin: x red, y green, z blue, `len` long.
    fn axes(&mut self, len: f64) {
        let o = Vector3::zeros();
        for (axis, c) in [
            (Vector3::x(), RGBAColor(230, 60, 60, 1.0)),
            (Vector3::y(), RGBAColor(60, 200, 60, 1.0)),
            (Vector3::z(), RGBAColor(70, 110, 240, 1.0)),
        ] {
            self.segment(&o, &(axis * len), c, 3.0);
        }
    }
}

/// Draws `entities` as `cam` sees them over a ground grid under `tank`, with `text` (one line
/// each) at the top left; the PNG file's bytes.
pub fn render(
    entities: &[SceneEntity],
    tank: &Tank,
    cam: &Camera,
    text: &[String],
) -> Result<Vec<u8>, SnapshotError> {
    let (w, h) = cam.size();
    if !(16..=8192).contains(&w) || !(16..=8192).contains(&h) {
        return Err(SnapshotError::Size(w, h));
    }
    let mut painter = Painter {
        cam,
        ops: Vec::new(),
    };
    let a = tank.axis_point();
    let r = tank.radius();
    // Under the base and the tank, both in its extent.
    painter.grid(
        (-0.2, tank.far_x() + 0.2),
        ((a.y - r).min(0.0) - 0.3, (a.y + r).max(0.0) + 0.3),
        (a.z - r).min(0.0) - 0.05,
    );
    painter.axes(0.15);
    for e in entities {
        painter.entity(e);
    }
    let mut ops = painter.ops;
    ops.sort_by(|x, y| y.0.total_cmp(&x.0));
    plots::register_font()?;
    let (sw, sh) = (w * SUPERSAMPLE, h * SUPERSAMPLE);
    let mut big = vec![0u8; (sw * sh * 3) as usize];
    let drawn = (|| -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        let root = BitMapBackend::with_buffer(&mut big, (sw, sh)).into_drawing_area();
        root.fill(&BACKGROUND)?;
        for (_, op) in &ops {
            match op {
                Op::Polygon(p, c) => root.draw(&Polygon::new(p.clone(), c.filled()))?,
                Op::Disc(p, r, c) => root.draw(&Circle::new(*p, *r, c.filled()))?,
                Op::Line(p, c, w) => {
                    root.draw(&PathElement::new(p.to_vec(), c.stroke_width(*w)))?
                }
            }
        }
        let size = 15 * SUPERSAMPLE;
        for (i, line) in text.iter().enumerate() {
            let at = (
                12 * SUPERSAMPLE as i32,
                ((10 + i as u32 * 22) * SUPERSAMPLE) as i32,
            );
            let style = (plots::FONT, size)
                .into_font()
                .color(&RGBColor(225, 225, 230));
            root.draw(&Text::new(line.as_str(), at, style))?;
        }
        root.present()?;
        Ok(())
    })();
    drawn.map_err(|source| plots::PlotError::Draw {
        what: "the view's still".into(),
        source,
    })?;
    // Averaged down to the output size.
    let s = SUPERSAMPLE as usize;
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    for y in 0..h as usize {
        for x in 0..w as usize {
            for ch in 0..3 {
                let mut sum = 0u32;
                for dy in 0..s {
                    for dx in 0..s {
                        sum += big[((y * s + dy) * sw as usize + x * s + dx) * 3 + ch] as u32;
                    }
                }
                rgb[(y * w as usize + x) * 3 + ch] = (sum / (s * s) as u32) as u8;
            }
        }
    }
    Ok(plots::encode_png(&rgb, (w, h), "the view's still")?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_target_is_in_the_middle_and_depth_grows_away_from_the_eye() {
        let cam = Camera::looking_at(
            Vector3::new(0.0, -2.0, 0.0),
            Vector3::zeros(),
            (640, 480),
            40.0,
        );
        let (x, y, z) = cam.project(&Vector3::zeros()).unwrap();
        assert!((x - 320.0).abs() < 1e-9 && (y - 240.0).abs() < 1e-9 && (z - 2.0).abs() < 1e-12);
        // +x is to the right, +z up on the image; behind the eye is not drawn.
        assert!(cam.project(&Vector3::new(0.1, 0.0, 0.0)).unwrap().0 > 320.0);
        assert!(cam.project(&Vector3::new(0.0, 0.0, 0.1)).unwrap().1 < 240.0);
        assert!(cam.project(&Vector3::new(0.0, -3.0, 0.0)).is_none());
        // 40° across 480 px: a point at the top edge of the view.
        let top = 2.0 * (20f64).to_radians().tan();
        assert!((cam.project(&Vector3::new(0.0, 0.0, top)).unwrap().1).abs() < 1e-9);
    }

    #[test]
    fn the_scene_camera_sees_the_base_and_the_whole_tank() {
        let tank = Tank::default();
        let cam = Camera::for_scene(&tank, (1280, 720));
        for p in [
            Vector3::zeros(),
            Vector3::new(tank.far_x(), tank.axis_point().y, tank.axis_point().z),
        ] {
            let (x, y, _) = cam.project(&p).unwrap();
            assert!(
                (0.0..1280.0).contains(&x) && (0.0..720.0).contains(&y),
                "{p}"
            );
        }
    }
}
