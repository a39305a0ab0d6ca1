//! The analysis of one run in one pass: [`Analyzer`] takes every [`Event`] of a file and sums it
//! up as a [`Report`] in fixed memory (histograms for the percentiles, bounded windows for
//! matching commands to their targets and estimates to the targets of their mission time, a
//! fixed lookback of estimates and cable states for the protective stop).

use std::collections::BTreeMap;
use std::io::Read;

use bus::recording_info::{RecordingInfo, RunInfo};
use bus::{
    cable_fault, fault, CableCommand, CableState, JointEstimate, JointTarget, PerStream, Process,
    Status, Stream, ANGLES, CABLES,
};

use crate::histogram::Histogram;
use crate::read::{Completeness, Event, McapReader, MessageRef};
use crate::report::{
    CableExtreme, ChannelSummary, Clearance, FaultCount, FileSummary, Gaps, HopLatency,
    InjectedFault, JointExtreme, Latency, ProtectiveStop, Range, Report, SegmentTracking,
    StreamReport, TimedValue, TrackingError,
};
use crate::sample::{cable_name, joint_name, Decoded};
use crate::stop::{CableSample, Injected, StopWatch, TipSample};
use crate::tracking::{ErrorAcc, Tracking};
use crate::AnalysisError;

/// Something that takes the events of a file as they are read: the [`Analyzer`], the
/// recovery writer, and any exporter, so that all of them share one pass over the file.
pub trait Sink {
    /// Takes one event, in file order. An error stops the pass.
    fn event(&mut self, event: &Event<'_>) -> Result<(), AnalysisError>;
}

/// Reads the whole file, handing every event to each sink in turn; how the file ended.
pub fn run<R: Read>(
    reader: &mut McapReader<R>,
    sinks: &mut [&mut dyn Sink],
) -> Result<Completeness, AnalysisError> {
    while let Some(event) = reader.next_event()? {
        for sink in sinks.iter_mut() {
            sink.event(&event)?;
        }
    }
    Ok(reader
        .completeness()
        .cloned()
        .unwrap_or(Completeness::Complete))
}

/// Analyses a whole recording from any source (wrap a file in a `BufReader`).
pub fn analyze<R: Read>(src: R) -> Result<Report, AnalysisError> {
    let mut reader = McapReader::new(src);
    let mut analyzer = Analyzer::new();
    run(&mut reader, &mut [&mut analyzer])?;
    Ok(analyzer.finish(&reader))
}

/// Analyses a recording held in memory (e.g. a fuzzing input): [`analyze`] over the bytes.
pub fn analyze_bytes(bytes: &[u8]) -> Result<Report, AnalysisError> {
    analyze(bytes)
}

/// Distinct faults kept per stream; more are counted under one "other faults" entry.
const MAX_FAULT_KINDS: usize = 64;
/// Targets remembered for matching cable commands to them (and commands waiting for theirs).
const HOP_WINDOW: usize = 4096;
/// Metadata record names kept for the summary.
const MAX_METADATA_NAMES: usize = 32;

/// Per channel: what `mcap info` shows, and the last `seq` of each publisher.
#[derive(Debug)]
struct ChannelAcc {
    summary: ChannelSummary,
    stream: Option<Stream>,
    /// Slot 0 for the channel's one publisher; on `/arm/status` slot k for process code k.
    last_seq: [Option<u64>; 6],
}

/// The least and greatest of a set of named values.
#[derive(Debug, Default)]
struct Extremes {
    /// (value, index, publish time ns)
    min: Option<(f64, usize, u64)>,
    max: Option<(f64, usize, u64)>,
}

impl Extremes {
    /// Takes the values of one sample, converted by `scale`; `false` if any was not finite
    /// (those are skipped).
    fn take(&mut self, values: &[f64], scale: impl Fn(f64) -> f64, t: u64) -> bool {
        let mut finite = true;
        for (i, &raw) in values.iter().enumerate() {
            let v = scale(raw);
            if !v.is_finite() {
                finite = false;
                continue;
            }
            if self.min.is_none_or(|(m, _, _)| v < m) {
                self.min = Some((v, i, t));
            }
            if self.max.is_none_or(|(m, _, _)| v > m) {
                self.max = Some((v, i, t));
            }
        }
        finite
    }
}

/// Per stream: counts, latency, gaps, faults.
#[derive(Debug)]
struct StreamAcc {
    topic: Option<String>,
    messages: u64,
    decode_errors: u64,
    non_finite: u64,
    latency: Histogram,
    negative: u64,
    gaps: u64,
    out_of_order: u64,
    /// (process, fault) → (count, first publish time ns)
    faults: BTreeMap<(Option<String>, String), (u64, u64)>,
}

impl StreamAcc {
    fn new() -> Self {
        StreamAcc {
            topic: None,
            messages: 0,
            decode_errors: 0,
            non_finite: 0,
            latency: Histogram::new(),
            negative: 0,
            gaps: 0,
            out_of_order: 0,
            faults: BTreeMap::new(),
        }
    }

