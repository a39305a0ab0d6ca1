//! `cablearm plan`, run as the real binary: the default oil-tank mission's CSV and JSON summary,
//! the control rate, a scenario file that changes the mission, and exit code 2 with one line
//! naming the problem on every kind of bad input.

mod common;

use common::{cablearm, json, list, refused};
use serde_json::Value;
use std::path::PathBuf;
use std::sync::OnceLock;

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("{v} is not a number"))
}

/// A fresh directory of this process's own under the system temp dir.
fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cablearm-plan-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The default mission's segment durations (scenario.rs), s: lift off, approach, line up,
/// insert, to circle, circle, from circle, withdraw.
const SEGMENTS_S: [f64; 8] = [3.0, 11.0, 6.0, 15.0, 5.0, 20.0, 5.0, 15.0];
/// When the circle segment starts and ends, s.
fn circle_window() -> (f64, f64) {
    let start: f64 = SEGMENTS_S[..5].iter().sum();
    (start, start + SEGMENTS_S[5])
}
const JOINTS: usize = 20;
const CABLES: usize = 30;
/// The default tank (kinematics::scene): its axis and far wall, and the circle's standoff, mm.
const AXIS_Y_MM: f64 = 550.0;
const AXIS_Z_MM: f64 = 751.0;
const FAR_WALL_X_MM: f64 = 1650.0;
const CIRCLE_STANDOFF_MM: f64 = 50.0;
const DEFAULT_CIRCLE_RADIUS_MM: f64 = 30.0;
/// The default robot: 10 joints of 200 mm pitch, straight along the base x axis.
const ARM_LENGTH_MM: f64 = 2000.0;
/// The default limits.
const MAX_ANGLE_DEG: f64 = 45.0;
const CABLE_STROKE_MM: f64 = 60.0;
const MIN_CLEARANCE_MM: f64 = 5.0;
const MAX_TIP_ERROR_MM: f64 = 0.1;

/// The header the CSV must have, built from its definition.
fn expected_header() -> String {
    let mut h = vec!["t_s".to_string()];
    h.extend((1..=JOINTS).map(|i| format!("q{i}_rad")));
    h.extend(["tip_x_mm", "tip_y_mm", "tip_z_mm"].map(String::from));
    h.join(",")
}

/// A parsed CSV: its header line and every data row as numbers.
struct Csv {
    header: String,
    rows: Vec<Vec<f64>>,
}

impl Csv {
    fn read(path: &PathBuf) -> Self {
        let text = std::fs::read_to_string(path).expect("the --csv file was written");
        let mut lines = text.lines();
        let header = lines.next().expect("a header line").to_string();
        let rows = lines
            .enumerate()
            .map(|(i, l)| {
                l.split(',')
                    .map(|f| {
                        f.parse::<f64>()
                            .unwrap_or_else(|_| panic!("row {}: {f:?} is not a number", i + 1))
                    })
                    .collect::<Vec<f64>>()
            })
            .collect();
        Self { header, rows }
    }
    fn t(row: &[f64]) -> f64 {
        row[0]
    }
    fn q(row: &[f64]) -> &[f64] {
        &row[1..1 + JOINTS]
    }
    fn tip(row: &[f64]) -> [f64; 3] {
        [row[1 + JOINTS], row[2 + JOINTS], row[3 + JOINTS]]
    }
}

/// Runs `plan` with `args` plus `--csv` into a temp file, and returns the JSON and the CSV.
fn plan_with_csv(tag: &str, args: &[&str]) -> (Value, Csv) {
    let dir = temp_dir(tag);
    let csv = dir.join("plan.csv");
    let mut all = vec!["plan"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--csv", csv.to_str().unwrap()]);
    let out = cablearm(&all);
    let summary = json(&out);
    let table = Csv::read(&csv);
    std::fs::remove_dir_all(&dir).unwrap();
    (summary, table)
}

/// The default plan, run once and shared by the tests.
fn default_plan() -> &'static (Value, Csv) {
    static PLAN: OnceLock<(Value, Csv)> = OnceLock::new();
    PLAN.get_or_init(|| plan_with_csv("default", &[]))
}

