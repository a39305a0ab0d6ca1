//! The real driver-sim process in real time, alone on a run, fed cable commands by the test: it
//! steps on its own clock and takes the freshest command at each step, keeps its own mission
//! time, and once the commands stop its watchdog brakes the cables to rest, holds them there
//! and says so on `/arm/status`.

mod common;

use bus::{cable_fault, fault, Bus, CableCommand, CableState, Listens, Process, Status, Stream};
use launcher::{ChildSpec, Supervisor};
use std::time::Duration;

#[test]
fn the_drives_take_each_command_on_their_clock_and_hold_when_commands_stop() {
    let run = format!("drives-{}", std::process::id());
    let mut sup = Supervisor::start(&[ChildSpec {
        name: "driver-sim".into(),
        program: env!("CARGO_BIN_EXE_cablearm").into(),
        args: vec!["driver-sim".into(), "--run".into(), run.clone()],
        quiet: true,
    }])
    .unwrap();
    let bus = Bus::open(&run, "test-decoupler").unwrap();
    let mut commands = bus.publisher::<CableCommand>(Stream::CableCommand).unwrap();
    let states = bus
        .subscriber_with_buffer::<CableState>(Stream::CableState, bus::MAX_BUFFER)
        .unwrap();
    let statuses = bus
        .subscriber_with_buffer::<Status>(Stream::Status, bus::MAX_BUFFER)
        .unwrap();
    common::until_read(&commands, &mut sup, "drives");

    // 200 commands about a millisecond apart, cable 1 to 2 mm, cable 30 to -1 mm.
    let mut last_seq = 0;
    // The stamp of the first state that followed the last command (it may come at once).
    let mut answered_last = None;
    for k in 0..200u64 {
        last_seq = commands
            .publish(|c| {
                c.stamp_ns = k * 1_000_000;
                c.target_seq = k;
                c.dl[0] = 2e-3;
                c.dl[29] = -1e-3;
            })
            .unwrap();
        std::thread::sleep(Duration::from_millis(1));
        while let Some(s) = states.try_recv() {
            if k == 199 && s.command_seq == last_seq {
                answered_last.get_or_insert(s.stamp_ns);
            }
        }
    }
    // Then silence: the drives step on without commands, answer the last one, and trip.
    let mut tripped_at = None;
    let mut held = Vec::new();
    for _ in 0..3000 {
        while let Some(s) = states.try_recv() {
            if s.command_seq == last_seq && answered_last.is_none() {
                answered_last = Some(s.stamp_ns);
            }
            if tripped_at.is_some() {
                held.push(s);
            }
        }
        while let Some(s) = statuses.try_recv() {
            // The last report counts: a test process held off the cores for 50 ms while it
            // still fed commands would trip the watchdog early too.
            if s.process == Process::DriverSim.code() && s.fault == fault::WATCHDOG {
                tripped_at = Some(s.stamp_ns);
            }
        }
        if held.len() >= 400 {
            break;
        }
        let subs: [&dyn Listens; 2] = [&states, &statuses];
        bus::wait_any(&subs, Duration::from_millis(20)).unwrap();
    }
    let answered = answered_last.expect("no cable state answered the last command");
    // The drives keep their own mission time, a tick per step of their own clock (here ahead of
    // the stamps of commands that came a little slower than 1 kHz): the watchdog trips 50 ms
    // after the step that took the last command.
    let tripped_at = tripped_at.expect("the watchdog reported");
    assert!(answered >= 199 * 1_000_000, "answered at {answered} ns");
    assert!(
        (49_000_000..=51_000_000).contains(&(tripped_at - answered)),
        "the watchdog reported {} ns after the last command was taken",
        tripped_at - answered
    );
    assert!(
        held.len() >= 400,
        "the drives stopped stepping after the watchdog"
    );
    // Held: the last hundred states (300 ms after the trip and more) are one position, at rest,
    // flagged by the watchdog.
    let rest = &held[held.len() - 100..];
    for (s, next) in rest.iter().zip(&rest[1..]) {
        assert_eq!(next.stamp_ns, s.stamp_ns + 1_000_000, "one tick a step");
    }
    for s in rest {
        assert_ne!(s.faults & cable_fault::WATCHDOG, 0, "watchdog bit");
        assert_eq!(s.mode, bus::drive_mode::HELD);
        assert_eq!(s.dl, rest[0].dl, "the cables moved while held");
        assert!(
            s.rate.iter().all(|r| r.abs() < 1e-6),
            "a cable still moving"
        );
    }
    // Toward the commands: cable 1 lengthened, cable 30 shortened.
    assert!(rest[0].dl[0] > 0.0 && rest[0].dl[29] < 0.0);
    sup.shutdown(&["driver-sim"], Duration::from_secs(5));
}
