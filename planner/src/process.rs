//! The planner process: the mission checked whole before anything moves, then resolved online,
//! one joint target per control tick.
//!
//! Real time: a target every 1/rate s, on deadlines measured from the start (no drift), each
//! `[control] lead_ms` before its own mission time. Lockstep:
//! as fast as the slowest stage, never more than a window of targets ahead of the estimates
//! coming back (and, with `recorder_ack`, of the recorder's acknowledgements), so no reader ever
//! overflows; every stage takes its samples in order, so the run is deterministic.

use crate::plan::plan;
use bus::report::Reporter;
use bus::{
    fault, stop_requested, target_flag, wait_any, Bus, JointEstimate, JointTarget, Listens,
    Process, ProcessState, Status, Stream, WaitOutcome,
};
use std::time::{Duration, Instant};

/// In lockstep, how many targets may be in flight ahead of the slowest reader (below the
/// readers' buffer of `bus::MAX_BUFFER`).
const WINDOW: u64 = 16;

/// After a protective stop, how long to wait for the supervisor to report the arm held, s of
/// wall time.
const HELD_TIMEOUT_S: f64 = 5.0;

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

/// What the statuses that have arrived say: the last estimate seq the recorder has written, and
/// the supervisor's stop and whether the arm is held since.
#[derive(Debug, Default)]
struct Heard {
    recorded: Option<u64>,
    stop: Option<StopReport>,
    held: bool,
}

