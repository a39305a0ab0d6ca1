//! The oil tank of the paper and the clearance of the arm's body to it.
//!
//! World frame, x along the tank axis. The tank is three zero-thickness surfaces:
//! - the near wall, an annulus in the plane `x = near_x` (inner radius the near opening's,
//!   outer radius the tank's);
//! - the far wall, an annulus in the plane `x = far_x` (inner radius the opening P's);
//! - the shell, the cylinder of the tank's radius between the two walls.
//!
//! The body is a polyline swept by a radius (a chain of capsules); its clearance is the least
//! distance from the polyline to the surfaces minus the body radius, negative when it penetrates.
//!
//! The segment distance is a depth-first branch-and-bound over the segment parameter: each
//! interval's lower bound is the better of the Lipschitz bound (the point distance is
//! 1-Lipschitz) and a geometric bound that is exact for the flat and cylindrical parts and
//! second-order tight near the rims, so a near segment costs a few dozen point evaluations.
//! Everything is SI (metres); the configuration alone is in millimetres.
//! See docs/model.md for the tank's defaults.

use crate::KinError;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The tank as written in a TOML file, in millimetres. Every key is optional and defaults to
/// the paper's tank; unknown keys are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TankConfig {
    /// World y of the tank axis, mm.
    pub axis_y_mm: f64,
    /// World z of the tank axis, mm.
    pub axis_z_mm: f64,
    /// World x of the near wall (the one with the entry opening), mm.
    pub near_wall_x_mm: f64,
    /// World x of the far wall (the one with the opening P), mm.
    pub far_wall_x_mm: f64,
    /// Radius of the shell and of both walls, mm.
    pub radius_mm: f64,
    /// Radius of the round opening in the near wall, on the axis, mm.
    pub near_opening_radius_mm: f64,
    /// Radius of the opening P in the far wall, on the axis, mm.
    pub far_opening_radius_mm: f64,
}

impl Default for TankConfig {
    fn default() -> Self {
        Self {
            axis_y_mm: 550.0,
            axis_z_mm: 751.0,
            near_wall_x_mm: 1250.0,
            far_wall_x_mm: 1650.0,
            radius_mm: 160.0,
            near_opening_radius_mm: 80.0,
            far_opening_radius_mm: 30.0,
        }
    }
}

/// The validated tank in SI units (metres).
#[derive(Debug, Clone, PartialEq)]
pub struct Tank {
    config: TankConfig,
    axis_y: f64,
    axis_z: f64,
    near_x: f64,
    far_x: f64,
    radius: f64,
    near_opening: f64,
    far_opening: f64,
}

/// One of the tank's three surfaces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Surface {
    /// The annulus at `x = near_x` around the entry opening.
    NearWall,
    /// The annulus at `x = far_x` around the opening P.
    FarWall,
    /// The cylinder between the walls.
    Shell,
}

impl Surface {
    /// A human name: "near wall", "far wall" or "shell".
    pub fn name(self) -> &'static str {
        match self {
            Surface::NearWall => "near wall",
            Surface::FarWall => "far wall",
            Surface::Shell => "shell",
        }
    }
}

/// The distance from a point to the tank and where it is attained.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    /// Euclidean distance to the nearest surface, m (≥ 0).
    pub distance: f64,
    /// The surface holding the nearest point.
    pub surface: Surface,
    /// The nearest point on that surface, world frame, m.
    pub point: Vector3<f64>,
}

/// The least distance from a segment to the tank and where it is attained.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentDistance {
    /// Least distance from the segment to the surfaces, m (exact to within the tolerance asked).
    pub distance: f64,
    /// Segment parameter of the nearest body point, in [0, 1] (0 at `a`, 1 at `b`).
    pub t: f64,
    /// The nearest point on the segment, `a + t (b − a)`, world frame, m.
    pub body_point: Vector3<f64>,
    /// The surface holding the nearest surface point.
    pub surface: Surface,
    /// The nearest point on the surface, world frame, m.
    pub surface_point: Vector3<f64>,
}

/// The clearance of a body polyline of given radius to the tank.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clearance {
    /// Least distance from the polyline to the surfaces minus the body radius, m; negative when
    /// the body penetrates a surface.
    pub value: f64,
    /// 0-based index of the segment attaining it (segment `i` runs from point `i` to `i + 1`).
    pub segment: usize,
    /// Parameter along that segment, in [0, 1].
    pub t: f64,
    /// The nearest point on the polyline's axis, world frame, m.
    pub body_point: Vector3<f64>,
    /// The surface holding the nearest surface point.
    pub surface: Surface,
    /// The nearest point on the surface, world frame, m.
    pub surface_point: Vector3<f64>,
}

/// Default tolerance of [`Tank::clearance`], m.
pub const CLEARANCE_TOL: f64 = 1e-7;

