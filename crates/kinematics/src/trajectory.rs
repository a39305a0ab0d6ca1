//! Trajectory planning: quintic polynomial time scaling, spatial linear interpolation and
//! spatial circular interpolation.
//!
//! A [`Segment`] couples a geometric [`Path3`] (parametrised by s ∈ [0, 1], points in m) with a
//! rest-to-rest [`Quintic`] time scaling s(t), giving position, velocity and acceleration in
//! m, m/s and m/s².

use crate::KinError;
use nalgebra::Vector3;
use std::f64::consts::TAU;

fn degenerate(msg: String) -> KinError {
    KinError::Degenerate(msg)
}

fn check_finite(what: &str, x: f64) -> Result<(), KinError> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(degenerate(format!("{what} is not a finite number ({x})")))
    }
}

fn check_finite3(what: &str, v: &Vector3<f64>) -> Result<(), KinError> {
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(i) => Err(degenerate(format!(
            "{what} has a non-finite coordinate {} ({})",
            ["x", "y", "z"][i],
            v[i]
        ))),
    }
}

/// Horner evaluation of Σ c[k]·x^k (coefficients lowest order first).
fn horner(c: &[f64], x: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &ck| acc * x + ck)
}

/// Coefficients of the derivative of `c` (lowest order first).
fn derivative<const N: usize, const M: usize>(c: &[f64; N]) -> [f64; M] {
    debug_assert_eq!(M + 1, N);
    std::array::from_fn(|k| (k + 1) as f64 * c[k + 1])
}

/// A root of `c` in [lo, hi] when `c` changes sign there (or vanishes at an end), by bisection
/// to machine precision.
fn bisect_root(c: &[f64], mut lo: f64, mut hi: f64) -> Option<f64> {
    let mut flo = horner(c, lo);
    let fhi = horner(c, hi);
    if flo == 0.0 {
        return Some(lo);
    }
    if fhi == 0.0 {
        return Some(hi);
    }
    if flo.signum() == fhi.signum() {
        return None;
    }
    for _ in 0..200 {
        let mid = lo + 0.5 * (hi - lo);
        if mid <= lo || mid >= hi {
            break;
        }
        let fmid = horner(c, mid);
        if fmid == 0.0 {
            return Some(mid);
        }
        if fmid.signum() == flo.signum() {
            lo = mid;
            flo = fmid;
        } else {
            hi = mid;
        }
    }
    Some(lo + 0.5 * (hi - lo))
}

/// The real sign-changing roots of the polynomial `c` (lowest order first, degree ≤ 5) in
/// [lo, hi], ascending, written to `out`; returns how many. The derivative's roots split the
/// interval into monotone pieces, each bisected, so the roots are exact to machine precision.
fn roots_in(c: &[f64], lo: f64, hi: f64, out: &mut [f64; 5]) -> usize {
    let mut n = c.len().min(6);
    while n > 0 && c[n - 1] == 0.0 {
        n -= 1;
    }
    if n <= 1 {
        return 0; // a constant has no isolated roots
    }
    let mut d = [0.0; 5];
    for k in 1..n {
        d[k - 1] = k as f64 * c[k];
    }
    let mut crit = [0.0; 5];
    let ncrit = roots_in(&d[..n - 1], lo, hi, &mut crit);
    let mut knots = [0.0; 7];
    let mut nk = 0;
    knots[nk] = lo;
    nk += 1;
    for &x in crit[..ncrit].iter().filter(|&&x| x > lo && x < hi) {
        knots[nk] = x;
        nk += 1;
    }
    knots[nk] = hi;
    nk += 1;
    let mut count = 0;
    for w in knots[..nk].windows(2) {
        if let Some(r) = bisect_root(&c[..n], w[0], w[1]) {
            if count < out.len() && (count == 0 || r > out[count - 1]) {
                out[count] = r;
                count += 1;
            }
        }
    }
    count
}

/// One sample of a scalar trajectory: position (u), velocity (u/s), acceleration (u/s²) and
/// jerk (u/s³), where u is the unit of the planned quantity (m, rad, or 1 for a time scaling).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample1 {
    /// Position, u.
    pub pos: f64,
    /// Velocity, u/s.
    pub vel: f64,
    /// Acceleration, u/s².
    pub acc: f64,
    /// Jerk, u/s³.
    pub jerk: f64,
}

/// A fifth-order polynomial on t ∈ [0, T] (s) meeting given position, velocity and
/// acceleration at both ends. Outside [0, T] it holds the boundary position with zero
/// derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quintic {
    /// Position coefficients in normalised time τ = t/T, lowest order first.
    pos: [f64; 6],
    /// dq/dτ coefficients.
    vel: [f64; 5],
    /// d²q/dτ² coefficients.
    acc: [f64; 4],
    /// d³q/dτ³ coefficients.
    jerk: [f64; 3],
    /// T, s.
    duration: f64,
}

