//! One universal joint: its transform (Eq. 1–3) and the length of one cable across it (Eq. 6/10).
//!
//! Frame `{i}` sits on the centre of disk i, `{i+1}` on the centre of disk i+1, the joint centre Q
//! half way between them. `{i} → {i+1} = Trans(0,0,d/2) · Rot(X, α) · Rot(Y, ψ) · Trans(0,0,d/2)`.
//! A cable runs from the hole at radius `r`, azimuth `β` on disk i to the same hole on disk i+1.
//! See docs/model.md.

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use wide::f64x4;

/// `Rot(X, α) · Rot(Y, ψ)`: the rotation of one joint.
pub fn rotation(alpha: f64, psi: f64) -> Matrix3<f64> {
    JointTrig::new(alpha, psi).rotation()
}

/// Eq. (3): the rigid transform from disk i to disk i+1 across one joint, `d` in m.
pub fn transform(alpha: f64, psi: f64, d: f64) -> Isometry3<f64> {
    let half = Translation3::new(0.0, 0.0, d / 2.0);
    let rot = UnitQuaternion::from_matrix(&rotation(alpha, psi));
    Isometry3::from_parts(half, UnitQuaternion::identity())
        * Isometry3::from_parts(Translation3::identity(), rot)
        * Isometry3::from_parts(half, UnitQuaternion::identity())
}

/// Eq. (6)/(10): length in m of the cable at azimuth `beta` (rad) across a joint bent by `alpha`,
/// `psi` (rad), with hole radius `r` and disk gap `d` (m). `f(0, 0, β) = d`.
pub fn cable_length(alpha: f64, psi: f64, beta: f64, r: f64, d: f64) -> f64 {
    JointTrig::new(alpha, psi).cable(beta.cos(), beta.sin(), r, d)
}

/// The cable length of [`cable_length`] with its analytic gradient `[∂f/∂α, ∂f/∂ψ]` (m/rad).
pub fn cable_length_grad(alpha: f64, psi: f64, beta: f64, r: f64, d: f64) -> (f64, [f64; 2]) {
    JointTrig::new(alpha, psi).cable_grad(beta.cos(), beta.sin(), r, d)
}

/// Sines and cosines of one joint's two angles, computed once and shared by every cable and frame.
#[derive(Debug, Clone, Copy)]
pub(crate) struct JointTrig {
    pub ca: f64,
    pub sa: f64,
    pub cp: f64,
    pub sp: f64,
}

/// Sines and cosines of all joints' angles, four angles per vector instruction.
#[inline]
pub(crate) fn all_trig(q: &crate::Angles) -> [JointTrig; crate::JOINTS] {
    let mut out = [JointTrig {
        ca: 1.0,
        sa: 0.0,
        cp: 1.0,
        sp: 0.0,
    }; crate::JOINTS];
    for k in 0..crate::ANGLES / 4 {
        let x = f64x4::new([q[4 * k], q[4 * k + 1], q[4 * k + 2], q[4 * k + 3]]);
        let (s, c) = x.sin_cos();
        let (s, c) = (s.to_array(), c.to_array());
        out[2 * k] = JointTrig {
            ca: c[0],
            sa: s[0],
            cp: c[1],
            sp: s[1],
        };
        out[2 * k + 1] = JointTrig {
            ca: c[2],
            sa: s[2],
            cp: c[3],
            sp: s[3],
        };
    }
    out
}

/// Lengths below this are treated as this when dividing (m): the disks would have to touch.
const MIN_LENGTH: f64 = 1e-12;

impl JointTrig {
    #[inline]
    pub fn new(alpha: f64, psi: f64) -> Self {
        let (sa, ca) = alpha.sin_cos();
        let (sp, cp) = psi.sin_cos();
        Self { ca, sa, cp, sp }
    }

    /// The sines and cosines at `x + step` (rad) from these, at `x`: by the angle sums, the
    /// step's own by their series where it is small (below 10⁻² rad each, where the series'
    /// first term left out is below 10⁻¹⁷), by `sin_cos` otherwise.
    #[inline]
    pub(crate) fn stepped(&self, x: [f64; 2], step: [f64; 2]) -> Self {
        if step.iter().any(|s| s.abs() > 1e-2) {
            return Self::new(x[0] + step[0], x[1] + step[1]);
        }
        let small = |h: f64| {
            let h2 = h * h;
            let sin = h * (1.0 - h2 / 6.0 * (1.0 - h2 / 20.0));
            let cos = 1.0 - h2 / 2.0 * (1.0 - h2 / 12.0 * (1.0 - h2 / 30.0));
            (sin, cos)
        };
        let (sh, ch) = small(step[0]);
        let (sk, ck) = small(step[1]);
        Self {
            sa: self.sa * ch + self.ca * sh,
            ca: self.ca * ch - self.sa * sh,
            sp: self.sp * ck + self.cp * sk,
            cp: self.cp * ck - self.sp * sk,
        }
    }