/// Interval stack of the branch-and-bound: depth-first, so it never holds more than
/// `MAX_DEPTH + 1` entries.
const STACK: usize = 64;
/// Deepest bisection (intervals of `2^-60` of the segment); reached only for tolerances below
/// about `length · 1e-18`.
const MAX_DEPTH: u32 = 60;

impl Default for Tank {
    fn default() -> Self {
        Self::new(TankConfig::default()).expect("the default tank is valid")
    }
}

impl TryFrom<TankConfig> for Tank {
    type Error = KinError;
    fn try_from(config: TankConfig) -> Result<Self, KinError> {
        Self::new(config)
    }
}

impl Tank {
    /// Validates a configuration (mm) and converts it to metres. Refuses non-finite values,
    /// non-positive radii, a far wall not beyond the near wall and openings not smaller than the
    /// tank; each refusal ([`KinError::Params`]) names the key.
    pub fn new(config: TankConfig) -> Result<Self, KinError> {
        let c = &config;
        let bad = |key: &str, value: f64, why: String| {
            Err(KinError::Params(format!("tank: `{key}` = {value} {why}")))
        };
        for (key, value) in [
            ("axis_y_mm", c.axis_y_mm),
            ("axis_z_mm", c.axis_z_mm),
            ("near_wall_x_mm", c.near_wall_x_mm),
            ("far_wall_x_mm", c.far_wall_x_mm),
            ("radius_mm", c.radius_mm),
            ("near_opening_radius_mm", c.near_opening_radius_mm),
            ("far_opening_radius_mm", c.far_opening_radius_mm),
        ] {
            if !value.is_finite() {
                return bad(key, value, "is not a finite number".into());
            }
        }
        for (key, value) in [
            ("radius_mm", c.radius_mm),
            ("near_opening_radius_mm", c.near_opening_radius_mm),
            ("far_opening_radius_mm", c.far_opening_radius_mm),
        ] {
            if value <= 0.0 {
                return bad(key, value, "must be positive".into());
            }
        }
        if c.far_wall_x_mm <= c.near_wall_x_mm {
            return bad(
                "far_wall_x_mm",
                c.far_wall_x_mm,
                format!(
                    "must be greater than `near_wall_x_mm` = {}",
                    c.near_wall_x_mm
                ),
            );
        }
        for (key, value) in [
            ("near_opening_radius_mm", c.near_opening_radius_mm),
            ("far_opening_radius_mm", c.far_opening_radius_mm),
        ] {
            if value >= c.radius_mm {
                return bad(
                    key,
                    value,
                    format!("must be smaller than `radius_mm` = {}", c.radius_mm),
                );
            }
        }
        Ok(Self {
            axis_y: c.axis_y_mm * 1e-3,
            axis_z: c.axis_z_mm * 1e-3,
            near_x: c.near_wall_x_mm * 1e-3,
            far_x: c.far_wall_x_mm * 1e-3,
            radius: c.radius_mm * 1e-3,
            near_opening: c.near_opening_radius_mm * 1e-3,
            far_opening: c.far_opening_radius_mm * 1e-3,
            config,
        })
    }

    /// The configuration this tank came from (mm).
    pub fn config(&self) -> &TankConfig {
        &self.config
    }
    /// The point `(0, y, z)` of the tank axis, m (the axis runs along +x through it).
    pub fn axis_point(&self) -> Vector3<f64> {
        Vector3::new(0.0, self.axis_y, self.axis_z)
    }
    /// World x of the near wall, m.
    pub fn near_x(&self) -> f64 {
        self.near_x
    }
    /// World x of the far wall, m.
    pub fn far_x(&self) -> f64 {
        self.far_x
    }
    /// Radius of the shell and walls, m.
    pub fn radius(&self) -> f64 {
        self.radius
    }
    /// Radius of the near wall's opening, m.
    pub fn near_opening_radius(&self) -> f64 {
        self.near_opening
    }
    /// Radius of the far wall's opening P, m.
    pub fn far_opening_radius(&self) -> f64 {
        self.far_opening
    }
    /// Centre of the near wall's opening (on the axis), world frame, m.
    pub fn near_opening_centre(&self) -> Vector3<f64> {
        Vector3::new(self.near_x, self.axis_y, self.axis_z)
    }
    /// Centre of the far wall's opening P (on the axis), world frame, m.
    pub fn far_opening_centre(&self) -> Vector3<f64> {
        Vector3::new(self.far_x, self.axis_y, self.axis_z)
    }

    /// Exact Euclidean distance (m) from `p` (world, m) to the union of the three surfaces, with
    /// the nearest surface point. On the axis, where every radial direction is nearest, the rim
    /// point is taken in the +y direction. Ties go to the near wall, then the far wall.
    pub fn point_distance(&self, p: Vector3<f64>) -> SurfacePoint {
        let (ry, rz) = (p.y - self.axis_y, p.z - self.axis_z);
        let (d2, surface) = self.local_distance2(p.x, ry, rz);
        let rho = (ry * ry + rz * rz).sqrt();
        let (uy, uz) = if rho > 0.0 {
            (ry / rho, rz / rho)
        } else {
            (1.0, 0.0)
        };
        let (x, r) = match surface {
            Surface::NearWall => (self.near_x, rho.clamp(self.near_opening, self.radius)),
            Surface::FarWall => (self.far_x, rho.clamp(self.far_opening, self.radius)),
            Surface::Shell => (p.x.clamp(self.near_x, self.far_x), self.radius),
        };
        SurfacePoint {
            distance: d2.sqrt(),
            surface,
            point: Vector3::new(x, self.axis_y + r * uy, self.axis_z + r * uz),
        }
    }

