//! Execution in real time, judged from the recordings as a user would: how closely the measured
//! arm follows the plan, and how fast a protective stop comes.
//!
//! `cargo bench --bench tracking [-- nominal plant stop]` (all three by default) prints Markdown
//! for BENCHMARKS.md. Every run is a real-time `cablearm launch` of the default mission at
//! 1 kHz with its recording; the load average is printed before each.
//!
//! - `nominal`: `CABLEARM_BENCH_ROUNDS` (default 3) runs on the defaults. Per run: the measured
//!   tip (reconstructed from the cables) against the plan at the same mission time, largest,
//!   RMS and p99, beside the encoder floor (`cablearm plan`: the plan's cables read on the
//!   1 µm grid and solved back); the least measured body clearance beside the plan's; states
//!   with a drive fault; how often and how long the drives ran with no fresh command.
//! - `plant`: as `nominal`, on drives unlike their data sheet (lag × 1.5, 2 % gain error on every
//!   axis, 1 µm encoder noise), beside the floor that grid and that noise leave.
//! - `stop`: injected faults (a cable stuck in the insertion, one slipped, one stuck beside the
//!   far wall) and a clearance limit the measured body crosses: when the limit was crossed, when
//!   the supervisor stopped the arm, when the drives braked and were at rest, in mission time.

mod common;
use common::{load_average, machine};

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use bus::{
    drive_mode, fault, CableState, JointEstimate, JointTarget, ProcessState, Sample, Status,
};

const CABLEARM: &str = env!("CARGO_BIN_EXE_cablearm");

fn rounds() -> usize {
    common::rounds("CABLEARM_BENCH_ROUNDS", 3)
}

fn temp_dir(tag: &str) -> PathBuf {
    common::scratch_dir("bench", tag)
}

/// What a recording says.
struct Run {
    exit: Option<i32>,
    targets: BTreeMap<u64, JointTarget>,
    states: Vec<CableState>,
    estimates: Vec<JointEstimate>,
    statuses: Vec<Status>,
    last_line: String,
}

/// A real-time launch of the default mission with `scenario` (TOML) added.
fn launch(tag: &str, scenario: &str) -> Run {
    let dir = temp_dir(tag);
    let file = dir.join("scenario.toml");
    std::fs::write(&file, scenario).expect("scenario");
    let record = dir.join("run.mcap");
    let out = Command::new(CABLEARM)
        .args(["launch", "--scenario"])
        .arg(&file)
        .arg("--record")
        .arg(&record)
        .output()
        .expect("launch");
    let run = read(&record, &out);
    let _ = std::fs::remove_dir_all(&dir);
    run
}

fn read(record: &Path, out: &std::process::Output) -> Run {
    let bytes = std::fs::read(record).expect("recording");
    let mut run = Run {
        exit: out.status.code(),
        targets: BTreeMap::new(),
        states: Vec::new(),
        estimates: Vec::new(),
        statuses: Vec::new(),
        last_line: String::from_utf8_lossy(&out.stderr)
            .trim_end()
            .lines()
            .last()
            .unwrap_or_default()
            .to_string(),
    };
    for m in mcap::MessageStream::new(&bytes).expect("mcap") {
        let m = m.expect("message");
        let d = &m.data[..];
        match m.channel.topic.as_str() {
            t if t == JointTarget::STREAM.topic() => {
                let s: JointTarget = bus::decode(d).expect("target");
                run.targets.insert(s.stamp_ns, s);
            }
            t if t == CableState::STREAM.topic() => run.states.push(bus::decode(d).expect("state")),
            t if t == JointEstimate::STREAM.topic() => {
                run.estimates.push(bus::decode(d).expect("estimate"))
            }
            t if t == Status::STREAM.topic() => run.statuses.push(bus::decode(d).expect("status")),
            _ => {}
        }
    }
    run
}

/// Largest, RMS and p99 of `v` (mm from m).
fn spread(v: &mut [f64]) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    let n = v.len().max(1);
    let rms = (v.iter().map(|x| x * x).sum::<f64>() / n as f64).sqrt();
    let p99 = v[((0.99 * n as f64).ceil() as usize).clamp(1, n) - 1];
    (v[n - 1] * 1e3, rms * 1e3, p99 * 1e3)
}