    /// The report of the stream `stream`, on `topic`, with its `gaps`.
    fn report(&self, topic: String, stream: Stream, gaps: Gaps) -> StreamReport {
        let faults = self
            .faults
            .iter()
            .map(|((process, name), &(count, first))| FaultCount {
                process: process.clone(),
                fault: name.clone(),
                count,
                first_t_s: seconds(first),
            })
            .collect();
        StreamReport {
            topic,
            schema: stream.schema_name().to_string(),
            messages: self.messages,
            decode_errors: self.decode_errors,
            non_finite: self.non_finite,
            latency_us: latency(&self.latency, self.negative),
            gaps,
            faults,
        }
    }

    fn fault(&mut self, process: Option<String>, name: String, t: u64) {
        let mut key = (process, name);
        if !self.faults.contains_key(&key) && self.faults.len() >= MAX_FAULT_KINDS {
            key = (None, "other faults".into());
        }
        let entry = self.faults.entry(key).or_insert((0, t));
        entry.0 += 1;
    }
}

/// Matches cable commands to the joint targets they answer, in a bounded window.
#[derive(Debug)]
struct Hop {
    /// Slot `seq % HOP_WINDOW`: (target seq, its publish wall time ns).
    targets: Vec<Option<(u64, i64)>>,
    /// Slot `target_seq % HOP_WINDOW`: a command whose target has not come yet.
    waiting: Vec<Option<(u64, i64)>>,
    latency: Histogram,
    negative: u64,
    matched: u64,
    unmatched: u64,
}

impl Hop {
    fn new() -> Self {
        Hop {
            targets: vec![None; HOP_WINDOW],
            waiting: vec![None; HOP_WINDOW],
            latency: Histogram::new(),
            negative: 0,
            matched: 0,
            unmatched: 0,
        }
    }

    fn pair(&mut self, command_ns: i64, target_ns: i64) {
        self.matched += 1;
        record_latency(&mut self.latency, &mut self.negative, command_ns, target_ns);
    }

    fn target(&mut self, seq: u64, ns: i64) {
        let slot = (seq % HOP_WINDOW as u64) as usize;
        self.targets[slot] = Some((seq, ns));
        if let Some((s, command_ns)) = self.waiting[slot] {
            if s == seq {
                self.waiting[slot] = None;
                self.pair(command_ns, ns);
            }
        }
    }

    fn command(&mut self, target_seq: u64, ns: i64) {
        let slot = (target_seq % HOP_WINDOW as u64) as usize;
        match self.targets[slot] {
            Some((s, target_ns)) if s == target_seq => self.pair(ns, target_ns),
            _ => {
                if self.waiting[slot].replace((target_seq, ns)).is_some() {
                    self.unmatched += 1;
                }
            }
        }
    }

