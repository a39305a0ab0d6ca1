//! The coupled cable map of the whole arm (Eq. 13), its Jacobian, and the decoupling solve.
//!
//! Joint k's three cables run through joints 1…k, so
//! `ΔL(3k−2+m) = Σ_{i=1..k} f(αi, ψi, βk + m·2π/3) − k·d`, m = 0, 1, 2.
//! The inverse goes joint by joint: with joints 1…k−1 known, their share is subtracted and joint k's
//! two angles follow from its three cables by least squares (Gauss–Newton).
//! See docs/model.md for the cable order and azimuths.

use crate::joint::{all_trig, JointTrig};
use crate::params::CABLE_LANES;
use crate::{
    angle_name, Angles, CableChanges, CableJacobian, KinError, RobotParams, CABLES, JOINTS,
};
use wide::f64x4;

/// Eq. (13): the 30 cable length changes (m) for joint angles `q` (rad).
pub fn joints_to_cables(p: &RobotParams, q: &Angles) -> CableChanges {
    let (r, d) = (p.hole_radius(), p.disk_gap());
    let mut dl = CableChanges::zeros();
    for (i, t) in all_trig(q).iter().enumerate() {
        for c in 3 * i..CABLES {
            let (cb, sb) = p.cable_dir(c);
            dl[c] += t.cable(cb, sb, r, d);
        }
    }
    for c in 0..CABLES {
        dl[c] -= (c / 3 + 1) as f64 * d;
    }
    dl
}

/// Vectors of four cables: cables `4g…4g+3` are group `g`.
const GROUPS: usize = CABLE_LANES / 4;

/// Eq. (13) for joint angles `q` (rad), and how fast each cable changes (m/s) while the joints
/// move at `qd` (rad/s): `ΔL(q)` and `(∂ΔL/∂q)·qd`, without forming the Jacobian, four cables
/// per vector instruction (the lanes of cables a joint does not carry count zero). For finite
/// `q` and `qd`: a non-finite angle also spoils the cables of earlier joints that share a
/// vector with its own (the guard refuses such targets before).
pub fn joints_to_cables_with_rates(
    p: &RobotParams,
    q: &Angles,
    qd: &Angles,
) -> (CableChanges, CableChanges) {
    let h = 0.5 * p.disk_gap();
    let mut sums = [f64x4::ZERO; GROUPS];
    let mut rates = [f64x4::ZERO; GROUPS];
    for (i, t) in all_trig(q).iter().enumerate() {
        // Joint i carries the cables of joints i… : from cable 3i on.
        let first = 3 * i;
        let on =
            |g: usize| f64x4::new([0, 1, 2, 3].map(|l| f64::from(u8::from(4 * g + l >= first))));
        for g in first / 4..GROUPS {
            let (wx, wy) = p.holes4(g);
            let (f, fd) = t.cables4_with_rates(wx, wy, h, qd[2 * i], qd[2 * i + 1]);
            sums[g] += f * on(g);
            rates[g] += fd * on(g);
        }
    }
    let (mut dl, mut rate) = (CableChanges::zeros(), CableChanges::zeros());
    for c in 0..CABLES {
        dl[c] = sums[c / 4].to_array()[c % 4] - (c / 3 + 1) as f64 * p.disk_gap();
        rate[c] = rates[c / 4].to_array()[c % 4];
    }
    (dl, rate)
}

/// Eq. (13) and its analytic 30×20 Jacobian `∂ΔL/∂q` (m/rad), lower block-triangular: cable c of
/// joint k depends on joints 1…k only.
pub fn joints_to_cables_with_jacobian(
    p: &RobotParams,
    q: &Angles,
) -> (CableChanges, CableJacobian) {
    let (r, d) = (p.hole_radius(), p.disk_gap());
    let mut dl = CableChanges::zeros();
    let mut jac = CableJacobian::zeros();
    for (i, t) in all_trig(q).iter().enumerate() {
        for c in 3 * i..CABLES {
            let (cb, sb) = p.cable_dir(c);
            let (f, g) = t.cable_grad(cb, sb, r, d);
            dl[c] += f;
            jac[(c, 2 * i)] = g[0];
            jac[(c, 2 * i + 1)] = g[1];
        }
    }
    for c in 0..CABLES {
        dl[c] -= (c / 3 + 1) as f64 * d;
    }
    (dl, jac)
}