/// The 1-based index in a name `prefix<N>`, if it has that form.
fn index_of(name: &str, prefix: &str) -> Option<usize> {
    let digits = name.strip_prefix(prefix)?;
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) || digits.starts_with('0') {
        return None;
    }
    digits.parse().ok()
}

#[test]
fn default_plan_prints_every_summary_field() {
    let (s, _) = default_plan();
    let obj = s.as_object().expect("a JSON object");
    for key in [
        "duration_s",
        "ticks",
        "rate_hz",
        "max_tip_error_mm",
        "max_tip_error_t_s",
        "min_clearance",
        "joint_range_deg",
        "cable_range_mm",
        "max_joint_speed_deg_s",
        "planning_cost",
    ] {
        assert!(obj.contains_key(key), "missing {key} in {s}");
    }
    for key in ["value_mm", "t_s", "segment", "link", "surface", "point_mm"] {
        assert!(
            s["min_clearance"].get(key).is_some(),
            "missing min_clearance.{key}"
        );
    }
    assert!(s["min_clearance"]["segment"].is_string());
    assert!(s["min_clearance"]["surface"].is_string());
    assert!(s["min_clearance"]["link"].is_u64());
    let point = s["min_clearance"]["point_mm"].as_array().expect("an array");
    assert_eq!(point.len(), 3);
    point.iter().for_each(|v| assert!(num(v).is_finite()));
    for range in ["joint_range_deg", "cable_range_mm"] {
        for end in ["min", "max"] {
            for key in ["value", "name", "t_s"] {
                assert!(
                    s[range][end].get(key).is_some(),
                    "missing {range}.{end}.{key}"
                );
            }
        }
    }
    for key in ["median_us", "p99_us", "max_us"] {
        assert!(
            s["planning_cost"].get(key).is_some(),
            "missing planning_cost.{key}"
        );
    }
    let c = &s["planning_cost"];
    let (median, p99, max) = (num(&c["median_us"]), num(&c["p99_us"]), num(&c["max_us"]));
    assert!(
        0.0 <= median && median <= p99 && p99 <= max,
        "planning cost {c}"
    );
    let speed = num(&s["max_joint_speed_deg_s"]);
    assert!(speed.is_finite() && speed > 0.0, "max joint speed {speed}");
}

#[test]
fn default_plan_lasts_80_s_at_1_khz() {
    let (s, csv) = default_plan();
    let duration: f64 = SEGMENTS_S.iter().sum();
    assert_eq!(num(&s["duration_s"]), duration);
    assert_eq!(num(&s["rate_hz"]), 1000.0);
    let ticks = (duration * 1000.0) as u64 + 1;
    assert_eq!(ticks, 80001);
    assert_eq!(s["ticks"].as_u64(), Some(ticks));
    assert_eq!(csv.rows.len() as u64, ticks, "CSV data rows");
}

#[test]
fn default_csv_has_the_documented_columns_and_times() {
    let (_, csv) = default_plan();
    assert_eq!(csv.header, expected_header());
    for (i, row) in csv.rows.iter().enumerate() {
        assert_eq!(
            row.len(),
            1 + JOINTS + 3,
            "row {} has {} fields",
            i + 1,
            row.len()
        );
    }
    let t: Vec<f64> = csv.rows.iter().map(|r| Csv::t(r)).collect();
    assert_eq!(t[0], 0.0);
    assert!((t[1] - 0.001).abs() < 1e-9, "second t_s {}", t[1]);
    assert!(
        (t[t.len() - 1] - 80.0).abs() < 1e-9,
        "last t_s {}",
        t[t.len() - 1]
    );
    for (k, tk) in t.iter().enumerate() {
        assert!(
            (tk - k as f64 / 1000.0).abs() < 1e-9,
            "row {}: t_s {tk}",
            k + 1
        );
    }
}

