//! Execution that follows the plan, judged from the recordings of real lockstep launches: the
//! nominal mission with no drive reaching a limit and the measured tip on the plan; drives
//! unlike their data sheet still followed, through the feedback; and every injected drive fault
//! ending in a protective stop, named, soon after the fault, with the arm braked to rest and the
//! measured body never closer to the tank than allowed.

mod common;

use bus::{
    drive_mode, fault, CableCommand, CableState, JointEstimate, JointTarget, ProcessState, Sample,
    Status,
};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Output;

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cablearm-control-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A recorded run, decoded.
struct Run {
    out: Output,
    targets: Vec<JointTarget>,
    commands: Vec<CableCommand>,
    states: Vec<CableState>,
    estimates: Vec<JointEstimate>,
    statuses: Vec<Status>,
    /// The file's summary section was there: the recorder closed it.
    closed: bool,
}

/// A lockstep launch of the default mission with `scenario` (TOML) added, recorded in `dir`.
fn launch(dir: &Path, scenario: &str) -> Run {
    let tag = dir.file_name().unwrap().to_string_lossy().into_owned();
    let (record, out) = common::record_lockstep(dir, &tag, scenario);
    let bytes = std::fs::read(&record).expect("the recording exists");
    let closed = mcap::Summary::read(&bytes).is_ok_and(|s| s.is_some());
    let mut by_topic: BTreeMap<String, Vec<Vec<u8>>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        by_topic
            .entry(m.channel.topic.clone())
            .or_default()
            .push(m.data.to_vec());
    }
    fn all<T: Sample>(by: &BTreeMap<String, Vec<Vec<u8>>>) -> Vec<T> {
        by.get(T::STREAM.topic())
            .map(|v| v.iter().map(|d| bus::decode::<T>(d).unwrap()).collect())
            .unwrap_or_default()
    }
    Run {
        out,
        targets: all(&by_topic),
        commands: all(&by_topic),
        states: all(&by_topic),
        estimates: all(&by_topic),
        statuses: all(&by_topic),
        closed,
    }
}

impl Run {
    fn stderr(&self) -> String {
        String::from_utf8_lossy(&self.out.stderr).into_owned()
    }

    /// The tip's distance to the plan at the same mission time, for every estimate whose
    /// target is recorded (m), with the stamp.
    fn tracking(&self) -> Vec<(u64, f64)> {
        let plan: BTreeMap<u64, [f64; 3]> = self
            .targets
            .iter()
            .map(|t| (t.stamp_ns, t.tip_target))
            .collect();
        self.estimates
            .iter()
            .filter_map(|e| {
                let p = plan.get(&e.stamp_ns)?;
                let d = (0..3).map(|i| (e.tip[i] - p[i]).powi(2)).sum::<f64>();
                Some((e.stamp_ns, d.sqrt()))
            })
            .collect()
    }

    fn least_clearance(&self) -> f64 {
        self.estimates
            .iter()
            .map(|e| e.clearance)
            .fold(f64::INFINITY, f64::min)
    }

    /// The supervisor's stop: its status.
    fn stop(&self) -> Option<&Status> {
        self.statuses
            .iter()
            .find(|s| s.state == ProcessState::ProtectiveStop.code() && s.fault != fault::ARM_HELD)
    }
}

fn max(v: impl Iterator<Item = f64>) -> f64 {
    v.fold(0.0, f64::max)
}

fn rms(v: &[(u64, f64)]) -> f64 {
    (v.iter().map(|(_, e)| e * e).sum::<f64>() / v.len() as f64).sqrt()
}

