//! The monitor's loop, as the node harness runs it: the stream that woke it drained (every
//! stream on a tick), recorded, acknowledged, counted and reported.

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use bus::recording_info::{RecorderCounts, RecordingInfo, RunInfo};
use bus::report::RecorderReports;
use bus::{AnyReader, Bus, Decoded, PerStream, Stream, Waiter, MAX_BUFFER};
use node::{Context, Ended, Event, Handler, Schedule};

use crate::options::run_metadata;
use crate::output::{view_model, Output};
use crate::record::{Recorder, WriterPriority, WRITER_NICE};
use crate::stats::{Counts, Stats};
use crate::view::ViewModel;
use crate::{
    Behind, EndReason, Limits, MonitorError, MonitorOptions, MonitorSummary, StatsLine, StreamLine,
    StreamSummary,
};

/// Samples of one stream a drain pass takes at most before it reads the next stream.
const DRAIN_BATCH: usize = 64;

/// The longest the monitor sleeps: how late a flush or a report can be.
const TICK: Duration = Duration::from_millis(100);
/// How often statistics are reported.
const REPORT_PERIOD: Duration = Duration::from_secs(1);
/// The least time between two draws of the terminal view (about 10 a second): a little under
/// [`TICK`], so that a run with nothing arriving, which wakes the monitor only every tick, is
/// still drawn on each.
const REDRAW_PERIOD: Duration = Duration::from_millis(90);

/// What the monitor is made from: its options and the run chosen.
pub(crate) struct Attach {
    pub(crate) opts: MonitorOptions,
    pub(crate) run_id: String,
    /// Chosen through the registry: the monitor ends when the run's registration goes.
    pub(crate) from_registry: bool,
    /// With `when_late`: the reading thread, probed (and its memory locked) before the bus
    /// was opened, raised while samples reach it late.
    pub(crate) raise: Option<realtime::RaiseWhenLate>,
}

/// Nanoseconds since the Unix epoch, now.
fn wall_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

/// Every stream, each read as an observer (woken after the control path).
pub(crate) struct Subscribers(PerStream<Box<dyn AnyReader>>);

impl Subscribers {
    fn counts(&self) -> PerStream<Counts> {
        PerStream::from_fn(|s| Counts {
            received: self.0[s].received(),
            gaps: self.0[s].gaps(),
        })
    }
}

/// The monitor between wake-ups: what it counted, what it records, where its reports go.
pub(crate) struct Monitor {
    run_id: String,
    from_registry: bool,
    stats: Stats,
    recorder: Option<Recorder>,
    /// The announcement and the acknowledgements (with `ack` or `announce`). Kept even without
    /// acks: a publisher that goes away takes its unread samples with it.
    reports: Option<RecorderReports>,
    /// Wall time when every stream was subscribed (ns since the epoch).
    attached_ns: u64,
    /// Joint estimates received.
    estimates: u64,
    out: Output,
    started: Instant,
    last_report: Instant,
    /// The streams of the latest report: the view's rates and latencies.
    last_window: BTreeMap<String, StreamLine>,
    limits: Limits,
    /// When the view was last drawn; `None` before the first draw.
    last_draw: Option<Instant>,
    /// What the "attached" line says.
    node_name: String,
    record: Option<PathBuf>,
    ack: bool,
    /// Why the loop ended (`Signal` unless it ended itself).
    ended: EndReason,
    done: bool,
    /// With `when_late`: the reading thread, raised while samples reach it late.
    raise: Option<realtime::RaiseWhenLate>,
    /// The link to a remote run's host.
    link: Option<crate::RemoteLink>,
    /// The run host's clock minus this one's (ns), as last measured; 0 for a local run.
    clock_offset_ns: i64,
}

impl Monitor {
    /// The link now, and its latest clock offset kept for the latencies.
    fn link_line(&mut self) -> Option<crate::LinkLine> {
        let status = self.link.as_ref()?.0.link_status();
        if let Some(offset) = status.clock_offset_ns {
            self.clock_offset_ns = offset;
        }
        Some(status.into())
    }