#[test]
fn default_plan_starts_straight() {
    let (_, csv) = default_plan();
    let first = &csv.rows[0];
    assert!(
        Csv::q(first).iter().all(|&q| q == 0.0),
        "first q {:?}",
        Csv::q(first)
    );
    let tip = Csv::tip(first);
    let want = [ARM_LENGTH_MM, 0.0, 0.0];
    for k in 0..3 {
        assert!((tip[k] - want[k]).abs() < 1e-9, "first tip {tip:?}");
    }
}

#[test]
fn default_plan_keeps_within_the_limits() {
    let (s, csv) = default_plan();
    let limit = MAX_ANGLE_DEG.to_radians();
    for row in &csv.rows {
        for (j, &q) in Csv::q(row).iter().enumerate() {
            assert!(
                q.is_finite() && q.abs() <= limit + 1e-12,
                "q{} = {q} rad at t = {}",
                j + 1,
                Csv::t(row)
            );
        }
    }
    let clearance = num(&s["min_clearance"]["value_mm"]);
    assert!(
        clearance >= MIN_CLEARANCE_MM,
        "min clearance {clearance} mm"
    );
    let tip_error = num(&s["max_tip_error_mm"]);
    assert!(
        (0.0..=MAX_TIP_ERROR_MM).contains(&tip_error),
        "max tip error {tip_error} mm"
    );
    let duration: f64 = SEGMENTS_S.iter().sum();
    for t in [&s["max_tip_error_t_s"], &s["min_clearance"]["t_s"]] {
        assert!((0.0..=duration).contains(&num(t)), "time {t}");
    }
    for end in ["min", "max"] {
        let deg = num(&s["joint_range_deg"][end]["value"]);
        assert!(deg.abs() <= MAX_ANGLE_DEG, "joint {end} {deg}°");
        let mm = num(&s["cable_range_mm"][end]["value"]);
        assert!(mm.abs() <= CABLE_STROKE_MM, "cable {end} {mm} mm");
    }
}

#[test]
fn range_names_are_joints_and_cables() {
    let (s, _) = default_plan();
    for end in ["min", "max"] {
        let name = s["joint_range_deg"][end]["name"].as_str().unwrap();
        let i = index_of(name, "Theta").unwrap_or_else(|| panic!("joint name {name:?}"));
        assert!((1..=JOINTS).contains(&i), "joint name {name:?}");
        let name = s["cable_range_mm"][end]["name"].as_str().unwrap();
        let i = index_of(name, "DeltaL").unwrap_or_else(|| panic!("cable name {name:?}"));
        assert!((1..=CABLES).contains(&i), "cable name {name:?}");
    }
    assert!(
        num(&s["joint_range_deg"]["min"]["value"]) <= num(&s["joint_range_deg"]["max"]["value"])
    );
    assert!(num(&s["cable_range_mm"]["min"]["value"]) <= num(&s["cable_range_mm"]["max"]["value"]));
}

/// The rows next to an instant `t_s` of the plan: the tick itself, or the two ticks either side
/// of a half-tick instant (the planner checks those too).
fn rows_at(csv: &Csv, t_s: f64, rate: f64) -> Vec<&Vec<f64>> {
    let k = t_s * rate;
    let (lo, hi) = (k.floor(), k.ceil());
    let half = (k - lo - 0.5).abs() < 1e-6;
    let whole = (k - k.round()).abs() < 1e-6;
    assert!(whole || half, "t_s {t_s} is neither a tick nor a half tick");
    let ks: Vec<usize> = if whole {
        vec![k.round() as usize]
    } else {
        vec![lo as usize, hi as usize]
    };
    ks.into_iter()
        .map(|k| csv.rows.get(k).unwrap_or_else(|| panic!("no row {k}")))
        .collect()
}

