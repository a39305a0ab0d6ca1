//! The monitor: attaches to a running process set, reports rates, latency, tracking and faults,
//! and records every stream to MCAP.
//!
//! [`run`] opens the bus of a run (the one given, or the only one registered in
//! [`bus::runs`]), subscribes to all five streams with the largest buffer, and sleeps in a
//! [`bus::Waiter`] that wakes on every publish and every 100 ms. Each wake-up drains every
//! subscriber; once a second it reports, and with the terminal view it reads the keys and redraws
//! about ten times a second (never more often, whatever the sample rate). SIGINT or SIGTERM ends
//! it (and so do `q`, `Esc` and Ctrl-C in the terminal view): it drains once more, finishes the
//! recording and prints a [`MonitorSummary`]. Attached without a run id, it also ends when the
//! run's registration goes away.
//!
//! # Recording (`--record FILE.mcap`)
//!
//! Written to the file itself, zstd chunks, empty profile; one schema per stream (ros2msg, see
//! [`bus::Stream::schema_text`]) and one channel (`cdr`) per topic. Each message is
//! [`bus::cdr_payload`] of a sample: `sequence` its `seq` (wrapping at 2³²), `log_time` the
//! wall time it was received (ns, strictly increasing within the file), `publish_time` its
//! `stamp_ns`. A metadata record `run` comes first ([`MonitorOptions::metadata`], plus `run_id`
//! unless given); one named `recording` comes last, with `<topic>.received`, `<topic>.gaps` and
//! `ended`. The open chunk is closed and written out every 0.5 s. A file left by a `kill -9`
//! lacks its summary and end magic, and ends in the chunk that was open: a linear reader that
//! skips the end magic (`mcap::io::MessageReader` with `with_skip_end_magic(true)`) reads every
//! message up to the last closed chunk, and `cablearm recover` also what decompresses of the
//! open one, so the kill loses only what the writer had not yet written out.
//!
//! # Announcement (`--announce`) and acknowledgements (`--ack`)
//!
//! Once subscribed to every stream, an announcing monitor publishes on `/arm/status` one
//! [`bus::Status`] with `process` = monitor, `detail` = its process id and `value` = NaN: a
//! launcher starts the planner only after its recorder's announcement.
//!
//! For each `/arm/joint_estimate` received (and recorded) the monitor publishes on `/arm/status`
//! a [`bus::Status`] with `process` = monitor, `state` = running, `heartbeat` = estimates
//! received so far, `value` = that estimate's `seq`, `stamp_ns` = its `stamp_ns`. A lockstep
//! planner waits for it, so such a run never outruns the recorder. The acks of one wake-up go out
//! once all its samples are drained (draining takes one sample per stream per pass, so no stream
//! starves the others). These statuses are on the bus, so they are recorded too.
//!
//! # Output
//!
//! With `--headless`, or when stdout is not a terminal, stdout gets JSON lines, each with a
//! `kind`: one `"attached"` line (`run`, `node`, `recording`, `ack`) once subscribed, then one
//! `"stats"` line per second ([`StatsLine`] documents every field), and at the end one
//! `"summary"` line ([`MonitorSummary`] with `kind` added). Latencies are receive wall time minus
//! the sample's `publish_time`, in µs, of samples published after the monitor subscribed (a
//! late monitor's first sample of each stream is history, as old as it is).
//!
//! On a terminal without `--headless` the monitor takes the whole screen instead (ratatui on the
//! alternate screen, raw mode) and draws the same statistics about ten times a second:
//!
//! - per stream, in pipeline order: samples received and gaps (live), rate (Hz) and latency
//!   p50/p99/max (µs) of the latest one-second window;
//! - the tip error, latest and largest, and the clearance, latest and least (mm);
//! - the latest estimated joint angles Theta1…Theta20 (`/arm/joint_estimate` `q`, in degrees)
//!   and measured cable changes DeltaL1…DeltaL30 (`/arm/cable_state` `dl`, in mm) as bars
//!   growing from the centre, one row per universal joint, against the joint limit and the
//!   cable stroke ([`Limits`]: from `--scenario FILE.toml`, else ±45° and ±60 mm); a bar within
//!   10 % of its limit is red;
//! - the faults by name, most frequent first; the run, the recording, the time attached, and
//!   `q: quit`.
//!
//! `q`, `Esc` or Ctrl-C (a key in raw mode, not SIGINT) end it like SIGINT, with
//! [`EndReason::Quit`]. The terminal is put back (normal screen, cooked mode, cursor shown) on
//! every way out, an error or a panic included, and then the summary is printed as one line of
//! plain text. If the view cannot be opened, the monitor prints JSON lines instead.

