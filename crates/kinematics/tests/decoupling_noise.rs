//! The decoupling solve (cables → angles) under cable-measurement noise: a derived bound.
//!
//! # The bound
//!
//! The solve goes joint by joint (docs/model.md): with joints 1…k−1 solved as q̂_i = q_i + δq_i, their
//! share is subtracted from joint k's three cables and joint k's two angles are the least-squares
//! fit. Write J_ki for the 3×2 block of the cable Jacobian ∂ΔL/∂q at the pose (rows: joint k's
//! cables, columns: joint i's angles) and n_k for the noise on joint k's cables. To first order
//!
//! ```text
//! δq_k = J_kk⁺ (n_k − Σ_{i<k} J_ki δq_i),        J_kk⁺ = (J_kkᵀ J_kk)⁻¹ J_kkᵀ,
//! ```
//!
//! a linear map δq = S n, S 20×30, built recursively from the analytic Jacobian. With every
//! |n_c| ≤ ε, the worst case of angle j is reached at n_c = ε·sign(S_jc):
//!
//! ```text
//! |δq_j| ≤ ε · Σ_c |S_jc|        (the row 1-norm; attained, so the bound is tight).
//! ```
//!
//! **Closed form at the straight pose.** At q = 0 a small bend of one joint changes the cable at
//! azimuth β by r(sin β·α − cos β·ψ) (the hole at (r cos β, r sin β, ±d/2) turned about x or y),
//! so J_ki = J_k with rows r(sin β_km, −cos β_km) for every i ≤ k: the cables of joint k see each
//! earlier joint exactly as their own. With three holes 120° apart J_kᵀJ_k = (3r²/2)·I, so
//! J_k⁺ = (2/(3r))·[sin β_km; −cos β_km]. The recursion gives Σ_{i≤k} δq_i = J_k⁺ n_k, hence
//!
//! ```text
//! δq_k = J_k⁺ n_k − J_{k−1}⁺ n_{k−1}      (the second term absent for k = 1),
//! |δα_k| ≤ ε·(2/(3r))·(Σ_m |sin β_km| + Σ_m |sin β_{k−1,m}|),   ψ likewise with |cos|.
//! ```
//!
//! Σ_m |sin(β + 2πm/3)| lies in [√3, 2], so every angle's bound is ≤ 8ε/(3r). For ε = 1 µm and
//! r = 30 mm: 8ε/(3r) = 8.889e-5 rad = 0.005093°; the exact per-angle maximum over the 20 angles
//! (β_k = 12°·(k−1)) is 8.840e-5 rad = 0.005065°. Both are checked against S built from the
//! crate's Jacobian at q = 0.
//!
//! **Away from the straight pose** S is taken numerically at each pose. Over 1,000 poses within
//! ±40° its largest row 1-norm times 1 µm reached 2.05e-4 rad (0.0117°), 2.3 times the straight
//! pose's: bending makes some J_kk worse conditioned. The largest error actually seen with 1 µm
//! uniform noise was 9.2e-5 rad (0.0053°), at most 0.94 of its pose's bound. The test below asserts, at every pose, every angle error ≤ 1.01 × bound + 1e-9
//! rad (1 % and 1e-9 rad for the second-order terms: the measured nonlinearity at 1 µm is a few
//! 1e-4 of the linear term).
//!
//! **Residual.** The misfit left in joint k is, to first order, the part of
//! n_k − Σ_{i<k} J_ki δq_i outside the range of J_kk: ρ_k = (I − J_kk J_kk⁺)(n_k − Σ_{i<k} J_ki δq_i),
//! again linear, ρ = R n (R 30×30). So the reported residual |ρ| ≤ ‖R‖₂ |n| ≤ ‖R‖₂ √30 ε. At the
//! straight pose (I − P_k) J_k = 0 and ρ_k = (I − P_k) n_k, so there the residual is at most |n|
//! (≤ √30 µm ≈ 5.5 µm). In a bent pose it is *not*: an earlier joint's error moves joint k's
//! cables along J_ki δq_i, which joint k's own angles cannot absorb, and ‖R‖₂ reaches about 2.4
//! within ±40°, where the residual was seen at 1.4 |n|. The test asserts the residual equals |R n|
//! within 1 % + 1e-12 m, and is ≤ ‖R‖₂·√30·ε.
//!
//! **Quantisation.** Rounding every cable to the 1 µm encoder grid is noise with |n_c| ≤ 0.5 µm:
//! the same bound with ε = 0.5 µm.

