//! The driver-sim process: cable commands in, cable states out, at the control rate.
//!
//! Real time: the drives step at the control rate (1 ms by default) on their own clock, with the
//! freshest command, so a silent decoupler trips the watchdog; the clock's phase is locked to
//! `sync_shift_ms` after each command's publish ([`crate::clock`]). The drives keep their own
//! mission time, a tick per step, set by the first command and moved forward if a command comes
//! for a later tick; each state is stamped with it, and a command for an earlier tick (a late
//! one) is extrapolated to it. Lockstep: one step per command, at the command's own mission
//! time, as fast as commands come, so a run is deterministic.

use crate::clock::StepClock;
use crate::model::{DriveConfig, Drives, PlantConfig, Setpoint};
use bus::report::Reporter;
use bus::{
    fault, Bus, CableCommand, CableState, Process, ProcessState, Sample, Stream, Time, Waiter,
};
use kinematics::{CableChanges, RobotParams};
use std::collections::VecDeque;
use std::ops::ControlFlow;
use std::time::{Duration, Instant};

/// Commands kept until their tick comes (real time): more than the longest lead.
const QUEUE: usize = 256;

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
    /// The drives as their data sheet says (their feed-forward is tuned for this).
    pub drives: DriveConfig,
    /// What they really are, and the faults to inject.
    pub plant: PlantConfig,
    /// How long before its mission time each command comes (real time), ms.
    pub lead_ms: f64,
    /// The step loop's `SCHED_FIFO` priority, if it is to run in real time.
    pub realtime: Option<i32>,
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
    let mut drives = Drives::new(opts.robot.clone(), &opts.drives, &opts.plant)?;
    let dt = 1.0 / opts.rate_hz;
    let shift = opts.drives.sync_shift_ms * 1e-3;
    if !opts.lockstep && shift >= dt {
        return Err(ProcessError::Shift {
            shift_ms: opts.drives.sync_shift_ms,
            period_ms: dt * 1e3,
        });
    }
    if let Some(priority) = opts.realtime {
        realtime::enter("driver-sim", priority, true);
    }
    let bus = Bus::open(&opts.run, "driver-sim")?;
    let commands =
        bus.subscriber_with_buffer::<CableCommand>(Stream::CableCommand, bus::MAX_BUFFER)?;
    let mut states = bus.publisher::<CableState>(Stream::CableState)?;
    let mut report = Reporter::new(&bus, Process::DriverSim)?;
    report.state(ProcessState::Running, 0)?;
    let rate = opts.rate_hz;
    let tick_of = |c: &CableCommand| scenario::stamp_tick(c.stamp_ns, rate);
    let mut tripped = false;
    // One step at `tick`: `cmd` is the command due there (if any), `offset` the newest position
    // offset the feedback has sent; `followed` is the seq of the command followed; `fresh`,
    // whether the drives have a command of this tick's own (for the watchdog: it trips once they
    // have run on without one for its time).
    let mut step = |tick: u64,
                    cmd: Option<&CableCommand>,
                    offset: &CableChanges,
                    followed: u64,
                    fresh: bool| {
        if fresh {
            drives.received();
        }
        drives.set_offset(offset);
        let stamp_ns = scenario::tick_stamp_ns(tick, rate);
        let setpoint = cmd.map(|c| Setpoint {
            t: c.stamp_ns as f64 * 1e-9,
            dl: CableChanges::from_column_slice(&c.dl),
            rate: CableChanges::from_column_slice(&c.rate),
            hold: c.mode == bus::command_mode::HOLD,
        });
        let m = drives.step(stamp_ns as f64 * 1e-9, setpoint.as_ref(), dt);
        states.publish(|s| {
            s.stamp_ns = stamp_ns;
            s.command_seq = followed;
            s.dl.copy_from_slice(m.dl.as_slice());
            s.rate.copy_from_slice(m.rate.as_slice());
            s.tension.copy_from_slice(m.tension.as_slice());
            s.faults = m.faults;
            s.fault_cables = m.fault_cables;
            s.mode = m.mode;
            s.silent_steps = m.silent_steps;
            s.injected = m.injected;
            s.injected_cables = m.injected_cables;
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
        Ok::<u64, ProcessError>(stamp_ns)
    };
    let mut last_stamp = 0;
    if opts.lockstep {
        let mut waiter = Waiter::new()?;
        waiter.watch(&commands);
        let mut result = Ok(());
        waiter.run(|_| {
            while let Some(c) = commands.try_recv() {
                let offset = CableChanges::from_column_slice(&c.offset);
                match step(tick_of(&c), Some(&c), &offset, c.seq, true) {
                    Ok(stamp) => last_stamp = stamp,
                    Err(e) => {
                        result = Err(e);
                        return ControlFlow::Break(());
                    }
                }
            }
            ControlFlow::Continue(())
        })?;
        result?;
    } else {
        // The drives keep their own clock and read the commands when they step; they are not
        // woken by each command (see `clock`). Commands come `lead` ticks ahead of their time.
        bus::tight_timer_slack();
        let lead = (opts.lead_ms * 1e-3 * rate).round() as u64;
        let started = Instant::now();
        let mut clock = StepClock::new(0.0, dt, shift);
        // Commands received and not yet due, in order; the newest offset; the seq of the
        // command last followed; the tick of the next step, once the first command has set it.
        let mut queue: VecDeque<CableCommand> = VecDeque::new();
        let mut offset = CableChanges::zeros();
        let mut followed = 0;
        let mut tick: Option<u64> = None;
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
            let mut newest = None;
            while let Some(c) = commands.try_recv() {
                newest = Some(c);
                offset = CableChanges::from_column_slice(&c.offset);
                if c.mode == bus::command_mode::HOLD {
                    // A hold takes effect at the next step: the plan held for later is dropped
                    // (and, once holding, the drives follow nothing else).
                    queue.clear();
                }
                if queue.len() == QUEUE {
                    queue.pop_front();
                }
                queue.push_back(c);
            }
            // The first command sets the drives' mission time.
            if let (None, Some(c)) = (tick, queue.front()) {
                tick = Some(tick_of(c));
            }
            let age = newest.map(|c| (wall - c.publish_time().as_nanos()) as f64 * 1e-9);
            for _ in 0..clock.stepped(now, age) {
                let Some(t) = tick else {
                    // Before the first command: at rest, stamped 0.
                    last_stamp = step(0, None, &offset, 0, false)?;
                    continue;
                };
                // Every command due by this tick (a hold at once); the latest is followed.
                let mut due = None;
                while let Some(c) = queue.pop_front() {
                    if tick_of(&c) > t && c.mode != bus::command_mode::HOLD {
                        queue.push_front(c);
                        break;
                    }
                    due = Some(c);
                }
                if let Some(c) = &due {
                    followed = c.seq;
                }
                last_stamp = step(t, due.as_ref(), &offset, followed, due.is_some())?;
                tick = Some(t + 1);
            }
            // Commands further ahead than the lead means the drives fell behind (they lost
            // more than a catch-up's worth of steps): they move on to the oldest one waiting.
            if let (Some(next), Some(back), Some(front)) = (tick, queue.back(), queue.front()) {
                if tick_of(back) >= next + lead + 2 {
                    tick = Some(tick_of(front).max(next));
                }
            }
        }
    }
    report.state(ProcessState::Stopped, last_stamp)?;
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
        plant: sc.config.plant.clone(),
        lead_ms: sc.config.control.lead_ms,
        realtime: args.realtime_priority(&sc, scenario::RealtimeRole::Drives),
    })
}