#![warn(missing_docs)]

mod args;
mod record;
mod screen;
mod stats;
mod view;

use std::collections::BTreeMap;
use std::io::{IsTerminal, Write};
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use bus::{
    BusError, CableCommand, CableState, JointEstimate, JointTarget, Process, ProcessState,
    Publisher, Sample, Status, Stream, Subscriber, Waiter, MAX_BUFFER,
};
use serde::Serialize;

pub use args::MonitorArgs;
pub use stats::{Faults, Latency, ProtectiveStop, StreamLine, Tracking};
pub use view::Limits;

use record::{Recorder, WriterPriority, WRITER_NICE};
use screen::Screen;
use stats::{Counts, Stats};
use view::{StreamView, ViewModel};

/// The longest the monitor sleeps: how late a flush or a report can be.
const TICK: Duration = Duration::from_millis(100);
/// How often statistics are reported.
const REPORT_PERIOD: Duration = Duration::from_secs(1);
/// The least time between two draws of the terminal view (about 10 a second): a little under
/// [`TICK`], so that a run with nothing arriving, which wakes the monitor only every tick, is
/// still drawn on each.
const REDRAW_PERIOD: Duration = Duration::from_millis(90);

/// What the monitor does.
#[derive(Debug, Clone, PartialEq)]
pub struct MonitorOptions {
    /// The run to attach to; `None`: the only active run ([`bus::runs::active_runs`]).
    pub run: Option<String>,
    /// Wait for the run to become active (or, with `run` `None`, for one run to be) instead of
    /// refusing.
    pub wait: bool,
    /// Record every stream to this MCAP file (created or overwritten).
    pub record: Option<PathBuf>,
    /// Print JSON lines even on a terminal.
    pub headless: bool,
    /// Acknowledge each joint estimate on `/arm/status` (for a lockstep planner).
    pub ack: bool,
    /// Announce on `/arm/status` once every stream is subscribed (for a launcher); `ack`
    /// announces too.
    pub announce: bool,
    /// Entries of the recording's "run" metadata record (e.g. the run id, the parameters, the
    /// scenario TOML); a later duplicate key wins.
    pub metadata: Vec<(String, String)>,
    /// The iceoryx2 node name of the monitor.
    pub node_name: String,
    /// What the terminal view draws the joint and cable bars against.
    pub limits: Limits,
    /// Read the streams under `SCHED_FIFO` at this priority, memory locked (where permitted);
    /// the file writer then runs under `SCHED_FIFO` 1, below the reads, above normal work.
    pub realtime: Option<i32>,
}

impl Default for MonitorOptions {
    /// Attach to the only active run, no recording, no acks, node name `monitor`, the limits
    /// of the default scenario.
    fn default() -> Self {
        MonitorOptions {
            run: None,
            wait: false,
            record: None,
            headless: false,
            ack: false,
            announce: false,
            metadata: Vec::new(),
            node_name: Process::Monitor.name().into(),
            limits: Limits::default(),
            realtime: None,
        }
    }
}

/// Why the monitor could not run; each message is one line.
#[derive(Debug, thiserror::Error)]
pub enum MonitorError {
    /// No run id was given and no run is registered.
    #[error("no cablearm run is active (--wait waits for one)")]
    NoActiveRun,
    /// The run named is not active.
    #[error(
        "run {run:?} is not active ({}); --wait waits for it",
        match active.is_empty() {
            true => "no run is".to_string(),
            false => format!("active: {}", active.join(", ")),
        }
    )]
    RunNotActive {
        /// The run named.
        run: String,
        /// The runs that are active.
        active: Vec<String>,
    },
    /// No run id was given and several runs are registered.
    #[error("{} runs are active ({}): choose one with --run ID", .0.len(), .0.join(", "))]
    SeveralRuns(Vec<String>),
    /// The bus failed (opening, subscribing, publishing an ack, waiting).
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The MCAP file could not be created or written.
    #[error("cannot record to {}: {reason}", path.display())]
    Record {
        /// The file.
        path: PathBuf,
        /// What failed.
        reason: String,
    },
    /// A `--meta-file` could not be read.
    #[error("cannot read --meta-file {key}={}: {reason}", path.display())]
    MetaFile {
        /// The metadata key.
        key: String,
        /// The file.
        path: PathBuf,
        /// What failed.
        reason: String,
    },
    /// The `--scenario` file could not be read or is not a valid scenario.
    #[error("--scenario {}: {reason}", path.display())]
    Scenario {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
}