/// The Jacobian `∂ΔL/∂q` alone (m/rad).
pub fn cable_jacobian(p: &RobotParams, q: &Angles) -> CableJacobian {
    joints_to_cables_with_jacobian(p, q).1
}

/// Settings of the decoupling solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecoupleOptions {
    /// Largest misfit (m, Euclidean norm over a joint's three cables) still taken as consistent.
    pub tolerance: f64,
    /// How far (rad) a solved angle may lie beyond the joint limit before the input is refused.
    pub limit_margin: f64,
    /// Gauss–Newton iterations per joint at most.
    pub max_iterations: usize,
    /// A Gauss–Newton step below this (rad, both angles together) is a joint's last: taken,
    /// not evaluated. Near the solution the error after a step of `h` is of the order of `h²`
    /// (rad): the default, [`FINAL_STEP`], leaves below 1e-14 rad; a caller whose cables are
    /// known only to a micrometre may take larger last steps and save an evaluation.
    pub final_step: f64,
}

impl Default for DecoupleOptions {
    fn default() -> Self {
        Self {
            tolerance: 10e-6,
            limit_margin: 1e-9,
            max_iterations: 40,
            final_step: FINAL_STEP,
        }
    }
}

/// The result of the decoupling solve.
#[derive(Debug, Clone, PartialEq)]
pub struct Decoupled {
    /// Joint angles, rad.
    pub q: Angles,
    /// Misfit of all 30 cables, m: `|ΔL(q) − ΔL_in|` (Euclidean). Near zero for a consistent set.
    pub residual: f64,
    /// Misfit of each joint's three cables, m.
    pub joint_residuals: [f64; JOINTS],
}

/// Cables → joints: the decoupling solve, started from the small-angle estimate of each joint.
pub fn cables_to_joints(
    p: &RobotParams,
    dl: &CableChanges,
    opts: &DecoupleOptions,
) -> Result<Decoupled, KinError> {
    solve(p, dl, None, opts)
}

/// Cables → joints, each joint's Gauss–Newton started from `start` (rad), e.g. the last solution.
pub fn cables_to_joints_from(
    p: &RobotParams,
    dl: &CableChanges,
    start: &Angles,
    opts: &DecoupleOptions,
) -> Result<Decoupled, KinError> {
    solve(p, dl, Some(start), opts)
}