#[test]
fn joint_range_is_the_csvs_own() {
    let (s, csv) = default_plan();
    let r = &s["joint_range_deg"];
    let (min, max) = (num(&r["min"]["value"]), num(&r["max"]["value"]));
    let degs =
        |row: &Vec<f64>| -> Vec<f64> { Csv::q(row).iter().map(|q| q.to_degrees()).collect() };
    let all: Vec<f64> = csv.rows.iter().flat_map(degs).collect();
    let csv_min = all.iter().copied().fold(f64::INFINITY, f64::min);
    let csv_max = all.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    // The planner also checks the half-tick instants, but those interpolate two ticks linearly,
    // so nothing there lies outside the ticks' own extremes.
    assert!(
        csv_min >= min - 1e-9 && csv_max <= max + 1e-9,
        "CSV range [{csv_min}, {csv_max}]° outside the summary's [{min}, {max}]°"
    );
    assert!(
        (csv_min - min).abs() < 1e-9,
        "CSV min {csv_min}° vs summary {min}°"
    );
    assert!(
        (csv_max - max).abs() < 1e-9,
        "CSV max {csv_max}° vs summary {max}°"
    );
    // The named joint reaches the extreme at the reported time.
    for (end, value) in [("min", min), ("max", max)] {
        let e = &r[end];
        let j = index_of(e["name"].as_str().unwrap(), "Theta").unwrap() - 1;
        let t = num(&e["t_s"]);
        let near = rows_at(csv, t, 1000.0)
            .iter()
            .map(|row| (Csv::q(row)[j].to_degrees() - value).abs())
            .fold(f64::INFINITY, f64::min);
        assert!(
            near < 1e-3,
            "{end}: {} at t = {t} s is {near}° from {value}°",
            e["name"]
        );
    }
}

#[test]
fn cable_range_is_reached_by_the_named_cable_at_its_time() {
    let (s, csv) = default_plan();
    for end in ["min", "max"] {
        let e = &s["cable_range_mm"][end];
        let c = index_of(e["name"].as_str().unwrap(), "DeltaL").unwrap() - 1;
        let value = num(&e["value"]);
        let t = num(&e["t_s"]);
        let rows = rows_at(csv, t, 1000.0);
        // The joint angles then: the tick, or the mean of the two ticks around a half tick.
        let q: Vec<f64> = (0..JOINTS)
            .map(|j| rows.iter().map(|r| Csv::q(r)[j]).sum::<f64>() / rows.len() as f64)
            .map(f64::to_degrees)
            .collect();
        let kin = json(&cablearm(&["kin", "--angles-deg", &list(&q)]));
        let cables: Vec<f64> = kin["cables_mm"]
            .as_array()
            .unwrap()
            .iter()
            .map(num)
            .collect();
        assert!(
            (cables[c] - value).abs() < 1e-6,
            "{end}: {} at t = {t} s is {} mm, summary says {value} mm",
            e["name"],
            cables[c]
        );
        let beyond = cables.iter().any(|&x| {
            if end == "min" {
                x < value - 1e-6
            } else {
                x > value + 1e-6
            }
        });
        assert!(
            !beyond,
            "{end}: a cable beyond {value} mm at t = {t} s: {cables:?}"
        );
    }
}

#[test]
fn default_circle_is_30_mm_around_the_axis() {
    let (_, csv) = default_plan();
    check_circle(csv, DEFAULT_CIRCLE_RADIUS_MM);
}

/// During the circle segment the tip stays `radius` ± the tip error limit from the tank axis, in
/// the plane `circle_standoff_mm` before the far wall.
fn check_circle(csv: &Csv, radius: f64) {
    let (start, end) = circle_window();
    let x = FAR_WALL_X_MM - CIRCLE_STANDOFF_MM;
    let mut seen = 0;
    for row in csv
        .rows
        .iter()
        .filter(|r| (start..=end).contains(&Csv::t(r)))
    {
        let tip = Csv::tip(row);
        let r = (tip[1] - AXIS_Y_MM).hypot(tip[2] - AXIS_Z_MM);
        assert!(
            (r - radius).abs() <= MAX_TIP_ERROR_MM,
            "t = {}: tip {tip:?} is {r} mm from the axis, not {radius}",
            Csv::t(row)
        );
        assert!(
            (tip[0] - x).abs() <= MAX_TIP_ERROR_MM,
            "t = {}: tip {tip:?} is not at x = {x}",
            Csv::t(row)
        );
        seen += 1;
    }
    assert!(seen > 1000, "only {seen} rows in the circle window");
}