impl MonitorError {
    /// Whether the monitor was given bad input (a `--meta-file` or `--scenario` it cannot use, a
    /// run that is not active or is another user's), as opposed to failing while it ran.
    pub fn is_input(&self) -> bool {
        matches!(
            self,
            MonitorError::MetaFile { .. }
                | MonitorError::Scenario { .. }
                | MonitorError::RunNotActive { .. }
                | MonitorError::NoActiveRun
                | MonitorError::SeveralRuns(_)
                | MonitorError::Bus(BusError::NotOwner { .. } | BusError::ForeignFile { .. })
        )
    }
}

/// Why the monitor stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EndReason {
    /// SIGINT or SIGTERM.
    Signal,
    /// The run it attached to through the registry is no longer active.
    RunEnded,
    /// `q`, `Esc` or Ctrl-C in the terminal view.
    Quit,
}

impl EndReason {
    /// `signal`, `run_ended` or `quit`.
    pub fn name(self) -> &'static str {
        match self {
            EndReason::Signal => "signal",
            EndReason::RunEnded => "run_ended",
            EndReason::Quit => "quit",
        }
    }
}

/// One stream in a [`MonitorSummary`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StreamSummary {
    /// Samples received.
    pub received: u64,
    /// Samples lost (sequence gaps).
    pub gaps: u64,
    /// Latency over the whole run (`None` if nothing arrived).
    pub latency_us: Option<Latency>,
}

/// What a monitor run saw, returned by [`run`] (and printed as its last line).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MonitorSummary {
    /// The run attached to.
    pub run: String,
    /// Why the monitor stopped.
    pub ended: EndReason,
    /// Seconds attached.
    pub duration_s: f64,
    /// Per stream, by topic.
    pub streams: BTreeMap<String, StreamSummary>,
    /// Largest tip error against the plan at the same mission time (m), `None` without joint
    /// estimates.
    pub tip_error_max_m: Option<f64>,
    /// RMS of the tip errors (m), `None` without joint estimates.
    pub tip_error_rms_m: Option<f64>,
    /// Least clearance (m), `None` without joint estimates.
    pub clearance_min_m: Option<f64>,
    /// Faults seen.
    pub faults: Faults,
    /// The protective stop the supervisor reported, if one ended the run.
    pub protective_stop: Option<ProtectiveStop>,
    /// Acknowledgements published (0 without `ack`).
    pub acks: u64,
    /// The MCAP file written, if recording.
    pub mcap: Option<PathBuf>,
}

/// One `"stats"` line of the JSON output, printed once a second.
///
/// ```json
/// {"kind":"stats","run":"r1","elapsed_s":3.0,
///  "streams":{"/arm/joint_estimate":{"received":3000,"rate_hz":1000.0,"gaps":0,
///             "latency_us":{"p50":41.0,"p99":97.5,"max":130.2},
///             "latency_run_us":{"p50":40.8,"p99":99.0,"max":410.7}}, …},
///  "tracking":{"tip_error_last_m":0.0012,"tip_error_max_m":0.0031,
///              "clearance_last_m":0.052,"clearance_min_m":0.031},
///  "faults":{"status":{"decoupler: watchdog":1},"cable":{"slack":4}},
///  "acks":3000,"recording":"run.mcap"}
/// ```
#[derive(Debug, Clone, Serialize)]
pub struct StatsLine {
    /// Always `"stats"`.
    pub kind: &'static str,
    /// The run attached to.
    pub run: String,
    /// Seconds since the monitor attached.
    pub elapsed_s: f64,
    /// Every stream, by topic: counts since attaching, the rate and latency since the previous
    /// line, and the latency over the whole run.
    pub streams: BTreeMap<String, StreamLine>,
    /// Tip error and clearance, latest and worst.
    pub tracking: Tracking,
    /// Samples that carried each fault, since attaching.
    pub faults: Faults,
    /// The protective stop, once the supervisor reported one (`null` before).
    pub protective_stop: Option<ProtectiveStop>,
    /// Acknowledgements published so far (0 without `--ack`).
    pub acks: u64,
    /// The MCAP file being written (`null` when not recording).
    pub recording: Option<PathBuf>,
}

