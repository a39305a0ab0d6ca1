//! `cablearm kin`, run as the real binary: its JSON on good input, and exit code 2 with one line
//! naming the problem on every kind of bad input.

mod common;

use common::{cablearm, json, list};
use serde_json::Value;

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

const VECTOR2_DEG: [f64; 20] = [
    10.0, -5.0, 20.0, 15.0, -30.0, 25.0, 5.0, -10.0, 0.0, 0.0, 40.0, -40.0, 12.0, 3.0, -7.0, 8.0,
    30.0, -20.0, 1.0, 2.0,
];

#[test]
fn angles_give_the_documented_object() {
    let out = json(&cablearm(&["kin", "--angles-deg", &list(&VECTOR2_DEG)]));
    let keys: Vec<&str> = out
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    for key in [
        "angles_deg",
        "tip_mm",
        "tip_rotation",
        "cables_mm",
        "joint_centres_mm",
    ] {
        assert!(keys.contains(&key), "missing {key} in {keys:?}");
    }
    assert!(out.get("residual_mm").is_none());
    assert_eq!(numbers(&out["angles_deg"]), VECTOR2_DEG.to_vec());
    let tip = numbers(&out["tip_mm"]);
    let expected = [1423.254931026, -848.641640868, 71.096025499];
    for k in 0..3 {
        assert!((tip[k] - expected[k]).abs() < 1e-8, "tip {tip:?}");
    }
    assert_eq!(numbers(&out["cables_mm"]).len(), 30);
    let centres = out["joint_centres_mm"].as_array().unwrap();
    assert_eq!(centres.len(), 10);
    // Q_1 does not move: it is d/2 along the base axis.
    assert_eq!(numbers(&centres[0]), vec![20.0, 0.0, 0.0]);
    // The rotation is orthonormal.
    let r: Vec<Vec<f64>> = out["tip_rotation"]
        .as_array()
        .unwrap()
        .iter()
        .map(numbers)
        .collect();
    for i in 0..3 {
        for j in 0..3 {
            let dot: f64 = (0..3).map(|k| r[k][i] * r[k][j]).sum();
            let want = if i == j { 1.0 } else { 0.0 };
            assert!((dot - want).abs() < 1e-12);
        }
    }
}

#[test]
fn cables_solve_back_to_the_angles() {
    let angles: Vec<f64> = (0..20)
        .map(|j| (0.3 * (0.7 * j as f64 + 0.2).sin()).to_degrees())
        .collect();
    let forward = json(&cablearm(&["kin", "--angles-deg", &list(&angles)]));
    let cables = numbers(&forward["cables_mm"]);
    assert!(
        (cables[0] - -7.323078127).abs() < 1e-8,
        "ΔL1 = {}",
        cables[0]
    );
    let back = json(&cablearm(&["kin", "--cables-mm", &list(&cables)]));
    let solved = numbers(&back["angles_deg"]);
    for (a, b) in solved.iter().zip(&angles) {
        assert!((a - b).abs() < 1e-10, "{a} vs {b}");
    }
    let residual = back["residual_mm"]
        .as_f64()
        .expect("residual_mm is reported");
    assert!(residual < 1e-9, "residual {residual} mm");
    let (a, b) = (numbers(&back["tip_mm"]), numbers(&forward["tip_mm"]));
    for k in 0..3 {
        assert!((a[k] - b[k]).abs() < 1e-9, "tip {a:?} vs {b:?}");
    }
}

