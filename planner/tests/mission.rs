//! The default oil-tank mission, planned and then checked independently of the planner's own
//! checks: clearance densely between ticks, limits, tip tracking, continuity, the circle of P.

use kinematics::cables::joints_to_cables;
use kinematics::fk::{forward, tip};
use kinematics::Angles;
use planner::mission::Mission;
use planner::plan::{plan, Plan, PlanError};
use planner::scenario::Scenario;
use std::sync::OnceLock;

/// The default plan, computed once for all tests of this file.
fn default_plan() -> &'static (Scenario, Plan) {
    static PLAN: OnceLock<(Scenario, Plan)> = OnceLock::new();
    PLAN.get_or_init(|| {
        let sc = Scenario::default();
        let p = plan(&sc, 1000.0).expect("the default mission plans");
        (sc, p)
    })
}

#[test]
fn the_mission_is_the_papers() {
    let (sc, p) = default_plan();
    assert_eq!(p.ticks.len(), 80_001);
    assert!((p.ticks.last().unwrap().t - 80.0).abs() < 1e-12);
    let first = &p.ticks[0];
    assert_eq!(first.q, Angles::zeros());
    assert!((first.tip - nalgebra::Vector3::new(2.0, 0.0, 0.0)).norm() < 1e-15);
    // It ends withdrawn: the tip out of the tank, before the near wall.
    let last = p.ticks.last().unwrap();
    assert!(
        last.tip.x < sc.tank.near_x() - 0.05,
        "tip ends at {:?}",
        last.tip
    );
}

/// Clearance at 8 instants inside every tick interval (joint targets interpolated linearly, as a
/// drive following them would), never below 5 mm.
#[test]
fn the_body_never_comes_within_5_mm_of_the_tank_even_between_ticks() {
    let (sc, p) = default_plan();
    let mut least = f64::INFINITY;
    for w in p.ticks.windows(2) {
        for k in 0..8 {
            let s = k as f64 / 8.0;
            let q = w[0].q * (1.0 - s) + w[1].q * s;
            let body = forward(&sc.robot, &q).body_polyline();
            let c = sc.tank.clearance(&body, sc.robot.body_radius()).unwrap();
            least = least.min(c.value);
            assert!(
                c.value >= 5e-3,
                "at t = {:.4} s the {} is {:.3} mm from link {}",
                w[0].t + s * (w[1].t - w[0].t),
                c.surface.name(),
                c.value * 1e3,
                c.segment
            );
        }
    }
    assert!((least * 1e3 - p.summary.min_clearance.value_mm).abs() < 0.01);
}

/// Links at least two apart never come within 5 mm of each other (capsules of the body radius),
/// checked by brute force on a subsample, independently of the planner's own check.
#[test]
fn the_body_never_touches_itself() {
    let (sc, p) = default_plan();
    let r = sc.robot.body_radius();
    for t in p.ticks.iter().step_by(500) {
        let pts = forward(&sc.robot, &t.q).body_polyline();
        for i in 0..pts.len() - 1 {
            for j in i + 2..pts.len() - 1 {
                for a in 0..=40 {
                    for b in 0..=40 {
                        let pa = pts[i] + (pts[i + 1] - pts[i]) * (a as f64 / 40.0);
                        let pb = pts[j] + (pts[j + 1] - pts[j]) * (b as f64 / 40.0);
                        let gap = (pa - pb).norm() - 2.0 * r;
                        assert!(
                            gap >= 5e-3,
                            "t = {} s: links {i} and {j} {} mm apart",
                            t.t,
                            gap * 1e3
                        );
                    }
                }
            }
        }
    }
    assert!(p.summary.min_self_clearance_mm >= 5.0);
}

#[test]
fn every_angle_and_cable_stays_within_its_limit() {
    let (sc, p) = default_plan();
    let limit = 45f64.to_radians();
    for t in &p.ticks {
        let worst = t.q.abs().max();
        assert!(worst <= limit, "t = {} s: {}°", t.t, worst.to_degrees());
        let dl = joints_to_cables(&sc.robot, &t.q);
        assert!(
            dl.abs().max() <= 0.060,
            "t = {} s: {} mm",
            t.t,
            dl.abs().max() * 1e3
        );
    }
}