#[test]
fn the_nominal_mission_reaches_no_drive_limit_and_follows_the_plan() {
    let dir = temp_dir("nominal");
    let run = launch(&dir, "");
    assert!(run.out.status.success(), "{}", run.stderr());
    assert!(run.closed, "the recording was not closed");
    assert_eq!(run.targets.len(), 80_001);
    assert!(run.stop().is_none(), "a protective stop: {:?}", run.stop());
    // Zero drive-limit faults, in every state the drives sent.
    let faulty = run.states.iter().filter(|s| s.faults != 0).count();
    assert_eq!(faulty, 0, "states with drive faults");
    // The measured tip against the plan at the same mission time: within 0.1 mm at most and
    // 0.02 mm RMS, over every tick of the mission.
    let tracking = run.tracking();
    assert_eq!(tracking.len(), 80_001);
    let worst = max(tracking.iter().map(|(_, e)| *e));
    assert!(worst < 0.1e-3, "largest tip error {} mm", worst * 1e3);
    assert!(rms(&tracking) < 0.02e-3, "RMS {} mm", rms(&tracking) * 1e3);
    // The measured body keeps the plan's clearance (10.000 mm) to within 0.3 mm.
    let least = run.least_clearance();
    assert!(least > 9.7e-3, "least clearance {} mm", least * 1e3);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn drives_unlike_their_data_sheet_are_followed_through_the_feedback() {
    // Lag 1.5 times the data sheet's, every actuator moving 2 % more than commanded, 1 µm of
    // encoder noise.
    let plant = "[plant]\ntau_ms = 15\ngain_error_pct = 2\nnoise_um = 1\nseed = 11\n";
    let dir = temp_dir("plant");
    let run = launch(&dir, plant);
    assert!(run.out.status.success(), "{}", run.stderr());
    assert_eq!(run.states.iter().filter(|s| s.faults != 0).count(), 0);
    let tracking = run.tracking();
    let worst = max(tracking.iter().map(|(_, e)| *e));
    assert!(worst < 0.3e-3, "largest tip error {} mm", worst * 1e3);
    // What the feedback did: up to the gain error's 2 % of the cables' travel.
    let offset = max(run
        .commands
        .iter()
        .flat_map(|c| c.offset.iter().map(|v| v.abs())));
    assert!(offset > 0.5e-3, "largest correction {} mm", offset * 1e3);
    // Without it, the same drives drift off the plan within seconds, and the supervisor stops
    // them.
    let open_dir = temp_dir("plant-open");
    let open = launch(&open_dir, &format!("{plant}[control]\nfeedback = false\n"));
    assert_eq!(open.out.status.code(), Some(3), "{}", open.stderr());
    let stop = open.stop().expect("stopped");
    assert!(stop.stamp_ns < 10_000_000_000, "at {} ns", stop.stamp_ns);
    std::fs::remove_dir_all(&dir).unwrap();
    std::fs::remove_dir_all(&open_dir).unwrap();
}

/// What a faulted run must show: exit code 3 and one last line naming the reason, a stop of
/// `code` about `detail` within `bound` (s) of `at` (s), before the measured clearance crossed
/// the 5 mm limit and with none below it afterwards, the drives braking at once and held, and
/// the recording closed.
fn stops(run: &Run, code: u32, detail: u32, words: &str, at: f64, bound: f64) {
    let stderr = run.stderr();
    assert_eq!(run.out.status.code(), Some(3), "{stderr}");
    let last = stderr.trim_end().lines().last().unwrap_or_default();
    assert!(
        last.starts_with("error: protective stop at ") && last.contains(words),
        "{last}"
    );
    let stop = run.stop().expect("a protective stop on /arm/status");
    assert_eq!((stop.fault, stop.detail), (code, detail), "{last}");
    let t = stop.stamp_ns as f64 * 1e-9;
    assert!(
        t >= at && t <= at + bound,
        "stopped at {t} s for a fault at {at} s (bound {bound} s)"
    );
    assert!(
        run.least_clearance() >= 5e-3,
        "measured clearance {} mm",
        run.least_clearance() * 1e3
    );
    // The drives brake from the next tick on, and come to rest and stay there.
    let braking = run
        .states
        .iter()
        .find(|s| s.mode != drive_mode::TRACKING)
        .expect("the drives braked");
    assert!(
        braking.stamp_ns <= stop.stamp_ns + 2_000_000,
        "braking from {} ns, stop at {} ns",
        braking.stamp_ns,
        stop.stamp_ns
    );
    let last_state = run.states.last().unwrap();
    assert_eq!(last_state.mode, drive_mode::HELD);
    assert!(last_state.rate.iter().all(|r| *r == 0.0));
    assert!(
        run.statuses.iter().any(|s| s.fault == fault::ARM_HELD),
        "the arm was not reported held"
    );
    // No target after the stop was followed.
    assert!(run
        .commands
        .iter()
        .filter(|c| c.stamp_ns > stop.stamp_ns + 1_000_000)
        .all(|c| c.mode == bus::command_mode::HOLD));
    assert!(run.closed, "the recording was not closed");
}

/// The planned rate of cable `cable` (1-based) at mission time `at` (s), m/s.
fn planned_rate(run: &Run, cable: usize, at: f64) -> f64 {
    let stamp = (at * 1e9).round() as u64;
    let c = run
        .commands
        .iter()
        .find(|c| c.stamp_ns == stamp)
        .expect("a command at the fault's time");
    c.rate[cable - 1]
}

#[test]
fn a_cable_that_sticks_during_insertion_stops_the_arm_before_it_can_touch() {
    // DeltaL14 moves at about 0.9 mm/s at 25 s, in the middle of the insertion. Stuck, it falls
    // behind its plan at that speed: the stop comes once it is 0.05 mm behind, within
    // 0.05 mm / its speed, and a tick.
    let dir = temp_dir("stick");
    let run = launch(
        &dir,
        "[[plant.faults]]\nkind = \"stick\"\ncable = 14\nat_s = 25\n",
    );
    let speed = planned_rate(&run, 14, 25.0).abs();
    assert!(speed > 0.5e-3, "{speed} m/s");
    stops(
        &run,
        fault::CABLE_STUCK,
        14,
        "DeltaL14 stuck",
        25.0,
        0.05e-3 / speed + 2e-3,
    );
    // The stop came as soon as a measurement crossed the limit.
    let crossed = run
        .estimates
        .iter()
        .find(|e| e.cable_error > 0.05e-3)
        .expect("the cable error crossed the limit");
    assert_eq!(crossed.stamp_ns, run.stop().unwrap().stamp_ns);
    // The injected fault is in the recording.
    let s = run
        .states
        .iter()
        .find(|s| s.injected != 0)
        .expect("the fault is recorded");
    assert_eq!(
        (s.injected, s.injected_cables, s.stamp_ns),
        (bus::injected::STUCK, 1 << 13, 25_000_000_000)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_cable_that_slips_stops_the_arm_at_the_next_tick() {
    let dir = temp_dir("slip");
    let run = launch(
        &dir,
        "[[plant.faults]]\nkind = \"slip\"\ncable = 14\nat_s = 27\nslip_mm = 0.5\n",
    );
    stops(
        &run,
        fault::CABLE_SLIPPED,
        14,
        "DeltaL14 slipped by 0.500 mm",
        27.0,
        1e-3,
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_axis_that_turns_slow_stops_the_arm() {
    // DeltaL5 moves at about 2.8 mm/s at 30 s. With its lag three times the data sheet's, the
    // drive's feed-forward gives it a third of that speed, and it cannot make up the rest
    // within its acceleration limit: the drive says so at once, naming the axis.
    let dir = temp_dir("slow");
    let run = launch(
        &dir,
        "[[plant.faults]]\nkind = \"slow\"\ncable = 5\nat_s = 30\nfactor = 3\n",
    );
    stops(
        &run,
        fault::DRIVE_FAULT,
        bus::cable_fault::ACCEL_LIMIT,
        "the drives report acceleration limit on DeltaL5",
        30.0,
        1e-3,
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_cable_that_sticks_beside_the_far_wall_stops_the_arm_before_it_can_touch() {
    // At 50 s the tip runs the circle of P, 10 mm from the far wall: the least clearance of the
    // mission. DeltaL29 moves at about 2 mm/s there.
    let dir = temp_dir("stick-circle");
    let run = launch(
        &dir,
        "[[plant.faults]]\nkind = \"stick\"\ncable = 29\nat_s = 50\n",
    );
    let speed = planned_rate(&run, 29, 50.0).abs();
    stops(
        &run,
        fault::CABLE_STUCK,
        29,
        "DeltaL29 stuck",
        50.0,
        0.05e-3 / speed + 2e-3,
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_measured_body_closer_than_the_limit_stops_the_arm() {
    // The plan keeps 10.000 mm from the far wall; the measured body comes within 9.99 mm of it.
    // With the limit at 9.995 mm the plan passes, and the measurement stops the arm at the wall.
    let dir = temp_dir("clearance");
    let run = launch(&dir, "[limits]\nmin_clearance_mm = 9.995\n");
    let stderr = run.stderr();
    assert_eq!(run.out.status.code(), Some(3), "{stderr}");
    let stop = run.stop().expect("stopped");
    assert_eq!(stop.fault, fault::CLEARANCE, "{stderr}");
    assert!(stop.value < 9.995e-3, "{}", stop.value);
    assert!(stderr.contains("mm from the tank"), "{stderr}");
    // It is the estimate of the stop's tick that crossed the limit.
    let first = run
        .estimates
        .iter()
        .find(|e| e.clearance < 9.995e-3)
        .unwrap();
    assert_eq!(first.stamp_ns, stop.stamp_ns);
    std::fs::remove_dir_all(&dir).unwrap();
}