impl Quintic {
    /// The quintic from (p0 u, v0 u/s, a0 u/s²) at t = 0 to (p1, v1, a1) at t = `duration` s.
    /// Refuses non-finite input and a duration ≤ 0.
    pub fn new(
        p0: f64,
        v0: f64,
        a0: f64,
        p1: f64,
        v1: f64,
        a1: f64,
        duration: f64,
    ) -> Result<Quintic, KinError> {
        for (what, x) in [
            ("quintic: start position", p0),
            ("quintic: start velocity", v0),
            ("quintic: start acceleration", a0),
            ("quintic: end position", p1),
            ("quintic: end velocity", v1),
            ("quintic: end acceleration", a1),
            ("quintic: duration", duration),
        ] {
            check_finite(what, x)?;
        }
        if duration <= 0.0 {
            return Err(degenerate(format!(
                "quintic: duration must be positive, got {duration} s"
            )));
        }
        let t = duration;
        // Boundary conditions in τ = t/T: q'(τ) = T·v, q''(τ) = T²·a.
        let (vv0, vv1, aa0, aa1) = (v0 * t, v1 * t, a0 * t * t, a1 * t * t);
        let h = p1 - p0;
        let pos = [
            p0,
            vv0,
            0.5 * aa0,
            10.0 * h - 6.0 * vv0 - 4.0 * vv1 - 0.5 * (3.0 * aa0 - aa1),
            -15.0 * h + 8.0 * vv0 + 7.0 * vv1 + 0.5 * (3.0 * aa0 - 2.0 * aa1),
            6.0 * h - 3.0 * vv0 - 3.0 * vv1 - 0.5 * (aa0 - aa1),
        ];
        if pos.iter().any(|c| !c.is_finite()) {
            return Err(degenerate(
                "quintic: the boundary values overflow the polynomial coefficients".to_string(),
            ));
        }
        let vel = derivative::<6, 5>(&pos);
        let acc = derivative::<5, 4>(&vel);
        let jerk = derivative::<4, 3>(&acc);
        Ok(Quintic {
            pos,
            vel,
            acc,
            jerk,
            duration,
        })
    }

    /// The rest-to-rest time scaling s(t) = 10τ³ − 15τ⁴ + 6τ⁵, τ = t/T, from s = 0 to 1 (unitless)
    /// over `duration` s with zero velocity and acceleration at both ends. Refuses a non-finite
    /// duration or one ≤ 0.
    pub fn rest_to_rest(duration: f64) -> Result<Quintic, KinError> {
        Quintic::new(0.0, 0.0, 0.0, 1.0, 0.0, 0.0, duration)
    }

    /// The duration T, s.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// Position, velocity, acceleration and jerk at time `t` (s). Before 0 and after T it holds
    /// the boundary position with zero derivatives; a NaN `t` gives NaN.
    pub fn eval(&self, t: f64) -> Sample1 {
        let hold = |pos| Sample1 {
            pos,
            vel: 0.0,
            acc: 0.0,
            jerk: 0.0,
        };
        if t < 0.0 {
            return hold(self.pos[0]);
        }
        if t > self.duration {
            return hold(horner(&self.pos, 1.0));
        }
        let tau = t / self.duration;
        let inv = 1.0 / self.duration;
        Sample1 {
            pos: horner(&self.pos, tau),
            vel: horner(&self.vel, tau) * inv,
            acc: horner(&self.acc, tau) * inv * inv,
            jerk: horner(&self.jerk, tau) * inv * inv * inv,
        }
    }

    /// The largest |velocity| over [0, T], u/s: exact, from the endpoints and the roots of the
    /// acceleration polynomial.
    pub fn max_abs_vel(&self) -> f64 {
        Self::max_abs_on_unit(&self.vel, &self.acc) / self.duration
    }

    /// The largest |acceleration| over [0, T], u/s²: exact, from the endpoints and the roots of
    /// the jerk polynomial.
    pub fn max_abs_acc(&self) -> f64 {
        Self::max_abs_on_unit(&self.acc, &self.jerk) / (self.duration * self.duration)
    }

    /// max |f(τ)| over τ ∈ [0, 1], given f and its derivative `df`.
    fn max_abs_on_unit(f: &[f64], df: &[f64]) -> f64 {
        let mut roots = [0.0; 5];
        let n = roots_in(df, 0.0, 1.0, &mut roots);
        roots[..n]
            .iter()
            .chain([0.0, 1.0].iter())
            .map(|&tau| horner(f, tau).abs())
            .fold(0.0, f64::max)
    }
}

/// A curve in space parametrised by s ∈ [0, 1]; points in m.
pub trait Path3 {
    /// The point p(s), m.
    fn point(&self, s: f64) -> Vector3<f64>;
    /// The first derivative dp/ds, m.
    fn tangent(&self, s: f64) -> Vector3<f64>;
    /// The second derivative d²p/ds², m.
    fn curvature_vec(&self, s: f64) -> Vector3<f64>;
    /// The arc length over s ∈ [0, 1], m.
    fn length(&self) -> f64;
}

/// Spatial linear interpolation: the straight segment p(s) = a + s·(b − a), m. Values of s
/// outside [0, 1] extrapolate the line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearPath {
    a: Vector3<f64>,
    b: Vector3<f64>,
}

impl LinearPath {
    /// The segment from `a` to `b` (m). `a == b` is allowed (the point stays put); non-finite
    /// coordinates are refused.
    pub fn new(a: Vector3<f64>, b: Vector3<f64>) -> Result<LinearPath, KinError> {
        check_finite3("linear path: start", &a)?;
        check_finite3("linear path: end", &b)?;
        Ok(LinearPath { a, b })
    }

