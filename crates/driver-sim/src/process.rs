//! The driver-sim process: cable commands in, cable states out, at the control rate.
//!
//! Real time: the drives step at the control rate (1 ms by default) on their own clock, with the
//! freshest command, so a silent decoupler trips the watchdog; the clock's phase is locked to
//! `sync_shift_ms` after each command's publish ([`crate::clock`]). Lockstep: one step per command, as fast as commands
//! come, so a run is deterministic.

use crate::clock::StepClock;
use crate::model::{DriveConfig, Drives};
use bus::report::Reporter;
use bus::{
    fault, Bus, CableCommand, CableState, Process, ProcessState, Sample, Stream, Time, Waiter,
};
use kinematics::{CableChanges, RobotParams};
use std::ops::ControlFlow;
use std::time::{Duration, Instant};

/// How the process runs.
#[derive(Debug, Clone)]
pub struct Options {
    /// The run to join (its bus prefix).
    pub run: String,
    /// Control rate, Hz.
    pub rate_hz: f64,
    /// One step per command instead of a fixed interval.
    pub lockstep: bool,
    pub robot: RobotParams,
    pub drives: DriveConfig,
}

/// Why the process stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum ProcessError {
    #[error(transparent)]
    Bus(#[from] bus::BusError),
    #[error(transparent)]
    Config(#[from] crate::model::DriveConfigError),
    #[error(transparent)]
    Scenario(#[from] scenario::ScenarioError),
    #[error(
        "drives: sync_shift_ms = {shift_ms} must be below the control period ({period_ms} ms)"
    )]
    Shift { shift_ms: f64, period_ms: f64 },
}

/// Runs until SIGINT or SIGTERM.
pub fn run(opts: &Options) -> Result<(), ProcessError> {
    let mut drives = Drives::new(opts.robot.clone(), &opts.drives)?;
    let dt = 1.0 / opts.rate_hz;
    let shift = opts.drives.sync_shift_ms * 1e-3;
    if !opts.lockstep && shift >= dt {
        return Err(ProcessError::Shift {
            shift_ms: opts.drives.sync_shift_ms,
            period_ms: dt * 1e3,
        });
    }
    let bus = Bus::open(&opts.run, "driver-sim")?;
    let commands =
        bus.subscriber_with_buffer::<CableCommand>(Stream::CableCommand, bus::MAX_BUFFER)?;
    let mut states = bus.publisher::<CableState>(Stream::CableState)?;
    let mut report = Reporter::new(&bus, Process::DriverSim)?;
    report.state(ProcessState::Running, 0)?;
    let mut latest: Option<CableCommand> = None;
    let mut tripped = false;
    let mut step = |cmd: Option<&CableCommand>, latest: Option<&CableCommand>| {
        let dl = cmd.map(|c| CableChanges::from_column_slice(&c.dl));
        let m = drives.step(dl.as_ref(), dt);
        let (stamp_ns, seq) = latest.map(|c| (c.stamp_ns, c.seq)).unwrap_or((0, 0));
        states.publish(|s| {
            s.stamp_ns = stamp_ns;
            s.command_seq = seq;
            s.dl.copy_from_slice(m.dl.as_slice());
            s.rate.copy_from_slice(m.rate.as_slice());
            s.tension.copy_from_slice(m.tension.as_slice());
            s.faults = m.faults;
        })?;
        let watchdog = m.faults & bus::cable_fault::WATCHDOG != 0;
        if watchdog && !tripped {
            report.fault(
                stamp_ns,
                fault::WATCHDOG,
                m.faults,
                opts.drives.watchdog_ms * 1e-3,
            )?;
        }
        tripped = watchdog;
        report.beat_due(stamp_ns)?;
        Ok::<(), ProcessError>(())
    };
    if opts.lockstep {
        let mut waiter = Waiter::new()?;
        waiter.watch(&commands);
        let mut result = Ok(());
        waiter.run(|_| {
            while let Some(c) = commands.try_recv() {
                latest = Some(c);
                if let Err(e) = step(Some(&c), Some(&c)) {
                    result = Err(e);
                    return ControlFlow::Break(());
                }
            }
            ControlFlow::Continue(())
        })?;
        result?;
    } else {
        // The drives keep their own clock and read the commands when they step; they are not
        // woken by each command (see `clock`).
        bus::tight_timer_slack();
        let started = Instant::now();
        let mut clock = StepClock::new(0.0, dt, shift);
        loop {
            let due = started + Duration::from_secs_f64(clock.next_step());
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                if !bus.sleep(wait) {
                    break;
                }
                continue;
            }
            let now = started.elapsed().as_secs_f64();
            let wall = Time::now().as_nanos();
            commands.clear_wakeups();
            let mut fresh = None;
            while let Some(c) = commands.try_recv() {
                fresh = Some(c);
            }
            latest = fresh.or(latest);
            let age = fresh.map(|c| (wall - c.publish_time().as_nanos()) as f64 * 1e-9);
            for i in 0..clock.stepped(now, age) {
                step(fresh.filter(|_| i == 0).as_ref(), latest.as_ref())?;
            }
        }
    }
    report.state(
        ProcessState::Stopped,
        latest.map(|c| c.stamp_ns).unwrap_or(0),
    )?;
    Ok(())
}

/// Runs with the options a command line gives.
pub fn run_args(args: &scenario::ProcessArgs) -> Result<(), ProcessError> {
    let sc = args.load()?;
    run(&Options {
        run: args.run.clone(),
        rate_hz: args.rate,
        lockstep: args.lockstep,
        robot: sc.robot.clone(),
        drives: sc.config.drives.clone(),
    })
}
