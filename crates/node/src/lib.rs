//! One process's life on the bus of a run, the same for every process: the process is a
//! [`Handler`] of its samples and [`run`] owns the rest.
//!
//! The life of a node, in order (modelled on a task's lifecycle, new / start / process / stop):
//!
//! 1. real time, where [`Setup::realtime`] asks for it ([`realtime::enter`], `SCHED_FIFO` and
//!    locked memory, or one warning and the normal priority), before anything is opened; with
//!    [`Setup::cpus_awake`], the processors held out of their idle states
//!    ([`realtime::hold_cpu_latency`]);
//! 2. the run's bus, opened as [`Setup::node_name`];
//! 3. [`Handler::start`]: the handler is made from its configuration and opens its ports;
//! 4. with [`Setup::reports`], its reports on `/arm/status` ([`bus::report::Reporter`]):
//!    `starting`, then `running`;
//! 5. [`Handler::begin`], then the loop, phase by phase as [`Handler::schedule`] says: woken by
//!    its inputs ([`Schedule::Events`]) or at the instants it names ([`Schedule::Clock`]), each
//!    wake-up handed to [`Handler::process`]; SIGINT or SIGTERM ends the loop;
//! 6. [`Handler::finish`], told how the loop ended (or the error it failed with);
//! 7. `stopped`, or on an error `fault` with [`bus::fault::INTERNAL`], stamped
//!    [`Handler::final_stamp_ns`]; the handler's result is returned as it is.
//!
//! Heartbeats stay where the samples go out: the handler tells its [`Context`] the mission time
//! of what it published ([`Context::beat_due`]) and the harness beats every
//! [`bus::report::HEARTBEAT_NS`] of it, so a lockstep run beats at the same samples every time.
//!
//! [`init_logging`] is the one logging setup of every binary (the root `cablearm` and each
//! process's own), and [`exit`] the end of a standalone binary.

#![warn(missing_docs)]

mod context;
mod handler;
mod logging;

pub use bus::one_line;
pub use context::Context;
pub use handler::{Event, Handler, Schedule};
pub use logging::{exit, init_logging};

pub use bus::Ended;

use bus::report::Reporter;
use bus::{fault, Bus, Process, ProcessState, Waiter};
use std::ops::ControlFlow;
use std::time::Instant;

/// Real time for a node: `SCHED_FIFO` at `priority`, memory locked; `who` names it in the
/// warning where the system refuses (e.g. `recorder`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Realtime {
    /// The name in the warning.
    pub who: &'static str,
    /// The `SCHED_FIFO` priority, 1 to [`realtime::MAX_PRIORITY`].
    pub priority: i32,
}

/// Where and as what a node runs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Setup {
    /// The run to join (its bus prefix).
    pub run_id: String,
    /// The iceoryx2 node name.
    pub node_name: String,
    /// The process it reports as on `/arm/status`; `None`: it reports nothing (a monitor).
    pub reports: Option<Process>,
    /// Real time, if the process asks for it.
    pub realtime: Option<Realtime>,
    /// Whether the node keeps the processors out of their idle states for its life
    /// ([`realtime::hold_cpu_latency`] at 0 µs).
    pub cpus_awake: bool,
}

impl Setup {
    /// `process` on run `run_id`: its name as the node name, reporting as itself, no real time.
    pub fn new(process: Process, run_id: &str) -> Setup {
        Setup {
            run_id: run_id.into(),
            node_name: process.name().into(),
            reports: Some(process),
            realtime: None,
            cpus_awake: false,
        }
    }

    /// Keeps the processors out of their idle states while the node runs, if `awake`.
    pub fn cpus_awake(mut self, awake: bool) -> Setup {
        self.cpus_awake = awake;
        self
    }

    /// Asks for real time at `priority` (none if `None`), under its process name.
    pub fn realtime(self, priority: Option<i32>) -> Setup {
        let who = self.reports.map_or("node", Process::name);
        self.realtime_as(who, priority)
    }

    /// Asks for real time at `priority` (none if `None`), named `who` in a warning.
    pub fn realtime_as(mut self, who: &'static str, priority: Option<i32>) -> Setup {
        self.realtime = priority.map(|priority| Realtime { who, priority });
        self
    }
}