    /// The start point a, m.
    pub fn start(&self) -> Vector3<f64> {
        self.a
    }

    /// The end point b, m.
    pub fn end(&self) -> Vector3<f64> {
        self.b
    }
}

impl Path3 for LinearPath {
    fn point(&self, s: f64) -> Vector3<f64> {
        self.a + (self.b - self.a) * s
    }

    fn tangent(&self, _s: f64) -> Vector3<f64> {
        self.b - self.a
    }

    fn curvature_vec(&self, _s: f64) -> Vector3<f64> {
        Vector3::zeros()
    }

    fn length(&self) -> f64 {
        (self.b - self.a).norm()
    }
}

/// Spatial circular interpolation: p(s) = c + r·(cos θ·u + sin θ·(n × u)), θ = s·sweep, where
/// c is the centre (m), n the unit normal, r the radius (m) and u the unit direction of s = 0.
/// The arc turns about n by the right-hand rule; values of s outside [0, 1] continue round the
/// circle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArcPath {
    centre: Vector3<f64>,
    normal: Vector3<f64>,
    /// Unit direction from the centre to p(0).
    u: Vector3<f64>,
    /// n × u.
    w: Vector3<f64>,
    radius: f64,
    sweep: f64,
}

impl ArcPath {
    /// The arc of `radius` m about `centre` (m) in the plane with `normal` (any length), starting
    /// in the direction of `start` (m) projected onto that plane as seen from the centre, and
    /// turning by `sweep_rad` rad (negative for clockwise about `normal`, 2π for a full circle).
    /// Refuses a zero normal, radius ≤ 0, a start on the axis and non-finite values.
    pub fn from_centre_normal_radius(
        centre: Vector3<f64>,
        normal: Vector3<f64>,
        radius: f64,
        start: Vector3<f64>,
        sweep_rad: f64,
    ) -> Result<ArcPath, KinError> {
        check_finite3("arc: centre", &centre)?;
        check_finite3("arc: normal", &normal)?;
        check_finite3("arc: start", &start)?;
        check_finite("arc: radius", radius)?;
        check_finite("arc: sweep", sweep_rad)?;
        if radius <= 0.0 {
            return Err(degenerate(format!(
                "arc: radius must be positive, got {radius} m"
            )));
        }
        let n = normal
            .try_normalize(0.0)
            .filter(|n| n.iter().all(|x| x.is_finite()));
        let Some(n) = n else {
            return Err(degenerate("arc: the normal is the zero vector".to_string()));
        };
        let d = start - centre;
        let inplane = d - n * n.dot(&d);
        let tol = 1e-12 * d.norm().max(radius);
        if inplane.norm() <= tol {
            return Err(degenerate(
                "arc: the start point lies on the circle's axis, so it gives no direction"
                    .to_string(),
            ));
        }
        let u = inplane.normalize();
        Ok(ArcPath {
            centre,
            normal: n,
            u,
            w: n.cross(&u),
            radius,
            sweep: sweep_rad,
        })
    }

    /// The circle through three points (m): centre, unit normal oriented so that p1 → p2 → p3
    /// runs counter-clockwise, and radius. Refuses non-finite, coincident or collinear points.
    fn circumcircle(
        p1: Vector3<f64>,
        p2: Vector3<f64>,
        p3: Vector3<f64>,
    ) -> Result<(Vector3<f64>, Vector3<f64>, f64), KinError> {
        check_finite3("arc: p1", &p1)?;
        check_finite3("arc: p2", &p2)?;
        check_finite3("arc: p3", &p3)?;
        let (d12, d23, d13) = ((p2 - p1).norm(), (p3 - p2).norm(), (p3 - p1).norm());
        let tol = 1e-9 * d12.max(d23).max(d13);
        for (name, d) in [("p1 and p2", d12), ("p2 and p3", d23), ("p1 and p3", d13)] {
            if d <= tol {
                return Err(degenerate(format!(
                    "arc: {name} coincide, so no unique circle passes the three points"
                )));
            }
        }
        let a = p2 - p1;
        let b = p3 - p1;
        let axb = a.cross(&b);
        let axb2 = axb.norm_squared();
        if axb.norm() <= 1e-9 * d12 * d13 {
            return Err(degenerate(
                "arc: the three points are collinear, so no circle passes them".to_string(),
            ));
        }
        let centre = p1
            + (b.cross(&axb) * a.norm_squared() + axb.cross(&a) * b.norm_squared()) / (2.0 * axb2);
        let normal = axb / axb2.sqrt();
        Ok((centre, normal, (p1 - centre).norm()))
    }

    /// The arc that starts at `p1`, passes `p2` and ends at `p3` (m). Refuses coincident,
    /// collinear or non-finite points.
    pub fn through_three_points(
        p1: Vector3<f64>,
        p2: Vector3<f64>,
        p3: Vector3<f64>,
    ) -> Result<ArcPath, KinError> {
        let (centre, normal, radius) = Self::circumcircle(p1, p2, p3)?;
        let mut arc = Self::from_centre_normal_radius(centre, normal, radius, p1, TAU)?;
        let d3 = p3 - centre;
        let mut theta = d3.dot(&arc.w).atan2(d3.dot(&arc.u));
        if theta <= 0.0 {
            theta += TAU;
        }
        arc.sweep = theta;
        Ok(arc)
    }