/// The default mission keeps its margins (85 % of the joint limit, 70 % of the stroke, checked
/// here on every tick independently of the planner), and its joint angles lie inside the
/// paper's own run of the task, [−39.236°, 38.121°].
#[test]
fn the_default_mission_keeps_its_margins_and_the_papers_joint_range() {
    let (sc, p) = default_plan();
    let limits = &sc.config.limits;
    let (mut q_lo, mut q_hi, mut worst_cable) = (0.0f64, 0.0f64, 0.0f64);
    for t in &p.ticks {
        q_lo = q_lo.min(t.q.min().to_degrees());
        q_hi = q_hi.max(t.q.max().to_degrees());
        worst_cable = worst_cable.max(joints_to_cables(&sc.robot, &t.q).abs().max() * 1e3);
    }
    let joint_use = q_lo.abs().max(q_hi) / limits.max_angle_deg * 100.0;
    let stroke_use = worst_cable / limits.cable_stroke_mm * 100.0;
    assert!(
        joint_use <= limits.max_joint_use_pct,
        "{joint_use} % of the joint limit"
    );
    assert!(
        stroke_use <= limits.max_stroke_use_pct,
        "{stroke_use} % of the stroke"
    );
    assert!((joint_use - p.summary.joint_use_pct).abs() < 1e-9);
    assert!((stroke_use - p.summary.stroke_use_pct).abs() < 1e-9);
    assert!(q_lo >= -39.236 && q_hi <= 38.121, "[{q_lo}, {q_hi}]°");
}

/// Narrower margins refuse the same mission, naming the segment, the instant, the joint or the
/// cable and the key.
#[test]
fn a_plan_past_its_margins_is_refused_naming_where() {
    let refusal = |text: &str| match plan(&Scenario::from_toml_str(text).unwrap(), 1000.0) {
        Err(PlanError::Infeasible { segment, reason }) => (segment, reason),
        other => panic!("expected a refusal, got {:?}", other.map(|p| p.summary)),
    };
    let (segment, reason) = refusal("[limits]\nmax_joint_use_pct = 60\n");
    assert_eq!(segment, "approach", "{reason}");
    assert!(
        reason.starts_with("at t = ")
            && reason.contains(" reaches ")
            && reason.contains("Theta")
            && reason.contains("beyond the margin `limits.max_joint_use_pct` = 60 %"),
        "{reason}"
    );
    let (_, reason) = refusal("[limits]\nmax_stroke_use_pct = 40\n");
    assert!(
        reason.contains("DeltaL")
            && reason.contains("of the ±60 mm stroke")
            && reason.contains("beyond the margin `limits.max_stroke_use_pct` = 40 %"),
        "{reason}"
    );
}

/// The cable drives follow at most 20 mm/s: the plan never asks for more.
#[test]
fn the_cables_never_move_faster_than_the_drives() {
    let (sc, p) = default_plan();
    let mut fastest = 0.0f64;
    for w in p.ticks.windows(2) {
        let a = joints_to_cables(&sc.robot, &w[0].q);
        let b = joints_to_cables(&sc.robot, &w[1].q);
        fastest = fastest.max((b - a).abs().max() / (w[1].t - w[0].t));
    }
    assert!(fastest < 0.020, "{} mm/s", fastest * 1e3);
    assert!((fastest * 1e3 - p.summary.max_cable_speed_mm_s).abs() < 1e-6);
}