fn solve(
    p: &RobotParams,
    dl: &CableChanges,
    start: Option<&Angles>,
    opts: &DecoupleOptions,
) -> Result<Decoupled, KinError> {
    for (c, v) in dl.iter().enumerate() {
        if !v.is_finite() {
            return Err(KinError::NonFinite {
                what: "cable change",
                index: c + 1,
                value: *v,
            });
        }
    }
    if let Some(s) = start {
        if let Some(i) = s.iter().position(|v| !v.is_finite()) {
            return Err(KinError::NonFinite {
                what: "start angle",
                index: i + 1,
                value: s[i],
            });
        }
    }
    let (r, d) = (p.hole_radius(), p.disk_gap());
    // Running share of the already solved joints in every cable's length (m).
    let mut share = [0.0; CABLES];
    // The sines and cosines at the start, all at once.
    let start_trig = start.map(all_trig);
    let mut q = Angles::zeros();
    let mut joint_residuals = [0.0; JOINTS];
    for k in 0..JOINTS {
        let mut target = [0.0; 3];
        let mut dirs = [(0.0, 0.0); 3];
        for m in 0..3 {
            let c = 3 * k + m;
            target[m] = dl[c] + (k + 1) as f64 * d - share[c];
            dirs[m] = p.cable_dir(c);
        }
        let limit = p.joint_limit();
        let (x, t) = solve_joint_global(
            &target,
            &dirs,
            r,
            d,
            start
                .zip(start_trig)
                .map(|(s, t)| ([s[2 * k], s[2 * k + 1]], t[k])),
            limit,
            opts,
        );
        for (j, v) in x.iter().enumerate() {
            if !v.is_finite() || v.abs() > limit + opts.limit_margin {
                return Err(KinError::OutOfReach {
                    joint: k + 1,
                    name: angle_name(2 * k + j),
                    value_deg: v.to_degrees(),
                    limit_deg: limit.to_degrees(),
                });
            }
        }
        // The misfit at the angles themselves (the solve's own figure is that before its last,
        // unevaluated step), from the sines and cosines the later joints' shares use too.
        let res = (0..3)
            .map(|m| (t.cable(dirs[m].0, dirs[m].1, r, d) - target[m]).powi(2))
            .sum::<f64>()
            .sqrt();
        if res.is_nan() || res > opts.tolerance {
            return Err(KinError::Inconsistent {
                joint: k + 1,
                residual_mm: res * 1e3,
                tolerance_mm: opts.tolerance * 1e3,
            });
        }
        q[2 * k] = x[0];
        q[2 * k + 1] = x[1];
        joint_residuals[k] = res;
        for (c, s) in share.iter_mut().enumerate().skip(3 * (k + 1)) {
            let (cb, sb) = p.cable_dir(c);
            *s += t.cable(cb, sb, r, d);
        }
    }
    let residual = joint_residuals.iter().map(|v| v * v).sum::<f64>().sqrt();
    Ok(Decoupled {
        q,
        residual,
        joint_residuals,
    })
}

/// Solves one joint from the caller's start (if any), and where that ends outside the limits or
/// off the cables, from the small-angle estimate and then from a grid over the limits: Gauss–Newton
/// can settle in a false minimum beyond the limits from a far start. The first start that lands
/// within the limits and the tolerance wins; otherwise the best attempt is returned for the caller
/// to refuse.
fn solve_joint_global(
    target: &[f64; 3],
    dirs: &[(f64, f64); 3],
    r: f64,
    d: f64,
    start: Option<([f64; 2], JointTrig)>,
    limit: f64,
    opts: &DecoupleOptions,
) -> ([f64; 2], JointTrig) {
    let good = |x: &[f64; 2], res: f64| {
        res <= opts.tolerance && x.iter().all(|v| v.abs() <= limit + opts.limit_margin)
    };
    let guess = linear_guess(target, dirs, r, d);
    let mut best: Option<(Solved, bool)> = None;
    let grid = [-0.5, 0.5].map(|g| g * limit);
    let candidates = start.into_iter().chain(
        std::iter::once(guess)
            .chain([[0.0, 0.0]])
            .chain(grid.iter().flat_map(|&a| grid.iter().map(move |&b| [a, b])))
            .map(|x| (x, JointTrig::new(x[0], x[1]))),
    );
    for x0 in candidates {
        let mut sol = solve_joint(target, dirs, r, d, x0, opts);
        if good(&sol.x, sol.res) && !sol.converged {
            // Within the tolerance but still creeping (a far start spends its iterations on
            // damped steps): finish from here, where Gauss–Newton is quadratic.
            sol = solve_joint(target, dirs, r, d, (sol.x, sol.trig), opts);
        }
        let (x, res) = (sol.x, sol.res);
        if good(&x, res) {
            return (x, sol.trig);
        }
        // Prefer an answer within the limits, then the smaller misfit.
        let inside = x.iter().all(|v| v.abs() <= limit + opts.limit_margin);
        let better = match &best {
            None => true,
            Some((b, binside)) => (inside && !*binside) || (inside == *binside && res < b.res),
        };
        if better {
            best = Some((sol, inside));
        }
    }
    let (sol, _) = best.expect("at least one start was tried");
    (sol.x, sol.trig)
}