    /// Least distance (m) from the segment `a → b` (world, m) to the surfaces, exact to within
    /// `tol` (m; the result never exceeds the true distance by more than `tol` and is never
    /// below it). Non-finite inputs give a non-finite distance.
    pub fn segment_distance(&self, a: Vector3<f64>, b: Vector3<f64>, tol: f64) -> SegmentDistance {
        let (t, _) = self.segment_search(a, b, tol, f64::INFINITY);
        self.segment_result(a, b, t)
    }

    /// As [`Tank::segment_distance`], but only looks for distances below `bound` (m): `None`
    /// means the segment is no closer than `bound − tol`; `Some` holds a distance below `bound`,
    /// exact to within `tol` (NaN inputs give `None`). Pass the best distance found so far to skip far segments quickly.
    pub fn segment_distance_below(
        &self,
        a: Vector3<f64>,
        b: Vector3<f64>,
        tol: f64,
        bound: f64,
    ) -> Option<SegmentDistance> {
        let (t, d2) = self.segment_search(a, b, tol, bound);
        (d2.sqrt() < bound).then(|| self.segment_result(a, b, t))
    }

    /// The [`SegmentDistance`] of the point at parameter `t` of `a → b`.
    fn segment_result(&self, a: Vector3<f64>, b: Vector3<f64>, t: f64) -> SegmentDistance {
        let body_point = a + (b - a) * t;
        let sp = self.point_distance(body_point);
        SegmentDistance {
            distance: sp.distance,
            t,
            body_point,
            surface: sp.surface,
            surface_point: sp.point,
        }
    }

    /// Clearance (m) of the polyline `polyline` (world, m, at least 2 points) swept by
    /// `body_radius` (m, ≥ 0): least distance to the surfaces minus the radius, exact to within
    /// [`CLEARANCE_TOL`]. Refuses ([`KinError::Degenerate`]) fewer than 2 points, non-finite
    /// points and a negative or non-finite radius.
    pub fn clearance(
        &self,
        polyline: &[Vector3<f64>],
        body_radius: f64,
    ) -> Result<Clearance, KinError> {
        self.clearance_with_tol(polyline, body_radius, CLEARANCE_TOL)
    }

    /// As [`Tank::clearance`] with the tolerance `tol` (m, > 0).
    pub fn clearance_with_tol(
        &self,
        polyline: &[Vector3<f64>],
        body_radius: f64,
        tol: f64,
    ) -> Result<Clearance, KinError> {
        if polyline.len() < 2 {
            return Err(KinError::Degenerate(format!(
                "clearance needs a polyline of at least 2 points, got {}",
                polyline.len()
            )));
        }
        if let Some(i) = polyline
            .iter()
            .position(|p| !p.iter().all(|c| c.is_finite()))
        {
            let p = polyline[i];
            return Err(KinError::Degenerate(format!(
                "clearance: polyline point {} = ({}, {}, {}) is not finite",
                i + 1,
                p.x,
                p.y,
                p.z
            )));
        }
        if !(body_radius.is_finite() && body_radius >= 0.0) {
            return Err(KinError::Degenerate(format!(
                "clearance: body radius {body_radius} m must be finite and non-negative"
            )));
        }
        if !(tol.is_finite() && tol > 0.0) {
            return Err(KinError::Degenerate(format!(
                "clearance: tolerance {tol} m must be finite and positive"
            )));
        }
        // The vertices give a cheap first bound, so far segments are pruned at their root.
        let mut best = (f64::INFINITY, 0, 0.0);
        for (i, p) in polyline.iter().enumerate() {
            let d2 = self
                .local_distance2(p.x, p.y - self.axis_y, p.z - self.axis_z)
                .0;
            if d2 < best.0 {
                best = if i + 1 < polyline.len() {
                    (d2, i, 0.0)
                } else {
                    (d2, i - 1, 1.0)
                };
            }
        }
        let mut best = (best.0.sqrt(), best.1, best.2);
        for (i, w) in polyline.windows(2).enumerate() {
            let (t, d2) = self.segment_search(w[0], w[1], tol, best.0);
            let d = d2.sqrt();
            if d < best.0 {
                best = (d, i, t);
            }
        }
        let (_, segment, t) = best;
        let (a, b) = (polyline[segment], polyline[segment + 1]);
        let body_point = a + (b - a) * t;
        let sp = self.point_distance(body_point);
        Ok(Clearance {
            value: sp.distance - body_radius,
            segment,
            t,
            body_point,
            surface: sp.surface,
            surface_point: sp.point,
        })
    }

