//! Redundancy resolution, one control tick at a time.
//!
//! The tip follows its reference exactly (first task); the body is shaped by two more tasks and a
//! null-space motion:
//! - outside the tank, the tip's heading is held along the tank axis, so the arm arrives at the
//!   opening already pointing in;
//! - once the body crosses the near wall's plane, the crossing point is held on the tank axis (a
//!   remote centre of motion at the opening), which keeps the body in the middle of the opening
//!   while it slides in, pivots for the circle and slides out; the two tasks cross-fade over the
//!   first few centimetres of insertion;
//! - in the null space: repulsion of every body segment that comes within reach of a tank surface,
//!   a push back from the joint limits and from the cable stroke, a gentle pull of every cable
//!   change toward zero (which keeps the arm from curling up to take up its slack) and a weak pull
//!   toward the straight arm.
//!
//! All tasks are stacked into one damped least-squares solve (7 rows, one 7×7 Cholesky), so the
//! joint velocity is a continuous function of the state and the reference.

use kinematics::cables::joints_to_cables_with_jacobian;
use kinematics::fk::{tip_state, TipState};
use kinematics::scene::Tank;
use kinematics::{Angles, CableChanges, RobotParams, ANGLES, CABLES, JOINTS};
use nalgebra::{SMatrix, SVector, Vector3};

const ROWS: usize = 7;
/// The stacked tasks' rows: tip (0–2), heading (3, 4), crossing (5, 6).
type Rows = SMatrix<f64, ROWS, ANGLES>;
/// What each row asks for.
type Want = SVector<f64, ROWS>;

/// Gains and thresholds of the resolver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResolverGains {
    /// Tip position feedback, 1/s.
    pub tip: f64,
    /// Weight of the tip task against the body tasks.
    pub tip_weight: f64,
    /// Heading feedback, 1/s.
    pub heading: f64,
    /// Length that turns the heading (unitless) into metres, to weigh it against position, m.
    pub heading_lever: f64,
    /// Crossing-point feedback, 1/s.
    pub crossing: f64,
    /// Insertion depth over which the heading task hands over to the crossing task, m.
    pub handover: f64,
    /// Half-width of the zone around a joint centre in which the crossing task blends the two
    /// links that meet there, m.
    pub corner_blend: f64,
    /// Clearance below which a body segment is pushed away, m.
    pub repel_within: f64,
    /// Strength of that push, m/s at zero clearance.
    pub repel: f64,
    /// Fraction of the joint limit beyond which an angle is pushed back.
    pub limit_zone: f64,
    /// Strength of that push, rad/s at the limit.
    pub limit_push: f64,
    /// Pull toward the straight arm, 1/s.
    pub posture: f64,
    /// The drives' stroke: cable changes are kept well inside ±this, m.
    pub cable_stroke: f64,
    /// Pull of every cable change toward zero, in units of the stroke, 1/s.
    pub cable_pull: f64,
    /// Fraction of the stroke beyond which a cable is pushed back.
    pub cable_zone: f64,
    /// Strength of that push, 1/s at the stroke.
    pub cable_push: f64,
    /// Damping of the stacked solve, m.
    pub damping: f64,
    /// The paper's resolution instead: the damped pseudo-inverse of the tip task alone, no body
    /// tasks, no null-space motion. For comparison; it does not avoid the tank.
    pub plain: bool,
    /// Mobility of the tip along its heading below which that direction is damped, m/rad.
    pub singular_threshold: f64,
    /// Damping of that direction at zero mobility, m.
    pub singular_damping: f64,
}

impl Default for ResolverGains {
    fn default() -> Self {
        Self {
            tip: 50.0,
            tip_weight: 10.0,
            heading: 5.0,
            heading_lever: 0.2,
            crossing: 20.0,
            handover: 0.05,
            corner_blend: 0.03,
            repel_within: 0.03,
            repel: 0.05,
            limit_zone: 0.6,
            limit_push: 4.0,
            posture: 0.02,
            cable_stroke: 0.06,
            cable_pull: 0.1,
            cable_zone: 0.5,
            cable_push: 4.0,
            damping: 1e-3,
            plain: false,
            singular_threshold: 0.1,
            singular_damping: 0.001,
        }
    }
}