impl Run {
    /// The tip's distance to the plan at the same mission time, every estimate (m).
    fn tracking(&self) -> Vec<f64> {
        self.estimates
            .iter()
            .filter_map(|e| {
                let t = self.targets.get(&e.stamp_ns)?;
                Some(
                    (0..3)
                        .map(|i| (e.tip[i] - t.tip_target[i]).powi(2))
                        .sum::<f64>()
                        .sqrt(),
                )
            })
            .collect()
    }

    fn least_clearance(&self) -> f64 {
        self.estimates
            .iter()
            .map(|e| e.clearance)
            .fold(f64::INFINITY, f64::min)
    }

    fn stop(&self) -> Option<&Status> {
        self.statuses
            .iter()
            .find(|s| s.state == ProcessState::ProtectiveStop.code() && s.fault != fault::ARM_HELD)
    }
}

/// What `cablearm plan` says of a scenario: its least clearance (mm) and the encoder floor
/// (largest, RMS, mm).
fn plan_figures() -> (f64, f64, f64) {
    let out = Command::new(CABLEARM).arg("plan").output().expect("plan");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("plan json");
    (
        v["min_clearance"]["value_mm"].as_f64().expect("clearance"),
        v["encoder_floor"]["max_mm"].as_f64().expect("floor"),
        v["encoder_floor"]["rms_mm"].as_f64().expect("floor"),
    )
}

/// The floor of the plant case: the plan's cables with seeded Gaussian noise of `noise` (m),
/// read on the grid and solved back, against the plan's tip (largest, RMS, mm).
fn noise_floor(noise: f64, grid: f64) -> (f64, f64) {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    let sc = scenario::Scenario::default();
    let plan = planner::plan::plan(&sc, 1000.0).expect("plan");
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
    let n = Normal::new(0.0, noise).expect("noise");
    let opts = kinematics::cables::DecoupleOptions {
        limit_margin: 1e-3,
        tolerance: 1e-4,
        ..Default::default()
    };
    let mut start = kinematics::Angles::zeros();
    let mut errs = Vec::new();
    for t in &plan.ticks {
        let read = kinematics::cables::joints_to_cables(&sc.robot, &t.q)
            .map(|v| ((v + n.sample(&mut rng)) / grid).round() * grid);
        let Ok(s) = kinematics::cables::cables_to_joints_from(&sc.robot, &read, &start, &opts)
        else {
            continue;
        };
        start = s.q;
        errs.push((kinematics::fk::tip(&sc.robot, &s.q).origin - t.tip).norm());
    }
    let (max, rms, _) = spread(&mut errs);
    (max, rms)
}

fn tracking_table(title: &str, scenario: &str, floor: (f64, f64), plan_clearance: f64) {
    println!("\n## {title}\n");
    println!(
        "| run | load avg | exit | tip max mm | × floor | tip RMS mm | × floor | tip p99 mm | \
         least clearance mm (plan {plan_clearance:.3}) | states with a drive fault | \
         mission ticks the drives had no fresh command | longest run without one |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for k in 1..=rounds() {
        let load = load_average();
        let run = launch(&format!("track-{k}"), scenario);
        let (max, rms, p99) = spread(&mut run.tracking());
        let faults = run.states.iter().filter(|s| s.faults != 0).count();
        // During the mission: from its first tick after the start to its last.
        let last = run.targets.keys().next_back().copied().unwrap_or(0);
        let during: Vec<&CableState> = run
            .states
            .iter()
            .filter(|s| s.stamp_ns > 0 && s.stamp_ns <= last)
            .collect();
        let silent = during.iter().filter(|s| s.silent_steps > 0).count();
        let longest = during.iter().map(|s| s.silent_steps).max().unwrap_or(0);
        println!(
            "| {k} | {load} | {} | {max:.4} | {:.2} | {rms:.4} | {:.2} | {p99:.4} | {:.3} | {faults} | {silent} of {} | {longest} ms |",
            run.exit.map_or("signal".into(), |c| c.to_string()),
            max / floor.0,
            rms / floor.1,
            run.least_clearance() * 1e3,
            during.len(),
        );
        if run.exit != Some(0) {
            println!("\n> {}\n", run.last_line);
        }
    }
}

