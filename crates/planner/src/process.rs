//! The planner process: the mission checked whole before anything moves, then resolved online,
//! one joint target per control tick.
//!
//! Real time: a target every 1/rate s, on deadlines measured from the start (no drift). Lockstep:
//! as fast as the slowest stage, never more than a window of targets ahead of the estimates
//! coming back (and, with `recorder_ack`, of the recorder's acknowledgements), so no reader ever
//! overflows; every stage takes its samples in order, so the run is deterministic.

use crate::mission::Mission;
use crate::plan::plan;
use crate::resolver::{Resolver, ResolverGains};
use bus::report::Reporter;
use bus::{
    stop_requested, wait_any, Bus, JointEstimate, JointTarget, Listens, Process, ProcessState,
    Status, Stream, WaitOutcome,
};
use std::time::{Duration, Instant};

/// In lockstep, how many targets may be in flight ahead of the slowest reader (below the
/// readers' buffer of `bus::MAX_BUFFER`).
const WINDOW: u64 = 16;

/// Takes in the estimates and the recorder's acknowledgements that have arrived: the seq of the
/// last estimate, and the last estimate seq the recorder has written.
fn drain(
    estimates: &bus::Subscriber<JointEstimate>,
    statuses: &bus::Subscriber<Status>,
    estimated: &mut Option<u64>,
    recorded: &mut Option<u64>,
) {
    while let Some(e) = estimates.try_recv() {
        *estimated = Some(e.seq);
    }
    while let Some(s) = statuses.try_recv() {
        if s.process == Process::Monitor.code() && s.value.is_finite() {
            *recorded = Some(s.value as u64);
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
}

/// Runs the mission once, then returns (or earlier on SIGINT/SIGTERM).
pub fn run_args(args: &scenario::ProcessArgs, recorder_ack: bool) -> Result<(), ProcessError> {
    let sc = args.load()?;
    let rate = args.rate;
    // Said before anything moves: a mission that cannot be done is refused here.
    let checked = plan(&sc, rate)?;
    tracing::info!(
        "mission checked: {} ticks, least clearance {:.3} mm",
        checked.summary.ticks,
        checked.summary.min_clearance.value_mm
    );
    let mission = Mission::new(&sc).map_err(crate::plan::PlanError::from)?;
    let bus = Bus::open(&args.run, "planner")?;
    let mut targets = bus.publisher::<JointTarget>(Stream::JointTarget)?;
    // Only lockstep reads the estimates and acknowledgements back. In real time a reader that
    // never reads would still cost every publisher a notification and an overflow per sample.
    let feedback = if args.lockstep {
        Some((
            bus.subscriber_with_buffer::<JointEstimate>(Stream::JointEstimate, bus::MAX_BUFFER)?,
            bus.subscriber_with_buffer::<Status>(Stream::Status, bus::MAX_BUFFER)?,
        ))
    } else {
        None
    };
    let mut report = Reporter::new(&bus, Process::Planner)?;
    report.state(ProcessState::Running, 0)?;
    let gains = ResolverGains {
        cable_stroke: sc.config.limits.cable_stroke_mm * 1e-3,
        ..ResolverGains::default()
    };
    let mut resolver = Resolver::new(sc.robot.clone(), sc.tank.clone(), gains, mission.start_q);
    let dt = 1.0 / rate;
    let n = checked.ticks.len();
    if !args.lockstep {
        // The ticks are timed sleeps: wake at the deadline, not up to 50 µs after it.
        bus::tight_timer_slack();
    }
    let start = Instant::now();
    let (mut estimated, mut recorded) = (None::<u64>, None::<u64>);
    for k in 0..n {
        if stop_requested() {
            break;
        }
        let t = k as f64 / rate;
        let (q, qd) = if k == 0 {
            (mission.start_q, kinematics::Angles::zeros())
        } else {
            let now = mission.reference((k - 1) as f64 / rate).pos;
            let next = mission.reference(t).pos;
            let tick = resolver.step(&now, &next, dt);
            (tick.q, tick.qd)
        };
        let tip = mission.reference(t).pos;
        if !args.lockstep {
            // Sleep in the node, so SIGINT or SIGTERM ends the run at once.
            let due = start + Duration::from_secs_f64(t);
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                if !bus.sleep(wait) {
                    break;
                }
            }
        }
        if let Some((estimates, statuses)) = &feedback {
            // Flow control: at most WINDOW targets ahead of the pipeline's estimates and of the
            // recorder's acknowledgements, well inside every reader's buffer, so nothing is
            // ever dropped. Every stage handles its samples in order, so the run stays
            // deterministic however the stages interleave.
            let k = k as u64;
            let behind = |seen: Option<u64>| seen.map_or(k, |s| k.saturating_sub(s + 1));
            loop {
                drain(estimates, statuses, &mut estimated, &mut recorded);
                let free =
                    behind(estimated) < WINDOW && (!recorder_ack || behind(recorded) < WINDOW);
                if free || stop_requested() {
                    break;
                }
                let subs: [&dyn Listens; 2] = [estimates, statuses];
                if let WaitOutcome::Signal = wait_any(&subs, Duration::from_millis(100))? {
                    break;
                }
            }
        }
        let stamp_ns = (k as u64 * 1_000_000_000) / rate as u64;
        targets.publish(|s| {
            s.stamp_ns = stamp_ns;
            s.q.copy_from_slice(q.as_slice());
            s.qd.copy_from_slice(qd.as_slice());
            s.tip_target.copy_from_slice(tip.as_slice());
        })?;
        report.beat_due(stamp_ns)?;
    }
    if let Some((estimates, statuses)) = feedback.as_ref().filter(|_| n > 0) {
        // The last targets are still in flight: wait for them to come back and be recorded.
        let last = n as u64 - 1;
        loop {
            drain(estimates, statuses, &mut estimated, &mut recorded);
            let done = estimated.is_some_and(|e| e >= last)
                && (!recorder_ack || recorded.is_some_and(|r| r >= last));
            if done || stop_requested() {
                break;
            }
            let subs: [&dyn Listens; 2] = [estimates, statuses];
            if let WaitOutcome::Signal = wait_any(&subs, Duration::from_millis(100))? {
                break;
            }
        }
    }
    report.state(
        ProcessState::Stopped,
        (n as u64 * 1_000_000_000) / rate as u64,
    )?;
    Ok(())
}