/// The resolver's state: the joint angles and velocities of the last tick.
#[derive(Debug, Clone)]
pub struct Resolver {
    robot: RobotParams,
    tank: Tank,
    gains: ResolverGains,
    q: Angles,
    qd: Angles,
}

/// What one tick produced.
#[derive(Debug, Clone, Copy)]
pub struct Tick {
    /// Joint angles after the tick, rad.
    pub q: Angles,
    /// Joint velocities over the tick, rad/s.
    pub qd: Angles,
}

impl Resolver {
    /// A resolver starting at rest at `q0` (rad).
    pub fn new(robot: RobotParams, tank: Tank, gains: ResolverGains, q0: Angles) -> Self {
        Self {
            robot,
            tank,
            gains,
            q: q0,
            qd: Angles::zeros(),
        }
    }

    /// Current joint angles, rad.
    pub fn q(&self) -> &Angles {
        &self.q
    }

    /// Current joint velocities, rad/s.
    pub fn qd(&self) -> &Angles {
        &self.qd
    }

    /// Advances one tick of `dt` (s) in which the tip reference moves from `x_now` to `x_next`
    /// (m): the feed-forward is that chord's velocity, the feedback the error at the tick's start,
    /// so the tip lands on `x_next` up to the second-order term of the kinematics.
    pub fn step(&mut self, x_now: &Vector3<f64>, x_next: &Vector3<f64>, dt: f64) -> Tick {
        let st = tip_state(&self.robot, &self.q);
        let v = (x_next - x_now) / dt;
        let qd = self.velocity(&st, x_now, &v);
        self.qd = qd;
        self.q += qd * dt;
        Tick { q: self.q, qd }
    }

    /// The joint velocity the tasks ask for at the state `st`.
    fn velocity(&self, st: &TipState, x_ref: &Vector3<f64>, v_ref: &Vector3<f64>) -> Angles {
        let g = &self.gains;
        let tip = st.tip.origin;
        let jac = &st.jacobian;
        let mut rows = Rows::zeros();
        let mut want = Want::zeros();

        // 1. Tip position, weighted above the body tasks so it wins where they conflict.
        rows.fixed_rows_mut::<3>(0)
            .copy_from(&(jac.fixed_rows::<3>(0) * g.tip_weight));
        want.fixed_rows_mut::<3>(0)
            .copy_from(&((v_ref + (x_ref - tip) * g.tip) * g.tip_weight));

        let w_cross = self.crossing_weight(&tip);
        let w_head = 1.0 - w_cross;
        // 2. Heading h (the tip frame's z) toward +x.
        if w_head > 0.0 && !g.plain {
            self.heading_task(st, w_head, &mut rows, &mut want);
        }
        // 3. The point where the body crosses the near wall's plane, held on the axis.
        if w_cross > 0.0 {
            self.crossing_task(st, w_cross, &mut rows, &mut want);
        }

        // Null-space motion: clearance, limits, posture.
        let mut null = Angles::zeros();
        if !g.plain {
            self.add_null_motion(st, &mut null);
        }
        self.solve(st, &rows, &want, null)
    }

    /// The crossing task's share against the heading task's, from the insertion depth
    /// (smoothstep over [`ResolverGains::handover`]): 0 outside the tank, 1 well inside. Depth
    /// counts only for a tip inside the tank's cylinder, not one merely beyond the plane.
    fn crossing_weight(&self, tip: &Vector3<f64>) -> f64 {
        let g = &self.gains;
        let axis = self.tank.axis_point();
        let radial = ((tip.y - axis.y).powi(2) + (tip.z - axis.z).powi(2)).sqrt();
        let depth = if g.plain {
            -1.0
        } else if radial < self.tank.radius() {
            tip.x - self.tank.near_x()
        } else {
            -1.0
        };
        let s = (depth / g.handover).clamp(0.0, 1.0);
        s * s * (3.0 - 2.0 * s)
    }