/// Runs the monitor until SIGINT/SIGTERM (or, attached through the registry, until the run is
/// no longer active); see the crate docs.
pub fn run(opts: &MonitorOptions) -> Result<MonitorSummary, MonitorError> {
    let (run_id, from_registry) = match &opts.run {
        Some(r) => {
            until_live(r, opts.wait)?;
            (r.clone(), false)
        }
        None => loop {
            match choose_run(bus::runs::active_runs()) {
                Err(MonitorError::NoActiveRun) if opts.wait => std::thread::sleep(WAIT_POLL),
                chosen => break (chosen?, true),
            }
        },
    };
    let realtime = opts
        .realtime
        .is_some_and(|p| realtime::enter("recorder", p, true).is_realtime());
    let bus = bus::Bus::open(&run_id, &opts.node_name)?;
    let subs = Subscribers {
        joint_target: bus.observer_with_buffer(Stream::JointTarget, MAX_BUFFER)?,
        cable_command: bus.observer_with_buffer(Stream::CableCommand, MAX_BUFFER)?,
        cable_state: bus.observer_with_buffer(Stream::CableState, MAX_BUFFER)?,
        joint_estimate: bus.observer_with_buffer(Stream::JointEstimate, MAX_BUFFER)?,
        status: bus.observer_with_buffer(Stream::Status, MAX_BUFFER)?,
    };
    let mut status = match opts.ack || opts.announce {
        true => Some(bus.publisher::<Status>(Stream::Status)?),
        false => None,
    };
    if let Some(p) = &mut status {
        // Announce that every stream is subscribed, so a launcher starts the run only once its
        // recorder misses nothing. `value` is NaN: this acknowledges no estimate.
        p.publish(|s| {
            s.process = Process::Monitor.code();
            s.state = ProcessState::Running.code();
            s.detail = std::process::id();
            s.value = f64::NAN;
        })?;
    }
    // Kept even without acks: a publisher that goes away takes its unread samples with it.
    let ack = opts.ack;
    // Samples published before this are history (the latest of each stream, handed to a new
    // subscriber): recorded and counted, but their age is no delivery latency.
    let attached_ns = wall_ns();
    let recorder = match &opts.record {
        Some(path) => Some(Recorder::create(
            path,
            run_metadata(opts, &run_id),
            if realtime {
                WriterPriority::Fifo(1)
            } else {
                WriterPriority::Nice(WRITER_NICE)
            },
        )?),
        None => None,
    };
    let json = opts.headless || !std::io::stdout().is_terminal();
    let now = Instant::now();
    let mut m = Monitor {
        run_id,
        from_registry,
        stats: Stats::new(),
        recorder,
        status,
        ack,
        attached_ns,
        estimates: 0,
        unacked: Vec::new(),
        acks: 0,
        out: Output::new(json),
        started: now,
        last_report: now,
        last_window: BTreeMap::new(),
        limits: opts.limits,
        last_draw: None,
    };
    m.out
        .attached(&m.run_id, &opts.node_name, opts.record.as_ref(), opts.ack);

    let mut waiter = Waiter::new()?;
    waiter.watch(&subs.joint_target);
    waiter.watch(&subs.cable_command);
    waiter.watch(&subs.cable_state);
    waiter.watch(&subs.joint_estimate);
    waiter.watch(&subs.status);
    waiter.set_interval(TICK);

    let mut failure = None;
    let mut ended = EndReason::Signal;
    let waited = waiter.run(|_| match m.step(&subs) {
        Ok(ControlFlow::Continue(())) => ControlFlow::Continue(()),
        Ok(ControlFlow::Break(reason)) => {
            ended = reason;
            ControlFlow::Break(())
        }
        Err(e) => {
            failure = Some(e);
            ControlFlow::Break(())
        }
    });
    let looped = match (failure, waited) {
        (Some(e), _) => Err(e),
        (None, Err(e)) => Err(e.into()),
        // Take what arrived since the last wake-up, then the last acks (to record them).
        (None, Ok(_)) => m.drain(&subs).and_then(|()| {
            while m.take(&subs.status, |m, s| m.stats.status(s))? {}
            Ok(())
        }),
    };
    // Finish the file even after a failure: it is then readable to the end.
    let finished = m.finish(&subs, ended);
    // Back to the normal screen before anything more is printed (errors included).
    m.out.leave_screen();
    looped?;
    let summary = finished?;
    m.out.summary(&summary);
    Ok(summary)
}

