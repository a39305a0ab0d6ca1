//! The decoupler process: joint targets → guarded cable commands with feedback on the measured
//! cables, measured cable states → joint estimates judged by the supervisor, and the protective
//! stop.
//!
//! Each target becomes the plan at its tick: Eq. 13 of its angles and the cable rates of its
//! joint rates, remembered by tick. Its command is that plan plus the feedback's correction, so
//! the measured cables follow the plan at every tick's mission time. Each cable state is solved
//! back to the pose, scored against the plan at the state's own mission time and shown to the
//! supervisor, and its error feeds the integral.
//!
//! A target that is not finite, lies beyond the joint limits or the stroke, or is faster than
//! the drives is never forwarded. It stops the arm, as does anything the supervisor finds
//! (`crate::supervisor`). On a stop every later command is a hold: the drives brake to rest and
//! hold, the reason goes to `/arm/status` (state `protective stop`), targets are dropped, and once
//! the drives have held still for [`HELD_TICKS`] ticks a second status says so
//! ([`bus::fault::ARM_HELD`]), which the planner waits for before it ends the run.
//!
//! Lockstep: the command of a target goes out only once the drives have answered the one before
//! (the feedback then always uses the state of the tick before, as in real time), so a run is
//! the same every time.

use crate::control::{Controller, DriveLimits, PlanMemory, PlanPoint};
use crate::maps::Estimate;
use crate::maps::{CableFilter, Estimator, Guard, Rejection};
use crate::supervisor::{Observation, Supervisor, Trip};
use bus::{
    command_mode, drive_mode, fault, target_flag, Bus, CableCommand, CableState, JointEstimate,
    JointTarget, Process, Publisher, Stream, Subscriber, Waiter,
};
use kinematics::{Angles, CableChanges, KinError};
use nalgebra::Vector3;
use node::{Context, Ended, Event, Handler, Schedule, Setup};
use scenario::Scenario;
use std::collections::VecDeque;
use std::ops::ControlFlow;
use std::time::{Duration, Instant};

/// Largest misfit of a joint's three measured cables still taken as a pose, m. The encoder's
/// grid and noise leave micrometres; a slipped or broken cable leaves tenths of a millimetre
/// and more.
const TOLERANCE: f64 = 0.3e-3;

/// After a stop: ticks the drives must hold still before the arm is reported held (and, in
/// lockstep, before the decoupler stops answering the drives).
pub const HELD_TICKS: u64 = 20;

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
            (fault::TARGET_BEYOND_STROKE, index_of(name), value_mm * 1e-3)
        }
        Rejection::TooFast {
            name, speed_mm_s, ..
        } => (fault::TARGET_TOO_FAST, index_of(name), speed_mm_s * 1e-3),
        Rejection::Stale { stamp_ns, .. } => (fault::TARGET_TOO_FAST, 0, *stamp_ns as f64 * 1e-9),
    }
}

/// The measured pose as the supervisor judges it: the body's clearance and link and the tip's
/// error, or why the cables fit no pose (the joint, the misfit in m).
fn pose_of(
    estimate: &Result<Estimate, KinError>,
    tip_error: Option<f64>,
) -> Result<(f64, u32, Option<f64>), (u32, f64)> {
    match estimate {
        Ok(e) => Ok((e.clearance, e.link as u32, tip_error)),
        Err(KinError::Inconsistent {
            joint, residual_mm, ..
        }) => Err((*joint as u32, residual_mm * 1e-3)),
        Err(_) => Err((0, f64::NAN)),
    }
}

/// The number at the end of `Theta5` or `DeltaL14`.
fn index_of(name: &str) -> u32 {
    name.trim_start_matches(|c: char| !c.is_ascii_digit())
        .parse()
        .unwrap_or(0)
}

/// After a protective stop.
#[derive(Debug, Clone, Copy)]
struct Stopped {
    trip: Trip,
    /// The tick from which the drives have been held still, once they are.
    held_from: Option<u64>,
    /// The arm is reported held.
    reported: bool,
}