impl Heard {
    fn take(&mut self, s: &Status) {
        if s.process == Process::Monitor.code() && s.value.is_finite() {
            self.recorded = Some(s.value as u64);
        }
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

/// Takes in the estimates and statuses that have arrived: the seq of the last estimate, and
/// what the statuses say.
fn drain(
    estimates: Option<&bus::Subscriber<JointEstimate>>,
    statuses: &bus::Subscriber<Status>,
    estimated: &mut Option<u64>,
    heard: &mut Heard,
) {
    if let Some(estimates) = estimates {
        while let Some(e) = estimates.try_recv() {
            *estimated = Some(e.seq);
        }
    }
    while let Some(s) = statuses.try_recv() {
        heard.take(&s);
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
}

/// Runs the mission once, then returns (or earlier on SIGINT/SIGTERM, or on a protective
/// stop).
pub fn run_args(args: &scenario::ProcessArgs, recorder_ack: bool) -> Result<(), ProcessError> {
    let sc = args.load()?;
    let rate = args.rate;
    // Said before anything moves: a mission that cannot be done is refused here. What was
    // checked is what is sent.
    let checked = plan(&sc, rate)?;
    tracing::info!(
        "mission checked: {} ticks, least clearance {:.3} mm",
        checked.summary.ticks,
        checked.summary.min_clearance.value_mm
    );
    // After the plan: checking it is a burst of computation the rest of the machine should
    // share in; sending it is what must keep time.
    if let Some(priority) = args.realtime_priority(&sc, scenario::RealtimeRole::Planner) {
        realtime::enter("planner", priority, true);
    }
    let bus = Bus::open(&args.run, "planner")?;
    let mut targets = bus.publisher::<JointTarget>(Stream::JointTarget)?;
    // Only lockstep reads the estimates back. The statuses say when the supervisor stops the
    // arm; in real time they are only polled at each tick, so they wake nothing.
    let estimates = if args.lockstep {
        Some(bus.subscriber_with_buffer::<JointEstimate>(Stream::JointEstimate, bus::MAX_BUFFER)?)
    } else {
        None
    };
    let statuses = if args.lockstep {
        bus.subscriber_with_buffer::<Status>(Stream::Status, bus::MAX_BUFFER)?
    } else {
        bus.observer_with_buffer::<Status>(Stream::Status, bus::MAX_BUFFER)?
    };
    let mut report = Reporter::new(&bus, Process::Planner)?;
    report.state(ProcessState::Running, 0)?;
    let ticks = &checked.ticks;
    let n = ticks.len();
    if !args.lockstep {
        // The ticks are timed sleeps: wake at the deadline, not up to 50 µs after it.
        bus::tight_timer_slack();
    }
    let lead = sc.config.control.lead_ms * 1e-3;
    let start = Instant::now();
    let mut estimated = None::<u64>;
    let mut heard = Heard::default();
    let mut sent = 0u64;
    // Waits for an estimate or a status; true on SIGINT or SIGTERM.
    let wait = |estimates: Option<&bus::Subscriber<JointEstimate>>, timeout| {
        let subs: Vec<&dyn Listens> = match estimates {
            Some(e) => vec![e, &statuses],
            None => vec![&statuses],
        };
        wait_any(&subs, timeout).map(|o| matches!(o, WaitOutcome::Signal))
    };
    for (k, tick) in ticks.iter().enumerate() {
        if stop_requested() {
            break;
        }
        if !args.lockstep {
            // Each target goes out `lead` ahead of its time; the drives hold it until then.
            // Sleep in the node, so SIGINT or SIGTERM ends the run at once.
            let due = start + Duration::from_secs_f64((tick.t - lead).max(0.0));
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                if !bus.sleep(wait) {
                    break;
                }
            }
            drain(None, &statuses, &mut estimated, &mut heard);
        } else {
            // Flow control: at most WINDOW targets ahead of the pipeline's estimates and of the
            // recorder's acknowledgements, well inside every reader's buffer, so nothing is
            // ever dropped. Every stage handles its samples in order, so the run stays
            // deterministic however the stages interleave.
            let k = k as u64;
            let behind = |seen: Option<u64>| seen.map_or(k, |s| k.saturating_sub(s + 1));
            loop {
                drain(estimates.as_ref(), &statuses, &mut estimated, &mut heard);
                let free = behind(estimated) < WINDOW
                    && (!recorder_ack || behind(heard.recorded) < WINDOW);
                if free || stop_requested() || heard.stop.is_some() {
                    break;
                }
                if wait(estimates.as_ref(), Duration::from_millis(100))? {
                    break;
                }
            }
        }
        if heard.stop.is_some() {
            break;
        }
        let stamp_ns = scenario::tick_stamp_ns(k as u64, rate);
        let qd = checked.sent_rates(k);
        targets.publish(|s| {
            s.stamp_ns = stamp_ns;
            s.q.copy_from_slice(tick.q.as_slice());
            s.qd.copy_from_slice(qd.as_slice());
            s.tip_target.copy_from_slice(tick.reference.as_slice());
            s.segment = tick.segment as u32;
            s.flags = if k + 1 == n { target_flag::LAST } else { 0 };
        })?;
        sent += 1;
        report.beat_due(stamp_ns)?;
    }
    let end_ns = scenario::tick_stamp_ns(sent, rate);
    if let Some(e) = estimates.as_ref().filter(|_| n > 0 && heard.stop.is_none()) {
        // The last targets are still in flight: wait for them to come back and be recorded.
        let last = n as u64 - 1;
        loop {
            drain(Some(e), &statuses, &mut estimated, &mut heard);
            let done = estimated.is_some_and(|e| e >= last)
                && (!recorder_ack || heard.recorded.is_some_and(|r| r >= last));
            if done || stop_requested() || heard.stop.is_some() {
                break;
            }
            if wait(Some(e), Duration::from_millis(100))? {
                break;
            }
        }
    }
    if heard.stop.is_some() {
        // Stopped: wait until the supervisor has the arm held (and, in lockstep, the recorder
        // has written every estimate), so the run ends with the stop recorded whole.
        let waited = Instant::now();
        report.state(ProcessState::Stopping, end_ns)?;
        loop {
            drain(estimates.as_ref(), &statuses, &mut estimated, &mut heard);
            let recorded = !recorder_ack || heard.recorded >= estimated;
            if (heard.held && recorded)
                || stop_requested()
                || waited.elapsed().as_secs_f64() > HELD_TIMEOUT_S
            {
                break;
            }
            if wait(estimates.as_ref(), Duration::from_millis(20))? {
                break;
            }
        }
    }
    report.state(ProcessState::Stopped, end_ns)?;
    match heard.stop {
        Some(stop) => Err(ProcessError::ProtectiveStop(stop)),
        None => Ok(()),
    }
}