/// Runs a node's whole life (see the crate docs): `config` is what [`Handler::start`] makes the
/// handler from. Returns the handler's result.
pub fn run<H: Handler>(setup: &Setup, config: H::Config) -> Result<H::Output, H::Error> {
    let realtime = setup
        .realtime
        .is_some_and(|rt| realtime::enter(rt.who, rt.priority, true).is_realtime());
    if setup.cpus_awake {
        keep_cpus_awake(setup);
    }
    // Declared first, dropped last: the status publisher outlives the handler's ports.
    let mut ctx = Context::new(Bus::open(&setup.run_id, &setup.node_name)?);
    let (mut handler, inputs) = H::start(config, ctx.bus(), realtime)?;
    if let Some(process) = setup.reports {
        ctx.reporter = Some(Reporter::new(ctx.bus(), process)?);
    }
    ctx.state(ProcessState::Running, 0)?;
    let ended = run_loop(&mut handler, &inputs, &mut ctx);
    let result = handler.finish(&inputs, ended, &mut ctx);
    let stamp_ns = handler.final_stamp_ns();
    match &result {
        Ok(_) => ctx.state(ProcessState::Stopped, stamp_ns)?,
        // The error is what the caller is told; one in saying so is only logged.
        Err(_) => {
            if let Err(e) = ctx.failed(stamp_ns, fault::INTERNAL, 0, 0.0) {
                tracing::debug!(
                    "{}: cannot report the failure: {}",
                    setup.node_name,
                    one_line(&e)
                );
            }
        }
    }
    result
}

/// Holds the processors' wake-up latency at 0 µs for the node's life, or says once why not.
fn keep_cpus_awake(setup: &Setup) {
    let who = setup.realtime.map_or(setup.node_name.as_str(), |rt| rt.who);
    match realtime::hold_cpu_latency(0) {
        Ok(_) => tracing::debug!("{who}: processors kept out of idle states"),
        Err(e) => tracing::warn!(
            "{who}: processors not kept awake: {e}; it needs root; \
             `[realtime] cpus_awake = false` turns it off"
        ),
    }
}

/// [`Handler::begin`], then each phase the handler schedules, until it is done or a signal
/// comes.
fn run_loop<H: Handler>(
    handler: &mut H,
    inputs: &H::Inputs,
    ctx: &mut Context,
) -> Result<Ended, H::Error> {
    handler.begin(inputs, ctx)?;
    loop {
        let ended = match handler.schedule() {
            Schedule::Done => return Ok(Ended::Stopped),
            Schedule::Events => events(handler, inputs, ctx)?,
            Schedule::Clock => clock(handler, inputs, ctx)?,
        };
        if ended == Ended::Signal {
            return Ok(Ended::Signal);
        }
    }
}

/// One phase woken by what [`Handler::watch`] attaches, in one WaitSet.
fn events<H: Handler>(
    handler: &mut H,
    inputs: &H::Inputs,
    ctx: &mut Context,
) -> Result<Ended, H::Error> {
    let mut waiter = Waiter::new()?;
    handler.watch(inputs, &mut waiter);
    // The waiter's callback can only stop it: the handler's error waits here until it returns.
    let mut failed = None;
    let ended = waiter.run(
        |wake| match handler.process(inputs, Event::from(wake), ctx) {
            Ok(flow) => flow,
            Err(e) => {
                failed = Some(e);
                ControlFlow::Break(())
            }
        },
    )?;
    match failed {
        Some(e) => Err(e),
        None => Ok(ended),
    }
}

/// One phase woken at the instants [`Handler::due`] names: asleep in the node in between (so
/// SIGINT or SIGTERM ends it at once), with the timer slack of a control clock.
fn clock<H: Handler>(
    handler: &mut H,
    inputs: &H::Inputs,
    ctx: &mut Context,
) -> Result<Ended, H::Error> {
    bus::tight_timer_slack();
    loop {
        if bus::stop_requested() {
            return Ok(Ended::Signal);
        }
        let due = handler.due();
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            if !ctx.bus().sleep(wait) {
                return Ok(Ended::Signal);
            }
            // Woken by the deadline or by a signal that asks for nothing: look again.
            continue;
        }
        if handler.process(inputs, Event::Due, ctx)?.is_break() {
            return Ok(Ended::Stopped);
        }
    }
}
