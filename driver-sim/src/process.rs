//! The driver-sim process: cable commands in, cable states out, at the control rate.
//!
//! Real time: the drives step at the control rate (1 ms by default) on their own clock, with the
//! freshest command, so a silent decoupler trips the watchdog; the clock's phase is locked to
//! `sync_shift_ms` after each command's publish ([`crate::clock`]). The drives keep their own
//! mission time, a tick per step, set by the first command and moved forward if a command comes
//! for a later tick; each state is stamped with it, and a command for an earlier tick (a late
//! one) is extrapolated to it. Lockstep: one step per command, at the command's own mission
//! time, as fast as commands come, so a run is deterministic.

use crate::clock::{age_at_tick, StepClock};
use crate::model::{DriveConfig, Drives, PlantConfig, Setpoint};
use bus::{
    fault, Bus, CableCommand, CableState, Process, Publisher, Sample, Stream, Subscriber, Time,
    Waiter,
};
use kinematics::{CableChanges, RobotParams};
use node::{Context, Ended, Event, Handler, Schedule, Setup};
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
    /// Whether the processors are kept out of their idle states while it runs.
    pub cpus_awake: bool,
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
    let drives = Drives::new(opts.robot.clone(), &opts.drives, &opts.plant)?;
    let dt = 1.0 / opts.rate_hz;
    if !opts.lockstep && opts.drives.sync_shift_ms * 1e-3 >= dt {
        return Err(ProcessError::Shift {
            shift_ms: opts.drives.sync_shift_ms,
            period_ms: dt * 1e3,
        });
    }
    let setup = Setup::new(Process::DriverSim, &opts.run)
        .realtime(opts.realtime)
        .cpus_awake(opts.cpus_awake);
    node::run::<DriverSim>(&setup, (opts.clone(), drives))
}

/// Runs with the options a command line gives.
pub fn run_args(args: &scenario::ProcessArgs) -> Result<(), ProcessError> {
    let sc = args.load()?;
    run(&Options {
        run: args.run.clone(),
        rate_hz: args.rate(),
        lockstep: args.lockstep,
        robot: sc.robot.clone(),
        drives: sc.config.drives.clone(),
        plant: sc.config.plant.clone(),
        lead_ms: sc.config.control.lead_ms,
        realtime: args.realtime_priority(&sc, scenario::RealtimeRole::Drives),
        cpus_awake: args.cpus_awake(&sc),
    })
}

/// The drives and what they publish: one step at a time.
struct Axes {
    drives: Drives,
    states: Publisher<CableState>,
    /// Control rate, Hz, and its period, s.
    rate: f64,
    dt: f64,
    /// The watchdog's time, s (the value of its fault report).
    watchdog_s: f64,
    /// The watchdog has tripped (reported once per trip).
    tripped: bool,
    /// The stamp of the last state, ns.
    last_stamp: u64,
}