    fn report(&self) -> HopLatency {
        let waiting = self.waiting.iter().flatten().count() as u64;
        HopLatency {
            latency_us: latency(&self.latency, self.negative),
            matched: self.matched,
            unmatched: self.unmatched + waiting,
        }
    }
}

/// Counts `later − earlier` (ns) in `h`, a negative difference as 0.
fn record_latency(h: &mut Histogram, negative: &mut u64, later: i64, earlier: i64) {
    let d = i128::from(later) - i128::from(earlier);
    if d < 0 {
        *negative += 1;
        h.record(0);
    } else {
        h.record(u64::try_from(d).unwrap_or(u64::MAX));
    }
}

fn latency(h: &Histogram, negative: u64) -> Option<Latency> {
    let us = |ns: u64| ns as f64 / 1e3;
    Some(Latency {
        samples: h.len(),
        p50: us(h.quantile(0.5)?),
        p99: us(h.quantile(0.99)?),
        max: us(h.max()?),
        negative,
    })
}

/// Seconds from nanoseconds.
fn seconds(ns: u64) -> f64 {
    ns as f64 / 1e9
}

/// Takes every event of a file and sums the run up ([`Analyzer::finish`]).
#[derive(Debug)]
pub struct Analyzer {
    library: String,
    profile: String,
    channels: BTreeMap<u16, ChannelAcc>,
    messages: u64,
    log: Option<(u64, u64)>,
    mission: Option<(u64, u64)>,
    joints: Extremes,
    cables: Extremes,
    tracking: Tracking,
    cable_error: Option<(f64, u64)>,
    clearance: Option<(f64, u64, [f64; 3])>,
    stop: StopWatch,
    injected: Injected,
    streams: PerStream<StreamAcc>,
    hop: Hop,
    attachments: u64,
    metadata_records: u64,
    metadata_names: Vec<String>,
    run: Option<RunInfo>,
    recording: Option<RecordingInfo>,
}

impl Default for Analyzer {
    fn default() -> Self {
        Self::new()
    }
}

impl Analyzer {
    /// An analyzer that has seen nothing yet.
    pub fn new() -> Self {
        Analyzer {
            library: String::new(),
            profile: String::new(),
            channels: BTreeMap::new(),
            messages: 0,
            log: None,
            mission: None,
            joints: Extremes::default(),
            cables: Extremes::default(),
            tracking: Tracking::new(),
            cable_error: None,
            clearance: None,
            stop: StopWatch::new(),
            injected: Injected::new(),
            streams: PerStream::from_fn(|_| StreamAcc::new()),
            hop: Hop::new(),
            attachments: 0,
            metadata_records: 0,
            metadata_names: Vec::new(),
            run: None,
            recording: None,
        }
    }

    /// Counts, times and checks one message for gaps, then takes its sample's figures.
    fn message(&mut self, m: &MessageRef<'_>) {
        self.messages += 1;
        self.log = Some(widen(self.log, m.log_time));
        let Some(ch) = self.channels.get_mut(&m.channel.id) else {
            return;
        };
        ch.summary.messages += 1;
        let Some(stream) = ch.stream else {
            return;
        };
        let acc = &mut self.streams[stream];
        acc.messages += 1;
        let sample = match Decoded::decode(stream, m.data) {
            Ok(s) => s,
            Err(_) => {
                acc.decode_errors += 1;
                return;
            }
        };
        self.mission = Some(widen(self.mission, m.publish_time));
        let log_ns = i64::try_from(m.log_time).unwrap_or(i64::MAX);
        let sent_ns = sample.publish_time().as_nanos();
        record_latency(&mut acc.latency, &mut acc.negative, log_ns, sent_ns);
        count_gaps(acc, &mut ch.last_seq, &sample);
        let t = m.publish_time;
        match sample {
            Decoded::JointTarget(s) => self.joint_target(stream, &s, t, sent_ns),
            Decoded::CableCommand(s) => self.cable_command(stream, &s, t, sent_ns),
            Decoded::CableState(s) => self.cable_state(stream, &s, t),
            Decoded::JointEstimate(s) => self.joint_estimate(stream, &s, t),
            Decoded::Status(s) => self.status(stream, &s, t),
            // Counted, timed and checked for gaps like every stream; nothing more to judge.
            Decoded::RecorderReport(_) => {}
        }
    }