/// The decoupling solve linearised about a pose `q0` (rad), for cables measured close to it.
///
/// Built ahead of time ([`Tangent::at`], about as costly as Eq. 13 with its Jacobian), it turns
/// the next cable set into joint angles with a few hundred multiply-adds: the same Gauss–Newton
/// step from `q0` that [`cables_to_joints_from`] takes first, with the shares of the earlier
/// joints taken along their tangents instead of evaluated again. That differs from the full solve
/// by the order of the step squared, like the last step the full solve leaves unevaluated. So
/// it answers only where that solve would take its first step as its last, every joint's step
/// below [`DecoupleOptions::final_step`], and leaves the rest to it.
#[derive(Debug, Clone)]
pub struct Tangent {
    /// The pose it was built at, rad.
    q0: Angles,
    /// Eq. 13 at `q0`, m.
    dl0: [f64; CABLES],
    /// `∂ΔL/∂q` at `q0` by rows (m/rad); row `c` of joint k is used up to its own two angles.
    rows: [[f64; crate::ANGLES]; CABLES],
    /// Per joint, the damped least-squares inverse `(AᵀA)⁻¹Aᵀ` of its own 3×2 block `A`.
    inverse: [[[f64; 3]; 2]; JOINTS],
}

impl Tangent {
    /// The solve linearised at `q0` (rad, finite).
    pub fn at(p: &RobotParams, q0: &Angles) -> Self {
        let (dl0, jac) = joints_to_cables_with_jacobian(p, q0);
        let rows = std::array::from_fn(|c| std::array::from_fn(|j| jac[(c, j)]));
        let r = p.hole_radius();
        let inverse = std::array::from_fn(|k| {
            let a: [[f64; 2]; 3] =
                std::array::from_fn(|m| [jac[(3 * k + m, 2 * k)], jac[(3 * k + m, 2 * k + 1)]]);
            least_squares_inverse(&a, r)
        });
        Self {
            q0: *q0,
            dl0: dl0.into(),
            rows,
            inverse,
        }
    }

    /// The pose it was built at, rad.
    pub fn origin(&self) -> &Angles {
        &self.q0
    }

    /// Cables `dl` (m) → joints, or `None` where the full solve must answer: a joint's step of
    /// [`DecoupleOptions::final_step`] or more, an angle past the limits, a misfit past the
    /// tolerance, or a value that is not finite. The misfits returned are those of the
    /// linearised equations.
    pub fn solve(
        &self,
        p: &RobotParams,
        dl: &CableChanges,
        opts: &DecoupleOptions,
    ) -> Option<Decoupled> {
        let limit = p.joint_limit() + opts.limit_margin;
        let mut dq = [0.0; crate::ANGLES];
        let mut joint_residuals = [0.0; JOINTS];
        for k in 0..JOINTS {
            // Joint k's own share of its cables' change: what is left once the earlier joints'
            // steps have taken theirs.
            let mut rhs = [0.0; 3];
            for (m, v) in rhs.iter_mut().enumerate() {
                let c = 3 * k + m;
                let row = &self.rows[c];
                let mut e = dl[c] - self.dl0[c];
                for j in 0..2 * k {
                    e -= row[j] * dq[j];
                }
                *v = e;
            }
            let inv = &self.inverse[k];
            let step = [0, 1].map(|u| inv[u][0] * rhs[0] + inv[u][1] * rhs[1] + inv[u][2] * rhs[2]);
            // False for a NaN too.
            let small = step[0].abs() + step[1].abs() < opts.final_step;
            if !small {
                return None;
            }
            dq[2 * k] = step[0];
            dq[2 * k + 1] = step[1];
            let misfit = (0..3)
                .map(|m| {
                    let row = &self.rows[3 * k + m];
                    (rhs[m] - row[2 * k] * step[0] - row[2 * k + 1] * step[1]).powi(2)
                })
                .sum::<f64>()
                .sqrt();
            let fits = misfit <= opts.tolerance;
            if !fits {
                return None;
            }
            joint_residuals[k] = misfit;
        }
        let q = self.q0 + Angles::from(dq);
        if !q.iter().all(|v| v.abs() <= limit) {
            return None;
        }
        let residual = joint_residuals.iter().map(|v| v * v).sum::<f64>().sqrt();
        Some(Decoupled {
            q,
            residual,
            joint_residuals,
        })
    }
}