use kinematics::cables::{
    cables_to_joints, joints_to_cables, joints_to_cables_with_jacobian, DecoupleOptions,
};
use kinematics::{Angles, CableChanges, RobotParams, ANGLES, CABLES, JOINTS};
use nalgebra::{Matrix3, SMatrix};
use proptest::prelude::*;
use proptest::test_runner::{Config as ProptestConfig, RngAlgorithm, TestRng, TestRunner};
use std::cell::Cell;
use std::f64::consts::PI;

/// Noise → angle error, 20×30 (rad/m).
type NoiseMap = SMatrix<f64, ANGLES, CABLES>;
/// Noise → per-joint residual vector, 30×30.
type ResidualMap = SMatrix<f64, CABLES, CABLES>;

const UM: f64 = 1e-6;
/// Margin for the terms of second order in the noise.
const NONLINEAR_FACTOR: f64 = 1.01;
const NONLINEAR_ABS: f64 = 1e-9; // rad

/// S and R of the doc comment, from the analytic cable Jacobian at `q`.
fn linear_maps(p: &RobotParams, q: &Angles) -> (NoiseMap, ResidualMap) {
    let (_, jac) = joints_to_cables_with_jacobian(p, q);
    let mut s = NoiseMap::zeros();
    let mut r = ResidualMap::zeros();
    for k in 0..JOINTS {
        let jkk = jac.fixed_view::<3, 2>(3 * k, 2 * k).into_owned();
        let pinv = (jkk.transpose() * jkk)
            .try_inverse()
            .expect("joint Jacobian of full rank")
            * jkk.transpose();
        // n_k − Σ_{i<k} J_ki δq_i as a map of the whole noise vector.
        let mut m = SMatrix::<f64, 3, CABLES>::zeros();
        for c in 0..3 {
            m[(c, 3 * k + c)] = 1.0;
        }
        for i in 0..k {
            m -= jac.fixed_view::<3, 2>(3 * k, 2 * i) * s.fixed_view::<2, CABLES>(2 * i, 0);
        }
        s.fixed_view_mut::<2, CABLES>(2 * k, 0)
            .copy_from(&(pinv * m));
        let outside = Matrix3::identity() - jkk * pinv;
        r.fixed_view_mut::<3, CABLES>(3 * k, 0)
            .copy_from(&(outside * m));
    }
    (s, r)
}

/// Per-angle bound ε · Σ_c |S_jc|, rad.
fn bounds(s: &NoiseMap, eps: f64) -> Angles {
    Angles::from_fn(|j, _| eps * s.row(j).abs().sum())
}

fn spectral_norm(r: &ResidualMap) -> f64 {
    r.svd(false, false).singular_values.max()
}

fn solve(p: &RobotParams, dl: &CableChanges) -> kinematics::cables::Decoupled {
    cables_to_joints(p, dl, &DecoupleOptions::default()).expect("noisy cables still solve")
}

/// Azimuth of joint k's (0-based) cable m, by the conventions: βk = 12°·k, then +120°, +240°.
fn beta(k: usize, m: usize) -> f64 {
    (12.0 * k as f64).to_radians() + m as f64 * 2.0 * PI / 3.0
}

/// S at the straight pose has the closed form δq_k = J_k⁺ n_k − J_{k−1}⁺ n_{k−1}.
#[test]
fn noise_map_at_the_straight_pose_is_the_closed_form() {
    let p = RobotParams::default();
    let r = p.hole_radius();
    let (s, _) = linear_maps(&p, &Angles::zeros());
    let mut closed = NoiseMap::zeros();
    let g = 2.0 / (3.0 * r);
    for k in 0..JOINTS {
        for m in 0..3 {
            closed[(2 * k, 3 * k + m)] = g * beta(k, m).sin();
            closed[(2 * k + 1, 3 * k + m)] = -g * beta(k, m).cos();
            if k > 0 {
                closed[(2 * k, 3 * (k - 1) + m)] = -g * beta(k - 1, m).sin();
                closed[(2 * k + 1, 3 * (k - 1) + m)] = g * beta(k - 1, m).cos();
            }
        }
    }
    let err = (s - closed).abs().max();
    assert!(
        err <= 1e-9 * g,
        "S(0) differs from the closed form by {err:e} rad/m"
    );
}