/// What the decoupler reads: the targets and the measured cable states.
struct Inputs {
    targets: Subscriber<JointTarget>,
    states: Subscriber<CableState>,
}

/// Indices of [`Inputs`] in the waiter.
const TARGETS: usize = 0;
const STATES: usize = 1;

/// What the decoupler is made from.
struct Config {
    sc: Scenario,
    lockstep: bool,
    /// Control rate, Hz.
    rate: f64,
}

/// The process's working state between wake-ups.
struct Decoupler {
    lockstep: bool,
    rate: f64,
    guard: Guard,
    filter: CableFilter,
    estimator: Estimator,
    controller: Controller,
    supervisor: Supervisor,
    plan: PlanMemory,
    commands: Publisher<CableCommand>,
    estimates: Publisher<JointEstimate>,
    /// Lockstep: targets waiting for the drives to answer the command before.
    pending: VecDeque<JointTarget>,
    /// Lockstep: commands sent that the drives have not answered yet.
    in_flight: u64,
    last_target: Option<JointTarget>,
    last_state_tick: Option<u64>,
    last_estimate: Option<JointEstimate>,
    /// When the last target and the last state arrived (real time, for the stale check).
    target_seen: Option<Instant>,
    state_seen: Option<Instant>,
    /// The mission's last target has come: silence is no fault from then on.
    finished: bool,
    stopped: Option<Stopped>,
    /// Counts for the log, which reports every 1000th.
    failures: u64,
}

impl Decoupler {
    fn new(config: &Config, bus: &Bus) -> Result<Decoupler, ProcessError> {
        let sc = &config.sc;
        let drives = &sc.config.drives;
        let limits = DriveLimits {
            speed: drives.max_speed_mm_s * 1e-3,
            accel: drives.max_accel_mm_s2 * 1e-3,
        };
        // In lockstep the targets come in order, not ahead of their time.
        let lead = match config.lockstep {
            true => 0.0,
            false => sc.config.control.lead_ms * 1e-3,
        };
        let dt = 1.0 / config.rate;
        Ok(Decoupler {
            lockstep: config.lockstep,
            rate: config.rate,
            guard: Guard::new(sc.robot.clone(), limits.speed, drives.stroke_mm * 1e-3),
            filter: CableFilter::new(sc.config.control.cable_filter_ms * 1e-3, dt),
            estimator: Estimator::new(sc.robot.clone(), sc.tank.clone(), TOLERANCE),
            controller: Controller::new(&sc.config.control, limits, dt),
            supervisor: Supervisor::new(&sc.config.limits, lead),
            plan: PlanMemory::new(),
            commands: bus.publisher::<CableCommand>(Stream::CableCommand)?,
            estimates: bus.publisher::<JointEstimate>(Stream::JointEstimate)?,
            pending: VecDeque::new(),
            in_flight: 0,
            last_target: None,
            last_state_tick: None,
            last_estimate: None,
            target_seen: None,
            state_seen: None,
            finished: false,
            stopped: None,
            failures: 0,
        })
    }

    fn dt(&self) -> f64 {
        1.0 / self.rate
    }

    fn on_target(&mut self, t: JointTarget, ctx: &mut Context) -> Result<(), ProcessError> {
        self.target_seen = Some(Instant::now());
        if self.stopped.is_some() {
            return Ok(());
        }
        if self.lockstep {
            // Taken in order, one command in flight at a time (`pump`).
            self.pending.push_back(t);
            return self.pump(ctx);
        }
        self.take(t, ctx)
    }

    /// A target's turn: the guard, then its command; or the stop.
    fn take(&mut self, t: JointTarget, ctx: &mut Context) -> Result<(), ProcessError> {
        let q = Angles::from_column_slice(&t.q);
        let qd = Angles::from_column_slice(&t.qd);
        match self.guard.command(&q, &qd, t.stamp_ns) {
            Ok((dl, rate)) => {
                self.plan.insert(PlanPoint {
                    tick: scenario::stamp_tick(t.stamp_ns, self.rate),
                    dl,
                    rate,
                    tip: Vector3::from_column_slice(&t.tip_target),
                });
                self.finished |= t.flags & target_flag::LAST != 0;
                self.last_target = Some(t);
                self.send(&t, ctx)
            }
            Err(r) => {
                tracing::warn!("target {} refused: {r}", t.seq);
                let (fault, detail, value) = fault_of(&r);
                let trip = Trip {
                    fault,
                    detail,
                    value,
                    stamp_ns: t.stamp_ns,
                };
                match self.supervisor.trip(trip) {
                    Some(trip) => self.stop(trip, ctx),
                    None => Ok(()),
                }
            }
        }
    }