    /// A joint target published at `t` (mission time, ns), sent at wall time `sent_ns`: the
    /// joint range, the decoupler hop, the plan the estimates are tracked against.
    fn joint_target(&mut self, stream: Stream, s: &JointTarget, t: u64, sent_ns: i64) {
        let finite = self.joints.take(&s.q, f64::to_degrees, t);
        if !finite || s.tip_target.iter().any(|x| !x.is_finite()) {
            self.streams[stream].non_finite += 1;
        }
        self.hop.target(s.seq, sent_ns);
        self.tracking.target(s.stamp_ns, s.tip_target, s.segment);
    }

    /// A cable command: the cable-change range (mm) and the decoupler hop.
    fn cable_command(&mut self, stream: Stream, s: &CableCommand, t: u64, sent_ns: i64) {
        if !self.cables.take(&s.dl, |m| m * 1e3, t) {
            self.streams[stream].non_finite += 1;
        }
        self.hop.command(s.target_seq, sent_ns);
    }

    /// A cable state: the drives' faults, the cables after a stop, the injected faults.
    fn cable_state(&mut self, stream: Stream, s: &CableState, t: u64) {
        let acc = &mut self.streams[stream];
        for name in cable_fault::names(s.faults) {
            acc.fault(None, name.into_owned(), t);
        }
        self.stop.cable_state(&CableSample {
            stamp: s.stamp_ns,
            t,
            dl: s.dl,
            mode: s.mode,
        });
        self.injected.take(s.injected, s.injected_cables, t);
    }

    /// A joint estimate: the cable error and clearance (mm), the tracking error, the tip after
    /// a stop.
    fn joint_estimate(&mut self, stream: Stream, s: &JointEstimate, t: u64) {
        let e = s.cable_error * 1e3;
        let c = s.clearance * 1e3;
        let tip = s.tip.map(|x| x * 1e3);
        if e.is_finite() && self.cable_error.is_none_or(|(m, _)| e > m) {
            self.cable_error = Some((e, t));
        }
        if c.is_finite() && self.clearance.is_none_or(|(m, _, _)| c < m) {
            self.clearance = Some((c, t, tip));
        }
        if !e.is_finite() || !c.is_finite() || tip.iter().any(|x| !x.is_finite()) {
            self.streams[stream].non_finite += 1;
        }
        self.tracking.estimate(s.stamp_ns, s.tip, t);
        self.stop.estimate(TipSample {
            stamp: s.stamp_ns,
            t,
            tip: s.tip,
            clearance: s.clearance,
        });
    }

    /// A status: the protective stop, and its fault counted by process.
    fn status(&mut self, stream: Stream, s: &Status, t: u64) {
        self.stop.status(s, t);
        if s.fault != fault::NONE {
            let process = Process::from_code(s.process)
                .map_or_else(|| format!("process {}", s.process), |p| p.name().into());
            let name = match fault::name(s.fault) {
                "unknown" => format!("fault {}", s.fault),
                n => n.to_string(),
            };
            self.streams[stream].fault(Some(process), name, t);
        }
    }

