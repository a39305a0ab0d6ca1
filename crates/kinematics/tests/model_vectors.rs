//! The two reference vectors (docs/model.md), on the default geometry.

use kinematics::cables::{cables_to_joints, joints_to_cables, DecoupleOptions};
use kinematics::fk::forward;
use kinematics::{Angles, RobotParams};

fn vector1() -> Angles {
    Angles::from_fn(|j, _| 0.3 * (0.7 * j as f64 + 0.2).sin())
}

const VECTOR1_CABLES_MM: [f64; 30] = [
    -7.323078127,
    4.760142243,
    1.685055039,
    -12.101177636,
    16.099399022,
    -6.906768356,
    -4.366013542,
    13.106060879,
    -12.053502497,
    -0.355723225,
    0.171572938,
    -5.411953963,
    -4.231530620,
    0.422092487,
    -2.139432202,
    -2.927234087,
    8.801632217,
    -13.942557591,
    5.488324121,
    6.695100428,
    -20.998850277,
    4.177077754,
    -3.072270177,
    -11.521160614,
    -4.039126950,
    -3.834503941,
    -3.934753038,
    -0.140613303,
    -0.848855102,
    -11.758388500,
];

#[test]
fn vector1_tip() {
    let tip = forward(&RobotParams::default(), &vector1()).tip.origin * 1e3;
    let expected = [1865.078700593, -363.275335157, -434.489887153];
    for k in 0..3 {
        assert!((tip[k] - expected[k]).abs() < 1e-8, "{tip:?}");
    }
}

#[test]
fn vector1_cables() {
    let dl = joints_to_cables(&RobotParams::default(), &vector1()) * 1e3;
    for (c, expected) in VECTOR1_CABLES_MM.iter().enumerate() {
        assert!(
            (dl[c] - expected).abs() < 1e-8,
            "ΔL{} = {} mm, the reference says {expected}",
            c + 1,
            dl[c]
        );
    }
}

#[test]
fn vector1_decoupling_gives_the_angles_back() {
    let p = RobotParams::default();
    let q = vector1();
    let sol = cables_to_joints(&p, &joints_to_cables(&p, &q), &DecoupleOptions::default()).unwrap();
    let err = (sol.q - q).abs().max();
    assert!(err < 1e-14, "angle error {err:e} rad");
    assert!(sol.residual < 1e-15, "residual {:e} m", sol.residual);
}

#[test]
fn vector2_tip() {
    let deg = [
        10.0, -5.0, 20.0, 15.0, -30.0, 25.0, 5.0, -10.0, 0.0, 0.0, 40.0, -40.0, 12.0, 3.0, -7.0,
        8.0, 30.0, -20.0, 1.0, 2.0,
    ];
    let q = Angles::from_iterator(deg.iter().map(|d: &f64| d.to_radians()));
    let tip = forward(&RobotParams::default(), &q).tip.origin * 1e3;
    let expected = [1423.254931026, -848.641640868, 71.096025499];
    for k in 0..3 {
        assert!((tip[k] - expected[k]).abs() < 1e-8, "{tip:?}");
    }
}