/// The closed-form bound at q = 0, per angle, and its ceiling 8ε/(3r) ≈ 8.9e-5 rad for 1 µm.
#[test]
fn straight_pose_bound_closed_form() {
    let p = RobotParams::default();
    let r = p.hole_radius();
    let eps = UM;
    let (s, _) = linear_maps(&p, &Angles::zeros());
    let b = bounds(&s, eps);
    let sum_sin = |k: usize| (0..3).map(|m| beta(k, m).sin().abs()).sum::<f64>();
    let sum_cos = |k: usize| (0..3).map(|m| beta(k, m).cos().abs()).sum::<f64>();
    let g = eps * 2.0 / (3.0 * r);
    for k in 0..JOINTS {
        let (mut ea, mut ep) = (g * sum_sin(k), g * sum_cos(k));
        if k > 0 {
            ea += g * sum_sin(k - 1);
            ep += g * sum_cos(k - 1);
        }
        assert!(
            (b[2 * k] - ea).abs() <= 1e-9 * ea,
            "α{}: {} vs {ea}",
            k + 1,
            b[2 * k]
        );
        assert!(
            (b[2 * k + 1] - ep).abs() <= 1e-9 * ep,
            "ψ{}: {} vs {ep}",
            k + 1,
            b[2 * k + 1]
        );
    }
    let ceiling = 8.0 * eps / (3.0 * r);
    assert!((ceiling - 8.888_888_888_888_9e-5).abs() < 1e-15);
    let worst = b.max();
    assert!(worst <= ceiling, "{worst:e} above 8ε/(3r) = {ceiling:e}");
    // Σ|sin| ≥ √3 for every joint: the ceiling is within 2·√3/2 = 87 % of the truth or better.
    assert!(worst >= ceiling * 3f64.sqrt() / 2.0);
    eprintln!(
        "straight pose, ε = 1 µm: max bound {worst:.4e} rad = {:.6}°, 8ε/(3r) = {ceiling:.4e} rad = {:.6}°",
        worst.to_degrees(),
        ceiling.to_degrees()
    );
}

/// S describes the solver: the actual error is S n up to second-order terms, and the bound is
/// reached by the worst-case noise ε·sign(S_j·) (so it is not vacuous).
#[test]
fn the_linear_map_predicts_the_solver_and_the_bound_is_attained() {
    let p = RobotParams::default();
    let poses = [
        Angles::zeros(),
        Angles::from_fn(|j, _| 0.5 * (0.9 * j as f64 + 0.4).sin()),
        Angles::from_fn(|j, _| 0.65 * (1.7 * j as f64 - 0.3).cos()),
    ];
    for q in poses {
        let (s, _) = linear_maps(&p, &q);
        let clean = joints_to_cables(&p, &q);
        let b = bounds(&s, UM);
        for j in 0..ANGLES {
            let n = CableChanges::from_fn(|c, _| UM * s[(j, c)].signum());
            let dq = solve(&p, &(clean + n)).q - q;
            let predicted = s * n;
            let lin = (dq - predicted).abs().max();
            assert!(
                lin <= 1e-2 * predicted.abs().max() + 1e-12,
                "angle {j}: nonlinear part {lin:e}"
            );
            assert!(
                (dq[j].abs() - b[j]).abs() <= 1e-2 * b[j],
                "angle {j}: worst case {:e} vs bound {:e}",
                dq[j],
                b[j]
            );
        }
    }
}

/// Running maxima for the report printed at the end of a property run.
#[derive(Default)]
struct Stats {
    max_bound: Cell<f64>,
    max_error: Cell<f64>,
    max_ratio: Cell<f64>,
    max_residual: Cell<f64>,
    max_residual_over_noise: Cell<f64>,
}

impl Stats {
    fn up(cell: &Cell<f64>, v: f64) {
        cell.set(cell.get().max(v));
    }
}

fn poses_within(deg: f64) -> impl Strategy<Value = Angles> {
    let l = deg.to_radians();
    proptest::array::uniform20(-l..=l).prop_map(|a| Angles::from_column_slice(&a))
}

fn runner(cases: u32) -> TestRunner {
    let config = ProptestConfig {
        cases,
        failure_persistence: None,
        ..ProptestConfig::default()
    };
    TestRunner::new_with_rng(config, TestRng::deterministic_rng(RngAlgorithm::ChaCha))
}