impl Axes {
    /// One step at `tick`: `cmd` is the command due there (if any), `offset` the newest position
    /// offset the feedback has sent; `followed` is the seq of the command followed; `fresh`,
    /// whether the drives have a command of this tick's own (for the watchdog: it trips once
    /// they have run on without one for its time).
    fn step(
        &mut self,
        tick: u64,
        cmd: Option<&CableCommand>,
        offset: &CableChanges,
        followed: u64,
        fresh: bool,
        ctx: &mut Context,
    ) -> Result<(), ProcessError> {
        if fresh {
            self.drives.received();
        }
        self.drives.set_offset(offset);
        let stamp_ns = scenario::tick_stamp_ns(tick, self.rate);
        let setpoint = cmd.map(|c| Setpoint {
            t: c.stamp_ns as f64 * 1e-9,
            dl: CableChanges::from_column_slice(&c.dl),
            rate: CableChanges::from_column_slice(&c.rate),
            hold: c.mode == bus::command_mode::HOLD,
        });
        let m = self
            .drives
            .step(stamp_ns as f64 * 1e-9, setpoint.as_ref(), self.dt);
        self.states.publish(|s| {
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
        if watchdog && !self.tripped {
            ctx.fault(stamp_ns, fault::WATCHDOG, m.faults, self.watchdog_s)?;
        }
        self.tripped = watchdog;
        ctx.beat_due(stamp_ns)?;
        self.last_stamp = stamp_ns;
        Ok(())
    }

    fn tick_of(&self, c: &CableCommand) -> u64 {
        scenario::stamp_tick(c.stamp_ns, self.rate)
    }
}

/// Real time: the drives' own clock and the commands held for their tick.
struct Clocked {
    clock: StepClock,
    /// When the clock started.
    started: Instant,
    /// How many ticks ahead of their time the commands come.
    lead: u64,
    /// Commands received and not yet due, in order.
    queue: VecDeque<CableCommand>,
    /// The newest position offset.
    offset: CableChanges,
    /// The seq of the command last followed.
    followed: u64,
    /// The tick of the next step, once the first command has set it.
    tick: Option<u64>,
}

/// The simulated drives as the node harness runs them.
struct DriverSim {
    axes: Axes,
    lockstep: bool,
    clocked: Clocked,
}

/// What the drives read: the commands.
struct Inputs {
    commands: Subscriber<CableCommand>,
}

impl DriverSim {
    /// Lockstep: one step per command, at its own mission time.
    fn on_commands(&mut self, inputs: &Inputs, ctx: &mut Context) -> Result<(), ProcessError> {
        while let Some(c) = inputs.commands.try_recv() {
            let offset = CableChanges::from_column_slice(&c.offset);
            self.axes
                .step(self.axes.tick_of(&c), Some(&c), &offset, c.seq, true, ctx)?;
        }
        Ok(())
    }

    /// Real time, at a step's time: the commands that came, then every step due.
    fn on_step(&mut self, inputs: &Inputs, ctx: &mut Context) -> Result<(), ProcessError> {
        let now = self.clocked.started.elapsed().as_secs_f64();
        let wall = Time::now().as_nanos();
        let newest = self.take_commands(inputs);
        // Against the tick this wake-up steps first, so the steps stay on their own commands.
        let step_tick = self.clocked.tick.unwrap_or(0);
        let (lead, dt) = (self.clocked.lead, self.axes.dt);
        let age = newest.map(|c| {
            let age = (wall - c.publish_time().as_nanos()) as f64 * 1e-9;
            age_at_tick(age, dt, step_tick, self.axes.tick_of(&c), lead)
        });
        for _ in 0..self.clocked.clock.stepped(now, age) {
            self.step_due(ctx)?;
        }
        // Commands further ahead than the lead means the drives fell behind (they lost more
        // than a catch-up's worth of steps): they move on to the oldest one waiting.
        let rt = &mut self.clocked;
        if let (Some(next), Some(back), Some(front)) = (rt.tick, rt.queue.back(), rt.queue.front())
        {
            if self.axes.tick_of(back) >= next + rt.lead + 2 {
                rt.tick = Some(self.axes.tick_of(front).max(next));
            }
        }
        Ok(())
    }

    /// Queues the commands that arrived (a hold drops the plan held for later); the newest.
    fn take_commands(&mut self, inputs: &Inputs) -> Option<CableCommand> {
        let rt = &mut self.clocked;
        inputs.commands.clear_wakeups();
        let mut newest = None;
        while let Some(c) = inputs.commands.try_recv() {
            newest = Some(c);
            rt.offset = CableChanges::from_column_slice(&c.offset);
            if c.mode == bus::command_mode::HOLD {
                // A hold takes effect at the next step: the plan held for later is dropped
                // (and, once holding, the drives follow nothing else).
                rt.queue.clear();
            }
            if rt.queue.len() == QUEUE {
                rt.queue.pop_front();
            }
            rt.queue.push_back(c);
        }
        // The first command sets the drives' mission time.
        if let (None, Some(c)) = (rt.tick, rt.queue.front()) {
            rt.tick = Some(self.axes.tick_of(c));
        }
        newest
    }

    /// One step of the drives' clock.
    fn step_due(&mut self, ctx: &mut Context) -> Result<(), ProcessError> {
        let rt = &mut self.clocked;
        let Some(t) = rt.tick else {
            // Before the first command: at rest, stamped 0.
            return self.axes.step(0, None, &rt.offset, 0, false, ctx);
        };
        // Every command due by this tick (a hold at once); the latest is followed.
        let mut due = None;
        while let Some(c) = rt.queue.pop_front() {
            if self.axes.tick_of(&c) > t && c.mode != bus::command_mode::HOLD {
                rt.queue.push_front(c);
                break;
            }
            due = Some(c);
        }
        if let Some(c) = &due {
            rt.followed = c.seq;
        }
        let fresh = due.is_some();
        self.axes
            .step(t, due.as_ref(), &rt.offset, rt.followed, fresh, ctx)?;
        rt.tick = Some(t + 1);
        Ok(())
    }
}

impl Handler for DriverSim {
    type Config = (Options, Drives);
    type Inputs = Inputs;
    type Output = ();
    type Error = ProcessError;

    fn start(
        (opts, drives): (Options, Drives),
        bus: &Bus,
        _realtime: bool,
    ) -> Result<(Self, Inputs), ProcessError> {
        let commands = bus.subscriber_with_buffer(Stream::CableCommand, bus::MAX_BUFFER)?;
        let dt = 1.0 / opts.rate_hz;
        let axes = Axes {
            drives,
            states: bus.publisher::<CableState>(Stream::CableState)?,
            rate: opts.rate_hz,
            dt,
            watchdog_s: opts.drives.watchdog_ms * 1e-3,
            tripped: false,
            last_stamp: 0,
        };
        // The drives keep their own clock and read the commands when they step; they are not
        // woken by each command (see `clock`). Commands come `lead` ticks ahead of their time.
        let clocked = Clocked {
            clock: StepClock::new(0.0, dt, opts.drives.sync_shift_ms * 1e-3),
            started: Instant::now(),
            lead: (opts.lead_ms * 1e-3 * opts.rate_hz).round() as u64,
            queue: VecDeque::new(),
            offset: CableChanges::zeros(),
            followed: 0,
            tick: None,
        };
        let sim = DriverSim {
            axes,
            lockstep: opts.lockstep,
            clocked,
        };
        Ok((sim, Inputs { commands }))
    }

    fn begin(&mut self, _inputs: &Inputs, _ctx: &mut Context) -> Result<(), ProcessError> {
        self.clocked.started = Instant::now();
        Ok(())
    }

    fn schedule(&self) -> Schedule {
        match self.lockstep {
            true => Schedule::Events,
            false => Schedule::Clock,
        }
    }

    fn watch<'a>(&self, inputs: &'a Inputs, waiter: &mut Waiter<'a>) {
        waiter.watch(&inputs.commands);
    }

    fn due(&self) -> Instant {
        self.clocked.started + Duration::from_secs_f64(self.clocked.clock.next_step())
    }

    fn process(
        &mut self,
        inputs: &Inputs,
        _event: Event,
        ctx: &mut Context,
    ) -> Result<ControlFlow<()>, ProcessError> {
        match self.lockstep {
            true => self.on_commands(inputs, ctx)?,
            false => self.on_step(inputs, ctx)?,
        }
        Ok(ControlFlow::Continue(()))
    }

    fn finish(
        &mut self,
        _inputs: &Inputs,
        ended: Result<Ended, ProcessError>,
        _ctx: &mut Context,
    ) -> Result<(), ProcessError> {
        ended.map(drop)
    }

    /// The stamp of the last state.
    fn final_stamp_ns(&self) -> u64 {
        self.axes.last_stamp
    }
}