#[test]
fn params_file_changes_the_robot() {
    let dir = std::env::temp_dir().join(format!("cablearm-kin-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("long.toml");
    std::fs::write(&file, "pitch_mm = 250\n").unwrap();
    let zeros = list(&[0.0; 20]);
    let out = json(&cablearm(&[
        "kin",
        "--angles-deg",
        &zeros,
        "--params",
        file.to_str().unwrap(),
    ]));
    assert_eq!(numbers(&out["tip_mm"]), vec![2500.0, 0.0, 0.0]);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Runs `args`, expects exit code 2, nothing on stdout and one stderr line containing `needle`.
fn refused(args: &[&str], needle: &str) {
    common::refused(args, &[needle]);
}

#[test]
fn bad_angle_lists_are_refused() {
    refused(
        &["kin", "--angles-deg", &list(&[1.0; 19])],
        "needs 20 angles",
    );
    refused(&["kin", "--angles-deg", &list(&[1.0; 21])], "got 21");
    let mut v: Vec<String> = vec!["0".into(); 20];
    v[4] = "NaN".into();
    refused(&["kin", "--angles-deg", &v.join(",")], "value 5 is NaN");
    v[4] = "-inf".into();
    refused(&["kin", "--angles-deg", &v.join(",")], "value 5 is -inf");
    v[4] = "abc".into();
    refused(
        &["kin", "--angles-deg", &v.join(",")],
        "value 5 (\"abc\") is not a number",
    );
    v[4] = "45.5".into();
    refused(
        &["kin", "--angles-deg", &v.join(",")],
        "Theta5 = 45.5° is beyond the joint limit",
    );
    v[4] = "-90".into();
    refused(&["kin", "--angles-deg", &v.join(",")], "Theta5 = -90°");
}

#[test]
fn the_limit_itself_is_allowed() {
    let mut v = [0.0; 20];
    v[3] = 45.0;
    v[7] = -45.0;
    json(&cablearm(&["kin", "--angles-deg", &list(&v)]));
}

#[test]
fn bad_cable_lists_are_refused() {
    refused(
        &["kin", "--cables-mm", &list(&[0.0; 29])],
        "needs 30 cable changes",
    );
    let mut v: Vec<String> = vec!["0".into(); 30];
    v[12] = "inf".into();
    refused(&["kin", "--cables-mm", &v.join(",")], "value 13 is inf");
    // One cable of joint 2 alone: no pose stretches one cable and leaves its two partners.
    let mut c = [0.0; 30];
    c[3] = 1.0;
    refused(
        &["kin", "--cables-mm", &list(&c)],
        "joint 2 are inconsistent",
    );
    // A consistent set that needs 60° at Theta5.
    let mut a = [0.0; 20];
    a[4] = 44.0;
    let far = numbers(&json(&cablearm(&["kin", "--angles-deg", &list(&a)]))["cables_mm"]);
    let far: Vec<f64> = far.iter().map(|x| x * 1.5).collect();
    refused(&["kin", "--cables-mm", &list(&far)], "Theta5");
}

#[test]
fn bad_parameter_files_are_refused() {
    let dir = std::env::temp_dir().join(format!("cablearm-kin-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let zeros = list(&[0.0; 20]);
    for (name, text, needle) in [
        (
            "unknown.toml",
            "hole_radius_mm = 30\npich_mm = 200\n",
            "pich_mm",
        ),
        ("negative.toml", "hole_radius_mm = -30\n", "hole_radius_mm"),
        ("gap.toml", "disk_gap_mm = 300\n", "disk_gap_mm"),
        ("limit.toml", "joint_limit_deg = 120\n", "joint_limit_deg"),
        ("syntax.toml", "pitch_mm = = 3\n", "line 1"),
    ] {
        let file = dir.join(name);
        std::fs::write(&file, text).unwrap();
        refused(
            &[
                "kin",
                "--angles-deg",
                &zeros,
                "--params",
                file.to_str().unwrap(),
            ],
            needle,
        );
    }
    refused(
        &[
            "kin",
            "--angles-deg",
            &zeros,
            "--params",
            dir.join("missing.toml").to_str().unwrap(),
        ],
        "cannot read --params",
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn usage_errors_exit_2_on_one_line() {
    refused(&["kin"], "--angles-deg");
    let zeros20 = list(&[0.0; 20]);
    let zeros30 = list(&[0.0; 30]);
    refused(
        &["kin", "--angles-deg", &zeros20, "--cables-mm", &zeros30],
        "cannot be used with",
    );
    refused(&["kin", "--frobnicate"], "--frobnicate");
}