    /// Rows 3 and 4: the heading h (the tip frame's z) turned toward +x, `ḣ = ω × h` along y
    /// and z, weighted by `w_head`.
    fn heading_task(&self, st: &TipState, w_head: f64, rows: &mut Rows, want: &mut Want) {
        let g = &self.gains;
        let jac = &st.jacobian;
        let h = st.tip.rotation.column(2).into_owned();
        let k = w_head * g.heading_lever;
        for j in 0..ANGLES {
            let w = Vector3::new(jac[(3, j)], jac[(4, j)], jac[(5, j)]);
            let hd = w.cross(&h);
            rows[(3, j)] = k * hd.y;
            rows[(4, j)] = k * hd.z;
        }
        want[3] = k * g.heading * -h.y;
        want[4] = k * g.heading * -h.z;
    }

    /// Rows 5 and 6: the point where the body crosses the near wall's plane, held on the tank
    /// axis, weighted by `w_cross`.
    fn crossing_task(&self, st: &TipState, w_cross: f64, rows: &mut Rows, want: &mut Want) {
        let g = &self.gains;
        let Some((link, _, _)) = crossing(st, &self.tank) else {
            return;
        };
        let axis = self.tank.axis_point();
        let pts = st.body_polyline();
        let x0 = self.tank.near_x();
        for (l, weight) in corner_blend(&pts, link, x0, g.corner_blend) {
            if weight <= 0.0 {
                continue;
            }
            let (a, b) = (pts[l], pts[l + 1]);
            let dir = b - a;
            if dir.x.abs() < 1e-9 {
                continue;
            }
            let p = a + dir * ((x0 - a.x) / dir.x);
            let jm = material_jacobian(st, l, &p);
            let (ry, rz) = (dir.y / dir.x, dir.z / dir.x);
            let k = w_cross * weight;
            for j in 0..ANGLES {
                rows[(5, j)] += k * (jm[(1, j)] - ry * jm[(0, j)]);
                rows[(6, j)] += k * (jm[(2, j)] - rz * jm[(0, j)]);
            }
            want[5] += k * g.crossing * (axis.y - p.y);
            want[6] += k * g.crossing * (axis.z - p.z);
        }
    }

    /// One damped solve of the stacked tasks around the null-space motion `null`:
    /// `qd = z + Tᵀ (T Tᵀ + Λ)⁻¹ (v − T z)`.
    fn solve(&self, st: &TipState, rows: &Rows, want: &Want, null: Angles) -> Angles {
        let g = &self.gains;
        let mut a = rows * rows.transpose();
        for i in 0..ROWS {
            a[(i, i)] += g.damping * g.damping;
        }
        // The arm near straight cannot move its tip along itself: the singular direction is the
        // tip's heading h. Damp that direction alone, as much as it lacks mobility (Maciejewski
        // and Klein's rule on σ_h = |J_pᵀ h|), so the other directions track exactly.
        let h = st.tip.rotation.column(2).into_owned();
        let sigma = (st.jacobian.fixed_rows::<3>(0).transpose() * h).norm();
        if sigma < g.singular_threshold {
            let lam2 = g.singular_damping.powi(2)
                * (1.0 - (sigma / g.singular_threshold).powi(2))
                * g.tip_weight.powi(2);
            for r in 0..3 {
                for c in 0..3 {
                    a[(r, c)] += lam2 * h[r] * h[c];
                }
            }
        }
        let rhs = want - rows * null;
        let y = a
            .cholesky()
            .map(|c| c.solve(&rhs))
            .unwrap_or_else(SVector::zeros);
        null + rows.transpose() * y
    }

