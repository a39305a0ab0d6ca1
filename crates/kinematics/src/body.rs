//! The body against itself: the least distance between two links that do not share a joint.
//!
//! The body is the polyline base → Q_1 → … → Q_10 → tip swept by the body radius (capsules); two
//! links that meet at a joint always touch there, so only links at least two apart count.

use nalgebra::Vector3;

/// Least distance between the segments p1→q1 and p2→q2 (m), with the parameters in [0, 1] of
/// the nearest points on each.
pub fn segment_distance(
    p1: &Vector3<f64>,
    q1: &Vector3<f64>,
    p2: &Vector3<f64>,
    q2: &Vector3<f64>,
) -> (f64, f64, f64) {
    // Minimise |p1 + s d1 − p2 − t d2|² over the unit square: the unconstrained optimum on
    // the line pair, clamped, then the other parameter re-solved and clamped in turn.
    let (d1, d2, r) = (q1 - p1, q2 - p2, p1 - p2);
    let (a, e, f) = (d1.dot(&d1), d2.dot(&d2), d2.dot(&r));
    let eps = 1e-30;
    let (s, t) = if a <= eps && e <= eps {
        (0.0, 0.0)
    } else if a <= eps {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(&r);
        if e <= eps {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let mut s = if denom > eps * a * e {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0 // parallel: any s, take an end
            };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    let gap = (p1 + d1 * s) - (p2 + d2 * t);
    (gap.norm(), s, t)
}

/// The body's clearance to itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SelfClearance {
    /// Least distance between two links at least two apart, minus twice the body radius, m.
    pub value: f64,
    /// The two links (0-based, link i runs from polyline point i to i+1).
    pub links: (usize, usize),
}

/// Self-clearance of a body polyline swept by `body_radius` (m).
pub fn self_clearance(polyline: &[Vector3<f64>], body_radius: f64) -> SelfClearance {
    let mut best = SelfClearance {
        value: f64::INFINITY,
        links: (0, 0),
    };
    let n = polyline.len().saturating_sub(1);
    for i in 0..n {
        for j in i + 2..n {
            let (d, _, _) = segment_distance(
                &polyline[i],
                &polyline[i + 1],
                &polyline[j],
                &polyline[j + 1],
            );
            let v = d - 2.0 * body_radius;
            if v < best.value {
                best = SelfClearance {
                    value: v,
                    links: (i, j),
                };
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z)
    }

    #[test]
    fn hand_computed_cases() {
        // Crossing at right angles, 1 apart in z.
        let (d, s, t) = segment_distance(
            &v(-1., 0., 0.),
            &v(1., 0., 0.),
            &v(0., -1., 1.),
            &v(0., 1., 1.),
        );
        assert!((d - 1.0).abs() < 1e-15 && (s - 0.5).abs() < 1e-15 && (t - 0.5).abs() < 1e-15);
        // Parallel, overlapping, 2 apart.
        let (d, _, _) = segment_distance(
            &v(0., 0., 0.),
            &v(4., 0., 0.),
            &v(1., 2., 0.),
            &v(3., 2., 0.),
        );
        assert!((d - 2.0).abs() < 1e-15);
        // Collinear, end to end with a gap of 3.
        let (d, s, t) = segment_distance(
            &v(0., 0., 0.),
            &v(1., 0., 0.),
            &v(4., 0., 0.),
            &v(6., 0., 0.),
        );
        assert!((d - 3.0).abs() < 1e-15 && s == 1.0 && t == 0.0);
        // A point against a segment.
        let (d, _, t) = segment_distance(
            &v(0., 3., 0.),
            &v(0., 3., 0.),
            &v(-1., 0., 0.),
            &v(1., 0., 0.),
        );
        assert!((d - 3.0).abs() < 1e-15 && (t - 0.5).abs() < 1e-15);
    }

    #[test]
    fn a_straight_body_is_far_from_itself() {
        let pts: Vec<_> = (0..12).map(|i| v(0.2 * i as f64, 0.0, 0.0)).collect();
        let c = self_clearance(&pts, 0.04);
        // Links two apart are one link (0.2 m) apart along the line.
        assert!((c.value - (0.2 - 0.08)).abs() < 1e-12, "{c:?}");
    }

    #[test]
    fn a_folded_body_touches_itself() {
        // A hairpin: out along x, a short turn, back 50 mm beside itself.
        let pts = [
            v(0., 0., 0.),
            v(0.4, 0., 0.),
            v(0.4, 0.05, 0.),
            v(0., 0.05, 0.),
        ];
        let c = self_clearance(&pts, 0.04);
        assert!((c.value - (0.05 - 0.08)).abs() < 1e-12, "{c:?}");
        assert_eq!(c.links, (0, 2));
    }

    proptest! {
        /// Never more than the distance of any pair of sampled points, and within the sampling
        /// step of the least of them.
        #[test]
        fn agrees_with_dense_sampling(c in proptest::array::uniform12(-1.0f64..1.0)) {
            let (p1, q1) = (v(c[0], c[1], c[2]), v(c[3], c[4], c[5]));
            let (p2, q2) = (v(c[6], c[7], c[8]), v(c[9], c[10], c[11]));
            let (d, s, t) = segment_distance(&p1, &q1, &p2, &q2);
            let gap = ((p1 + (q1 - p1) * s) - (p2 + (q2 - p2) * t)).norm();
            prop_assert!((gap - d).abs() < 1e-12);
            let n = 200;
            let mut least = f64::INFINITY;
            for i in 0..=n {
                for j in 0..=n {
                    let a = p1 + (q1 - p1) * (i as f64 / n as f64);
                    let b = p2 + (q2 - p2) * (j as f64 / n as f64);
                    least = least.min((a - b).norm());
                }
            }
            prop_assert!(d <= least + 1e-12);
            let step = ((q1 - p1).norm() + (q2 - p2).norm()) / n as f64;
            prop_assert!(least - d <= step);
        }
    }
}