#[test]
fn the_tip_stays_within_0_1_mm_of_its_path() {
    let (sc, p) = default_plan();
    let mission = Mission::new(sc).unwrap();
    for w in p.ticks.windows(2) {
        for k in 0..4 {
            let s = k as f64 / 4.0;
            let t = w[0].t + s * (w[1].t - w[0].t);
            let q = w[0].q * (1.0 - s) + w[1].q * s;
            let err = (tip(&sc.robot, &q).origin - mission.reference(t).pos).norm();
            assert!(
                err <= 1e-4,
                "t = {t:.4} s: the tip is {:.4} mm off",
                err * 1e3
            );
        }
    }
}

/// Joint velocities change by at most a small step between ticks, everywhere, segment joins
/// included: no jumps. The bound is what a smooth motion at the plan's own peak acceleration
/// would give, with a factor of 4 for slack; a jump of 1°/s in one tick would be 50 times over.
#[test]
fn joint_velocities_and_accelerations_are_continuous() {
    let (_, p) = default_plan();
    let dt = 1e-3;
    let acc: Vec<Angles> = p
        .ticks
        .windows(2)
        .map(|w| (w[1].qd - w[0].qd) / dt)
        .collect();
    let peak_acc = acc.iter().map(|a| a.abs().max()).fold(0.0, f64::max);
    assert!(peak_acc < 1.0, "peak joint acceleration {peak_acc} rad/s²");
    for (k, w) in p.ticks.windows(2).enumerate().skip(1) {
        let jump = (w[1].qd - w[0].qd).abs().max();
        assert!(
            jump <= 4.0 * peak_acc * dt + 1e-9,
            "velocity jump {jump} rad/s at tick {k}"
        );
    }
    // Accelerations, too, change little from one tick to the next.
    let peak_jerk = acc
        .windows(2)
        .map(|w| ((w[1] - w[0]) / dt).abs().max())
        .fold(0.0, f64::max);
    assert!(peak_jerk < 50.0, "peak joint jerk {peak_jerk} rad/s³");
    // At the joins of the mission's segments the tip is at rest (the body may still settle in
    // the null space, smoothly: the bound above holds there too).
    let mission = Mission::new(&Scenario::default()).unwrap();
    for s in &mission.segments[1..] {
        let k = (s.start * 1000.0).round() as usize;
        let moved = (p.ticks[k + 1].tip - p.ticks[k].tip).norm();
        assert!(
            moved < 1e-6,
            "the tip moves {moved} m in the tick at the start of {}",
            s.name
        );
    }
}

#[test]
fn the_tip_covers_the_whole_circle_of_p() {
    let (sc, p) = default_plan();
    let mission = Mission::new(sc).unwrap();
    let circle = mission
        .segments
        .iter()
        .find(|s| s.name == "circle")
        .unwrap();
    let axis = sc.tank.axis_point();
    let mut bins = [false; 72];
    for t in &p.ticks {
        if t.t >= circle.start && t.t <= circle.start + circle.segment.duration() {
            let (y, z) = (t.tip.y - axis.y, t.tip.z - axis.z);
            let r = (y * y + z * z).sqrt();
            assert!(
                (r - 0.030).abs() < 1e-4,
                "radius {} mm at {} s",
                r * 1e3,
                t.t
            );
            assert!((t.tip.x - (sc.tank.far_x() - 0.050)).abs() < 1e-4);
            let a = z.atan2(y).rem_euclid(std::f64::consts::TAU);
            bins[(a / std::f64::consts::TAU * 72.0) as usize % 72] = true;
        }
    }
    assert!(bins.iter().all(|b| *b), "the tip missed part of the circle");
}

#[test]
fn an_unreachable_point_is_refused_before_anything_moves() {
    let sc = Scenario::from_toml_str(
        "[[mission.segments]]\nkind = \"line\"\nto_mm = [1500, 1500, 751]\nduration_s = 10\n",
    )
    .unwrap();
    match plan(&sc, 1000.0) {
        Err(PlanError::Infeasible { segment, reason }) => {
            assert_eq!(segment, "segment 1");
            assert!(reason.contains("beyond the arm's reach"), "{reason}");
        }
        other => panic!("expected a refusal, got {:?}", other.map(|p| p.summary)),
    }
}