    /// The full circle (sweep 2π) through `p1`, `p2`, `p3` (m), starting at `p1` and heading
    /// toward `p2` (which it meets before `p3`). Refuses coincident, collinear or non-finite
    /// points.
    pub fn circle_through_three_points(
        p1: Vector3<f64>,
        p2: Vector3<f64>,
        p3: Vector3<f64>,
    ) -> Result<ArcPath, KinError> {
        let (centre, normal, radius) = Self::circumcircle(p1, p2, p3)?;
        Self::from_centre_normal_radius(centre, normal, radius, p1, TAU)
    }

    /// The centre, m.
    pub fn centre(&self) -> Vector3<f64> {
        self.centre
    }

    /// The unit normal of the circle's plane; the arc turns about it by the right-hand rule.
    pub fn normal(&self) -> Vector3<f64> {
        self.normal
    }

    /// The radius, m.
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// The signed angle turned from s = 0 to s = 1, rad.
    pub fn sweep(&self) -> f64 {
        self.sweep
    }

    /// The unit radial direction at s.
    fn radial(&self, s: f64) -> Vector3<f64> {
        let (sin, cos) = (s * self.sweep).sin_cos();
        self.u * cos + self.w * sin
    }
}

impl Path3 for ArcPath {
    fn point(&self, s: f64) -> Vector3<f64> {
        self.centre + self.radial(s) * self.radius
    }

    fn tangent(&self, s: f64) -> Vector3<f64> {
        let (sin, cos) = (s * self.sweep).sin_cos();
        (self.w * cos - self.u * sin) * (self.radius * self.sweep)
    }

    fn curvature_vec(&self, s: f64) -> Vector3<f64> {
        -self.radial(s) * (self.radius * self.sweep * self.sweep)
    }

    fn length(&self) -> f64 {
        self.sweep.abs() * self.radius
    }
}

/// One sample of a spatial trajectory: position (m), velocity (m/s), acceleration (m/s²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample3 {
    /// Position, m.
    pub pos: Vector3<f64>,
    /// Velocity, m/s.
    pub vel: Vector3<f64>,
    /// Acceleration, m/s².
    pub acc: Vector3<f64>,
}

/// A path travelled rest-to-rest in a given time: s(t) is [`Quintic::rest_to_rest`].
#[derive(Debug, Clone, PartialEq)]
pub struct Segment<P: Path3> {
    path: P,
    scaling: Quintic,
}

impl<P: Path3> Segment<P> {
    /// `path` travelled from rest to rest in `duration` s. Refuses a non-finite duration or one
    /// ≤ 0.
    pub fn new(path: P, duration: f64) -> Result<Segment<P>, KinError> {
        Ok(Segment {
            path,
            scaling: Quintic::rest_to_rest(duration)?,
        })
    }

    /// The duration, s.
    pub fn duration(&self) -> f64 {
        self.scaling.duration()
    }

    /// The geometric path.
    pub fn path(&self) -> &P {
        &self.path
    }

    /// The time scaling s(t) (unitless over s).
    pub fn scaling(&self) -> &Quintic {
        &self.scaling
    }

