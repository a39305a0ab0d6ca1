//! Damped least-squares inverse kinematics with a null-space term.
//!
//! `dq = J#·e + (I − J#·J)·z` with `J# = Jᵀ (J Jᵀ + λ² I)⁻¹`. The damping λ follows the smallest
//! singular value σ of J (Maciejewski & Klein): zero while σ ≥ ε, rising smoothly to `λmax` as σ
//! falls to zero, so the step stays bounded at the straight (singular) pose and is the exact
//! pseudo-inverse away from it.

use crate::fk::tip_state;
use crate::{Angles, RobotParams, ANGLES};
use nalgebra::{SMatrix, SVector, Vector3};

/// Settings of the damped least-squares step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DlsOptions {
    /// Damping at a singularity, `λmax` (in the task's units: m for a position task).
    pub max_damping: f64,
    /// Singular value below which damping sets in, `ε` (same units).
    pub singular_threshold: f64,
}

impl Default for DlsOptions {
    fn default() -> Self {
        // A 2 m arm: σ of the position Jacobian is O(1 m) when well bent, 0 when straight.
        Self {
            max_damping: 0.05,
            singular_threshold: 0.05,
        }
    }
}

/// One damped least-squares step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DlsStep {
    /// Joint increment, rad.
    pub dq: Angles,
    /// Damping used, λ.
    pub damping: f64,
    /// Smallest singular value of J.
    pub sigma_min: f64,
}

/// The DLS step for an M-dimensional task: Jacobian `jac` (M×20), task error `error` (desired minus
/// actual), and a joint-space motion `null` (rad) projected into the null space of the task.
pub fn dls_step<const M: usize>(
    jac: &SMatrix<f64, M, ANGLES>,
    error: &SVector<f64, M>,
    null: &Angles,
    opts: &DlsOptions,
) -> DlsStep
where
    SMatrix<f64, M, M>: SmallestEigenvalue,
{
    let jjt = jac * jac.transpose();
    let sigma_min = jjt.smallest_eigenvalue().max(0.0).sqrt();
    let eps = opts.singular_threshold;
    let damping: f64 = if sigma_min < eps {
        opts.max_damping * (1.0 - (sigma_min / eps).powi(2)).sqrt()
    } else {
        0.0
    };
    let mut a = jjt;
    for i in 0..M {
        a[(i, i)] += damping * damping;
    }
    // e − J z: what the null motion leaves of the task, then one solve serves both terms.
    let rhs = error - jac * null;
    let y = match a.cholesky() {
        Some(ch) => ch.solve(&rhs),
        // Singular and undamped only if max_damping is 0: fall back to a tiny regularisation.
        None => {
            for i in 0..M {
                a[(i, i)] += 1e-12;
            }
            a.cholesky()
                .map(|ch| ch.solve(&rhs))
                .unwrap_or_else(SVector::zeros)
        }
    };
    DlsStep {
        dq: null + jac.transpose() * y,
        damping,
        sigma_min,
    }
}

/// The smallest eigenvalue of a symmetric matrix: closed form for 3×3, nalgebra otherwise.
pub trait SmallestEigenvalue {
    fn smallest_eigenvalue(&self) -> f64;
}

impl SmallestEigenvalue for SMatrix<f64, 3, 3> {
    fn smallest_eigenvalue(&self) -> f64 {
        // Trigonometric solution of the characteristic cubic (Smith, 1961).
        let a = self;
        let p1 = a[(0, 1)].powi(2) + a[(0, 2)].powi(2) + a[(1, 2)].powi(2);
        let tr = a.trace() / 3.0;
        if p1 <= f64::EPSILON * tr.abs() * tr.abs() * 1e-6 {
            return a[(0, 0)].min(a[(1, 1)]).min(a[(2, 2)]);
        }
        let p2 = (a[(0, 0)] - tr).powi(2)
            + (a[(1, 1)] - tr).powi(2)
            + (a[(2, 2)] - tr).powi(2)
            + 2.0 * p1;
        let p = (p2 / 6.0).sqrt();
        let b = (a - SMatrix::<f64, 3, 3>::identity() * tr) / p;
        let r = (b.determinant() / 2.0).clamp(-1.0, 1.0);
        let phi = r.acos() / 3.0;
        // Eigenvalues tr + 2p cos(φ + 2πk/3); the smallest is k = 1.
        tr + 2.0 * p * (phi + 2.0 * std::f64::consts::PI / 3.0).cos()
    }
}

impl SmallestEigenvalue for SMatrix<f64, 6, 6> {
    fn smallest_eigenvalue(&self) -> f64 {
        self.symmetric_eigenvalues()
            .iter()
            .fold(f64::INFINITY, |a, &b| a.min(b))
    }
}

/// One IK step toward a tip position: forward kinematics, the position rows of the Jacobian, and
/// the DLS step with `null` projected into the null space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkStep {
    /// The new joint angles `q + dq`, rad (not clamped: the caller owns the limits).
    pub q: Angles,
    /// The step itself.
    pub step: DlsStep,
    /// Tip position error before the step, m.
    pub error: Vector3<f64>,
}

/// One DLS step moving the tip toward `target` (m, world).
pub fn position_step(
    p: &RobotParams,
    q: &Angles,
    target: &Vector3<f64>,
    null: &Angles,
    opts: &DlsOptions,
) -> IkStep {
    let state = tip_state(p, q);
    let error = target - state.tip.origin;
    let jp = state.jacobian.fixed_rows::<3>(0).into_owned();
    let step = dls_step(&jp, &error, null, opts);
    IkStep {
        q: q + step.dq,
        step,
        error,
    }
}

/// A joint-space motion that pulls every angle toward zero, scaled by the limit: the gradient of
/// `−½ Σ (qi / limit)²`, times `gain`. A usual null-space term for staying inside the limits.
pub fn centring_motion(p: &RobotParams, q: &Angles, gain: f64) -> Angles {
    let l = p.joint_limit();
    q * (-gain / (l * l))
}