    /// Sums up everything seen, with what the reader knows about the file (its size, chunks,
    /// how it ended).
    pub fn finish<R>(self, reader: &McapReader<R>) -> Report {
        let mut warnings = Vec::new();
        let incomplete = match reader.completeness() {
            Some(Completeness::Incomplete(i)) => {
                warnings.push(format!("incomplete: {i}"));
                Some(i.clone())
            }
            _ => None,
        };
        if let Some(counted) = reader.statistics_message_count() {
            if counted != self.messages {
                warnings.push(format!(
                    "the summary's statistics count {counted} messages, {} were read",
                    self.messages
                ));
            }
        }
        let summary = self.file_summary(reader);
        let unknown_channels = summary
            .channels
            .iter()
            .filter(|c| !c.known)
            .cloned()
            .collect();
        let streams = self.stream_reports(&mut warnings);
        let tracking_by_segment = self.segment_tracking(&mut warnings);
        let has = |s: Stream| self.streams[s].topic.is_some();
        Report {
            complete: incomplete.is_none(),
            incomplete,
            warnings,
            summary,
            unknown_channels,
            run: self.run.as_ref().map(RunInfo::to_metadata),
            joint_range_deg: range(&self.joints, |(value, i, t)| JointExtreme {
                value,
                joint: joint_name(i),
                t_s: seconds(t),
            }),
            cable_range_mm: range(&self.cables, |(value, i, t)| CableExtreme {
                value,
                cable: cable_name(i),
                t_s: seconds(t),
            }),
            tracking_error_mm: figures(&self.tracking.all).map(|(max, rms, p99, samples)| {
                TrackingError {
                    max,
                    rms,
                    p99,
                    samples,
                    unmatched: self.tracking.unmatched(),
                }
            }),
            tracking_by_segment,
            max_cable_error_mm: self.cable_error.map(timed),
            min_clearance_mm: self.clearance.map(|(value, t, tip_mm)| Clearance {
                value,
                t_s: seconds(t),
                tip_mm,
            }),
            streams,
            decoupler_latency_us: (has(Stream::JointTarget) && has(Stream::CableCommand))
                .then(|| self.hop.report()),
            protective_stop: self.protective_stop(),
            injected_faults: self.injected_faults(),
            recording_ended: self.recording.as_ref().and_then(|r| r.ended.clone()),
        }
    }

    /// What `mcap info` shows: the file's size, header, times, chunks, channels (with their
    /// rates over the log time) and records.
    fn file_summary<R>(&self, reader: &McapReader<R>) -> FileSummary {
        let (start_ns, end_ns) = match self.log {
            Some((a, b)) => (Some(a), Some(b)),
            None => (None, None),
        };
        let duration_s = self.log.map_or(0.0, |(a, b)| seconds(b - a));
        let channels = self
            .channels
            .values()
            .map(|c| {
                let mut s = c.summary.clone();
                s.rate_hz = (duration_s > 0.0).then(|| s.messages as f64 / duration_s);
                s
            })
            .collect();
        FileSummary {
            bytes: reader.bytes_read(),
            library: self.library.clone(),
            profile: self.profile.clone(),
            messages: self.messages,
            start_ns,
            end_ns,
            duration_s,
            mission_start_s: self.mission.map(|(a, _)| seconds(a)),
            mission_end_s: self.mission.map(|(_, b)| seconds(b)),
            chunks: reader.chunk_stats().to_vec(),
            channels,
            attachments: self.attachments,
            metadata_records: self.metadata_records,
            metadata: self.metadata_names.clone(),
        }
    }