    /// `Rot(X, α) · Rot(Y, ψ)`.
    #[inline]
    pub fn rotation(&self) -> Matrix3<f64> {
        let Self { ca, sa, cp, sp } = *self;
        Matrix3::new(cp, 0.0, sp, sa * sp, ca, -sa * cp, -ca * sp, sa, ca * cp)
    }

    /// The vector from hole A on disk i to hole B on disk i+1, in frame {i}.
    /// `w = (r cβ, r sβ, d/2)` is B seen from the joint centre in the rotated frame.
    #[inline]
    fn span(&self, wx: f64, wy: f64, h: f64) -> Vector3<f64> {
        let Self { ca, sa, cp, sp } = *self;
        let rx = cp * wx + sp * h;
        let ry = sa * sp * wx + ca * wy - sa * cp * h;
        let rz = -ca * sp * wx + sa * wy + ca * cp * h;
        Vector3::new(rx - wx, ry - wy, rz + h)
    }

    /// Cable length for azimuth with cosine `cb`, sine `sb`.
    #[inline]
    pub fn cable(&self, cb: f64, sb: f64, r: f64, d: f64) -> f64 {
        self.span(r * cb, r * sb, 0.5 * d).norm()
    }

    /// [`JointTrig::span`] of four cables at once, their holes at `wx`, `wy` (m).
    #[inline]
    fn span4(&self, wx: f64x4, wy: f64x4, h: f64) -> [f64x4; 3] {
        let Self { ca, sa, cp, sp } = *self;
        let s = f64x4::splat;
        let rx = s(cp) * wx + s(sp * h);
        let ry = s(sa * sp) * wx + s(ca) * wy - s(sa * cp * h);
        let rz = s(-ca * sp) * wx + s(sa) * wy + s(ca * cp * h);
        [rx - wx, ry - wy, rz + s(h)]
    }

    /// The lengths (m) of four cables across this joint and how fast they change (m/s) while
    /// its angles move at `qa`, `qp` (rad/s): `[∂f/∂α, ∂f/∂ψ] · (qa, qp)` without the gradient.
    #[inline]
    pub fn cables4_with_rates(
        &self,
        wx: f64x4,
        wy: f64x4,
        h: f64,
        qa: f64,
        qp: f64,
    ) -> (f64x4, f64x4) {
        let Self { ca, sa, cp, sp } = *self;
        let s = f64x4::splat;
        let [x, y, z] = self.span4(wx, wy, h);
        let f = (x * x + y * y + z * z).sqrt();
        // d(R w)/dt = ∂(R w)/∂α·qa + ∂(R w)/∂ψ·qp, as in `cable_grad`.
        let dx = (s(-sp) * wx + s(cp * h)) * s(qp);
        let dy = (s(ca * sp) * wx - s(sa) * wy - s(ca * cp * h)) * s(qa)
            + (s(sa * cp) * wx + s(sa * sp * h)) * s(qp);
        let dz = (s(sa * sp) * wx + s(ca) * wy - s(sa * cp * h)) * s(qa)
            + (s(-ca * cp) * wx - s(ca * sp * h)) * s(qp);
        let rate = (x * dx + y * dy + z * dz) / f.max(s(MIN_LENGTH));
        (f, rate)
    }