    /// The command of a target: its plan plus the feedback.
    fn send(&mut self, t: &JointTarget, ctx: &mut Context) -> Result<(), ProcessError> {
        let tick = scenario::stamp_tick(t.stamp_ns, self.rate);
        let Some(plan) = self.plan.at(tick, self.dt()) else {
            return Ok(());
        };
        let (dl, rate, offset) = self.controller.command(&plan);
        self.commands.publish(|c| {
            c.stamp_ns = t.stamp_ns;
            c.target_seq = t.seq;
            c.dl.copy_from_slice(dl.as_slice());
            c.rate.copy_from_slice(rate.as_slice());
            c.offset.copy_from_slice(offset.as_slice());
            c.mode = command_mode::TRACK;
        })?;
        self.in_flight += 1;
        ctx.beat_due(t.stamp_ns)?;
        Ok(())
    }

    /// A hold command, for the tick after the last state.
    fn hold(&mut self, ctx: &mut Context) -> Result<(), ProcessError> {
        let Some(stop) = self.stopped else {
            return Ok(());
        };
        let tick = self.last_state_tick.map_or(0, |t| t + 1);
        let stamp_ns = scenario::tick_stamp_ns(tick, self.rate);
        let target_seq = self.last_target.map_or(0, |t| t.seq);
        let dl = self.guard.last_command();
        self.commands.publish(|c| {
            c.stamp_ns = stamp_ns;
            c.target_seq = target_seq;
            c.dl.copy_from_slice(dl.as_slice());
            c.mode = command_mode::HOLD;
            c.fault = stop.trip.fault;
        })?;
        self.in_flight += 1;
        ctx.beat_due(stamp_ns)?;
        Ok(())
    }

    /// Lockstep: sends what may go now, one command in flight at a time.
    fn pump(&mut self, ctx: &mut Context) -> Result<(), ProcessError> {
        if !self.lockstep {
            return Ok(());
        }
        while self.in_flight == 0 {
            match self.stopped {
                Some(s) => {
                    let done = s.reported;
                    if !done {
                        self.hold(ctx)?;
                    }
                    break;
                }
                None => match self.pending.pop_front() {
                    Some(t) => self.take(t, ctx)?,
                    None => break,
                },
            }
        }
        Ok(())
    }

    fn stop(&mut self, trip: Trip, ctx: &mut Context) -> Result<(), ProcessError> {
        // On /arm/status, which the launcher and every monitor report: a log line at info.
        tracing::info!(
            "protective stop at {:.3} s: {}",
            trip.stamp_ns as f64 * 1e-9,
            trip.describe()
        );
        self.stopped = Some(Stopped {
            trip,
            held_from: None,
            reported: false,
        });
        self.pending.clear();
        ctx.protective_stop(trip.stamp_ns, trip.fault, trip.detail, trip.value)?;
        if !self.lockstep {
            self.hold(ctx)?;
        }
        Ok(())
    }