    /// One report per stream with a channel, in pipeline order, beside the recorder's own
    /// counts; warnings for messages that did not decode and for counts the file falls short
    /// of.
    fn stream_reports(&self, warnings: &mut Vec<String>) -> Vec<StreamReport> {
        let mut streams = Vec::new();
        for stream in Stream::ALL {
            let acc = &self.streams[stream];
            let Some(topic) = acc.topic.clone() else {
                continue;
            };
            if acc.decode_errors > 0 {
                warnings.push(format!(
                    "{} messages on {topic} are not {} samples (skipped)",
                    acc.decode_errors,
                    stream.schema_name()
                ));
            }
            let recorder = self
                .recording
                .as_ref()
                .map(|r| r.counts(&topic))
                .unwrap_or_default();
            let gaps = Gaps {
                from_seq: acc.gaps,
                out_of_order: acc.out_of_order,
                recorder: recorder.gaps,
                recorder_received: recorder.received,
            };
            if let Some(received) = gaps.recorder_received {
                if received > acc.messages {
                    warnings.push(format!(
                        "the recorder received {received} samples on {topic}, the file holds {}",
                        acc.messages
                    ));
                }
            }
            streams.push(acc.report(topic, stream, gaps));
        }
        streams
    }

    /// The tracking error per mission segment that has any, named from the run metadata.
    fn segment_tracking(&self, warnings: &mut Vec<String>) -> Vec<SegmentTracking> {
        let names = self.segment_names(warnings);
        self.tracking
            .segments
            .iter()
            .enumerate()
            .filter_map(|(i, acc)| {
                let (max, rms, p99, samples) = figures(acc.as_ref()?)?;
                Some(SegmentTracking {
                    segment: i as u32,
                    name: names
                        .get(i)
                        .cloned()
                        .unwrap_or_else(|| format!("segment {i}")),
                    max,
                    rms,
                    p99,
                    samples,
                })
            })
            .collect()
    }
}

/// `range` (least, greatest) widened to take `v`.
fn widen(range: Option<(u64, u64)>, v: u64) -> (u64, u64) {
    range.map_or((v, v), |(a, b)| (a.min(v), b.max(v)))
}

/// Counts the `seq` numbers `sample` skipped since its publisher's last one (its slot of
/// `last_seq`), or a sample out of order, in `acc`.
fn count_gaps(acc: &mut StreamAcc, last_seq: &mut [Option<u64>; 6], sample: &Decoded) {
    let seq = sample.seq();
    let publisher = match sample {
        // Unknown process codes are not tracked: they may be several publishers.
        Decoded::Status(s) => Process::from_code(s.process).map(|p| p.code() as usize),
        _ => Some(0),
    };
    let Some(last) = publisher.and_then(|p| last_seq.get_mut(p)) else {
        return;
    };
    if let Some(prev) = *last {
        if seq > prev {
            // A damaged seq can skip almost 2⁶⁴ at once: the count saturates.
            acc.gaps = acc.gaps.saturating_add(seq - prev - 1);
        } else {
            acc.out_of_order += 1;
        }
    }
    *last = Some(seq);
}

/// The least and greatest of `e`, each made an extreme by `extreme`; `None` without any.
fn range<T>(e: &Extremes, extreme: impl Fn((f64, usize, u64)) -> T) -> Option<Range<T>> {
    match (e.min, e.max) {
        (Some(lo), Some(hi)) => Some(Range {
            min: extreme(lo),
            max: extreme(hi),
        }),
        _ => None,
    }
}

/// The largest (and when), the RMS, the p99 and the count of some tracking errors; `None`
/// without any.
fn figures(acc: &ErrorAcc) -> Option<(TimedValue, f64, f64, u64)> {
    let max = acc.max.map(timed)?;
    Some((max, acc.rms(), acc.p99()?, acc.n))
}

/// A value and its publish time (ns) as a [`TimedValue`].
fn timed((value, t): (f64, u64)) -> TimedValue {
    TimedValue {
        value,
        t_s: seconds(t),
    }
}

impl Analyzer {
    /// The mission's segment names from the `run` metadata's `segments` (a JSON list of
    /// strings); none, with a warning when the entry is there but is not such a list.
    fn segment_names(&self, warnings: &mut Vec<String>) -> Vec<String> {
        let Some(text) = self.run.as_ref().and_then(|r| r.segments.as_ref()) else {
            return Vec::new();
        };
        serde_json::from_str(text).unwrap_or_else(|_| {
            warnings.push(
                "the run metadata's segments is not a JSON list of names: segments are numbered"
                    .into(),
            );
            Vec::new()
        })
    }