#[test]
fn rate_500_halves_the_ticks() {
    let s = json(&cablearm(&["plan", "--rate", "500"]));
    let duration: f64 = SEGMENTS_S.iter().sum();
    assert_eq!(num(&s["rate_hz"]), 500.0);
    assert_eq!(s["ticks"].as_u64(), Some((duration * 500.0) as u64 + 1));
    assert_eq!(s["ticks"].as_u64(), Some(40001));
    assert_eq!(num(&s["duration_s"]), duration);
}

#[test]
fn scenario_file_changes_the_circle() {
    let dir = temp_dir("circle");
    let file = dir.join("circle20.toml");
    std::fs::write(&file, "[mission]\ncircle_radius_mm = 20\n").unwrap();
    let (s, csv) = plan_with_csv("circle-run", &["--scenario", file.to_str().unwrap()]);
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(num(&s["duration_s"]), SEGMENTS_S.iter().sum::<f64>());
    assert_eq!(csv.header, expected_header());
    check_circle(&csv, 20.0);
}

#[test]
fn bad_scenario_files_are_refused() {
    let dir = temp_dir("bad");
    for (name, text, needles) in [
        ("unknown.toml", "[mission]\nfoo = 1\n", &["foo"][..]),
        (
            "negative.toml",
            "[mission]\ninsert_s = -1\n",
            &["insert_s"][..],
        ),
        (
            "robot.toml",
            "[robot]\nhole_radius_mm = -3\n",
            &["hole_radius_mm"][..],
        ),
        (
            "reach.toml",
            "[[mission.segments]]\nkind = \"line\"\nto_mm = [1500, 1500, 751]\nduration_s = 10\n",
            &["segment 1", "reach"][..],
        ),
    ] {
        let file = dir.join(name);
        std::fs::write(&file, text).unwrap();
        refused(&["plan", "--scenario", file.to_str().unwrap()], needles);
    }
    refused(
        &[
            "plan",
            "--scenario",
            dir.join("missing.toml").to_str().unwrap(),
        ],
        &["cannot read --scenario"],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_rates_are_refused() {
    for rate in ["0", "NaN", "inf"] {
        refused(&["plan", "--rate", rate], &["--rate", rate]);
    }
    refused(&["plan", "--rate=-5"], &["--rate", "-5"]);
    refused(&["plan", "--rate", "fast"], &["--rate", "fast"]);
}

/// `--rate -5` as two words: the refusal must still say which option is wrong.
#[test]
fn negative_rate_as_its_own_word_is_refused_naming_rate() {
    refused(&["plan", "--rate", "-5"], &["--rate", "-5"]);
}

#[test]
fn svg_draws_the_three_views_with_the_tank() {
    let dir = temp_dir("svg");
    let file = dir.join("mission.svg");
    let out = cablearm(&["plan", "--rate", "100", "--svg", file.to_str().unwrap()]);
    json(&out);
    let svg = std::fs::read_to_string(&file).expect("the SVG was written");
    assert!(
        svg.starts_with("<svg") || svg.contains("<svg "),
        "not an SVG"
    );
    for title in ["top view", "side view", "end view", "near wall", "tip path"] {
        assert!(svg.contains(title), "the SVG has no {title:?}");
    }
    // A path of polylines, not an empty frame.
    assert!(svg.matches("<polyline").count() >= 10);
    std::fs::remove_dir_all(&dir).unwrap();
}
