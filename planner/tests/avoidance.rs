//! Why the planner shapes the body: the paper's plain damped pseudo-inverse, given the same tip
//! reference, drives the body through the near wall. Run with `--nocapture` to see by how much.

use kinematics::fk::forward;
use planner::mission::Mission;
use planner::resolver::{Resolver, ResolverGains};
use planner::scenario::Scenario;

/// Least clearance (m) and the largest distance (m) of the body's crossing of the near wall's
/// plane from the tank axis, over the default mission resolved with `gains`.
fn run(gains: ResolverGains) -> (f64, f64) {
    let sc = Scenario::default();
    let mission = Mission::new(&sc).unwrap();
    let mut r = Resolver::new(sc.robot.clone(), sc.tank.clone(), gains, mission.start_q);
    let rate = 1000.0;
    let n = (mission.duration() * rate) as usize;
    let (mut least, mut widest) = (f64::INFINITY, 0.0f64);
    let axis = sc.tank.axis_point();
    for k in 1..=n {
        let now = mission.reference((k - 1) as f64 / rate).pos;
        let next = mission.reference(k as f64 / rate).pos;
        let tick = r.step(&now, &next, 1.0 / rate);
        if k % 10 == 0 {
            let frames = forward(&sc.robot, &tick.q);
            let c = sc
                .tank
                .clearance(&frames.body_polyline(), sc.robot.body_radius());
            least = least.min(c.unwrap().value);
            let state = kinematics::fk::tip_state(&sc.robot, &tick.q);
            // Only while the tip is inside the tank: then the body must pass the opening.
            let tip = state.tip.origin;
            let tip_radial = ((tip.y - axis.y).powi(2) + (tip.z - axis.z).powi(2)).sqrt();
            if tip.x > sc.tank.near_x() + 0.05 && tip_radial < sc.tank.radius() {
                widest = widest.max(plane_crossing_offset(&state, sc.tank.near_x(), &axis));
            }
        }
    }
    (least, widest)
}

/// Distance from the axis of the body's last crossing of the plane x = `x0` (m).
fn plane_crossing_offset(
    st: &kinematics::fk::TipState,
    x0: f64,
    axis: &nalgebra::Vector3<f64>,
) -> f64 {
    let pts = st.body_polyline();
    for seg in (0..pts.len() - 1).rev() {
        let (a, b) = (pts[seg], pts[seg + 1]);
        if (a.x - x0) * (b.x - x0) <= 0.0 && (b.x - a.x).abs() > 1e-12 {
            let p = a + (b - a) * ((x0 - a.x) / (b.x - a.x));
            return ((p.y - axis.y).powi(2) + (p.z - axis.z).powi(2)).sqrt();
        }
    }
    f64::INFINITY
}

#[test]
fn the_plain_pseudo_inverse_hits_the_wall_and_the_planner_does_not() {
    let plain = run(ResolverGains {
        plain: true,
        ..ResolverGains::default()
    });
    let ours = run(ResolverGains::default());
    println!(
        "plain damped pseudo-inverse: least clearance {:.1} mm, body crosses the wall plane up to {:.1} mm from the axis",
        plain.0 * 1e3,
        plain.1 * 1e3
    );
    println!(
        "planner: least clearance {:.1} mm, body crosses the wall plane at most {:.3} mm from the axis",
        ours.0 * 1e3,
        ours.1 * 1e3
    );
    assert!(
        plain.0 < 0.0,
        "the plain resolution did not touch: {} mm",
        plain.0 * 1e3
    );
    // Outside the 80 mm opening by more than the body's radius: through the wall.
    assert!(
        plain.1 > 0.08,
        "the plain resolution crossed within {} mm",
        plain.1 * 1e3
    );
    assert!(ours.0 >= 5e-3);
    // A 40 mm body through an 80 mm opening with 5 mm to spare may pass up to 35 mm off the
    // axis; the remote centre of motion keeps it within a few millimetres.
    assert!(
        ours.1 < 5e-3,
        "the planner crossed {} mm off the axis",
        ours.1 * 1e3
    );
}