    /// Squared distance from the point at world x and radial offset `(ry, rz)` from the axis.
    #[inline]
    fn local_distance2(&self, x: f64, ry: f64, rz: f64) -> (f64, Surface) {
        let rho = (ry * ry + rz * rz).sqrt();
        let r = self.radius;
        let hn = x - self.near_x;
        let en = rho - rho.clamp(self.near_opening, r);
        let mut best = (hn * hn + en * en, Surface::NearWall);
        let hf = x - self.far_x;
        let ef = rho - rho.clamp(self.far_opening, r);
        let df = hf * hf + ef * ef;
        if df < best.0 {
            best = (df, Surface::FarWall);
        }
        let dx = (self.near_x - x).max(x - self.far_x).max(0.0);
        let es = rho - r;
        let ds = es * es + dx * dx;
        if ds < best.0 {
            best = (ds, Surface::Shell);
        }
        best
    }

    /// Branch-and-bound over t ∈ [0, 1]: returns the best parameter and its squared distance.
    /// Intervals whose lower bound cannot beat `min(best, bound)` by more than `tol` are pruned.
    fn segment_search(&self, a: Vector3<f64>, b: Vector3<f64>, tol: f64, bound: f64) -> (f64, f64) {
        let tol = tol.max(0.0);
        let o = [a.x, a.y - self.axis_y, a.z - self.axis_z];
        let d = [b.x - a.x, b.y - a.y, b.z - a.z];
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let at = |t: f64| [o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]];
        let dist = |p: [f64; 3]| {
            #[cfg(test)]
            tests::EVALS.with(|c| c.set(c.get() + 1));
            self.local_distance2(p[0], p[1], p[2]).0.sqrt()
        };

        let (p0, p1) = (at(0.0), at(1.0));
        let (g0, g1) = (dist(p0), dist(p1));
        let (mut best, mut best_t) = if g1 < g0 { (g1, 1.0) } else { (g0, 0.0) };
        let lb = (0.5 * (g0 + g1 - len)).max(self.interval_bound(p0, p1));
        if !beats(lb, best.min(bound) - tol) {
            return (best_t, best * best);
        }

        let mut stack = [Interval::default(); STACK];
        stack[0] = Interval {
            t0: 0.0,
            t1: 1.0,
            g0,
            g1,
            lb,
            depth: 0,
        };
        let mut n = 1;
        while n > 0 {
            n -= 1;
            let iv = stack[n];
            if !beats(iv.lb, best.min(bound) - tol) || iv.depth >= MAX_DEPTH {
                continue;
            }
            let tm = 0.5 * (iv.t0 + iv.t1);
            let (q0, qm, q1) = (at(iv.t0), at(tm), at(iv.t1));
            let gm = dist(qm);
            if gm < best {
                best = gm;
                best_t = tm;
            }
            let thr = best.min(bound) - tol;
            let half = 0.5 * len * (iv.t1 - iv.t0);
            let left = Interval {
                t0: iv.t0,
                t1: tm,
                g0: iv.g0,
                g1: gm,
                lb: (0.5 * (iv.g0 + gm - half)).max(self.interval_bound(q0, qm)),
                depth: iv.depth + 1,
            };
            let right = Interval {
                t0: tm,
                t1: iv.t1,
                g0: gm,
                g1: iv.g1,
                lb: (0.5 * (gm + iv.g1 - half)).max(self.interval_bound(qm, q1)),
                depth: iv.depth + 1,
            };
            // Push the more promising child last so it is explored first.
            let (first, second) = if left.lb <= right.lb {
                (right, left)
            } else {
                (left, right)
            };
            for child in [first, second] {
                if beats(child.lb, thr) && n < STACK {
                    stack[n] = child;
                    n += 1;
                }
            }
        }
        (best_t, best * best)
    }

    /// A lower bound (m) of the distance from the sub-segment `p → q` (x world, y and z relative
    /// to the axis) to the surfaces. Exact for the wall faces (|h| is linear) and for the shell
    /// (|ρ − R| is convex or concave along a line); for each rim circle it bounds
    /// `h² + (ρ − r)² = h² + ρ² − 2rρ + r²` below by replacing the convex ρ with its chord, which
    /// leaves a convex quadratic and loses only second-order terms.
    fn interval_bound(&self, p: [f64; 3], q: [f64; 3]) -> f64 {
        let d = [q[0] - p[0], q[1] - p[1], q[2] - p[2]];
        let rho0 = (p[1] * p[1] + p[2] * p[2]).sqrt();
        let rho1 = (q[1] * q[1] + q[2] * q[2]).sqrt();
        let dr2 = d[1] * d[1] + d[2] * d[2];
        let rho_min = if dr2 > 0.0 {
            let s = (-(p[1] * d[1] + p[2] * d[2]) / dr2).clamp(0.0, 1.0);
            let (y, z) = (p[1] + s * d[1], p[2] + s * d[2]);
            (y * y + z * z).sqrt()
        } else {
            rho0
        };
        let rho_max = rho0.max(rho1);
        let w2 = dr2 + d[0] * d[0];
        let r = self.radius;
        let mut lb2 = f64::INFINITY;

        for (xc, inner) in [
            (self.near_x, self.near_opening),
            (self.far_x, self.far_opening),
        ] {
            let h0 = p[0] - xc;
            let h1 = q[0] - xc;
            // The face a ≤ ρ ≤ R: distance |h| where it applies.
            if rho_max >= inner && rho_min <= r {
                let face = if h0 * h1 <= 0.0 {
                    0.0
                } else {
                    h0.abs().min(h1.abs())
                };
                lb2 = lb2.min(face * face);
            }
            // The two rim circles.
            let wd = h0 * d[0] + p[1] * d[1] + p[2] * d[2];
            for rc in [inner, r] {
                let e0 = rho0 - rc;
                let c = h0 * h0 + e0 * e0;
                let bq = 2.0 * (wd - rc * (rho1 - rho0));
                let s = if w2 > 0.0 {
                    (-bq / (2.0 * w2)).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                lb2 = lb2.min(c + s * (bq + w2 * s));
            }
        }
        // The shell's side, where the sub-segment's x range meets the tank's.
        if p[0].max(q[0]) >= self.near_x && p[0].min(q[0]) <= self.far_x {
            let side = if rho_min >= r {
                rho_min - r
            } else if rho_max <= r {
                r - rho_max
            } else {
                0.0
            };
            lb2 = lb2.min(side * side);
        }
        lb2.max(0.0).sqrt()
    }
}