/// How often a monitor told to `wait` looks for its run.
const WAIT_POLL: Duration = Duration::from_millis(50);

/// Returns once the run `run` is live ([`bus::run_is_live`]): at once, or refusing, without
/// `wait` (saying whose the run is when it is another user's: [`BusError::NotOwner`]).
fn until_live(run: &str, wait: bool) -> Result<(), MonitorError> {
    let mut said = false;
    while !bus::run_is_live(run) {
        if !wait {
            // Each user's runs are their own: say so when the run named is someone else's.
            if let Some(owner) = bus::runs::other_users_run(run) {
                return Err(BusError::NotOwner {
                    run_id: run.to_string(),
                    owner,
                }
                .into());
            }
            return Err(MonitorError::RunNotActive {
                run: run.to_string(),
                active: bus::runs::active_runs(),
            });
        }
        if !said {
            tracing::info!("waiting for run {run:?}");
            said = true;
        }
        std::thread::sleep(WAIT_POLL);
    }
    Ok(())
}

/// The run to attach to when none is named: the only active one.
fn choose_run(mut active: Vec<String>) -> Result<String, MonitorError> {
    match active.len() {
        0 => Err(MonitorError::NoActiveRun),
        1 => Ok(active.remove(0)),
        _ => Err(MonitorError::SeveralRuns(active)),
    }
}

/// The "run" metadata record: `run_id` first (replaced if the caller gives one), then the
/// caller's entries.
fn run_metadata(opts: &MonitorOptions, run_id: &str) -> BTreeMap<String, String> {
    let mut meta = BTreeMap::from([("run_id".to_string(), run_id.to_string())]);
    meta.extend(opts.metadata.iter().cloned());
    meta
}

/// Nanoseconds since the Unix epoch, now.
fn wall_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

struct Subscribers {
    joint_target: Subscriber<JointTarget>,
    cable_command: Subscriber<CableCommand>,
    cable_state: Subscriber<CableState>,
    joint_estimate: Subscriber<JointEstimate>,
    status: Subscriber<Status>,
}

impl Subscribers {
    fn counts(&self) -> [Counts; 5] {
        fn of<T: Sample>(s: &Subscriber<T>) -> Counts {
            Counts {
                received: s.received(),
                gaps: s.gaps(),
            }
        }
        let mut c = [Counts::default(); 5];
        c[Stream::JointTarget.index()] = of(&self.joint_target);
        c[Stream::CableCommand.index()] = of(&self.cable_command);
        c[Stream::CableState.index()] = of(&self.cable_state);
        c[Stream::JointEstimate.index()] = of(&self.joint_estimate);
        c[Stream::Status.index()] = of(&self.status);
        c
    }
}

struct Monitor {
    run_id: String,
    from_registry: bool,
    stats: Stats,
    recorder: Option<Recorder>,
    /// The announcement's and the acks' publisher.
    status: Option<Publisher<Status>>,
    /// Whether to acknowledge each estimate.
    ack: bool,
    /// Wall time when every stream was subscribed (ns since the epoch).
    attached_ns: u64,
    estimates: u64,
    /// Estimates drained but not yet acknowledged: seq, stamp, estimates so far.
    unacked: Vec<(u64, u64, u64)>,
    acks: u64,
    out: Output,
    started: Instant,
    last_report: Instant,
    /// The streams of the latest report: the view's rates and latencies.
    last_window: BTreeMap<String, StreamLine>,
    limits: Limits,
    /// When the view was last drawn; `None` before the first draw.
    last_draw: Option<Instant>,
}

