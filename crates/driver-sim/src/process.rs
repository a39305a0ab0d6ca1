//! The driver-sim process: cable commands in, cable states out, at the control rate.
//!
//! Real time: the drives step on a fixed interval (1 ms by default) with the freshest command, so
//! a silent decoupler trips the watchdog. Lockstep: one step per command, as fast as commands
//! come, so a run is deterministic.

use crate::model::{DriveConfig, Drives};
use bus::report::Reporter;
use bus::{fault, Bus, CableCommand, CableState, Process, ProcessState, Stream, Waiter, Wake};
use kinematics::{CableChanges, RobotParams};
use std::ops::ControlFlow;
use std::time::Duration;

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
}

/// Runs until SIGINT or SIGTERM.
pub fn run(opts: &Options) -> Result<(), ProcessError> {
    let mut drives = Drives::new(opts.robot.clone(), &opts.drives)?;
    let bus = Bus::open(&opts.run, "driver-sim")?;
    let commands =
        bus.subscriber_with_buffer::<CableCommand>(Stream::CableCommand, bus::MAX_BUFFER)?;
    let mut states = bus.publisher::<CableState>(Stream::CableState)?;
    let mut report = Reporter::new(&bus, Process::DriverSim)?;
    let dt = 1.0 / opts.rate_hz;
    let mut waiter = Waiter::new()?;
    waiter.watch(&commands);
    if !opts.lockstep {
        waiter.set_interval(Duration::from_secs_f64(dt));
    }
    report.state(ProcessState::Running, 0)?;
    let mut latest: Option<CableCommand> = None;
    let started = std::time::Instant::now();
    let mut steps: u64 = 0;
    let mut fresh = false;
    let mut tripped = false;
    let mut step =
        |cmd: Option<&CableCommand>, stamp_ns: u64, seq: u64| -> Result<(), ProcessError> {
            let dl = cmd.map(|c| CableChanges::from_column_slice(&c.dl));
            let m = drives.step(dl.as_ref(), dt);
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
            Ok(())
        };
    let mut result = Ok(());
    waiter.run(|wake| {
        let r = match wake {
            Wake::Data(_) => {
                let mut r = Ok(());
                while let Some(c) = commands.try_recv() {
                    if opts.lockstep {
                        r = r.and(step(Some(&c), c.stamp_ns, c.seq));
                    } else {
                        latest = Some(c);
                        fresh = true;
                    }
                }
                r
            }
            Wake::Tick => {
                // Drive time follows the wall clock: a late wake-up steps as many ticks as were
                // due (at most 50, a watchdog's worth), the freshest command on the first.
                let due = ((started.elapsed().as_secs_f64() / dt) as u64).saturating_sub(steps);
                let mut r = Ok(());
                for i in 0..due.clamp(1, 50) {
                    let cmd = latest.filter(|_| fresh && i == 0);
                    let (stamp, seq) = latest.map(|c| (c.stamp_ns, c.seq)).unwrap_or((0, 0));
                    r = r.and_then(|_| step(cmd.as_ref(), stamp, seq));
                    steps += 1;
                }
                fresh = false;
                r
            }
            Wake::Missed(_) => Ok(()),
        };
        match r {
            Ok(()) => ControlFlow::Continue(()),
            Err(e) => {
                result = Err(e);
                ControlFlow::Break(())
            }
        }
    })?;
    result?;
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