fn stops() {
    println!("\n## Protective stops in real time (mission time, ms after the fault)\n");
    println!(
        "| case | load avg | exit | limit crossed ms | stop ms | stop − crossing ms | drives braking ms | \
         at rest ms | least clearance mm | reason |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let cases: [(&str, &str, f64); 4] = [
        (
            "DeltaL14 stuck in the insertion",
            "[[plant.faults]]\nkind = \"stick\"\ncable = 14\nat_s = 25\n",
            25.0,
        ),
        (
            "DeltaL14 slips 0.5 mm",
            "[[plant.faults]]\nkind = \"slip\"\ncable = 14\nat_s = 27\nslip_mm = 0.5\n",
            27.0,
        ),
        (
            "DeltaL29 stuck beside the far wall",
            "[[plant.faults]]\nkind = \"stick\"\ncable = 29\nat_s = 50\n",
            50.0,
        ),
        (
            "clearance limit 9.995 mm (the plan keeps 10.000)",
            "[limits]\nmin_clearance_mm = 9.995\n",
            0.0,
        ),
    ];
    for (name, scenario, at) in cases {
        let load = load_average();
        let run = launch("stop", scenario);
        let ms = |ns: u64| ns as f64 * 1e-6 - at * 1e3;
        let limit_cable = 0.05e-3;
        let crossed = run
            .estimates
            .iter()
            .find(|e| e.cable_error > limit_cable || (at == 0.0 && e.clearance < 9.995e-3))
            .map(|e| e.stamp_ns);
        let stop = run.stop();
        let braking = run
            .states
            .iter()
            .find(|s| s.mode != drive_mode::TRACKING)
            .map(|s| s.stamp_ns);
        let rest = run
            .states
            .iter()
            .find(|s| s.mode == drive_mode::HELD)
            .map(|s| s.stamp_ns);
        let cell = |v: Option<u64>| v.map_or("–".into(), |ns| format!("{:.0}", ms(ns)));
        let gap = match (crossed, stop) {
            (Some(c), Some(s)) => format!("{:.0}", (s.stamp_ns as f64 - c as f64) * 1e-6),
            _ => "–".into(),
        };
        println!(
            "| {name} | {load} | {} | {} | {} | {gap} | {} | {} | {:.3} | {} |",
            run.exit.map_or("signal".into(), |c| c.to_string()),
            cell(crossed),
            cell(stop.map(|s| s.stamp_ns)),
            cell(braking),
            cell(rest),
            run.least_clearance() * 1e3,
            stop.map_or("none".into(), |s| fault::describe(
                s.fault, s.detail, s.value
            )),
        );
    }
}

fn main() {
    let asked: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let wants = |what: &str| asked.is_empty() || asked.iter().any(|a| a == what);
    println!("# Tracking benchmark, {}", machine());
    let (plan_clearance, floor_max, floor_rms) = plan_figures();
    println!(
        "\nThe plan: least clearance {plan_clearance:.3} mm. The encoder floor on its poses (1 µm grid): \
         largest {floor_max:.4} mm, RMS {floor_rms:.4} mm."
    );
    if wants("nominal") {
        tracking_table(
            "The default mission in real time",
            "",
            (floor_max, floor_rms),
            plan_clearance,
        );
    }
    if wants("plant") {
        let (max, rms) = noise_floor(1e-6, 1e-6);
        println!(
            "\nThe floor of 1 µm of Gaussian noise on the 1 µm grid, on the plan's poses: largest {max:.4} mm, RMS {rms:.4} mm."
        );
        tracking_table(
            "Drives unlike their data sheet: lag × 1.5, 2 % gain error, 1 µm noise",
            "[plant]\ntau_ms = 15\ngain_error_pct = 2\nnoise_um = 1\nseed = 11\n",
            (max, rms),
            plan_clearance,
        );
    }
    if wants("stop") {
        stops();
    }
}