impl Monitor {
    /// One wake-up: drain, flush when due, report once a second, and about ten times a second
    /// read the keys and draw the terminal view.
    fn step(&mut self, subs: &Subscribers) -> Result<ControlFlow<EndReason>, MonitorError> {
        self.drain(subs)?;
        let now = Instant::now();
        let period = now.duration_since(self.last_report);
        if period >= REPORT_PERIOD {
            self.last_report = now;
            let line = StatsLine {
                kind: "stats",
                run: self.run_id.clone(),
                elapsed_s: now.duration_since(self.started).as_secs_f64(),
                streams: self.stats.take_window(&subs.counts(), period.as_secs_f64()),
                tracking: self.stats.tracking(),
                faults: self.stats.faults().clone(),
                protective_stop: self.stats.protective_stop().cloned(),
                acks: self.acks,
                recording: self.recorder.as_ref().map(|r| r.path().to_path_buf()),
            };
            self.out.stats(&line);
            self.last_window = line.streams;
            if self.from_registry && !bus::runs::active_runs().contains(&self.run_id) {
                return Ok(ControlFlow::Break(EndReason::RunEnded));
            }
        }
        let draw_due = self
            .last_draw
            .is_none_or(|t| now.duration_since(t) >= REDRAW_PERIOD);
        if self.out.has_screen() && draw_due {
            self.last_draw = Some(now);
            if self.out.quit_requested() {
                return Ok(ControlFlow::Break(EndReason::Quit));
            }
            let vm = ViewModel {
                run: self.run_id.clone(),
                elapsed_s: now.duration_since(self.started).as_secs_f64(),
                recording: self.recorder.as_ref().map(|r| r.path().to_path_buf()),
                ..view_model(&self.stats, &subs.counts(), &self.last_window, self.limits)
            };
            self.out.draw(&vm);
        }
        Ok(ControlFlow::Continue(()))
    }

    /// Reads every subscriber until it has nothing left.
    fn drain(&mut self, subs: &Subscribers) -> Result<(), MonitorError> {
        // One sample per stream per pass, so a busy stream cannot starve the others (whose
        // buffers would overflow meanwhile).
        loop {
            let mut got = self.take(&subs.joint_target, |_, _| {})?;
            got |= self.take(&subs.cable_command, |_, _| {})?;
            got |= self.take(&subs.cable_state, |m, s| m.stats.cable_state(s))?;
            got |= self.take(&subs.joint_estimate, |m, e| {
                m.stats.estimate(e);
                m.estimates += 1;
                if m.ack {
                    m.unacked.push((e.seq, e.stamp_ns, m.estimates));
                }
            })?;
            got |= self.take(&subs.status, |m, s| m.stats.status(s))?;
            if !got {
                break;
            }
        }
        // Acknowledge only now: in lockstep each ack lets the pipeline publish again, and
        // acknowledging inside the loop would keep it from ever running dry.
        self.acknowledge()
    }

    /// Receives the oldest unread sample of `sub`, if any: counts and records it, then hands it
    /// to `then`. Returns whether there was one.
    fn take<T: Sample>(
        &mut self,
        sub: &Subscriber<T>,
        then: impl FnOnce(&mut Self, &T),
    ) -> Result<bool, MonitorError> {
        let Some(sample) = sub.try_recv() else {
            return Ok(false);
        };
        let received = wall_ns();
        if sample.publish_time().as_nanos() >= self.attached_ns as i64 {
            self.stats
                .arrived(T::STREAM, sample.publish_time(), received);
        }
        if let Some(r) = &mut self.recorder {
            r.write(&sample, received)?;
        }
        then(self, &sample);
        Ok(true)
    }

    /// Publishes the acks of the estimates drained, in order.
    fn acknowledge(&mut self) -> Result<(), MonitorError> {
        let Some(p) = self.status.as_mut().filter(|_| self.ack) else {
            return Ok(());
        };
        for (seq, stamp_ns, heartbeat) in self.unacked.drain(..) {
            p.publish(|s| {
                s.stamp_ns = stamp_ns;
                s.process = Process::Monitor.code();
                s.state = ProcessState::Running.code();
                s.heartbeat = heartbeat;
                s.value = seq as f64;
            })?;
            self.acks += 1;
        }
        Ok(())
    }