/// Checks one noisy solve against the bounds; `eps` is the per-cable noise bound.
fn check_noisy(
    p: &RobotParams,
    q: &Angles,
    noisy: &CableChanges,
    eps: f64,
    stats: &Stats,
) -> Result<(), TestCaseError> {
    let clean = joints_to_cables(p, q);
    let n = noisy - clean;
    prop_assert!(
        n.abs().max() <= eps * (1.0 + 1e-9),
        "noise {:e} beyond ε",
        n.abs().max()
    );
    let (s, r) = linear_maps(p, q);
    let b = bounds(&s, eps);
    let sol = cables_to_joints(p, noisy, &DecoupleOptions::default());
    prop_assert!(sol.is_ok(), "noisy cables refused: {:?}", sol);
    let sol = sol.unwrap();
    let dq = sol.q - q;
    for j in 0..ANGLES {
        let limit = NONLINEAR_FACTOR * b[j] + NONLINEAR_ABS;
        prop_assert!(
            dq[j].abs() <= limit,
            "Theta{}: error {:e} rad above the bound {:e} rad at {:?}",
            j + 1,
            dq[j],
            limit,
            q
        );
        Stats::up(&stats.max_ratio, dq[j].abs() / b[j]);
    }
    // Residual: |R n| to first order, never above ‖R‖₂·√30·ε.
    let rn = (r * n).norm();
    prop_assert!(
        (sol.residual - rn).abs() <= 1e-2 * rn + 1e-12,
        "residual {:e} m, first-order prediction {:e} m",
        sol.residual,
        rn
    );
    let ceiling = spectral_norm(&r) * (CABLES as f64).sqrt() * eps;
    prop_assert!(
        sol.residual <= ceiling * NONLINEAR_FACTOR + 1e-12,
        "residual {:e} > {:e}",
        sol.residual,
        ceiling
    );
    Stats::up(&stats.max_bound, b.max());
    Stats::up(&stats.max_error, dq.abs().max());
    Stats::up(&stats.max_residual, sol.residual);
    Stats::up(&stats.max_residual_over_noise, sol.residual / n.norm());
    Ok(())
}

fn report(what: &str, stats: &Stats) {
    eprintln!(
        "{what}: max bound {:.4e} rad ({:.6}°), max error {:.4e} rad ({:.6}°), max error/bound {:.3}, max residual {:.3e} m, max residual/|noise| {:.3}",
        stats.max_bound.get(),
        stats.max_bound.get().to_degrees(),
        stats.max_error.get(),
        stats.max_error.get().to_degrees(),
        stats.max_ratio.get(),
        stats.max_residual.get(),
        stats.max_residual_over_noise.get(),
    );
}

/// 1 µm uniform noise on every cable at random poses within ±40°.
#[test]
fn uniform_one_micron_noise_stays_within_the_bound() {
    let p = RobotParams::default();
    let stats = Stats::default();
    let noise =
        proptest::array::uniform30(-UM..=UM).prop_map(|a| CableChanges::from_column_slice(&a));
    let result = runner(1_000).run(&(poses_within(40.0), noise), |(q, n)| {
        let noisy = joints_to_cables(&p, &q) + n;
        check_noisy(&p, &q, &noisy, UM, &stats)
    });
    report("1 µm uniform noise", &stats);
    if let Err(e) = result {
        panic!("{e}");
    }
    // The per-angle bound is a worst case over the noise box; random noise stays below it.
    assert!(stats.max_ratio.get() <= NONLINEAR_FACTOR);
}

/// Rounding every cable to the 1 µm encoder grid: the same bound with ε = 0.5 µm.
#[test]
fn quantised_cables_stay_within_the_half_micron_bound() {
    let p = RobotParams::default();
    let stats = Stats::default();
    let result = runner(1_000).run(&poses_within(40.0), |q| {
        let quantised = joints_to_cables(&p, &q).map(|v| (v / UM).round() * UM);
        check_noisy(&p, &q, &quantised, 0.5 * UM, &stats)
    });
    report("1 µm quantisation", &stats);
    if let Err(e) = result {
        panic!("{e}");
    }
}

/// At the straight pose the residual is at most the noise norm (the linear residual map is the
/// block-diagonal projection I − P_k there).
#[test]
fn straight_pose_residual_is_at_most_the_noise_norm() {
    let p = RobotParams::default();
    let (_, r) = linear_maps(&p, &Angles::zeros());
    assert!((spectral_norm(&r) - 1.0).abs() <= 1e-9);
    let noise =
        proptest::array::uniform30(-UM..=UM).prop_map(|a| CableChanges::from_column_slice(&a));
    runner(500)
        .run(&noise, |n| {
            let sol = solve(&p, &n);
            prop_assert!(sol.residual <= n.norm() * NONLINEAR_FACTOR + 1e-15);
            prop_assert!(sol.residual <= (CABLES as f64).sqrt() * UM * NONLINEAR_FACTOR);
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
}
