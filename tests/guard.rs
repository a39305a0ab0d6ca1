//! Bad joint targets injected on the bus (non-finite, beyond the limits or the stroke, a jump
//! the drives cannot follow) never reach `/arm/cable_command`: the real decoupler process stops
//! the arm instead. Its commands from then on are holds naming the fault, the stop goes on
//! `/arm/status`, later targets are dropped, and once the drives are at rest it says the arm is
//! held.

mod common;

use bus::{
    command_mode, fault, Bus, CableCommand, CableState, JointTarget, Listens, Process,
    ProcessState, Status, Stream,
};
use launcher::{ChildSpec, Supervisor};
use std::time::Duration;

fn child(name: &str, run: &str) -> ChildSpec {
    ChildSpec {
        name: name.into(),
        program: env!("CARGO_BIN_EXE_cablearm").into(),
        args: vec![name.into(), "--run".into(), run.into(), "--lockstep".into()],
        quiet: true,
    }
}

/// Sends a still target, a small one, `bad`, and a good one after it to a lockstep decoupler
/// and its drives; returns the commands and the decoupler's statuses that came back.
fn feed(tag: &str, bad: [f64; 20]) -> (Vec<CableCommand>, Vec<Status>, [f64; 20]) {
    let run = format!("guard-{}-{tag}", std::process::id());
    let mut sup =
        Supervisor::start(&[child("driver-sim", &run), child("decoupler", &run)]).unwrap();
    let bus = Bus::open(&run, "test-planner").unwrap();
    let mut targets = bus.publisher::<JointTarget>(Stream::JointTarget).unwrap();
    let commands = bus
        .subscriber_with_buffer::<CableCommand>(Stream::CableCommand, bus::MAX_BUFFER)
        .unwrap();
    let statuses = bus
        .subscriber_with_buffer::<Status>(Stream::Status, bus::MAX_BUFFER)
        .unwrap();
    common::until_read(&targets, &mut sup, "decoupler");
    // In lockstep the decoupler waits for the drives to answer each command: the drives must
    // read the commands (the test's own reader makes two) and the decoupler the states before
    // the first one goes out, or its answer is lost.
    let commands_probe = bus.publisher::<CableCommand>(Stream::CableCommand).unwrap();
    let states_probe = bus.publisher::<CableState>(Stream::CableState).unwrap();
    let ready = || commands_probe.subscribers() >= 2 && states_probe.subscribers() >= 1;
    for _ in 0..3000 {
        if ready() {
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    assert!(ready(), "the drives and the decoupler never all subscribed");
    // Steps small enough for the drives to take from one tick to the next (0.03 µm of cable)
    // without reaching their acceleration limit, which would stop the arm too.
    let mut small = [0.0; 20];
    small[0] = 1e-6;
    let mut later = small;
    later[1] = 1e-6;
    let robot = kinematics::RobotParams::default();
    for (k, q) in [[0.0; 20], small, bad, later].iter().enumerate() {
        // The tip each pose puts the arm at (the bad ones' tip does not matter).
        let pose =
            kinematics::Angles::from_column_slice(q).map(|v| if v.is_finite() { v } else { 0.0 });
        let tip = kinematics::fk::tip(&robot, &pose).origin;
        targets
            .publish(|t| {
                t.stamp_ns = k as u64 * 1_000_000;
                t.q = *q;
                t.tip_target = [tip.x, tip.y, tip.z];
            })
            .unwrap();
    }
    let (mut got, mut reports) = (Vec::new(), Vec::new());
    for _ in 0..500 {
        while let Some(c) = commands.try_recv() {
            got.push(c);
        }
        while let Some(s) = statuses.try_recv() {
            if s.process == Process::Decoupler.code() {
                reports.push(s);
            }
        }
        if reports.iter().any(|s| s.fault == fault::ARM_HELD) {
            // The commands sent between the read above and that status are in the buffer by
            // now: a publish delivers before it returns, and the decoupler sent them first.
            while let Some(c) = commands.try_recv() {
                got.push(c);
            }
            break;
        }
        let subs: [&dyn Listens; 2] = [&commands, &statuses];
        bus::wait_any(&subs, Duration::from_millis(20)).unwrap();
    }
    sup.shutdown(&["decoupler", "driver-sim"], Duration::from_secs(5));
    (got, reports, small)
}

#[test]
fn bad_targets_never_reach_the_drives_and_stop_the_arm() {
    let robot = kinematics::RobotParams::default();
    let mut small = [0.0; 20];
    small[0] = 1e-6;
    let mut nan = small;
    nan[6] = f64::NAN;
    let mut far = small;
    far[3] = 50f64.to_radians();
    let mut jump = small;
    jump[0] += 5f64.to_radians();
    // Within the joint limits, but joints 1 to 3 bent so far one way that joint 3's cables,
    // which pass all three, go beyond the 60 mm stroke.
    let mut stroke = [0.0; 20];
    for j in [0, 2, 4] {
        stroke[j] = 44f64.to_radians();
    }
    let cases = [
        ("nan", nan, fault::TARGET_NON_FINITE),
        ("far", far, fault::TARGET_BEYOND_LIMIT),
        ("jump", jump, fault::TARGET_TOO_FAST),
        ("stroke", stroke, fault::TARGET_BEYOND_STROKE),
    ];
    for (tag, bad, code) in cases {
        let (got, reports, small) = feed(tag, bad);
        let eq13 = |q: &[f64; 20]| {
            kinematics::cables::joints_to_cables(&robot, &kinematics::Angles::from_column_slice(q))
        };
        // The two good targets went out as Eq. 13 (the drives had not moved, so the feedback
        // added next to nothing: the straight arm's cables are zero to 1e-10 m).
        assert!(got.len() > 2, "{tag}: {} commands", got.len());
        assert_eq!(got[0].mode, command_mode::TRACK);
        assert_eq!(got[1].mode, command_mode::TRACK);
        assert_eq!(got[1].target_seq, 1);
        let off = (bus_dl(&got[1]) - eq13(&small)).abs().max();
        assert!(off < 1e-12, "{tag}: {off} m off Eq. 13");
        // Every command after them is a hold naming the fault; none carries the bad target or
        // the one after it.
        for c in &got[2..] {
            assert_eq!((c.mode, c.fault), (command_mode::HOLD, code), "{tag}");
            assert!(c.dl.iter().all(|v| v.is_finite()), "{tag}");
            assert!((bus_dl(c) - eq13(&later_of(&small))).abs().max() > 1e-9);
        }
        // On /arm/status: the stop, with the target's stamp, then the arm held.
        let stop = reports
            .iter()
            .find(|s| s.state == ProcessState::ProtectiveStop.code())
            .unwrap_or_else(|| panic!("{tag}: no protective stop reported"));
        assert_eq!((stop.fault, stop.stamp_ns), (code, 2_000_000), "{tag}");
        assert!(
            reports.iter().any(|s| s.fault == fault::ARM_HELD),
            "{tag}: the arm was not reported held"
        );
    }
}

/// The good target sent after the bad one.
fn later_of(small: &[f64; 20]) -> [f64; 20] {
    let mut later = *small;
    later[1] = 1e-6;
    later
}

fn bus_dl(c: &CableCommand) -> kinematics::CableChanges {
    kinematics::CableChanges::from_column_slice(&c.dl)
}