    /// Finishes the recording (with the "recording" metadata) and sums up.
    fn finish(
        &mut self,
        subs: &Subscribers,
        ended: EndReason,
    ) -> Result<MonitorSummary, MonitorError> {
        let counts = subs.counts();
        let mcap = match self.recorder.take() {
            Some(r) => {
                let mut meta = BTreeMap::from([("ended".to_string(), ended.name().to_string())]);
                for s in Stream::ALL {
                    let c = counts[s.index()];
                    meta.insert(format!("{}.received", s.topic()), c.received.to_string());
                    meta.insert(format!("{}.gaps", s.topic()), c.gaps.to_string());
                }
                Some(r.finish(meta)?)
            }
            None => None,
        };
        let tracking = self.stats.tracking();
        Ok(MonitorSummary {
            run: self.run_id.clone(),
            ended,
            duration_s: self.started.elapsed().as_secs_f64(),
            streams: Stream::ALL
                .into_iter()
                .map(|s| {
                    let c = counts[s.index()];
                    let summary = StreamSummary {
                        received: c.received,
                        gaps: c.gaps,
                        latency_us: self.stats.run_latency(s),
                    };
                    (s.topic().to_string(), summary)
                })
                .collect(),
            tip_error_max_m: tracking.tip_error_max_m,
            tip_error_rms_m: self.stats.tip_error_rms(),
            clearance_min_m: tracking.clearance_min_m,
            faults: self.stats.faults().clone(),
            protective_stop: self.stats.protective_stop().cloned(),
            acks: self.acks,
            mcap,
        })
    }
}

/// What the terminal view shows of `stats`: the counts of each stream as they are now, its
/// rate and latency from `window` (the latest report), the latest joints and cables. The run,
/// elapsed time and recording are left empty for the caller.
fn view_model(
    stats: &Stats,
    counts: &[Counts; 5],
    window: &BTreeMap<String, StreamLine>,
    limits: Limits,
) -> ViewModel {
    ViewModel {
        run: String::new(),
        elapsed_s: 0.0,
        recording: None,
        streams: Stream::ALL
            .into_iter()
            .map(|s| {
                let c = counts[s.index()];
                let w = window.get(s.topic());
                StreamView {
                    topic: s.topic().into(),
                    received: c.received,
                    gaps: c.gaps,
                    rate_hz: w.map(|w| w.rate_hz),
                    latency_us: w.and_then(|w| w.latency_us),
                }
            })
            .collect(),
        tracking: stats.tracking(),
        faults: stats.faults().clone(),
        stop: stats.protective_stop().cloned(),
        joints: stats.joints().copied(),
        cables: stats.cables().copied(),
        limits,
    }
}

/// Where reports go: JSON lines on stdout, or the full-screen terminal view (and plain text
/// once it is closed). A stdout nobody reads any more is given up on (once, with a note on
/// stderr), and so is a view that cannot be drawn; monitoring and recording go on.
struct Output {
    json: bool,
    broken: bool,
    screen: Option<Screen>,
}

impl Output {
    /// JSON lines if `json`, else the terminal view (JSON lines if it cannot be opened).
    fn new(json: bool) -> Output {
        let screen = match json {
            true => None,
            false => match Screen::enter() {
                Ok(s) => Some(s),
                Err(e) => {
                    eprintln!("monitor: cannot open the terminal view ({e}); printing JSON lines");
                    None
                }
            },
        };
        Output {
            json: screen.is_none(),
            broken: false,
            screen,
        }
    }

    fn has_screen(&self) -> bool {
        self.screen.is_some()
    }

    /// Closes the view, if open, putting the terminal back.
    fn leave_screen(&mut self) {
        self.screen = None;
    }

    fn give_up_screen(&mut self, e: &std::io::Error) {
        self.leave_screen();
        eprintln!("monitor: stopped the terminal view: {e}");
    }

    /// Whether a key asked to quit since the last call.
    fn quit_requested(&mut self) -> bool {
        let Some(screen) = &mut self.screen else {
            return false;
        };
        match screen.quit_requested() {
            Ok(quit) => quit,
            Err(e) => {
                self.give_up_screen(&e);
                false
            }
        }
    }

    fn draw(&mut self, vm: &ViewModel) {
        if let Some(screen) = &mut self.screen {
            if let Err(e) = screen.draw(vm) {
                self.give_up_screen(&e);
            }
        }
    }

    fn line(&mut self, text: &str) {
        if self.broken {
            return;
        }
        let mut out = std::io::stdout().lock();
        if let Err(e) = writeln!(out, "{text}").and_then(|()| out.flush()) {
            self.broken = true;
            eprintln!("monitor: stopped printing statistics: {e}");
        }
    }

    fn json(&mut self, value: &impl Serialize) {
        match serde_json::to_string(value) {
            Ok(text) => self.line(&text),
            Err(e) => eprintln!("monitor: cannot print statistics: {e}"),
        }
    }