    fn protective_stop(&self) -> Option<ProtectiveStop> {
        let a = &self.stop.after;
        let stop = a.stop?;
        let since = |stamp: u64| seconds(stamp.saturating_sub(stop.stamp));
        Some(ProtectiveStop {
            t_s: seconds(stop.t),
            process: StopWatch::process_name(stop.process),
            fault: fault::name(stop.fault).to_string(),
            code: stop.fault,
            detail: stop.detail,
            value: stop.value,
            reason: fault::describe(stop.fault, stop.detail, stop.value),
            rest_s: a.rest_s,
            held_after_s: a.held_stamp.map(since),
            recorded_after_s: a.last_stamp.map_or(0.0, since),
            tip_at_stop_mm: a.tip_ref.map(|p| p.map(|x| x * 1e3)),
            tip_max_move_mm: a.tip_max.map(timed),
            tip_end_move_mm: a.tip_last.map(timed),
            cable_travel_mm: a.travel_max.map(|(value, i, t)| CableExtreme {
                value,
                cable: cable_name(i),
                t_s: seconds(t),
            }),
            min_clearance_mm: a.clearance_min.map(timed),
        })
    }

    fn injected_faults(&self) -> Vec<InjectedFault> {
        let inj = &self.injected;
        let mut list: Vec<(u64, usize, Option<usize>)> = Vec::new();
        for (k, first) in inj.kind_first.iter().enumerate() {
            let Some(t) = *first else { continue };
            let cables: Vec<(u64, usize, Option<usize>)> = inj.first[k]
                .iter()
                .enumerate()
                .filter_map(|(c, at)| at.map(|at| (at, k, Some(c))))
                .collect();
            if cables.is_empty() {
                list.push((t, k, None));
            }
            list.extend(cables);
        }
        list.sort_unstable();
        list.into_iter()
            .map(|(t, k, c)| InjectedFault {
                kind: Injected::kind_name(k),
                cable: c.map(cable_name),
                t_s: seconds(t),
            })
            .collect()
    }
}

impl Sink for Analyzer {
    fn event(&mut self, event: &Event<'_>) -> Result<(), AnalysisError> {
        match event {
            Event::Header { profile, library } => {
                self.profile = profile.to_string();
                self.library = library.to_string();
            }
            Event::Schema(_) => {}
            Event::Channel(c) => {
                if let Some(stream) = c.stream {
                    let acc = &mut self.streams[stream];
                    if acc.topic.is_none() {
                        acc.topic = Some(c.topic.clone());
                    }
                }
                self.channels.insert(
                    c.id,
                    ChannelAcc {
                        summary: ChannelSummary {
                            id: c.id,
                            topic: c.topic.clone(),
                            schema: c.schema_name.clone(),
                            schema_encoding: c.schema_encoding.clone(),
                            message_encoding: c.message_encoding.clone(),
                            messages: 0,
                            rate_hz: None,
                            known: c.stream.is_some(),
                        },
                        stream: c.stream,
                        last_seq: [None; 6],
                    },
                );
            }
            Event::Message(m) => self.message(m),
            Event::Metadata { name, entries } => {
                self.metadata_records += 1;
                if self.metadata_names.len() < MAX_METADATA_NAMES {
                    self.metadata_names.push(name.to_string());
                }
                match *name {
                    RunInfo::NAME if self.run.is_none() => {
                        self.run = Some(RunInfo::from_metadata(entries));
                    }
                    RecordingInfo::NAME => {
                        self.recording = Some(RecordingInfo::from_metadata(entries));
                    }
                    _ => {}
                }
            }
            Event::Attachment(_) => self.attachments += 1,
        }
        Ok(())
    }
}

const _: () = assert!(ANGLES == 20 && CABLES == 30);