    /// A measured state: the cables filtered and solved back to the pose, the estimate sent, the
    /// supervisor's judgement, the feedback; after a stop, whether the arm is held.
    fn on_state(&mut self, s: CableState, ctx: &mut Context) -> Result<(), ProcessError> {
        self.state_seen = Some(Instant::now());
        self.in_flight = self.in_flight.saturating_sub(1);
        let tick = scenario::stamp_tick(s.stamp_ns, self.rate);
        self.last_state_tick = Some(tick);
        let dl = CableChanges::from_column_slice(&s.dl);
        let rate = CableChanges::from_column_slice(&s.rate);
        // The cables as the readings and the rates say together: the pose, the tip and the
        // feedback use these; the cable check judges the readings themselves.
        let cables = self.filter.update(tick, &dl, &rate);
        let plan = self.plan.at(tick, self.dt());
        let error = plan.map(|p| p.dl - cables);
        let estimate = self.estimator.estimate(&cables);
        let tip_error = match (&estimate, plan) {
            (Ok(e), Some(p)) => Some((e.tip - p.tip).norm()),
            _ => None,
        };
        // The estimate goes out first: the supervisor and the feedback change nothing in it.
        let pose = pose_of(&estimate, tip_error);
        let cable_error = plan.map_or(0.0, |p| (p.dl - dl).abs().max());
        let est = self.estimate_of(&s, estimate, tip_error, cable_error);
        self.estimates.send(&est)?;
        self.last_estimate = Some(est);
        let obs = Observation {
            plan_gap: self.plan_gap(tick),
            stamp_ns: s.stamp_ns,
            drive_faults: s.faults,
            fault_cables: s.fault_cables,
            dl,
            rate,
            plan: plan.map(|p| (p.dl, p.rate)),
            pose,
        };
        if let Some(trip) = self.supervisor.observe(&obs) {
            self.stop(trip, ctx)?;
        } else if self.stopped.is_none() {
            if let Some(e) = &error {
                self.controller.measured(e);
            }
        }
        self.after_stop(&s, tick, ctx)?;
        self.pump(ctx)?;
        // Off the hop: the next state's solve, linearised at this one's pose.
        self.estimator.prepare();
        Ok(())
    }

    /// How far the drives at `tick` are past the newest target while the mission runs, s.
    fn plan_gap(&self, tick: u64) -> f64 {
        match self.plan.latest() {
            Some(latest) if !self.finished && tick > latest => (tick - latest) as f64 * self.dt(),
            _ => 0.0,
        }
    }

    /// The estimate of state `s`: its pose, or, where the cables fit none, the last good pose
    /// marked with this state's seq.
    fn estimate_of(
        &mut self,
        s: &CableState,
        estimate: Result<Estimate, KinError>,
        tip_error: Option<f64>,
        cable_error: f64,
    ) -> JointEstimate {
        match estimate {
            Ok(e) => {
                let mut out = JointEstimate {
                    state_seq: s.seq,
                    stamp_ns: s.stamp_ns,
                    tip_error: tip_error.unwrap_or(0.0),
                    clearance: e.clearance,
                    cable_error,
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
                // Keep the stream going with the last good pose, marked by this state's seq.
                let mut out = self
                    .last_estimate
                    .unwrap_or_else(bytemuck::Zeroable::zeroed);
                out.state_seq = s.seq;
                out.stamp_ns = s.stamp_ns;
                out.cable_error = cable_error;
                out
            }
        }
    }

    /// After a stop: the arm is reported held once the drives have held still for
    /// [`HELD_TICKS`]; in real time every state is answered with a hold.
    fn after_stop(
        &mut self,
        s: &CableState,
        tick: u64,
        ctx: &mut Context,
    ) -> Result<(), ProcessError> {
        let Some(mut stop) = self.stopped else {
            return Ok(());
        };
        if s.mode == drive_mode::HELD {
            let from = *stop.held_from.get_or_insert(tick);
            if !stop.reported && tick >= from + HELD_TICKS {
                stop.reported = true;
                let to_rest =
                    from.saturating_sub(scenario::stamp_tick(stop.trip.stamp_ns, self.rate)) as f64
                        * self.dt();
                tracing::info!("the arm is held, {:.0} ms after the stop", to_rest * 1e3);
                ctx.fault(s.stamp_ns, fault::ARM_HELD, 0, to_rest)?;
            }
        } else {
            stop.held_from = None;
        }
        self.stopped = Some(stop);
        if !self.lockstep {
            self.hold(ctx)?;
        }
        Ok(())
    }

    /// Real time: the cable states have had nothing for a while.
    fn on_silence(&mut self, ctx: &mut Context) -> Result<(), ProcessError> {
        // Only while a mission runs: from its first target to its last.
        let (Some(seen), Some(_)) = (self.state_seen, self.target_seen) else {
            return Ok(());
        };
        if self.finished || self.stopped.is_some() {
            return Ok(());
        }
        let stamp_ns = self
            .last_state_tick
            .map_or(0, |t| scenario::tick_stamp_ns(t, self.rate));
        let silent = seen.elapsed().as_secs_f64();
        if let Some(trip) =
            self.supervisor
                .silent(Stream::CableState.index() as u32, silent, stamp_ns)
        {
            self.stop(trip, ctx)?;
        }
        Ok(())
    }

    /// Every state that has arrived; whether there was one.
    fn take_states(&mut self, inputs: &Inputs, ctx: &mut Context) -> Result<bool, ProcessError> {
        let mut got = false;
        while let Some(s) = inputs.states.try_recv() {
            got = true;
            self.on_state(s, ctx)?;
        }
        Ok(got)
    }
}

impl Handler for Decoupler {
    type Config = Config;
    type Inputs = Inputs;
    type Output = ();
    type Error = ProcessError;

