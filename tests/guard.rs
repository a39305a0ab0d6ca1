//! Bad joint targets injected on the bus (non-finite, beyond the limits, a jump the drives cannot
//! follow) never reach `/arm/cable_command`: the real decoupler process holds the last good
//! command and reports each on `/arm/status`.

mod common;

use bus::{fault, Bus, CableCommand, JointTarget, Listens, Process, Status, Stream};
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

#[test]
fn bad_targets_never_reach_the_drives() {
    let run = format!("guard-{}", std::process::id());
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

    let robot = kinematics::RobotParams::default();
    let mut small = [0.0; 20];
    small[0] = 1e-4;
    let mut nan = small;
    nan[6] = f64::NAN;
    let mut far = small;
    far[3] = 50f64.to_radians();
    let mut jump = small;
    jump[0] += 5f64.to_radians();
    let mut later = small;
    later[1] = 1e-4;
    let sent = [[0.0; 20], small, nan, far, jump, later];
    for (k, q) in sent.iter().enumerate() {
        targets
            .publish(|t| {
                t.stamp_ns = k as u64 * 1_000_000;
                t.q = *q;
            })
            .unwrap();
    }
    let mut got: Vec<CableCommand> = Vec::new();
    let mut faults: Vec<u32> = Vec::new();
    for _ in 0..500 {
        while let Some(c) = commands.try_recv() {
            got.push(c);
        }
        while let Some(s) = statuses.try_recv() {
            if s.process == Process::Decoupler.code() && s.fault != fault::NONE {
                faults.push(s.fault);
            }
        }
        if got.len() >= sent.len() && faults.len() >= 3 {
            break;
        }
        let subs: [&dyn Listens; 2] = [&commands, &statuses];
        bus::wait_any(&subs, Duration::from_millis(20)).unwrap();
    }
    assert_eq!(got.len(), sent.len(), "one command answers each target");
    let eq13 = |q: &[f64; 20]| {
        kinematics::cables::joints_to_cables(&robot, &kinematics::Angles::from_column_slice(q))
    };
    for (k, c) in got.iter().enumerate() {
        assert_eq!(c.target_seq, k as u64);
        assert!(
            c.dl.iter().all(|v| v.is_finite()),
            "command {k} is not finite"
        );
    }
    // The good ones are Eq. 13; each bad one is the last good command again.
    assert_eq!(got[1].dl.to_vec(), eq13(&small).as_slice().to_vec());
    for k in 2..=4 {
        assert_eq!(got[k].dl, got[1].dl, "target {k} reached the drives");
    }
    assert_eq!(got[5].dl.to_vec(), eq13(&later).as_slice().to_vec());
    assert_eq!(
        faults,
        vec![
            fault::TARGET_NON_FINITE,
            fault::TARGET_BEYOND_LIMIT,
            fault::TARGET_TOO_FAST
        ]
    );
    sup.shutdown(&["decoupler", "driver-sim"], Duration::from_secs(5));
}