/// `(AᵀA + δI)⁻¹Aᵀ` of a joint's 3×2 cable Jacobian `a` (m/rad), the map
/// [`gauss_newton_step`] applies to the misfits, by its columns: the negated step of each unit
/// misfit.
fn least_squares_inverse(a: &[[f64; 2]; 3], r: f64) -> [[f64; 3]; 2] {
    let columns: [[f64; 2]; 3] = std::array::from_fn(|m| {
        let mut unit = [0.0; 3];
        unit[m] = 1.0;
        gauss_newton_step(&unit, a, r).map(|v| -v)
    });
    std::array::from_fn(|u| std::array::from_fn(|m| columns[m][u]))
}

/// One joint's Gauss–Newton as it ended.
#[derive(Debug, Clone, Copy)]
struct Solved {
    /// The angles, rad.
    x: [f64; 2],
    /// Their sines and cosines.
    trig: JointTrig,
    /// The Euclidean misfit before the last step, m.
    res: f64,
    /// The last step was below `DecoupleOptions::final_step`.
    converged: bool,
}

/// Small-angle estimate: near the straight pose `f − d ≈ r (sβ α − cβ ψ)`, and the three azimuths
/// 120° apart make the least-squares solution `(α, ψ) = 2/(3r) Σ (sβ, −cβ)(f − d)`.
fn linear_guess(target: &[f64; 3], dirs: &[(f64, f64); 3], r: f64, d: f64) -> [f64; 2] {
    let mut x = [0.0; 2];
    for m in 0..3 {
        let e = target[m] - d;
        x[0] += dirs[m].1 * e;
        x[1] -= dirs[m].0 * e;
    }
    let lim = 1.5; // rad: keep the start where the joint model is meaningful
    x.map(|v| (v * 2.0 / (3.0 * r)).clamp(-lim, lim))
}

/// The Gauss–Newton step of misfits `e` (m) with Jacobian `j` (m/rad): the normal equations
/// `(JᵀJ) Δ = −Jᵀe`, 2×2, with a whisker of damping (scaled by the hole radius `r`, m) against
/// a flat Jacobian.
fn gauss_newton_step(e: &[f64; 3], j: &[[f64; 2]; 3], r: f64) -> [f64; 2] {
    let mut a = [[0.0; 2]; 2];
    let mut g = [0.0; 2];
    for m in 0..3 {
        for u in 0..2 {
            g[u] += j[m][u] * e[m];
            for v in 0..2 {
                a[u][v] += j[m][u] * j[m][v];
            }
        }
    }
    let damp = DAMPING * r * r;
    a[0][0] += damp;
    a[1][1] += damp;
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    [
        -(a[1][1] * g[0] - a[0][1] * g[1]) / det,
        -(a[0][0] * g[1] - a[1][0] * g[0]) / det,
    ]
}

/// The Gauss–Newton damping, relative to the hole radius squared.
const DAMPING: f64 = 1e-12;

/// The default [`DecoupleOptions::final_step`], rad.
pub const FINAL_STEP: f64 = 1e-7;