    /// The null-space motion: clearance, joint limits, cables, posture (rad/s).
    fn add_null_motion(&self, st: &TipState, null: &mut Angles) {
        let g = &self.gains;
        *null -= self.q * g.posture;
        let limit = self.robot.joint_limit();
        for j in 0..ANGLES {
            let over = self.q[j].abs() / limit - g.limit_zone;
            if over > 0.0 {
                let r = over / (1.0 - g.limit_zone);
                null[j] -= self.q[j].signum() * g.limit_push * r * r;
            }
        }
        // Cables: a gentle pull of every change toward zero, and a firm push back near the stroke.
        let (dl, cj) = joints_to_cables_with_jacobian(&self.robot, &self.q);
        let mut pull = CableChanges::zeros();
        for c in 0..CABLES {
            let u = dl[c] / g.cable_stroke;
            let over = u.abs() - g.cable_zone;
            let mut w = g.cable_pull * u;
            if over > 0.0 {
                let r = over / (1.0 - g.cable_zone);
                w += u.signum() * g.cable_push * r * r;
            }
            pull[c] = -w * g.cable_stroke;
        }
        // Joint motion whose first-order cable motion is that pull, scaled per cable length.
        *null += cj.transpose() * pull / (self.robot.hole_radius() * self.robot.hole_radius());
        let pts = st.body_polyline();
        let reach = g.repel_within + self.robot.body_radius();
        for seg in 1..pts.len() - 1 {
            if let Some(d) = self
                .tank
                .segment_distance_below(pts[seg], pts[seg + 1], 1e-5, reach)
            {
                if d.distance <= 0.0 {
                    continue;
                }
                let n = (d.body_point - d.surface_point) / d.distance;
                let r = (reach - d.distance) / g.repel_within;
                let jm = material_jacobian(st, seg, &d.body_point);
                // Joint motion that moves the body point along n, scaled by its leverage.
                let push = jm.transpose() * n;
                let lever2 = push.norm_squared().max(1e-9);
                *null += push * (g.repel * r * r / lever2.sqrt());
            }
        }
    }
}

/// The links whose crossings of the plane `x = x0` make the crossing task, and their weights,
/// the crossing being on link `link` of the polyline `pts`. The polyline has a corner at each
/// joint centre, where the crossing moves from one link to the next; within `blend` (m) of a
/// corner the two links' crossings are blended so the task, and with it the joint velocity,
/// changes smoothly.
fn corner_blend(pts: &[Vector3<f64>], link: usize, x0: f64, blend: f64) -> [(usize, f64); 2] {
    for corner in [link, link + 1] {
        if corner == 0 || corner >= pts.len() - 1 {
            continue;
        }
        let u = (pts[corner].x - x0) / blend;
        if u.abs() < 1.0 {
            // u = −1: the corner is outside, the crossing on the link after it.
            let s = ((1.0 - u) / 2.0).clamp(0.0, 1.0);
            let after = s * s * (3.0 - 2.0 * s);
            return [(corner, after), (corner - 1, 1.0 - after)];
        }
    }
    [(link, 1.0), (link, 0.0)]
}

/// Where the body passes through the near wall's plane within the tank's radius, nearest the tip:
/// (segment index, crossing point, segment direction). Segment i runs from polyline point i to
/// i+1.
pub fn crossing(st: &TipState, tank: &Tank) -> Option<(usize, Vector3<f64>, Vector3<f64>)> {
    let pts = st.body_polyline();
    let (x0, axis) = (tank.near_x(), tank.axis_point());
    for seg in (0..pts.len() - 1).rev() {
        let (a, b) = (pts[seg], pts[seg + 1]);
        if (a.x - x0) * (b.x - x0) <= 0.0 && (b.x - a.x).abs() > 1e-9 {
            let t = (x0 - a.x) / (b.x - a.x);
            let p = a + (b - a) * t;
            if ((p.y - axis.y).powi(2) + (p.z - axis.z).powi(2)).sqrt() < tank.radius() {
                return Some((seg, p, b - a));
            }
        }
    }
    None
}

/// Jacobian (3×20) of a body point `p` fixed to the module of polyline segment `seg`: that
/// segment (from Q_seg to Q_seg+1, the base for 0) moves with the angles of joints 1…seg.
pub fn material_jacobian(st: &TipState, seg: usize, p: &Vector3<f64>) -> SMatrix<f64, 3, ANGLES> {
    let mut jm = SMatrix::<f64, 3, ANGLES>::zeros();
    let n = (2 * seg).min(2 * JOINTS);
    for j in 0..n {
        let axis = Vector3::new(
            st.jacobian[(3, j)],
            st.jacobian[(4, j)],
            st.jacobian[(5, j)],
        );
        let col = axis.cross(&(p - st.joint_centres[j / 2]));
        jm.set_column(j, &col);
    }
    jm
}