/// Whether an interval with lower bound `lb` may hold a distance below `threshold` (false on
/// NaN, so non-finite input ends the search).
#[inline]
fn beats(lb: f64, threshold: f64) -> bool {
    lb < threshold
}

/// One interval of the branch-and-bound, with the distances at its ends and its lower bound.
#[derive(Debug, Clone, Copy, Default)]
struct Interval {
    t0: f64,
    t1: f64,
    g0: f64,
    g1: f64,
    lb: f64,
    depth: u32,
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::cell::Cell;

    thread_local! {
        /// Point evaluations made by the branch-and-bound on this thread.
        pub(super) static EVALS: Cell<usize> = const { Cell::new(0) };
    }

    /// World point from millimetres.
    fn mm(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z) * 1e-3
    }

    /// World point from millimetres, y and z relative to the default tank axis.
    fn tank_mm(x: f64, dy: f64, dz: f64) -> Vector3<f64> {
        mm(x, 550.0 + dy, 751.0 + dz)
    }

    fn evals<T>(f: impl FnOnce() -> T) -> (T, usize) {
        EVALS.with(|c| c.set(0));
        let out = f();
        (out, EVALS.with(|c| c.get()))
    }

    const TOL: f64 = 1e-7;
    const BODY: f64 = 0.040;

    fn assert_close(what: &str, got: f64, want: f64, tol: f64) {
        assert!(
            (got - want).abs() <= tol,
            "{what}: got {got}, want {want} (±{tol})"
        );
    }

    #[test]
    fn axis_segment_through_near_opening_is_80_mm_from_its_rim() {
        // x = 1000 → 1500 on the axis: the near rim is 80 mm away at x = 1250 (t = 0.5); the far
        // rim is ≥ √(150² + 30²) = 153 mm away, the shell 160 mm.
        let tank = Tank::default();
        let c = tank
            .clearance(
                &[tank_mm(1000.0, 0.0, 0.0), tank_mm(1500.0, 0.0, 0.0)],
                BODY,
            )
            .unwrap();
        assert_close("clearance", c.value, 0.040, TOL);
        assert_eq!(c.surface, Surface::NearWall);
        assert_eq!(c.segment, 0);
        assert_close("t", c.t, 0.5, 2e-4);
        // On the axis the rim point is taken in +y.
        assert!((c.surface_point - tank_mm(1250.0, 80.0, 0.0)).norm() < 1e-6);
    }

    #[test]
    fn axis_segment_ending_50_mm_before_p_is_nearest_to_p_rim() {
        // Ending at x = 1600 the far rim (30 mm, 50 mm ahead) is √(50² + 30²) = √3400 mm away,
        // nearer than the near rim's 80 mm.
        let tank = Tank::default();
        let c = tank
            .clearance(
                &[tank_mm(1000.0, 0.0, 0.0), tank_mm(1600.0, 0.0, 0.0)],
                BODY,
            )
            .unwrap();
        assert_close("clearance", c.value, 3400f64.sqrt() * 1e-3 - BODY, TOL);
        assert_eq!(c.surface, Surface::FarWall);
        assert_close("t", c.t, 1.0, 1e-9);
    }

    #[test]
    fn axis_segment_through_p_penetrates_by_10_mm() {
        // Through P (radius 30 mm) at x = 1650, t = 650/700: clearance 30 − 40 = −10 mm.
        let tank = Tank::default();
        let c = tank
            .clearance(
                &[tank_mm(1000.0, 0.0, 0.0), tank_mm(1700.0, 0.0, 0.0)],
                BODY,
            )
            .unwrap();
        assert_close("clearance", c.value, -0.010, TOL);
        assert_eq!(c.surface, Surface::FarWall);
        // Near a smooth minimum D ≈ 30 mm + h²/(60 mm), so within tol the position is only known
        // to √(60 mm · tol) ≈ 0.08 mm.
        assert_close("t", c.t, 650.0 / 700.0, 2e-4);
        assert!((c.body_point - tank_mm(1650.0, 0.0, 0.0)).norm() < 1.5e-4);
    }

    #[test]
    fn segment_parallel_to_axis_40_mm_off_touches_near_rim() {
        // 40 mm off the axis through the 80 mm opening: 40 mm from the rim at x = 1250.
        let tank = Tank::default();
        let c = tank
            .clearance(
                &[tank_mm(1100.0, 40.0, 0.0), tank_mm(1400.0, 40.0, 0.0)],
                BODY,
            )
            .unwrap();
        assert!(c.value.abs() <= 1e-6, "clearance {}", c.value);
        assert_eq!(c.surface, Surface::NearWall);
        assert!((c.surface_point - tank_mm(1250.0, 80.0, 0.0)).norm() < 1e-5);
    }

    #[test]
    fn tilted_segment_touches_near_rim_at_its_middle() {
        // The line through (1250, +40, 0) with direction (cos 30°, 0, sin 30°): at parameter s (m)
        // h = s cos 30°, ρ = u = √(0.04² + s² sin² 30°), and
        // D² − 0.04² = (u² − 0.04²) cot² 30° + (0.08 − u)² − 0.04² = (u − 0.04)·4u ≥ 0,
        // so the rim is exactly 40 mm away at s = 0 and farther elsewhere (ρ ≤ 64 mm keeps the
        // shell ≥ 96 mm away): a smooth interior minimum, clearance 0.
        let tank = Tank::default();
        let (c30, s30) = (30f64.to_radians().cos(), 0.5);
        let a = tank_mm(1250.0 - 100.0 * c30, 40.0, -100.0 * s30);
        let b = tank_mm(1250.0 + 100.0 * c30, 40.0, 100.0 * s30);
        let (c, n) = evals(|| tank.clearance(&[a, b], BODY).unwrap());
        assert!(c.value.abs() <= 1e-6, "clearance {}", c.value);
        assert!(c.value >= -1e-12, "never below the true clearance");
        assert_eq!(c.surface, Surface::NearWall);
        assert_close("t", c.t, 0.5, 1e-3);
        assert!(n < 200, "{n} point evaluations for one near segment");
    }

    #[test]
    fn segment_inside_tank_is_nearest_to_shell() {
        // 60 mm off the axis, x = 1400 → 1500: shell 160 − 60 = 100 mm; near wall
        // √(150² + 20²) mm, far wall 150 mm.
        let tank = Tank::default();
        let (c, n) = evals(|| {
            tank.clearance(
                &[tank_mm(1400.0, 60.0, 0.0), tank_mm(1500.0, 60.0, 0.0)],
                BODY,
            )
            .unwrap()
        });
        assert_close("clearance", c.value, 0.060, TOL);
        assert_eq!(c.surface, Surface::Shell);
        let want = Vector3::new(c.body_point.x, 0.710, 0.751);
        assert!((c.surface_point - want).norm() < 1e-9);
        // A constant distance along the whole segment: the geometric bound settles it at once.
        assert!(n < 10, "{n} point evaluations");
    }

    #[test]
    fn segment_crossing_a_wall_annulus_has_zero_distance() {
        let tank = Tank::default();
        // Through the near wall at ρ = 120 mm, inside the annulus 80…160.
        let c = tank
            .clearance(
                &[tank_mm(1200.0, 120.0, 0.0), tank_mm(1300.0, 120.0, 0.0)],
                BODY,
            )
            .unwrap();
        assert_close("clearance", c.value, -BODY, TOL);
        assert_eq!(c.surface, Surface::NearWall);
        // Slanted through the far wall at t = 0.3, where ρ = √(30² + 45²) mm.
        let a = tank_mm(1620.0, 0.0, 0.0);
        let b = tank_mm(1720.0, 100.0, 150.0);
        let d = tank.segment_distance(a, b, TOL);
        assert!(d.distance <= TOL, "distance {}", d.distance);
        assert_eq!(d.surface, Surface::FarWall);
        assert_close("t", d.t, 0.3, 1e-5);
    }

    #[test]
    fn straight_arm_at_rest_clears_the_shell() {
        // The arm lies on the world x axis, x = 0 … 2000 mm: every point is
        // ρ = √(550² + 751²) = √866501 mm ≈ 930.86 mm from the tank axis, so the nearest surface
        // points are the shell's generator facing the arm (x in 1250…1650, including both rims),
        // at ρ − 160 mm; the walls are farther (√(h² + (ρ − 160)²)). Clearance ρ − 160 − 40 mm.
        let tank = Tank::default();
        let arm: Vec<_> = (0..=10).map(|i| mm(200.0 * i as f64, 0.0, 0.0)).collect();
        let c = tank.clearance(&arm, BODY).unwrap();
        let want = (866501f64.sqrt() - 200.0) * 1e-3;
        assert_close("clearance", c.value, want, TOL);
        assert!((1.25..=1.65).contains(&c.body_point.x), "{}", c.body_point);
        assert!((6..=8).contains(&c.segment), "segment {}", c.segment);
        let sp = c.surface_point - tank.axis_point();
        assert_close("surface point radius", sp.y.hypot(sp.z), 0.160, 1e-12);
        assert!((1.25..=1.65).contains(&c.surface_point.x));
    }

    #[test]
    fn point_distance_picks_the_nearest_surface() {
        let tank = Tank::default();
        // On the axis in the near wall's plane: the opening's rim, in +y.
        let p = tank.point_distance(tank_mm(1250.0, 0.0, 0.0));
        assert_close("rim", p.distance, 0.080, 1e-12);
        assert_eq!(p.surface, Surface::NearWall);
        assert!((p.point - tank_mm(1250.0, 80.0, 0.0)).norm() < 1e-12);
        // Outside, beyond the near rim: √(40² + 30²) mm to the rim circle (wall and shell tie).
        let p = tank.point_distance(tank_mm(1210.0, 0.0, 190.0));
        assert_close("outer rim", p.distance, 0.050, 1e-12);
        assert!((p.point - tank_mm(1250.0, 0.0, 160.0)).norm() < 1e-12);
        // Inside, 10 mm before the far wall, 100 mm off the axis: the far wall's face.
        let p = tank.point_distance(tank_mm(1640.0, -100.0, 0.0));
        assert_close("face", p.distance, 0.010, 1e-12);
        assert_eq!(p.surface, Surface::FarWall);
        // Inside, 20 mm from the shell, mid-tank.
        let p = tank.point_distance(tank_mm(1450.0, 0.0, -140.0));
        assert_close("shell", p.distance, 0.020, 1e-12);
        assert_eq!(p.surface, Surface::Shell);
        assert!((p.point - tank_mm(1450.0, 0.0, -160.0)).norm() < 1e-12);
    }

    #[test]
    fn bounded_search_skips_far_segments() {
        let tank = Tank::default();
        let (a, b) = (tank_mm(1400.0, 60.0, 0.0), tank_mm(1500.0, 60.0, 0.0));
        // True distance 100 mm.
        assert!(tank.segment_distance_below(a, b, TOL, 0.09).is_none());
        let d = tank.segment_distance_below(a, b, TOL, 0.11).unwrap();
        assert_close("distance", d.distance, 0.100, TOL);
        // The resting arm's segment far from the tank is pruned at its root.
        let (none, n) =
            evals(|| tank.segment_distance_below(mm(0.0, 0.0, 0.0), mm(200.0, 0.0, 0.0), TOL, 0.8));
        assert!(none.is_none());
        assert!(n <= 2, "{n} point evaluations");
    }

    #[test]
    fn clearance_refuses_bad_input() {
        let tank = Tank::default();
        let p = tank_mm(1000.0, 0.0, 0.0);
        assert!(matches!(
            tank.clearance(&[p], BODY),
            Err(KinError::Degenerate(_))
        ));
        assert!(matches!(
            tank.clearance(&[], BODY),
            Err(KinError::Degenerate(_))
        ));
        let nan = Vector3::new(f64::NAN, 0.0, 0.0);
        let Err(KinError::Degenerate(msg)) = tank.clearance(&[p, nan], BODY) else {
            panic!("a NaN point must be refused")
        };
        assert!(msg.contains("point 2"), "{msg}");
        assert!(tank.clearance(&[p, p], -1.0).is_err());
        assert!(tank.clearance_with_tol(&[p, p], BODY, 0.0).is_err());
        // A zero-length segment is a point.
        let c = tank.clearance(&[p, p], BODY).unwrap();
        assert_close(
            "point",
            c.value,
            tank.point_distance(p).distance - BODY,
            0.0,
        );
    }

    fn refusal(edit: impl FnOnce(&mut TankConfig)) -> String {
        let mut c = TankConfig::default();
        edit(&mut c);
        match Tank::new(c) {
            Err(KinError::Params(msg)) => msg,
            other => panic!("expected a refusal, got {other:?}"),
        }
    }

    #[test]
    fn bad_tank_config_is_refused_naming_the_key() {
        let msg = refusal(|c| c.far_opening_radius_mm = 200.0);
        assert_eq!(
            msg,
            "tank: `far_opening_radius_mm` = 200 must be smaller than `radius_mm` = 160"
        );
        assert!(refusal(|c| c.near_opening_radius_mm = 160.0).contains("`near_opening_radius_mm`"));
        assert!(refusal(|c| c.axis_y_mm = f64::NAN).contains("`axis_y_mm` = NaN is not a finite"));
        assert!(refusal(|c| c.far_wall_x_mm = f64::INFINITY).contains("`far_wall_x_mm`"));
        assert!(refusal(|c| c.radius_mm = 0.0).contains("`radius_mm` = 0 must be positive"));
        assert!(refusal(|c| c.far_opening_radius_mm = -1.0).contains("`far_opening_radius_mm`"));
        let msg = refusal(|c| c.far_wall_x_mm = 1250.0);
        assert!(msg.contains("`far_wall_x_mm` = 1250 must be greater than `near_wall_x_mm` = 1250"));
    }

    #[test]
    fn tank_config_toml() {
        assert!(toml::from_str::<TankConfig>("radius_mm = 160.0\nwall_mm = 3.0\n").is_err());
        let c: TankConfig = toml::from_str("far_opening_radius_mm = 25.0\n").unwrap();
        assert_eq!(c.far_opening_radius_mm, 25.0);
        assert_eq!(c.radius_mm, 160.0);
        let text = toml::to_string(&TankConfig::default()).unwrap();
        assert_eq!(
            toml::from_str::<TankConfig>(&text).unwrap(),
            TankConfig::default()
        );
        let tank = Tank::new(c).unwrap();
        assert_close("far opening", tank.far_opening_radius(), 0.025, 1e-15);
    }

    #[test]
    fn default_tank_in_metres() {
        let t = Tank::default();
        let near = |a: Vector3<f64>, b: Vector3<f64>| (a - b).norm() < 1e-15;
        assert!(near(t.axis_point(), Vector3::new(0.0, 0.550, 0.751)));
        assert!(near(
            t.near_opening_centre(),
            Vector3::new(1.25, 0.550, 0.751)
        ));
        assert!(near(
            t.far_opening_centre(),
            Vector3::new(1.65, 0.550, 0.751)
        ));
        for (got, want) in [
            (t.near_x(), 1.25),
            (t.far_x(), 1.65),
            (t.radius(), 0.16),
            (t.near_opening_radius(), 0.08),
            (t.far_opening_radius(), 0.03),
        ] {
            assert_close("length", got, want, 1e-15);
        }
        assert_eq!(t.config(), &TankConfig::default());
        assert_eq!(Surface::NearWall.name(), "near wall");
        assert_eq!(Surface::FarWall.name(), "far wall");
        assert_eq!(Surface::Shell.name(), "shell");
    }

    /// A point near the tank, mm relative to the axis (x absolute), snapped to special values
    /// now and then so axis-parallel, in-plane and on-axis segments come up.
    fn near_point() -> impl Strategy<Value = (f64, f64, f64)> {
        let coord = |lo: f64, hi: f64, special: Vec<f64>| {
            prop_oneof![
                3 => lo..hi,
                1 => proptest::sample::select(special),
            ]
        };
        (
            coord(1100.0, 1800.0, vec![1250.0, 1650.0, 1400.0]),
            coord(-250.0, 250.0, vec![0.0, 40.0, -80.0, 160.0]),
            coord(-250.0, 250.0, vec![0.0, 30.0, -120.0]),
        )
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        #[test]
        fn segment_distance_matches_dense_sampling(
            (ax, ay, az) in near_point(),
            (bx, by, bz) in near_point(),
            share in 0..4u8,
        ) {
            let tank = Tank::default();
            let a = tank_mm(ax, ay, az);
            // Sometimes share a coordinate with `a` (parallel to the axis or to a wall).
            let b = match share {
                0 => tank_mm(bx, ay, az),
                1 => tank_mm(ax, by, bz),
                _ => tank_mm(bx, by, bz),
            };
            let d = tank.segment_distance(a, b, TOL);
            const N: usize = 10_000;
            let brute = (0..=N)
                .map(|i| tank.point_distance(a + (b - a) * (i as f64 / N as f64)).distance)
                .fold(f64::INFINITY, f64::min);
            // The samples are at most half a spacing from any point of the segment.
            let resolution = (b - a).norm() / N as f64 / 2.0;
            prop_assert!(d.distance <= brute + TOL + 1e-12,
                "{} exceeds the sampled {} by more than tol", d.distance, brute);
            prop_assert!(d.distance >= brute - resolution - 1e-12,
                "{} below the sampled {} by more than {}", d.distance, brute, resolution);
            // The reported points are consistent.
            prop_assert!((0.0..=1.0).contains(&d.t));
            prop_assert!((d.body_point - (a + (b - a) * d.t)).norm() < 1e-12);
            prop_assert!(((d.body_point - d.surface_point).norm() - d.distance).abs() < 1e-12);
        }
    }
}