/// The default mission's lift-off, by hand: 15° of an 800 mm arc from the straight arm, toward
/// the tank, in 3 s.
const LIFT_OFF: &str = "[[mission.segments]]\nkind = \"arc\"\nvia_mm = [1993.15, 61.69, 84.25]\nto_mm = [1972.74, 122.33, 167.06]\nduration_s = 3\n";

#[test]
fn a_path_through_the_wall_is_refused_naming_the_segment() {
    // Off the straight arm sideways (as the default mission lifts off), lined up 120 mm off the
    // axis, then straight on: into the near wall's face, off the opening.
    let sc = Scenario::from_toml_str(&format!(
        "{LIFT_OFF}[[mission.segments]]\nkind = \"line\"\nto_mm = [900, 550, 751]\nduration_s = 14\n\
         [[mission.segments]]\nkind = \"line\"\nto_mm = [1150, 550, 871]\nduration_s = 6\n\
         [[mission.segments]]\nkind = \"line\"\nto_mm = [1400, 550, 871]\nduration_s = 10\n",
    ))
    .unwrap();
    match plan(&sc, 1000.0) {
        Err(PlanError::Infeasible { segment, reason }) => {
            assert_eq!(segment, "segment 4", "{reason}");
            assert!(reason.contains("near wall"), "{reason}");
        }
        other => panic!("expected a refusal, got {:?}", other.map(|p| p.summary)),
    }
}

#[test]
fn a_plan_faster_than_the_drives_is_refused_naming_the_cable() {
    // 30 mm sideways in 2 s straight from the straight arm: the arm cannot move its tip that way
    // at first, and its cables accelerate at over 90 mm/s² to catch up, beyond the 90 mm/s² the
    // plan may ask of drives that can do 100 (10 % is kept for the feedback).
    let line = "[[mission.segments]]\nkind = \"line\"\nto_mm = [1995, 20, 20]\nduration_s = 2\n";
    let refusal = |text: &str| match plan(&Scenario::from_toml_str(text).unwrap(), 1000.0) {
        Err(PlanError::Infeasible { segment, reason }) => (segment, reason),
        other => panic!("expected a refusal, got {:?}", other.map(|p| p.summary)),
    };
    let (segment, reason) = refusal(line);
    assert_eq!(segment, "segment 1");
    assert!(
        reason.contains("accelerates at") && reason.contains("DeltaL"),
        "{reason}"
    );
    // Leaving sideways along an arc the same drives can follow (13 mm/s², 5.4 mm/s at most),
    // unless they are slower than 5 mm/s.
    assert!(plan(&Scenario::from_toml_str(LIFT_OFF).unwrap(), 1000.0).is_ok());
    let (_, reason) = refusal(&format!("{LIFT_OFF}[drives]\nmax_speed_mm_s = 5\n"));
    assert!(
        reason.contains("moves at") && reason.contains("the drives' 5 mm/s"),
        "{reason}"
    );
}

#[test]
fn bad_scenarios_are_refused_naming_the_key() {
    for (text, key) in [
        ("[mission]\ncircle_radius_mm = 200\n", "circle_radius_mm"),
        ("[mission]\ninsert_s = -1\n", "insert_s"),
        ("[mission]\nfoo = 1\n", "foo"),
        ("[robot]\nhole_radius_mm = -3\n", "hole_radius_mm"),
        ("[tank]\nradius_mm = 0\n", "radius_mm"),
        ("[limits]\nmax_angle_deg = 60\n", "max_angle_deg"),
        ("[limits]\nmax_joint_use_pct = 120\n", "max_joint_use_pct"),
        ("[limits]\nmax_stroke_use_pct = 0\n", "max_stroke_use_pct"),
        ("[[mission.segments]]\nkind = \"spiral\"\n", "spiral"),
    ] {
        let e = Scenario::from_toml_str(text).unwrap_err().to_string();
        assert!(e.contains(key), "{text:?} gave {e:?}");
        assert!(!e.contains('\n'), "{e:?} is not one line");
    }
}