    fn start(config: Config, bus: &Bus, _realtime: bool) -> Result<(Self, Inputs), ProcessError> {
        // The largest buffers: a decoupler descheduled for a few ticks catches up, it does not
        // lose targets.
        let inputs = Inputs {
            targets: bus.subscriber_with_buffer(Stream::JointTarget, bus::MAX_BUFFER)?,
            states: bus.subscriber_with_buffer(Stream::CableState, bus::MAX_BUFFER)?,
        };
        Ok((Decoupler::new(&config, bus)?, inputs))
    }

    fn schedule(&self) -> Schedule {
        Schedule::Events
    }

    fn watch<'a>(&self, inputs: &'a Inputs, waiter: &mut Waiter<'a>) {
        // Silent targets show as the plan running out under the drives (`Supervisor::observe`);
        // silent cable states, in real time, as a deadline missed.
        waiter.watch(&inputs.targets);
        if self.lockstep {
            waiter.watch(&inputs.states);
        } else {
            let stale = Duration::from_secs_f64(self.supervisor.stale_after());
            waiter.watch_with_deadline(&inputs.states, stale);
        }
    }

    fn process(
        &mut self,
        inputs: &Inputs,
        event: Event,
        ctx: &mut Context,
    ) -> Result<ControlFlow<()>, ProcessError> {
        match event {
            Event::Data(TARGETS) => {
                while let Some(t) = inputs.targets.try_recv() {
                    self.on_target(t, ctx)?;
                }
            }
            Event::Data(STATES) => {
                self.take_states(inputs, ctx)?;
            }
            // Whatever came meanwhile first: the decoupler itself may have been held off the
            // processor, not the drives.
            Event::Missed(STATES) => {
                let got = self.take_states(inputs, ctx)?;
                if !got {
                    self.on_silence(ctx)?;
                }
            }
            _ => {}
        }
        Ok(ControlFlow::Continue(()))
    }

    fn finish(
        &mut self,
        _inputs: &Inputs,
        ended: Result<Ended, ProcessError>,
        _ctx: &mut Context,
    ) -> Result<(), ProcessError> {
        tracing::info!(
            "{} estimates, {} of them from the tangent of the last pose, {} not decoupled",
            self.estimates.next_seq(),
            self.estimator.from_tangent(),
            self.failures
        );
        ended.map(drop)
    }
}

/// Runs until SIGINT or SIGTERM.
pub fn run_args(args: &scenario::ProcessArgs) -> Result<(), ProcessError> {
    let sc = args.load()?;
    let setup = Setup::new(Process::Decoupler, &args.run)
        .realtime(args.realtime_priority(&sc, scenario::RealtimeRole::Decoupler))
        .cpus_awake(args.cpus_awake(&sc));
    let config = Config {
        sc,
        lockstep: args.lockstep,
        rate: args.rate(),
    };
    node::run::<Decoupler>(&setup, config)
}