    /// Position (m), velocity (m/s) and acceleration (m/s²) at time `t` (s), by the chain rule
    /// v = p′(s)·ṡ, a = p″(s)·ṡ² + p′(s)·s̈. Before 0 and after the duration the path's ends are
    /// held at rest.
    pub fn eval(&self, t: f64) -> Sample3 {
        let s = self.scaling.eval(t);
        let tangent = self.path.tangent(s.pos);
        Sample3 {
            pos: self.path.point(s.pos),
            vel: tangent * s.vel,
            acc: self.path.curvature_vec(s.pos) * (s.vel * s.vel) + tangent * s.acc,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Unit};
    use proptest::prelude::*;

    fn assert_vec_close(a: Vector3<f64>, b: Vector3<f64>, tol: f64, what: &str) {
        assert!(
            (a - b).norm() <= tol,
            "{what}: {a:?} vs {b:?} (|Δ| = {:e})",
            (a - b).norm()
        );
    }

    /// The s ∈ [0, 1] at which `path` comes closest to `p`: a dense grid, then golden-section.
    fn closest_s(path: &impl Path3, p: Vector3<f64>) -> (f64, f64) {
        let n = 10_000;
        let dist = |s: f64| (path.point(s) - p).norm();
        let best = (0..=n)
            .min_by(|&i, &j| dist(i as f64 / n as f64).total_cmp(&dist(j as f64 / n as f64)));
        let i = best.unwrap() as f64;
        let (mut lo, mut hi) = (
            ((i - 1.0) / n as f64).max(0.0),
            ((i + 1.0) / n as f64).min(1.0),
        );
        let g = 0.5 * (5f64.sqrt() - 1.0);
        for _ in 0..100 {
            let (m1, m2) = (hi - g * (hi - lo), lo + g * (hi - lo));
            if dist(m1) < dist(m2) {
                hi = m2;
            } else {
                lo = m1;
            }
        }
        let s = 0.5 * (lo + hi);
        (s, dist(s))
    }

    /// Checks that tangent = dp/ds and curvature_vec = d(tangent)/ds by central differences.
    fn check_derivatives(path: &impl Path3, scale: f64) {
        let h = 1e-5;
        for i in 0..=20 {
            let s = i as f64 / 20.0;
            let dp = (path.point(s + h) - path.point(s - h)) / (2.0 * h);
            assert_vec_close(path.tangent(s), dp, 1e-6 * scale, "tangent vs dp/ds");
            let dt = (path.tangent(s + h) - path.tangent(s - h)) / (2.0 * h);
            assert_vec_close(path.curvature_vec(s), dt, 1e-5 * scale, "p'' vs dp'/ds");
        }
    }

    fn is_degenerate<T: std::fmt::Debug>(r: Result<T, KinError>) -> bool {
        matches!(r, Err(KinError::Degenerate(ref m)) if !m.is_empty() && !m.contains('\n'))
    }

    /// A circle by hand: centre, radius and a tilted plane (orthonormal e1, e2, normal e1 × e2).
    fn tilted_circle(
        centre: Vector3<f64>,
        radius: f64,
        axis: Vector3<f64>,
        angle: f64,
    ) -> (impl Fn(f64) -> Vector3<f64>, Vector3<f64>) {
        let rot = Rotation3::from_axis_angle(&Unit::new_normalize(axis), angle);
        let (e1, e2) = (rot * Vector3::x(), rot * Vector3::y());
        let n = e1.cross(&e2);
        (
            move |th: f64| centre + (e1 * th.cos() + e2 * th.sin()) * radius,
            n,
        )
    }

    proptest! {
        #[test]
        fn quintic_new_meets_boundary_conditions_and_derivatives_are_consistent(
            p0 in -10.0..10.0f64, v0 in -10.0..10.0f64, a0 in -10.0..10.0f64,
            p1 in -10.0..10.0f64, v1 in -10.0..10.0f64, a1 in -10.0..10.0f64,
            t in 0.1..10.0f64, frac in 0.05..0.95f64,
        ) {
            let q = Quintic::new(p0, v0, a0, p1, v1, a1, t).unwrap();
            prop_assert_eq!(q.duration(), t);
            let (s0, s1) = (q.eval(0.0), q.eval(t));
            // Each derivative compared on its own natural scale (1 + inputs) / T^k.
            let m = 1.0 + [p0, p1, v0 * t, v1 * t, a0 * t * t, a1 * t * t]
                .iter().fold(0.0f64, |acc, x| acc.max(x.abs()));
            let tol = |k: i32| 1e-12 * m / t.powi(k);
            prop_assert!((s0.pos - p0).abs() <= tol(0), "p(0) {} vs {}", s0.pos, p0);
            prop_assert!((s0.vel - v0).abs() <= tol(1), "v(0) {} vs {}", s0.vel, v0);
            prop_assert!((s0.acc - a0).abs() <= tol(2), "a(0) {} vs {}", s0.acc, a0);
            prop_assert!((s1.pos - p1).abs() <= tol(0), "p(T) {} vs {}", s1.pos, p1);
            prop_assert!((s1.vel - v1).abs() <= tol(1), "v(T) {} vs {}", s1.vel, v1);
            prop_assert!((s1.acc - a1).abs() <= tol(2), "a(T) {} vs {}", s1.acc, a1);

            let tm = frac * t;
            let h = 1e-5 * t;
            let (sm, sp, s) = (q.eval(tm - h), q.eval(tm + h), q.eval(tm));
            let cd = |f: f64, b: f64| (f - b) / (2.0 * h);
            prop_assert!((s.vel - cd(sp.pos, sm.pos)).abs() <= 1e-6 * m / t, "vel vs dp/dt");
            prop_assert!((s.acc - cd(sp.vel, sm.vel)).abs() <= 1e-6 * m / (t * t), "acc vs dv/dt");
            prop_assert!((s.jerk - cd(sp.acc, sm.acc)).abs() <= 1e-6 * m / t.powi(3), "jerk vs da/dt");
        }

        #[test]
        fn quintic_max_abs_vel_and_acc_bound_and_reach_the_sampled_extremes(
            p0 in -10.0..10.0f64, v0 in -10.0..10.0f64, a0 in -10.0..10.0f64,
            p1 in -10.0..10.0f64, v1 in -10.0..10.0f64, a1 in -10.0..10.0f64,
            t in 0.1..10.0f64,
        ) {
            let q = Quintic::new(p0, v0, a0, p1, v1, a1, t).unwrap();
            let n = 20_000;
            let (mut vmax, mut amax) = (0.0f64, 0.0f64);
            for i in 0..=n {
                let s = q.eval(t * (i as f64 / n as f64));
                vmax = vmax.max(s.vel.abs());
                amax = amax.max(s.acc.abs());
            }
            let (vx, ax) = (q.max_abs_vel(), q.max_abs_acc());
            // The exact maximum is never below a sample, and the dense grid comes close to it.
            prop_assert!(vx >= vmax * (1.0 - 1e-12), "max_abs_vel {} < sampled {}", vx, vmax);
            prop_assert!(vx <= vmax * (1.0 + 1e-6) + 1e-12, "max_abs_vel {} >> sampled {}", vx, vmax);
            prop_assert!(ax >= amax * (1.0 - 1e-12), "max_abs_acc {} < sampled {}", ax, amax);
            prop_assert!(ax <= amax * (1.0 + 1e-6) + 1e-12, "max_abs_acc {} >> sampled {}", ax, amax);
        }

        #[test]
        fn arc_through_three_points_recovers_a_tilted_circle(
            cx in -2.0..2.0f64, cy in -2.0..2.0f64, cz in -2.0..2.0f64,
            radius in 0.05..3.0f64,
            ax in -1.0..1.0f64, ay in -1.0..1.0f64, az in 0.1..1.0f64, tilt in 0.1..3.0f64,
            th0 in -3.0..3.0f64, gap1 in 0.2..3.0f64, gap2 in 0.2..3.0f64, reverse: bool,
        ) {
            let centre = Vector3::new(cx, cy, cz);
            let (circle, n_plane) = tilted_circle(centre, radius, Vector3::new(ax, ay, az), tilt);
            let dir = if reverse { -1.0 } else { 1.0 };
            let (p1, p2, p3) = (
                circle(th0),
                circle(th0 + dir * gap1),
                circle(th0 + dir * (gap1 + gap2)),
            );
            let arc = ArcPath::through_three_points(p1, p2, p3).unwrap();
            let tol = 1e-9 * (1.0 + radius);
            assert_vec_close(arc.centre(), centre, tol, "centre");
            prop_assert!((arc.radius() - radius).abs() <= tol);
            prop_assert!((arc.normal().norm() - 1.0).abs() <= 1e-12);
            prop_assert!((arc.normal().dot(&n_plane).abs() - 1.0).abs() <= 1e-9, "normal off the plane's");
            assert_vec_close(arc.point(0.0), p1, tol, "starts at p1");
            assert_vec_close(arc.point(1.0), p3, tol, "ends at p3");
            let (s2, d2) = closest_s(&arc, p2);
            prop_assert!(s2 > 0.0 && s2 < 1.0 && d2 <= 1e-7 * (1.0 + radius), "p2 at s={} d={}", s2, d2);
            prop_assert!((arc.sweep().abs() - (gap1 + gap2)).abs() <= 1e-9);
            prop_assert!((arc.length() - (gap1 + gap2) * radius).abs() <= tol);
            for i in 0..=50 {
                let p = arc.point(i as f64 / 50.0);
                prop_assert!(((p - centre).norm() - radius).abs() <= tol, "off the circle");
                prop_assert!((p - centre).dot(&n_plane).abs() <= tol, "off the plane");
            }
            check_derivatives(&arc, radius * (1.0 + arc.sweep().powi(3)));
        }
    }

    #[test]
    fn quintic_new_refuses_non_finite_input_and_bad_duration() {
        let ok = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 1.0];
        for i in 0..7 {
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let mut x = ok;
                x[i] = bad;
                let r = Quintic::new(x[0], x[1], x[2], x[3], x[4], x[5], x[6]);
                assert!(is_degenerate(r), "input {i} = {bad} accepted");
            }
        }
        for t in [0.0, -1.0, -0.0] {
            assert!(is_degenerate(Quintic::new(0.0, 0.0, 0.0, 1.0, 0.0, 0.0, t)));
            assert!(is_degenerate(Quintic::rest_to_rest(t)));
        }
        assert!(Quintic::new(ok[0], ok[1], ok[2], ok[3], ok[4], ok[5], ok[6]).is_ok());
    }

    #[test]
    fn quintic_holds_boundary_position_with_zero_derivatives_outside_the_interval() {
        let q = Quintic::new(1.0, 2.0, 3.0, -4.0, 5.0, -6.0, 2.0).unwrap();
        for t in [-1.0, -1e-9, f64::NEG_INFINITY] {
            let s = q.eval(t);
            assert_eq!(
                (s.pos, s.vel, s.acc, s.jerk),
                (q.eval(0.0).pos, 0.0, 0.0, 0.0)
            );
        }
        for t in [2.0 + 1e-9, 10.0, f64::INFINITY] {
            let s = q.eval(t);
            assert_eq!(
                (s.pos, s.vel, s.acc, s.jerk),
                (q.eval(2.0).pos, 0.0, 0.0, 0.0)
            );
        }
        assert!((q.eval(-1.0).pos - 1.0).abs() < 1e-12);
        assert!((q.eval(3.0).pos + 4.0).abs() < 1e-12);
    }

    #[test]
    fn rest_to_rest_boundaries_monotone_and_analytic_peaks() {
        for t in [0.01, 0.5, 1.0, 3.7, 100.0] {
            let q = Quintic::rest_to_rest(t).unwrap();
            let (s0, s1) = (q.eval(0.0), q.eval(t));
            assert_eq!(s0.pos, 0.0);
            assert!((s1.pos - 1.0).abs() <= 1e-15);
            for v in [s0.vel, s0.acc, s1.vel * t, s1.acc * t * t] {
                assert!(v.abs() <= 1e-12, "end derivative {v}");
            }
            let mut prev = q.eval(0.0).pos;
            for i in 1..=1000 {
                let s = q.eval(t * (i as f64 / 1000.0));
                assert!(s.pos >= prev && s.vel >= 0.0, "not monotone at step {i}");
                prev = s.pos;
            }
            // The known extremes of 10τ³ − 15τ⁴ + 6τ⁵.
            let vpeak = 15.0 / (8.0 * t);
            let apeak = 10.0 / (3f64.sqrt() * t * t);
            assert!((q.max_abs_vel() - vpeak).abs() <= 1e-12 * vpeak);
            assert!((q.max_abs_acc() - apeak).abs() <= 1e-12 * apeak);
            assert!((q.eval(0.5 * t).vel - vpeak).abs() <= 1e-12 * vpeak);
        }
    }

    #[test]
    fn linear_path_endpoints_tangent_and_length() {
        let (a, b) = (Vector3::new(0.1, -0.2, 0.3), Vector3::new(-1.0, 0.5, 2.0));
        let path = LinearPath::new(a, b).unwrap();
        assert_eq!((path.start(), path.end()), (a, b));
        assert_vec_close(path.point(0.0), a, 1e-15, "start");
        assert_vec_close(path.point(1.0), b, 1e-15, "end");
        assert_vec_close(path.point(0.5), (a + b) / 2.0, 1e-15, "midpoint");
        for s in [0.0, 0.3, 0.77, 1.0] {
            assert_vec_close(path.tangent(s), b - a, 1e-15, "tangent");
            assert_eq!(path.curvature_vec(s), Vector3::zeros());
        }
        let d = b - a;
        assert!((path.length() - (d.x * d.x + d.y * d.y + d.z * d.z).sqrt()).abs() <= 1e-15);
        check_derivatives(&path, 1.0);
        assert!(is_degenerate(LinearPath::new(
            a,
            Vector3::new(f64::NAN, 0.0, 0.0)
        )));
    }

    #[test]
    fn arc_through_three_points_refuses_collinear_and_coincident_points() {
        let (p, q) = (Vector3::new(1.0, 2.0, 3.0), Vector3::new(-0.5, 0.25, 4.0));
        let mid = p + (q - p) * 0.3;
        let beyond = p + (q - p) * 2.0;
        for (a, b, c) in [
            (p, mid, q),
            (p, q, beyond),
            (mid, p, q),
            (p, p, q),
            (p, q, q),
            (p, q, p),
        ] {
            assert!(is_degenerate(ArcPath::through_three_points(a, b, c)));
            assert!(is_degenerate(ArcPath::circle_through_three_points(a, b, c)));
        }
        let nan = Vector3::new(0.0, f64::NAN, 0.0);
        assert!(is_degenerate(ArcPath::through_three_points(p, nan, q)));
    }

    #[test]
    fn circle_through_three_points_is_full_and_heads_toward_p2() {
        let centre = Vector3::new(0.3, -0.1, 0.7);
        let (circle, n_plane) = tilted_circle(centre, 0.8, Vector3::new(1.0, 2.0, 0.5), 0.9);
        for (t1, t2, t3) in [(0.2, 1.0, 4.0), (0.2, -1.0, -4.0)] {
            let (p1, p2, p3) = (circle(t1), circle(t2), circle(t3));
            let c = ArcPath::circle_through_three_points(p1, p2, p3).unwrap();
            assert!((c.sweep() - TAU).abs() <= 1e-15);
            assert_vec_close(c.centre(), centre, 1e-12, "centre");
            assert!((c.radius() - 0.8).abs() <= 1e-12);
            assert!((c.normal().dot(&n_plane).abs() - 1.0).abs() <= 1e-12);
            assert_vec_close(c.point(0.0), p1, 1e-12, "start");
            assert_vec_close(c.point(1.0), p1, 1e-12, "returns to start");
            let (s2, d2) = closest_s(&c, p2);
            let (s3, d3) = closest_s(&c, p3);
            assert!(d2 <= 1e-7 && d3 <= 1e-7, "misses p2/p3: {d2} {d3}");
            assert!(s2 < s3, "meets p3 (s={s3}) before p2 (s={s2})");
            assert!((c.length() - TAU * 0.8).abs() <= 1e-12);
        }
    }

    #[test]
    fn arc_from_centre_normal_radius_full_turn_and_right_hand_rule() {
        let centre = Vector3::zeros();
        // The start is off the plane and off the radius: only its projected direction counts.
        let start = Vector3::new(5.0, 0.0, 3.0);
        let arc = ArcPath::from_centre_normal_radius(
            centre,
            Vector3::new(0.0, 0.0, 4.0),
            2.0,
            start,
            TAU,
        )
        .unwrap();
        assert_eq!(arc.normal(), Vector3::z());
        assert_vec_close(
            arc.point(0.0),
            Vector3::new(2.0, 0.0, 0.0),
            1e-15,
            "s = 0 on +x",
        );
        assert_vec_close(
            arc.point(0.25),
            Vector3::new(0.0, 2.0, 0.0),
            1e-12,
            "s = 0.25 on +y",
        );
        assert_vec_close(
            arc.point(0.5),
            Vector3::new(-2.0, 0.0, 0.0),
            1e-12,
            "s = 0.5 on -x",
        );
        assert_vec_close(arc.point(1.0), arc.point(0.0), 1e-12, "full turn returns");
        assert!((arc.length() - TAU * 2.0).abs() <= 1e-12);
        check_derivatives(&arc, 2.0 * TAU.powi(3));

        let cw =
            ArcPath::from_centre_normal_radius(centre, Vector3::z(), 2.0, start, -TAU).unwrap();
        assert_vec_close(
            cw.point(0.25),
            Vector3::new(0.0, -2.0, 0.0),
            1e-12,
            "negative sweep on -y",
        );
        assert!((cw.length() - TAU * 2.0).abs() <= 1e-12);

        // A tilted one: the full circle comes back to its start.
        let c = Vector3::new(0.4, -0.3, 1.1);
        let n = Vector3::new(0.3, -0.7, 0.2);
        let tilted =
            ArcPath::from_centre_normal_radius(c, n, 0.6, Vector3::new(1.0, 1.0, 1.0), TAU)
                .unwrap();
        assert_vec_close(
            tilted.point(1.0),
            tilted.point(0.0),
            1e-12,
            "tilted full turn",
        );
        assert!(((tilted.point(0.0) - c).norm() - 0.6).abs() <= 1e-12);
        assert!((tilted.point(0.37) - c).dot(&n).abs() <= 1e-12);
    }

    #[test]
    fn arc_from_centre_normal_radius_refuses_bad_input() {
        let (c, n, p) = (Vector3::zeros(), Vector3::z(), Vector3::x());
        let f = ArcPath::from_centre_normal_radius;
        assert!(
            is_degenerate(f(c, Vector3::zeros(), 1.0, p, 1.0)),
            "zero normal"
        );
        assert!(is_degenerate(f(c, n, 0.0, p, 1.0)), "zero radius");
        assert!(is_degenerate(f(c, n, -1.0, p, 1.0)), "negative radius");
        assert!(
            is_degenerate(f(c, n, 1.0, Vector3::new(0.0, 0.0, 2.0), 1.0)),
            "start on axis"
        );
        assert!(is_degenerate(f(c, n, 1.0, c, 1.0)), "start at centre");
        assert!(is_degenerate(f(c, n, f64::NAN, p, 1.0)), "NaN radius");
        assert!(
            is_degenerate(f(c, n, 1.0, p, f64::INFINITY)),
            "infinite sweep"
        );
        assert!(
            is_degenerate(f(Vector3::new(f64::NAN, 0.0, 0.0), n, 1.0, p, 1.0)),
            "NaN centre"
        );
        assert!(f(c, n, 1.0, p, 1.0).is_ok());
    }

    fn check_segment<P: Path3>(path: P, t: f64) {
        let (a, b) = (path.point(0.0), path.point(1.0));
        let scale = 1.0 + path.length();
        let seg = Segment::new(path, t).unwrap();
        assert_eq!(seg.duration(), t);
        let (s0, s1) = (seg.eval(0.0), seg.eval(t));
        assert_vec_close(s0.pos, a, 1e-12 * scale, "segment start");
        assert_vec_close(s1.pos, b, 1e-12 * scale, "segment end");
        for v in [s0.vel, s0.acc, s1.vel, s1.acc] {
            assert!(v.norm() <= 1e-10 * scale, "not at rest at an end: {v:?}");
        }
        let h = 1e-5 * t;
        for i in 1..20 {
            let tm = t * i as f64 / 20.0;
            let (m, p, s) = (seg.eval(tm - h), seg.eval(tm + h), seg.eval(tm));
            let vel_cd = (p.pos - m.pos) / (2.0 * h);
            let acc_cd = (p.vel - m.vel) / (2.0 * h);
            assert_vec_close(s.vel, vel_cd, 1e-6 * scale / t, "velocity vs dp/dt");
            assert_vec_close(
                s.acc,
                acc_cd,
                1e-5 * scale / (t * t),
                "acceleration vs dv/dt",
            );
            assert_vec_close(
                s.pos,
                seg.path().point(seg.scaling().eval(tm).pos),
                1e-15,
                "pos",
            );
        }
        let (before, after) = (seg.eval(-1.0), seg.eval(t + 1.0));
        assert_vec_close(before.pos, a, 1e-12 * scale, "held before start");
        assert_vec_close(after.pos, b, 1e-12 * scale, "held after end");
        assert_eq!(
            (before.vel, after.acc),
            (Vector3::zeros(), Vector3::zeros())
        );
    }

    #[test]
    fn segment_ends_at_rest_on_the_path_ends_and_velocity_matches_position() {
        let lin =
            LinearPath::new(Vector3::new(0.1, 0.2, 0.3), Vector3::new(0.9, -0.4, 1.3)).unwrap();
        check_segment(lin, 2.5);
        let arc = ArcPath::through_three_points(
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(0.0, 1.0, 0.5),
            Vector3::new(-1.0, 0.2, 1.0),
        )
        .unwrap();
        check_segment(arc, 0.7);
        let full = ArcPath::from_centre_normal_radius(
            Vector3::zeros(),
            Vector3::x(),
            0.3,
            Vector3::y(),
            TAU,
        )
        .unwrap();
        check_segment(full, 4.0);
        assert!(is_degenerate(Segment::new(lin, 0.0)));
        assert!(is_degenerate(Segment::new(lin, f64::NAN)));
    }
}
