//! The planner process: the mission checked whole before anything moves, then its ticks sent,
//! one joint target per control tick: the ticks the check accepted, with the reference each was
//! checked against as its tip target.
//!
//! Real time: a target every 1/rate s, on deadlines measured from the start (no drift), each
//! `[control] lead_ms` before its own mission time. Lockstep:
//! as fast as the slowest stage, never more than a window of targets ahead of the estimates
//! coming back (and, with `recorder_ack`, of the recorder's acknowledgements), so no reader ever
//! overflows; every stage takes its samples in order, so the run is deterministic.
//!
//! On a protective stop it stops sending, reports `stopping`, waits for the supervisor's
//! `arm held` (in lockstep also for the recorder to have written every estimate) and ends with
//! [`ProcessError::ProtectiveStop`].

use crate::plan::{plan, Plan};
use bus::report::acknowledged;
use bus::Sample;
use bus::{
    fault, target_flag, Bus, JointEstimate, JointTarget, Process, ProcessState, Publisher,
    RecorderReport, Status, Stream, Subscriber, Waiter,
};
use node::{Context, Ended, Event, Handler, Schedule, Setup};
use std::ops::ControlFlow;
use std::time::{Duration, Instant};

/// In lockstep, how many targets may be in flight ahead of the slowest reader (below the
/// readers' buffer of `bus::MAX_BUFFER`).
const WINDOW: u64 = 16;

/// After a protective stop, how long to wait for the supervisor to report the arm held, s of
/// wall time.
const HELD_TIMEOUT_S: f64 = 5.0;

/// While waiting for the arm to be held: how often to look again with nothing new.
const HELD_POLL: Duration = Duration::from_millis(20);

/// A protective stop the supervisor reported: its fault code, detail and value, and when.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopReport {
    /// A `bus::fault` code.
    pub fault: u32,
    /// What it is about, as the code says.
    pub detail: u32,
    /// The value that crossed the limit, SI units.
    pub value: f64,
    /// Mission time of the stop, ns.
    pub stamp_ns: u64,
}

impl core::fmt::Display for StopReport {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "protective stop at {:.3} s: {}",
            self.stamp_ns as f64 * 1e-9,
            fault::describe(self.fault, self.detail, self.value)
        )
    }
}

/// What has arrived: the last estimate seq the recorder has written (its reports), and the
/// supervisor's stop and whether the arm is held since (the statuses).
#[derive(Debug, Default)]
struct Heard {
    recorded: Option<u64>,
    stop: Option<StopReport>,
    held: bool,
}

impl Heard {
    fn report(&mut self, r: &RecorderReport) {
        if let Some(seq) = acknowledged(r) {
            self.recorded = Some(seq);
        }
    }

    fn take(&mut self, s: &Status) {
        if s.process == Process::Decoupler.code() && s.state == ProcessState::ProtectiveStop.code()
        {
            if s.fault == fault::ARM_HELD {
                self.held = true;
            } else if s.fault != fault::NONE && self.stop.is_none() {
                self.stop = Some(StopReport {
                    fault: s.fault,
                    detail: s.detail,
                    value: s.value,
                    stamp_ns: s.stamp_ns,
                });
            }
        }
    }
}

