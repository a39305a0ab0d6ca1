//! The decoupler process: joint targets → guarded cable commands, measured cable states → joint
//! estimates (the paper's check, live).
//!
//! A target that is not finite, lies beyond the joint limits or the stroke, or jumps faster than
//! the drives can follow is never forwarded: the last good command is sent again in its place
//! (answering that target's seq, so a lockstep run keeps going) and a fault goes to `/arm/status`.

use crate::maps::{Estimator, Guard, Rejection};
use bus::report::Reporter;
use bus::{
    fault, Bus, CableCommand, CableState, JointEstimate, JointTarget, Process, ProcessState,
    Stream, Waiter, Wake,
};
use kinematics::{Angles, CableChanges};
use nalgebra::Vector3;
use std::collections::VecDeque;
use std::ops::ControlFlow;

/// How many recent commands are remembered to find the target a cable state answers.
const MEMORY: usize = 256;

/// Largest misfit of a joint's three measured cables still taken as a pose, m. The encoder's
/// grid leaves micrometres, but the drives' lag does not move a joint's three cables in step (each
/// lags by its own speed times τ), which leaves up to about 0.1 mm on the mission; a slipped or
/// broken cable leaves millimetres.
const TOLERANCE: f64 = 0.3e-3;

/// Why the process stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum ProcessError {
    #[error(transparent)]
    Bus(#[from] bus::BusError),
    #[error(transparent)]
    Scenario(#[from] scenario::ScenarioError),
}

fn fault_of(r: &Rejection) -> (u32, u32, f64) {
    match r {
        Rejection::NonFinite(i) => (fault::TARGET_NON_FINITE, *i as u32, f64::NAN),
        Rejection::BeyondLimit {
            name, value_deg, ..
        } => (
            fault::TARGET_BEYOND_LIMIT,
            index_of(name),
            value_deg.to_radians(),
        ),
        Rejection::BeyondStroke { name, value_mm, .. } => {
            (fault::TARGET_BEYOND_LIMIT, index_of(name), value_mm * 1e-3)
        }
        Rejection::TooFast {
            name, speed_mm_s, ..
        } => (fault::TARGET_TOO_FAST, index_of(name), speed_mm_s * 1e-3),
        Rejection::Stale { stamp_ns, .. } => (fault::TARGET_TOO_FAST, 0, *stamp_ns as f64 * 1e-9),
    }
}

/// The number at the end of `Theta5` or `DeltaL14`.
fn index_of(name: &str) -> u32 {
    name.trim_start_matches(|c: char| !c.is_ascii_digit())
        .parse()
        .unwrap_or(0)
}

/// The process's working state between wake-ups.
struct Node {
    guard: Guard,
    estimator: Estimator,
    commands: bus::Publisher<CableCommand>,
    estimates: bus::Publisher<JointEstimate>,
    report: Reporter,
    /// (command seq, tip target) of recent commands, to score each state against its target.
    sent: VecDeque<(u64, Vector3<f64>)>,
    last_estimate: Option<JointEstimate>,
    /// Counts for the log, which reports every 1000th.
    refusals: u64,
    failures: u64,
}

impl Node {
    fn on_target(&mut self, t: JointTarget) -> Result<(), ProcessError> {
        let q = Angles::from_column_slice(&t.q);
        let dl = match self.guard.command(&q, t.stamp_ns) {
            Ok(dl) => dl,
            Err(r) => {
                let (code, detail, value) = fault_of(&r);
                if self.refusals.is_multiple_of(1000) {
                    tracing::warn!(
                        "target {} refused ({} so far): {r}",
                        t.seq,
                        self.refusals + 1
                    );
                }
                self.refusals += 1;
                self.report.fault(t.stamp_ns, code, detail, value)?;
                self.guard.last_command()
            }
        };
        let seq = self.commands.publish(|c| {
            c.stamp_ns = t.stamp_ns;
            c.target_seq = t.seq;
            c.dl.copy_from_slice(dl.as_slice());
        })?;
        if self.sent.len() == MEMORY {
            self.sent.pop_front();
        }
        self.sent
            .push_back((seq, Vector3::from_column_slice(&t.tip_target)));
        self.report.beat_due(t.stamp_ns)?;
        Ok(())
    }

    fn on_state(&mut self, s: CableState) -> Result<(), ProcessError> {
        let dl = CableChanges::from_column_slice(&s.dl);
        let target = self
            .sent
            .iter()
            .rev()
            .find(|(seq, _)| *seq == s.command_seq)
            .map(|(_, tip)| *tip);
        let est = match self.estimator.estimate(&dl) {
            Ok(e) => {
                let mut out = JointEstimate {
                    state_seq: s.seq,
                    stamp_ns: s.stamp_ns,
                    tip_error: target.map(|t| (e.tip - t).norm()).unwrap_or(0.0),
                    clearance: e.clearance,
                    ..bytemuck::Zeroable::zeroed()
                };
                out.q.copy_from_slice(e.q.as_slice());
                out.tip.copy_from_slice(e.tip.as_slice());
                out
            }
            Err(e) => {
                if self.failures.is_multiple_of(1000) {
                    tracing::warn!(
                        "cable state {} not decoupled ({} so far): {e}",
                        s.seq,
                        self.failures + 1
                    );
                }
                self.failures += 1;
                self.report
                    .fault(s.stamp_ns, fault::DECOUPLING_FAILED, s.seq as u32, 0.0)?;
                // Keep the stream going with the last good pose, marked by this state's seq.
                let mut out = self
                    .last_estimate
                    .unwrap_or_else(bytemuck::Zeroable::zeroed);
                out.state_seq = s.seq;
                out.stamp_ns = s.stamp_ns;
                out
            }
        };
        self.estimates.send(&est)?;
        self.last_estimate = Some(est);
        Ok(())
    }
}

/// Runs until SIGINT or SIGTERM.
pub fn run_args(args: &scenario::ProcessArgs) -> Result<(), ProcessError> {
    let sc = args.load()?;
    let bus = Bus::open(&args.run, "decoupler")?;
    // The largest buffers: a decoupler descheduled for a few ticks catches up, it does not lose
    // targets.
    let targets =
        bus.subscriber_with_buffer::<JointTarget>(Stream::JointTarget, bus::MAX_BUFFER)?;
    let states = bus.subscriber_with_buffer::<CableState>(Stream::CableState, bus::MAX_BUFFER)?;
    let drives = &sc.config.drives;
    let mut node = Node {
        guard: Guard::new(
            sc.robot.clone(),
            drives.max_speed_mm_s * 1e-3,
            drives.stroke_mm * 1e-3,
        ),
        estimator: Estimator::new(sc.robot.clone(), sc.tank.clone(), TOLERANCE),
        commands: bus.publisher::<CableCommand>(Stream::CableCommand)?,
        estimates: bus.publisher::<JointEstimate>(Stream::JointEstimate)?,
        report: Reporter::new(&bus, Process::Decoupler)?,
        sent: VecDeque::with_capacity(MEMORY),
        last_estimate: None,
        refusals: 0,
        failures: 0,
    };
    let mut waiter = Waiter::new()?;
    let t_idx = waiter.watch(&targets);
    let s_idx = waiter.watch(&states);
    node.report.state(ProcessState::Running, 0)?;
    let mut failure: Result<(), ProcessError> = Ok(());
    waiter.run(|wake| {
        let mut r = Ok(());
        match wake {
            Wake::Data(i) if i == t_idx => {
                while let Some(t) = targets.try_recv() {
                    r = r.and_then(|_| node.on_target(t));
                }
            }
            Wake::Data(i) if i == s_idx => {
                while let Some(s) = states.try_recv() {
                    r = r.and_then(|_| node.on_state(s));
                }
            }
            _ => {}
        }
        match r {
            Ok(()) => ControlFlow::Continue(()),
            Err(e) => {
                failure = Err(e);
                ControlFlow::Break(())
            }
        }
    })?;
    failure?;
    node.report.state(ProcessState::Stopped, 0)?;
    Ok(())
}