    /// Cable length and `[∂f/∂α, ∂f/∂ψ]`.
    #[inline]
    pub fn cable_grad(&self, cb: f64, sb: f64, r: f64, d: f64) -> (f64, [f64; 2]) {
        let Self { ca, sa, cp, sp } = *self;
        let (wx, wy, h) = (r * cb, r * sb, 0.5 * d);
        let v = self.span(wx, wy, h);
        let f = v.norm();
        // ∂(R w)/∂α and ∂(R w)/∂ψ; the hole on disk i does not move.
        let da = Vector3::new(
            0.0,
            ca * sp * wx - sa * wy - ca * cp * h,
            sa * sp * wx + ca * wy - sa * cp * h,
        );
        let dp = Vector3::new(
            -sp * wx + cp * h,
            sa * cp * wx + sa * sp * h,
            -ca * cp * wx - ca * sp * h,
        );
        let inv = 1.0 / f.max(MIN_LENGTH);
        (f, [v.dot(&da) * inv, v.dot(&dp) * inv])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const R: f64 = 0.03;
    const D: f64 = 0.04;

    #[test]
    fn a_stepped_trig_is_the_trig_of_the_sum() {
        let x = [0.61, -0.37];
        let t = JointTrig::new(x[0], x[1]);
        for step in [[1e-9, -3e-7], [4e-4, 1e-3], [-9.9e-3, 9.9e-3], [0.3, -0.02]] {
            let got = t.stepped(x, step);
            let want = JointTrig::new(x[0] + step[0], x[1] + step[1]);
            let err = [
                got.ca - want.ca,
                got.sa - want.sa,
                got.cp - want.cp,
                got.sp - want.sp,
            ]
            .map(f64::abs);
            assert!(err.iter().all(|e| *e < 4e-16), "{step:?}: {err:?}");
        }
    }

    #[test]
    fn four_cable_rates_at_once_are_the_gradients_times_the_joint_rates() {
        let t = JointTrig::new(0.4, -0.25);
        let betas = [0.1, 2.2, 4.3, 5.9f64];
        let wx = f64x4::new(betas.map(|b| R * b.cos()));
        let wy = f64x4::new(betas.map(|b| R * b.sin()));
        let (qa, qp) = (0.7, -1.3);
        let (f, rate) = t.cables4_with_rates(wx, wy, 0.5 * D, qa, qp);
        let (f, rate) = (f.to_array(), rate.to_array());
        for (l, b) in betas.iter().enumerate() {
            let (want, g) = t.cable_grad(b.cos(), b.sin(), R, D);
            assert!((f[l] - want).abs() < 1e-17, "length of lane {l}");
            assert!(
                (rate[l] - (g[0] * qa + g[1] * qp)).abs() < 1e-16,
                "rate of lane {l}"
            );
        }
    }

    #[test]
    fn straight_joint_cables_are_d() {
        for k in 0..12 {
            let beta = k as f64 * 0.5;
            assert!((cable_length(0.0, 0.0, beta, R, D) - D).abs() < 1e-16);
        }
    }

    #[test]
    fn length_is_distance_between_the_two_holes() {
        // Independent of Eq. (6): transform the hole through the joint's isometry.
        let (alpha, psi, beta): (f64, f64, f64) = (0.4, -0.3, 1.1);
        let hole = nalgebra::Point3::new(R * beta.cos(), R * beta.sin(), 0.0);
        let b = transform(alpha, psi, D) * hole;
        let expected = (b - hole).norm();
        assert!((cable_length(alpha, psi, beta, R, D) - expected).abs() < 1e-15);
    }

    #[test]
    fn transform_is_eq3() {
        let (alpha, psi): (f64, f64) = (0.3, 0.7);
        let t = transform(alpha, psi, D).to_homogeneous();
        let (ca, sa, cp, sp) = (alpha.cos(), alpha.sin(), psi.cos(), psi.sin());
        let eq3 = nalgebra::Matrix4::new(
            cp,
            0.0,
            sp,
            sp * D / 2.0,
            sa * sp,
            ca,
            -cp * sa,
            -cp * sa * D / 2.0,
            -ca * sp,
            sa,
            ca * cp,
            D / 2.0 + ca * cp * D / 2.0,
            0.0,
            0.0,
            0.0,
            1.0,
        );
        assert!((t - eq3).abs().max() < 1e-15);
    }

    #[test]
    fn vector_trig_matches_the_scalar_one() {
        let q = crate::Angles::from_fn(|j, _| 1.5 * (1.3 * j as f64 + 0.4).sin());
        for (i, t) in all_trig(&q).iter().enumerate() {
            let s = JointTrig::new(q[2 * i], q[2 * i + 1]);
            for (a, b) in [(t.ca, s.ca), (t.sa, s.sa), (t.cp, s.cp), (t.sp, s.sp)] {
                assert!((a - b).abs() <= 4.0 * f64::EPSILON, "{a} vs {b}");
            }
        }
    }

    #[test]
    fn gradient_matches_central_differences() {
        let h = 1e-6;
        for &(a, p, b) in &[
            (0.0, 0.0, 0.3),
            (0.5, -0.2, 2.0),
            (-0.7, 0.7, 4.0),
            (0.1, 0.6, 5.5),
        ] {
            let (_, g) = cable_length_grad(a, p, b, R, D);
            let ga =
                (cable_length(a + h, p, b, R, D) - cable_length(a - h, p, b, R, D)) / (2.0 * h);
            let gp =
                (cable_length(a, p + h, b, R, D) - cable_length(a, p - h, b, R, D)) / (2.0 * h);
            assert!((g[0] - ga).abs() < 1e-9, "{g:?} vs {ga}");
            assert!((g[1] - gp).abs() < 1e-9, "{g:?} vs {gp}");
        }
    }
}