/// Why the process stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum ProcessError {
    #[error(transparent)]
    Bus(#[from] bus::BusError),
    #[error(transparent)]
    Scenario(#[from] scenario::ScenarioError),
    #[error(transparent)]
    Plan(#[from] crate::plan::PlanError),
    /// The supervisor stopped the arm; the mission was not finished.
    #[error("{0}")]
    ProtectiveStop(StopReport),
    /// The recording to replay cannot be read.
    #[error("{}: {line}", path.display())]
    Replay {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong with it, in one line.
        line: String,
    },
}

/// What the process sends: the checked plan's ticks, or a recording's targets.
enum Targets {
    Plan(Box<Plan>),
    /// Recorded targets, each sent as it was recorded but for the header (and the last one
    /// flagged last); at `rate_hz`.
    Recorded {
        targets: Vec<JointTarget>,
        rate_hz: f64,
    },
}

impl Targets {
    fn len(&self) -> usize {
        match self {
            Targets::Plan(p) => p.ticks.len(),
            Targets::Recorded { targets, .. } => targets.len(),
        }
    }

    fn rate_hz(&self) -> f64 {
        match self {
            Targets::Plan(p) => p.summary.rate_hz,
            Targets::Recorded { rate_hz, .. } => *rate_hz,
        }
    }

    /// The mission time of target `k` (s), counted from the first one sent.
    fn t(&self, k: usize) -> Option<f64> {
        match self {
            Targets::Plan(p) => p.ticks.get(k).map(|t| t.t),
            Targets::Recorded { targets, .. } => {
                let first = targets.first()?.stamp_ns;
                targets
                    .get(k)
                    .map(|t| t.stamp_ns.saturating_sub(first) as f64 * 1e-9)
            }
        }
    }

    /// Fills target `k` (all but the header the publisher sets).
    fn fill(&self, k: usize, s: &mut JointTarget) {
        let last = k + 1 == self.len();
        match self {
            Targets::Plan(plan) => {
                let tick = &plan.ticks[k];
                s.stamp_ns = scenario::tick_stamp_ns(k as u64, plan.summary.rate_hz);
                s.q.copy_from_slice(tick.q.as_slice());
                s.qd.copy_from_slice(plan.sent_rates(k).as_slice());
                s.tip_target.copy_from_slice(tick.reference.as_slice());
                s.segment = tick.segment as u32;
                s.flags = if last { target_flag::LAST } else { 0 };
            }
            Targets::Recorded { targets, .. } => {
                let (seq, publish_time) = (s.seq, s.publish_time);
                *s = targets[k];
                s.set_header(seq, publish_time);
                if last {
                    s.flags |= target_flag::LAST;
                }
            }
        }
    }
}

/// What the process sends, and how.
struct Config {
    /// What it sends.
    targets: Targets,
    lockstep: bool,
    /// Lockstep: also keep within the window of the recorder's acknowledgements.
    recorder_ack: bool,
    /// How long before its mission time each target goes out (real time), s.
    lead: f64,
}

/// What the planner reads: the estimates and the recorder's reports (lockstep only) and the
/// statuses.
struct Inputs {
    estimates: Option<Subscriber<JointEstimate>>,
    reports: Option<Subscriber<RecorderReport>>,
    statuses: Subscriber<Status>,
}

#[derive(Debug, Clone, Copy)]
enum Phase {
    /// Sending the plan's ticks (in lockstep, then waiting for the last ones to come back).
    Sending,
    /// After a protective stop, since this instant: waiting for the arm to be held.
    Holding(Instant),
    Done,
}

/// The planner as the node harness runs it.
struct Planner {
    config: Config,
    targets: Publisher<JointTarget>,
    phase: Phase,
    /// When sending started (real time: the deadlines count from it).
    started: Instant,
    /// Targets sent (the next tick's index).
    sent: u64,
    /// The seq of the last estimate come back (lockstep).
    estimated: Option<u64>,
    heard: Heard,
}

impl Planner {
    fn ticks(&self) -> u64 {
        self.config.targets.len() as u64
    }

    /// Takes in the estimates and statuses that have arrived: the seq of the last estimate, and
    /// what the statuses say.
    fn drain(&mut self, inputs: &Inputs) {
        if let Some(estimates) = &inputs.estimates {
            while let Some(e) = estimates.try_recv() {
                self.estimated = Some(e.seq);
            }
        }
        if let Some(reports) = &inputs.reports {
            while let Some(r) = reports.try_recv() {
                self.heard.report(&r);
            }
        }
        while let Some(s) = inputs.statuses.try_recv() {
            self.heard.take(&s);
        }
    }

    /// Sends the next tick of the plan.
    fn send(&mut self, ctx: &mut Context) -> Result<(), ProcessError> {
        let k = self.sent as usize;
        let mut stamp_ns = 0;
        let targets = &self.config.targets;
        self.targets.publish(|s| {
            targets.fill(k, s);
            stamp_ns = s.stamp_ns;
        })?;
        self.sent += 1;
        ctx.beat_due(stamp_ns)?;
        Ok(())
    }

    /// Real time, at a tick's deadline: the statuses polled (a stop ends the sending), then the
    /// tick.
    fn on_deadline(
        &mut self,
        inputs: &Inputs,
        ctx: &mut Context,
    ) -> Result<ControlFlow<()>, ProcessError> {
        self.drain(inputs);
        if self.heard.stop.is_some() {
            return self.sent_all(inputs, ctx);
        }
        self.send(ctx)?;
        if self.sent == self.ticks() {
            return self.sent_all(inputs, ctx);
        }
        Ok(ControlFlow::Continue(()))
    }

    /// Lockstep: flow control. At most WINDOW targets ahead of the pipeline's estimates and of
    /// the recorder's acknowledgements, well inside every reader's buffer, so nothing is ever
    /// dropped. Every stage handles its samples in order, so the run stays deterministic however
    /// the stages interleave. Once every tick is out, the last ones come back and are recorded.
    fn in_lockstep(
        &mut self,
        inputs: &Inputs,
        ctx: &mut Context,
    ) -> Result<ControlFlow<()>, ProcessError> {
        loop {
            self.drain(inputs);
            if self.heard.stop.is_some() {
                return self.sent_all(inputs, ctx);
            }
            let n = self.ticks();
            if self.sent == n {
                let last = n.saturating_sub(1);
                let back = self.estimated.is_some_and(|e| e >= last)
                    && (!self.config.recorder_ack
                        || self.heard.recorded.is_some_and(|r| r >= last));
                return match n == 0 || back {
                    true => self.sent_all(inputs, ctx),
                    false => Ok(ControlFlow::Continue(())),
                };
            }
            let k = self.sent;
            let behind = |seen: Option<u64>| seen.map_or(k, |s| k.saturating_sub(s + 1));
            let free = behind(self.estimated) < WINDOW
                && (!self.config.recorder_ack || behind(self.heard.recorded) < WINDOW);
            if !free {
                return Ok(ControlFlow::Continue(()));
            }
            self.send(ctx)?;
        }
    }

    /// The sending is over: done, or after a stop, waiting until the supervisor has the arm held
    /// (and, in lockstep, the recorder has written every estimate), so the run ends with the
    /// stop recorded whole.
    fn sent_all(
        &mut self,
        inputs: &Inputs,
        ctx: &mut Context,
    ) -> Result<ControlFlow<()>, ProcessError> {
        self.phase = Phase::Done;
        if self.heard.stop.is_some() {
            ctx.state(ProcessState::Stopping, self.final_stamp_ns())?;
            self.phase = Phase::Holding(Instant::now());
            // Held already, perhaps: then the phase is over before it starts.
            let _ = self.on_holding(inputs);
        }
        Ok(ControlFlow::Break(()))
    }

    /// While holding: whether the wait is over.
    fn on_holding(&mut self, inputs: &Inputs) -> ControlFlow<()> {
        let Phase::Holding(since) = self.phase else {
            return ControlFlow::Break(());
        };
        self.drain(inputs);
        let recorded = !self.config.recorder_ack || self.heard.recorded >= self.estimated;
        if (self.heard.held && recorded) || since.elapsed().as_secs_f64() > HELD_TIMEOUT_S {
            self.phase = Phase::Done;
            return ControlFlow::Break(());
        }
        ControlFlow::Continue(())
    }
}

impl Handler for Planner {
    type Config = Config;
    type Inputs = Inputs;
    /// The protective stop that ended the mission, if one did.
    type Output = Option<StopReport>;
    type Error = ProcessError;

    fn start(config: Config, bus: &Bus, _realtime: bool) -> Result<(Self, Inputs), ProcessError> {
        let targets = bus.publisher::<JointTarget>(Stream::JointTarget)?;
        // Only lockstep reads the estimates back. The statuses say when the supervisor stops the
        // arm; in real time they are only polled at each tick, so they wake nothing.
        let estimates = match config.lockstep {
            true => Some(bus.subscriber_with_buffer(Stream::JointEstimate, bus::MAX_BUFFER)?),
            false => None,
        };
        let reports = match config.lockstep && config.recorder_ack {
            true => Some(bus.subscriber_with_buffer(Stream::RecorderReport, bus::MAX_BUFFER)?),
            false => None,
        };
        let statuses = match config.lockstep {
            true => bus.subscriber_with_buffer(Stream::Status, bus::MAX_BUFFER)?,
            false => bus.observer_with_buffer(Stream::Status, bus::MAX_BUFFER)?,
        };
        let phase = match config.targets.len() == 0 {
            true => Phase::Done,
            false => Phase::Sending,
        };
        let planner = Planner {
            config,
            targets,
            phase,
            started: Instant::now(),
            sent: 0,
            estimated: None,
            heard: Heard::default(),
        };
        Ok((
            planner,
            Inputs {
                estimates,
                reports,
                statuses,
            },
        ))
    }

    fn begin(&mut self, inputs: &Inputs, ctx: &mut Context) -> Result<(), ProcessError> {
        self.started = Instant::now();
        if self.config.lockstep {
            // The first window goes out before anything can come back (what comes next is in
            // the phase).
            let _ = self.in_lockstep(inputs, ctx)?;
        }
        Ok(())
    }

    fn schedule(&self) -> Schedule {
        match self.phase {
            Phase::Sending if !self.config.lockstep => Schedule::Clock,
            Phase::Sending | Phase::Holding(_) => Schedule::Events,
            Phase::Done => Schedule::Done,
        }
    }

    fn watch<'a>(&self, inputs: &'a Inputs, waiter: &mut Waiter<'a>) {
        if let Some(e) = &inputs.estimates {
            waiter.watch(e);
        }
        if let Some(r) = &inputs.reports {
            waiter.watch(r);
        }
        waiter.watch(&inputs.statuses);
        if let Phase::Holding(_) = self.phase {
            waiter.set_interval(HELD_POLL);
        }
    }

    /// Each target goes out `lead` ahead of its time; the drives hold it until then.
    fn due(&self) -> Instant {
        let t = self.config.targets.t(self.sent as usize).unwrap_or(0.0);
        self.started + Duration::from_secs_f64((t - self.config.lead).max(0.0))
    }

    fn process(
        &mut self,
        inputs: &Inputs,
        _event: Event,
        ctx: &mut Context,
    ) -> Result<ControlFlow<()>, ProcessError> {
        match self.phase {
            Phase::Sending if self.config.lockstep => self.in_lockstep(inputs, ctx),
            Phase::Sending => self.on_deadline(inputs, ctx),
            Phase::Holding(_) => Ok(self.on_holding(inputs)),
            Phase::Done => Ok(ControlFlow::Break(())),
        }
    }

    fn finish(
        &mut self,
        _inputs: &Inputs,
        ended: Result<Ended, ProcessError>,
        _ctx: &mut Context,
    ) -> Result<Option<StopReport>, ProcessError> {
        ended.map(|_| self.heard.stop)
    }

    /// The end of what was sent: the stamp of the tick after the last one.
    fn final_stamp_ns(&self) -> u64 {
        match &self.config.targets {
            Targets::Recorded { targets, rate_hz } => {
                let first = targets.first().map_or(0, |t| t.stamp_ns);
                first + scenario::tick_stamp_ns(self.sent, *rate_hz)
            }
            Targets::Plan(_) => scenario::tick_stamp_ns(self.sent, self.config.targets.rate_hz()),
        }
    }
}

/// Runs the mission once, then returns (or earlier on SIGINT/SIGTERM, or on a protective
/// stop). With `replay`, the targets are a recording's instead of the plan's: sent in their
/// recorded order at their recorded mission times (`ReplayError` if the file cannot be read).
pub fn run_args(
    args: &scenario::ProcessArgs,
    recorder_ack: bool,
    replay: Option<&std::path::Path>,
) -> Result<(), ProcessError> {
    let sc = args.load()?;
    let targets = match replay {
        Some(path) => {
            let targets = recorded_targets(path)?;
            tracing::info!("replaying {} targets of {}", targets.len(), path.display());
            Targets::Recorded {
                targets,
                rate_hz: args.rate(),
            }
        }
        None => {
            // Said before anything moves: a mission that cannot be done is refused here. What
            // was checked is what is sent.
            let checked = plan(&sc, args.rate())?;
            tracing::info!(
                "mission checked: {} ticks, least clearance {:.3} mm",
                checked.summary.ticks,
                checked.summary.min_clearance.value_mm
            );
            Targets::Plan(Box::new(checked))
        }
    };
    // Real time after the plan: checking it is a burst of computation the rest of the machine
    // should share in; sending it is what must keep time.
    let setup = Setup::new(Process::Planner, &args.run)
        .realtime(args.realtime_priority(&sc, scenario::RealtimeRole::Planner))
        .cpus_awake(args.cpus_awake(&sc));
    let config = Config {
        targets,
        lockstep: args.lockstep,
        recorder_ack,
        lead: sc.config.control.lead_ms * 1e-3,
    };
    match node::run::<Planner>(&setup, config)? {
        Some(stop) => Err(ProcessError::ProtectiveStop(stop)),
        None => Ok(()),
    }
}

/// Every `/arm/joint_target` sample of the recording at `path`, in log-time order.
pub fn recorded_targets(path: &std::path::Path) -> Result<Vec<JointTarget>, ProcessError> {
    let failed = |e: analysis::AnalysisError| ProcessError::Replay {
        path: path.to_path_buf(),
        line: analysis::one_line(&e),
    };
    let file = std::fs::File::open(path).map_err(|e| ProcessError::Replay {
        path: path.to_path_buf(),
        line: e.to_string(),
    })?;
    let options = analysis::replay::ReplayOptions {
        streams: vec![Stream::JointTarget],
        ..Default::default()
    };
    let mut replay = analysis::replay::Replay::new(std::io::BufReader::new(file), options);
    let mut targets = Vec::new();
    while let Some(r) = replay.next_sample().map_err(failed)? {
        if let bus::Decoded::JointTarget(t) = r.sample {
            targets.push(t);
        }
    }
    if let Some(analysis::Completeness::Incomplete(i)) = replay.completeness() {
        tracing::warn!("{}: incomplete: {i}", path.display());
    }
    Ok(targets)
}