    /// One wake-up (by stream `woken`, if a stream woke it): drain, flush when due, report once
    /// a second, and about ten times a second read the keys and draw the terminal view.
    fn step(
        &mut self,
        subs: &Subscribers,
        woken: Option<usize>,
    ) -> Result<ControlFlow<EndReason>, MonitorError> {
        self.drain(subs, woken)?;
        let now = Instant::now();
        if let Some(r) = &mut self.raise {
            r.awake(now);
        }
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
                acks: self.acks(),
                recording: self.recorder.as_ref().map(|r| r.path().to_path_buf()),
                link: self.link_line(),
            };
            self.out.stats(&line);
            self.last_window = line.streams;
            // A mirrored run ends here when it ends at its host.
            let ends_with_run = self.from_registry || self.link.is_some();
            if ends_with_run && !bus::runs::active_runs().contains(&self.run_id) {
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

    /// Reads the stream that woke it (`woken`) until it has nothing left, or, on a tick or at the
    /// end, every stream. A stream with samples has its own notification pending, which wakes
    /// this loop for it in turn (the waiter's recovery on every tick finds any that got lost),
    /// so a wake-up spends no empty reads on the other streams.
    fn drain(&mut self, subs: &Subscribers, woken: Option<usize>) -> Result<(), MonitorError> {
        let all = subs.0.values();
        match woken.filter(|i| *i < all.len()) {
            Some(i) => while self.take(all[i].as_ref())? {},
            None => loop {
                // At most DRAIN_BATCH samples of a stream per pass, so a busy stream cannot
                // starve the others (whose buffers would overflow meanwhile); another pass only
                // while one stopped at the batch.
                let mut full = false;
                for sub in all {
                    let mut n = 0;
                    while n < DRAIN_BATCH && self.take(sub.as_ref())? {
                        n += 1;
                    }
                    full |= n == DRAIN_BATCH;
                }
                if !full {
                    break;
                }
            },
        }
        // Acknowledge only now: in lockstep each ack lets the pipeline publish again, and
        // acknowledging inside the loop would keep it from ever running dry.
        self.acknowledge()
    }

    /// Receives the oldest unread sample of `sub`, if any: counts and records it, then takes
    /// in what it says. Returns whether there was one.
    fn take(&mut self, sub: &dyn AnyReader) -> Result<bool, MonitorError> {
        let Some(sample) = sub.try_recv_any() else {
            return Ok(false);
        };
        let received = wall_ns();
        // The publish time on this host's clock (the run's host may be another).
        let published = sample.publish_time().as_nanos() - self.clock_offset_ns;
        if published >= self.attached_ns as i64 {
            self.stats
                .arrived(sample.stream(), bus::Time::from_nanos(published), received);
            let age = Duration::from_nanos(u64::try_from(received as i64 - published).unwrap_or(0));
            if let Some(r) = self.raise.as_mut().filter(|_| age >= realtime::LATE) {
                r.arrived(age, Instant::now());
            }
        }
        if let Some(r) = &mut self.recorder {
            r.write(&sample, received)?;
        }
        match &sample {
            Decoded::CableState(s) => self.stats.cable_state(s),
            Decoded::JointEstimate(e) => {
                self.stats.estimate(e);
                self.estimates += 1;
                if let Some(r) = &mut self.reports {
                    r.written(e.seq, e.stamp_ns, self.estimates);
                }
            }
            Decoded::Status(s) => self.stats.status(s),
            _ => {}
        }
        Ok(true)
    }

    /// Publishes the acks of the estimates drained, in order.
    fn acknowledge(&mut self) -> Result<(), MonitorError> {
        match &mut self.reports {
            Some(r) => Ok(r.flush()?),
            None => Ok(()),
        }
    }

    /// Acknowledgements published so far.
    fn acks(&self) -> u64 {
        self.reports.as_ref().map_or(0, RecorderReports::acks)
    }

    /// Finishes the recording (with the "recording" metadata) and sums up.
    fn finish_recording(
        &mut self,
        subs: &Subscribers,
        ended: EndReason,
    ) -> Result<MonitorSummary, MonitorError> {
        let counts = subs.counts();
        let mcap = match self.recorder.take() {
            Some(r) => {
                let recording = RecordingInfo {
                    ended: Some(ended.name().to_string()),
                    streams: Stream::ALL
                        .into_iter()
                        .map(|s| {
                            let c = counts[s];
                            let counts = RecorderCounts {
                                received: Some(c.received),
                                gaps: Some(c.gaps),
                            };
                            (s.topic().to_string(), counts)
                        })
                        .collect(),
                    other: BTreeMap::new(),
                };
                Some(r.finish(recording)?)
            }
            None => None,
        };
        let tracking = self.stats.tracking();
        let link = self.link_line();
        Ok(MonitorSummary {
            run: self.run_id.clone(),
            ended,
            duration_s: self.started.elapsed().as_secs_f64(),
            streams: Stream::ALL
                .into_iter()
                .map(|s| {
                    let c = counts[s];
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
            acks: self.acks(),
            mcap,
            behind: self
                .raise
                .as_ref()
                .filter(|r| r.permitted())
                .map(|r| Behind {
                    priority: r.priority(),
                    raises: r.raises(),
                    raised_s: r.raised_for(Instant::now()).as_secs_f64(),
                }),
            link,
        })
    }
}

impl Handler for Monitor {
    type Config = Attach;
    type Inputs = Subscribers;
    type Output = MonitorSummary;
    type Error = MonitorError;

    fn start(a: Attach, bus: &Bus, realtime: bool) -> Result<(Self, Subscribers), MonitorError> {
        let opts = &a.opts;
        let subs = Subscribers(bus.observe_all(MAX_BUFFER)?);
        let mut reports = match opts.ack || opts.announce {
            true => Some(RecorderReports::open(bus, opts.ack)?),
            false => None,
        };
        if let Some(r) = &mut reports {
            // Every stream is subscribed: a launcher starts the run only once its recorder
            // misses nothing.
            r.announce()?;
        }
        // Samples published before this are history (the latest of each stream, handed to a
        // new subscriber): recorded and counted, but their age is no delivery latency.
        let attached_ns = wall_ns();
        let raise = a.raise;
        let realtime = realtime || raise.as_ref().is_some_and(|r| r.permitted());
        let writer = match realtime {
            true => WriterPriority::WhenBehind(1),
            false => WriterPriority::Nice(WRITER_NICE),
        };
        let recorder = match &opts.record {
            Some(path) => {
                // The options name the run's entries as the caller gave them.
                let run = RunInfo::from_metadata(&run_metadata(opts, &a.run_id));
                Some(Recorder::create(path, &run, writer, opts.compression)?)
            }
            None => None,
        };
        let json = opts.headless || !std::io::stdout().is_terminal();
        let now = Instant::now();
        let m = Monitor {
            run_id: a.run_id,
            from_registry: a.from_registry,
            stats: Stats::new(),
            recorder,
            reports,
            attached_ns,
            estimates: 0,
            out: Output::new(json),
            started: now,
            last_report: now,
            last_window: BTreeMap::new(),
            limits: opts.limits,
            last_draw: None,
            node_name: opts.node_name.clone(),
            record: opts.record.clone(),
            ack: opts.ack,
            ended: EndReason::Signal,
            done: false,
            raise,
            link: opts.link.clone(),
            clock_offset_ns: 0,
        };
        Ok((m, subs))
    }

    fn begin(&mut self, _subs: &Subscribers, _ctx: &mut Context) -> Result<(), MonitorError> {
        self.out.attached(
            &self.run_id,
            &self.node_name,
            self.record.as_ref(),
            self.ack,
        );
        Ok(())
    }

    fn schedule(&self) -> Schedule {
        match self.done {
            true => Schedule::Done,
            false => Schedule::Events,
        }
    }

    fn watch<'a>(&self, subs: &'a Subscribers, waiter: &mut Waiter<'a>) {
        for (_, sub) in subs.0.iter() {
            waiter.watch(sub.as_ref());
        }
        waiter.set_interval(TICK);
    }

    fn process(
        &mut self,
        subs: &Subscribers,
        event: Event,
        _ctx: &mut Context,
    ) -> Result<ControlFlow<()>, MonitorError> {
        let woken = match event {
            Event::Data(i) => Some(i),
            _ => None,
        };
        match self.step(subs, woken)? {
            ControlFlow::Continue(()) => Ok(ControlFlow::Continue(())),
            ControlFlow::Break(reason) => {
                self.ended = reason;
                self.done = true;
                Ok(ControlFlow::Break(()))
            }
        }
    }

    /// Takes what arrived since the last wake-up, then the last acks (to record them); finishes
    /// the file even after a failure (it is then readable to the end), and puts the terminal
    /// back before anything more is printed, errors included.
    fn finish(
        &mut self,
        subs: &Subscribers,
        ended: Result<Ended, MonitorError>,
        _ctx: &mut Context,
    ) -> Result<MonitorSummary, MonitorError> {
        let looped = ended.and_then(|_| {
            self.drain(subs, None)?;
            while self.take(subs.0[Stream::Status].as_ref())? {}
            Ok(())
        });
        let finished = self.finish_recording(subs, self.ended);
        self.out.leave_screen();
        looped?;
        let summary = finished?;
        self.out.summary(&summary);
        Ok(summary)
    }
}