    /// The `"attached"` line (JSON only: the view shows the same in its header).
    fn attached(&mut self, run: &str, node: &str, recording: Option<&PathBuf>, ack: bool) {
        if self.json {
            self.json(&serde_json::json!({
                "kind": "attached", "run": run, "node": node, "recording": recording, "ack": ack,
            }));
        }
    }

    /// A `"stats"` line (JSON only: the view draws from the same statistics).
    fn stats(&mut self, s: &StatsLine) {
        if self.json {
            self.json(s);
        }
    }

    fn summary(&mut self, s: &MonitorSummary) {
        if self.json {
            #[derive(Serialize)]
            struct Line<'a> {
                kind: &'static str,
                #[serde(flatten)]
                summary: &'a MonitorSummary,
            }
            return self.json(&Line {
                kind: "summary",
                summary: s,
            });
        }
        let received: u64 = s.streams.values().map(|t| t.received).sum();
        let gaps: u64 = s.streams.values().map(|t| t.gaps).sum();
        let rec = s
            .mcap
            .as_ref()
            .map_or(String::new(), |p| format!(", recorded to {}", p.display()));
        self.line(&format!(
            "monitor: run {} ({}): {received} samples, {gaps} lost, {} faults{rec}",
            s.run,
            s.ended.name(),
            s.faults.total()
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_only_active_run_is_chosen() {
        assert_eq!(choose_run(vec!["a".into()]).unwrap(), "a");
        assert_eq!(
            choose_run(vec![]).unwrap_err().to_string(),
            "no cablearm run is active (--wait waits for one)"
        );
        assert_eq!(
            choose_run(vec!["a".into(), "b".into()])
                .unwrap_err()
                .to_string(),
            "2 runs are active (a, b): choose one with --run ID"
        );
    }

    #[test]
    fn the_view_shows_the_counts_now_and_the_rates_of_the_last_report() {
        use bytemuck::Zeroable;
        let mut stats = Stats::new();
        let sent = bus::Time::from_nanos(1_000_000_000);
        stats.arrived(Stream::CableState, sent, 1_000_020_000);
        let mut counts = [Counts::default(); 5];
        counts[Stream::CableState.index()] = Counts {
            received: 1,
            gaps: 0,
        };
        let window = stats.take_window(&counts, 0.5);
        let mut e = JointEstimate::zeroed();
        e.q[4] = 0.5;
        e.tip_error = 0.002;
        stats.estimate(&e);
        let mut cs = CableState::zeroed();
        cs.dl[7] = -0.01;
        stats.cable_state(&cs);
        // Arrived since the report: counted, not yet in a rate.
        counts[Stream::CableState.index()] = Counts {
            received: 5,
            gaps: 2,
        };
        let limits = Limits {
            joint_rad: 0.6,
            cable_m: 0.05,
        };
        let vm = view_model(&stats, &counts, &window, limits);
        let topics: Vec<&str> = vm.streams.iter().map(|s| s.topic.as_str()).collect();
        let pipeline: Vec<&str> = Stream::ALL.iter().map(|s| s.topic()).collect();
        assert_eq!(topics, pipeline);
        let cs_row = &vm.streams[Stream::CableState.index()];
        assert_eq!((cs_row.received, cs_row.gaps), (5, 2));
        assert_eq!(cs_row.rate_hz, Some(2.0));
        assert_eq!(cs_row.latency_us.unwrap().max, 20.0);
        assert!(vm.streams[Stream::Status.index()].latency_us.is_none());
        assert_eq!(vm.joints.unwrap()[4], 0.5);
        assert_eq!(vm.cables.unwrap()[7], -0.01);
        assert_eq!(vm.tracking.tip_error_last_m, Some(0.002));
        assert_eq!(vm.limits, limits);
        // Before the first report there is no rate.
        let vm = view_model(&stats, &counts, &BTreeMap::new(), limits);
        assert!(vm.streams.iter().all(|s| s.rate_hz.is_none()));
    }

    #[test]
    fn run_metadata_has_the_run_id_unless_given() {
        let mut o = MonitorOptions {
            metadata: vec![("scenario".into(), "x = 1".into())],
            ..MonitorOptions::default()
        };
        let m = run_metadata(&o, "r7");
        assert_eq!(m["run_id"], "r7");
        assert_eq!(m["scenario"], "x = 1");
        o.metadata.push(("run_id".into(), "given".into()));
        assert_eq!(run_metadata(&o, "r7")["run_id"], "given");
        assert_eq!(MonitorOptions::default().node_name, "monitor");
    }
}