/// Gauss–Newton with backtracking on one joint's three cable equations, from `start` (rad)
/// and its sines and cosines.
fn solve_joint(
    target: &[f64; 3],
    dirs: &[(f64, f64); 3],
    r: f64,
    d: f64,
    start: ([f64; 2], JointTrig),
    opts: &DecoupleOptions,
) -> Solved {
    let eval = |t: &JointTrig| {
        let mut e = [0.0; 3];
        let mut j = [[0.0; 2]; 3];
        for m in 0..3 {
            let (f, g) = t.cable_grad(dirs[m].0, dirs[m].1, r, d);
            e[m] = f - target[m];
            j[m] = g;
        }
        (e, j)
    };
    let cost = |e: &[f64; 3]| e[0] * e[0] + e[1] * e[1] + e[2] * e[2];
    let (mut x, mut t) = start;
    let (mut e, mut j) = eval(&t);
    let mut c = cost(&e);
    let mut converged = false;
    for _ in 0..opts.max_iterations {
        let step = gauss_newton_step(&e, &j, r);
        if !(step[0].is_finite() && step[1].is_finite()) {
            break;
        }
        // Converged: Gauss–Newton is quadratic here (the error after a step of h rad is of the
        // order of h² times the cable's curvature over its slope), so this last step is taken
        // without evaluating it, and without line-searching in the noise. The misfit returned
        // is the one before it.
        if step[0].abs() + step[1].abs() < opts.final_step {
            t = t.stepped(x, step);
            x = [x[0] + step[0], x[1] + step[1]];
            converged = true;
            break;
        }
        let mut lambda = 1.0;
        let mut accepted = false;
        for _ in 0..30 {
            let xn = [x[0] + lambda * step[0], x[1] + lambda * step[1]];
            let tn = JointTrig::new(xn[0], xn[1]);
            let (en, jn) = eval(&tn);
            let cn = cost(&en);
            if cn < c {
                x = xn;
                t = tn;
                e = en;
                j = jn;
                c = cn;
                accepted = true;
                break;
            }
            lambda *= 0.5;
        }
        if !accepted {
            // No step lowers the misfit: at the floor of rounding, or stuck.
            converged = c.sqrt() < 1e-12;
            break;
        }
    }
    Solved {
        x,
        trig: t,
        res: c.sqrt(),
        converged,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_arm_has_no_cable_change() {
        let p = RobotParams::default();
        let dl = joints_to_cables(&p, &Angles::zeros());
        assert!(dl.abs().max() < 1e-16);
    }

    #[test]
    fn joint_k_cables_ignore_later_joints() {
        let p = RobotParams::default();
        let mut q = Angles::zeros();
        q[8] = 0.3; // α5
        q[9] = -0.2; // ψ5
        let dl = joints_to_cables(&p, &q);
        for c in 0..12 {
            assert_eq!(dl[c], 0.0, "cable {c} moved with joint 5");
        }
        for c in 12..30 {
            assert!(dl[c].abs() > 1e-4, "cable {c} did not move with joint 5");
        }
    }

    #[test]
    fn the_sum_runs_through_all_earlier_joints() {
        // ΔL of joint 3's first cable with only joint 1 bent equals joint 1's share at β3.
        let p = RobotParams::default();
        let mut q = Angles::zeros();
        q[0] = 0.2;
        q[1] = 0.1;
        let dl = joints_to_cables(&p, &q);
        let f = crate::joint::cable_length(0.2, 0.1, p.azimuth(2), p.hole_radius(), p.disk_gap());
        assert!((dl[6] - (f - p.disk_gap())).abs() < 1e-16);
    }

    /// Started 1e-4 rad behind (a tick of a joint at 0.1 rad/s), a solve whose last step may be
    /// as large as 1e-3 rad ends within 1e-8 rad of the pose, and the default within rounding.
    #[test]
    fn a_larger_final_step_costs_about_its_square() {
        let p = RobotParams::default();
        let q = Angles::from_fn(|j, _| 0.15 * (0.7 * j as f64 + 0.3).sin());
        let dl = joints_to_cables(&p, &q);
        let behind = q - Angles::from_fn(|j, _| 1e-4 * (1.3 * j as f64).cos());
        let error = |final_step: f64| {
            let opts = DecoupleOptions {
                final_step,
                ..DecoupleOptions::default()
            };
            let sol = cables_to_joints_from(&p, &dl, &behind, &opts).unwrap();
            (sol.q - q).abs().max()
        };
        let (fine, coarse) = (error(FINAL_STEP), error(1e-3));
        assert!(fine < 1e-13, "{fine}");
        // The start's own first step is taken unevaluated: what it leaves shows.
        assert!(coarse < 1e-8 && coarse > 10.0 * fine, "{coarse} vs {fine}");
    }

    /// From the last tick's pose, the tangent gives what the full solve gives with its first
    /// step unevaluated, to well below what that step leaves; farther away it declines.
    #[test]
    fn the_tangent_takes_the_solve_s_first_step() {
        let p = RobotParams::default();
        let q = Angles::from_fn(|j, _| 0.15 * (0.7 * j as f64 + 0.3).sin());
        let dl = joints_to_cables(&p, &q);
        let behind = q - Angles::from_fn(|j, _| 1e-4 * (1.3 * j as f64).cos());
        let coarse = DecoupleOptions {
            final_step: 1e-3,
            ..DecoupleOptions::default()
        };
        let tangent = Tangent::at(&p, &behind);
        assert_eq!(tangent.origin(), &behind);
        let lin = tangent.solve(&p, &dl, &coarse).expect("a step of 1e-4 rad");
        let full = cables_to_joints_from(&p, &dl, &behind, &coarse).unwrap();
        assert!(
            (lin.q - q).abs().max() < 1e-8,
            "{}",
            (lin.q - q).abs().max()
        );
        assert!((lin.q - full.q).abs().max() < 1e-8);
        // The linearised equations' misfit: what the earlier joints' tangents leave, a
        // hundredth of the encoders' micrometre.
        assert!(lin.residual < 1e-8, "{}", lin.residual);
        // The default options take no step this large unevaluated, nor do these one of 1e-2.
        assert!(tangent
            .solve(&p, &dl, &DecoupleOptions::default())
            .is_none());
        let far = Tangent::at(&p, &(q - Angles::from_element(1e-2)));
        assert!(far.solve(&p, &dl, &coarse).is_none());
    }

    #[test]
    fn the_tangent_leaves_bad_cables_to_the_full_solve() {
        let p = RobotParams::default();
        let opts = DecoupleOptions {
            final_step: 1e-3,
            ..DecoupleOptions::default()
        };
        let tangent = Tangent::at(&p, &Angles::zeros());
        let mut dl = CableChanges::zeros();
        dl[3] = 1e-4; // one of joint 2's cables alone, by 0.1 mm: no pose fits it
        assert!(tangent.solve(&p, &dl, &opts).is_none());
        dl[3] = f64::NAN;
        assert!(tangent.solve(&p, &dl, &opts).is_none());
        // At the limit, a step outwards is past it.
        let mut q = Angles::zeros();
        q[4] = p.joint_limit();
        let tangent = Tangent::at(&p, &q);
        q[4] += 1e-4;
        assert!(tangent
            .solve(&p, &joints_to_cables(&p, &q), &opts)
            .is_none());
        q[4] -= 2e-4;
        assert!(tangent
            .solve(&p, &joints_to_cables(&p, &q), &opts)
            .is_some());
    }

    #[test]
    fn inconsistent_cables_are_detected() {
        let p = RobotParams::default();
        let mut dl = CableChanges::zeros();
        dl[3] = 1e-3; // only one of joint 2's cables moves by 1 mm
        match cables_to_joints(&p, &dl, &DecoupleOptions::default()) {
            Err(KinError::Inconsistent {
                joint, residual_mm, ..
            }) => {
                assert_eq!(joint, 2);
                assert!(residual_mm > 0.1, "{residual_mm}");
            }
            other => panic!("expected an inconsistency, got {other:?}"),
        }
    }

    #[test]
    fn out_of_reach_cables_are_refused() {
        let p = RobotParams::default();
        let mut q = Angles::zeros();
        q[4] = 60f64.to_radians();
        let dl = joints_to_cables(&p, &q);
        match cables_to_joints(&p, &dl, &DecoupleOptions::default()) {
            Err(KinError::OutOfReach { joint, name, .. }) => {
                assert_eq!(joint, 3);
                assert_eq!(name, "Theta5");
            }
            other => panic!("expected out of reach, got {other:?}"),
        }
    }

    #[test]
    fn non_finite_cables_are_refused() {
        let p = RobotParams::default();
        let mut dl = CableChanges::zeros();
        dl[7] = f64::NAN;
        let e = cables_to_joints(&p, &dl, &DecoupleOptions::default()).unwrap_err();
        assert!(matches!(e, KinError::NonFinite { index: 8, .. }), "{e:?}");
        assert!(e.to_string().contains("cable change 8"));
    }
}
