//! The analysis of one run, as data: what `cablearm analyze --json` prints.
//!
//! Units follow the paper and the rest of cablearm's reports: angles in degrees, lengths in
//! millimetres, times in seconds of mission time (`t_s`, from each message's publish time, the
//! sample's `stamp_ns`), latencies in microseconds. Joints are named `Theta1` … `Theta20`
//! (α1, ψ1, …, α10, ψ10) and cables `DeltaL1` … `DeltaL30`, in the paper's order. A field whose
//! stream is absent from the file is `null`.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::read::{ChunkStats, Incomplete};

/// The whole analysis of one recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Whether the file was read to its end magic; `false` for a killed writer's file or a cut
    /// copy (then `incomplete` says what is missing and `warnings` says so too).
    pub complete: bool,
    /// Where an incomplete file stops, `null` when complete.
    pub incomplete: Option<Incomplete>,
    /// Problems that did not stop the analysis, one line each (incomplete file, undecodable
    /// messages, counts that disagree with the recorder's).
    pub warnings: Vec<String>,
    /// What `mcap info` shows.
    pub summary: FileSummary,
    /// Channels whose schema is not one of cablearm's streams: listed, their messages skipped.
    pub unknown_channels: Vec<ChannelSummary>,
    /// The entries of the `run` metadata record (`run_id`, `rate_hz`, `lockstep`, `scenario`,
    /// …), `null` when there is none.
    pub run: Option<BTreeMap<String, String>>,
    /// Least and greatest joint angle over every `/arm/joint_target` sample (°).
    pub joint_range_deg: Option<Range<JointExtreme>>,
    /// Least and greatest cable change over every `/arm/cable_command` sample (mm).
    pub cable_range_mm: Option<Range<CableExtreme>>,
    /// Tracking error of the tip reconstructed from the measured cables against the plan at
    /// the same mission time: each `/arm/joint_estimate` paired with the `/arm/joint_target` of
    /// the same `stamp_ns`, |`tip` − `tip_target`| (mm), over the whole mission; `null`
    /// without a single pair.
    pub tracking_error_mm: Option<TrackingError>,
    /// The same per mission segment (the paired target's `segment`), in segment order; only
    /// segments with pairs, at most the first 64.
    pub tracking_by_segment: Vec<SegmentTracking>,
    /// The largest `/arm/joint_estimate` `cable_error`: the largest distance of a measured
    /// cable from the plan's at the same mission time (mm), and when.
    pub max_cable_error_mm: Option<TimedValue>,
    /// Least body clearance (`/arm/joint_estimate` `clearance`, mm) and where the tip was then.
    pub min_clearance_mm: Option<Clearance>,
    /// Per stream, in pipeline order: messages, latency, gaps and faults.
    pub streams: Vec<StreamReport>,
    /// The decoupler hop: a cable command's publish wall time minus that of the joint target
    /// it answers (matched by `target_seq`), µs.
    pub decoupler_latency_us: Option<HopLatency>,
    /// The protective stop, if the run had one: when, why, and what the arm did after it.
    pub protective_stop: Option<ProtectiveStop>,
    /// Drive faults the simulation injected (`/arm/cable_state` `injected` and
    /// `injected_cables`, simulation truth), each kind and cable from the mission time it
    /// first appears, in time order.
    pub injected_faults: Vec<InjectedFault>,
    /// How the recorder ended (the `ended` entry of the `recording` metadata record), `null`
    /// without that record (e.g. a killed recorder).
    pub recording_ended: Option<String>,
}

/// What `mcap info` shows about a file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FileSummary {
    /// Size of the file as read (bytes).
    pub bytes: u64,
    /// The header's library, e.g. `mcap-rust/0.26.0`.
    pub library: String,
    /// The header's profile (empty for none).
    pub profile: String,
    /// Messages read, all channels.
    pub messages: u64,
    /// Earliest and latest log time (ns since the Unix epoch: receive wall time), `null`
    /// without messages.
    pub start_ns: Option<u64>,
    /// See `start_ns`.
    pub end_ns: Option<u64>,
    /// Latest minus earliest log time (s): how long the recording took on the wall clock.
    pub duration_s: f64,
    /// Earliest and latest publish time of the streams' messages (s of mission time).
    pub mission_start_s: Option<f64>,
    /// See `mission_start_s`.
    pub mission_end_s: Option<f64>,
    /// Chunks by compression.
    pub chunks: Vec<ChunkStats>,
    /// Every channel, in id order.
    pub channels: Vec<ChannelSummary>,
    /// Attachments read.
    pub attachments: u64,
    /// Metadata records read.
    pub metadata_records: u64,
    /// Names of the first 32 of them, in file order.
    pub metadata: Vec<String>,
}

/// One channel, as `mcap info` lists it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChannelSummary {
    /// Channel id.
    pub id: u16,
    /// Topic.
    pub topic: String,
    /// Schema name (empty for none).
    pub schema: String,
    /// Schema encoding (empty for none).
    pub schema_encoding: String,
    /// Message encoding.
    pub message_encoding: String,
    /// Messages read on it.
    pub messages: u64,
    /// Messages over the file's `duration_s` (Hz, as `mcap info` counts it), `null` when the
    /// duration is 0.
    pub rate_hz: Option<f64>,
    /// Whether its schema is one of cablearm's streams (otherwise its messages are skipped).
    pub known: bool,
}

/// Least and greatest value with where and when they occurred.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Range<T> {
    /// The least value (the first such sample in file order, the lowest index on a tie).
    pub min: T,
    /// The greatest value (the first such sample in file order, the lowest index on a tie).
    pub max: T,
}

/// An extreme joint angle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointExtreme {
    /// The angle (°).
    pub value: f64,
    /// Which: `Theta1` … `Theta20`.
    pub joint: String,
    /// When (s of mission time).
    pub t_s: f64,
}

/// An extreme cable change.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CableExtreme {
    /// The change, positive = longer (mm).
    pub value: f64,
    /// Which: `DeltaL1` … `DeltaL30`.
    pub cable: String,
    /// When (s of mission time).
    pub t_s: f64,
}

/// A value and when it occurred.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimedValue {
    /// The value (unit of the field holding it).
    pub value: f64,
    /// When (s of mission time).
    pub t_s: f64,
}

/// Tracking error of the reconstructed tip against the plan at the same mission time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackingError {
    /// The largest (mm) and when (the first such estimate in file order).
    pub max: TimedValue,
    /// Root mean square over every pair (mm).
    pub rms: f64,
    /// 99th percentile (mm), from a histogram of nanometres: within 0.4 % (exact below
    /// 256 nm), never above `max`.
    pub p99: f64,
    /// Estimates paired with their target (a non-finite tip on either side is skipped).
    pub samples: u64,
    /// Estimates without a target of the same `stamp_ns` in the file (e.g. those after the
    /// planner stopped), or too far from it in the file: a target is kept for the next 4096
    /// targets, an estimate waits for its target over the next 4096 estimates.
    pub unmatched: u64,
}

/// Tracking error over one mission segment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegmentTracking {
    /// The segment's index, from 0 (`/arm/joint_target` `segment`).
    pub segment: u32,
    /// Its name, from the `run` metadata's `segments` (e.g. `insert`), else `segment N`.
    pub name: String,
    /// The largest error (mm) and when.
    pub max: TimedValue,
    /// Root mean square (mm).
    pub rms: f64,
    /// 99th percentile (mm), as [`TrackingError::p99`].
    pub p99: f64,
    /// Pairs counted.
    pub samples: u64,
}

/// A protective stop: the first `/arm/status` with state `protective stop` whose fault is not
/// `arm held`. "After the stop" means samples whose mission time is at or after the stop's;
/// "at the stop" the first of them (the estimate or cable state of the stop's own tick).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProtectiveStop {
    /// When (s of mission time: the measurement that crossed the limit).
    pub t_s: f64,
    /// The process that stopped the arm (`decoupler`).
    pub process: String,
    /// The fault's name (`bus::fault`), e.g. `cable stuck`.
    pub fault: String,
    /// The fault code, with the status's `detail` and `value` (SI, as on the bus).
    pub code: u32,
    /// See `code`.
    pub detail: u32,
    /// See `code`.
    pub value: f64,
    /// Why, in one line in mm (`bus::fault::describe`), e.g. `DeltaL14 stuck, 0.052 mm from
    /// its plan`.
    pub reason: String,
    /// Time from the stop until the arm came to rest, as the `arm held` status reports it (s);
    /// `null` without that status.
    pub rest_s: Option<f64>,
    /// Time from the stop until the first `/arm/cable_state` whose mode is `held` (s); `null`
    /// if the drives never reported it.
    pub held_after_s: Option<f64>,
    /// How long the recording goes on after the stop: the latest mission time of an estimate or
    /// a cable state after it, minus the stop's (s).
    pub recorded_after_s: f64,
    /// The estimated tip at the stop, world frame (mm).
    pub tip_at_stop_mm: Option<[f64; 3]>,
    /// The tip's largest distance from `tip_at_stop_mm` after the stop (mm), and when.
    pub tip_max_move_mm: Option<TimedValue>,
    /// Where the tip ended: the last estimate's distance from `tip_at_stop_mm` (mm), and when.
    pub tip_end_move_mm: Option<TimedValue>,
    /// The largest cable travel after the stop: max over the cables of
    /// |`dl` − `dl` at the stop| from `/arm/cable_state` (mm), which cable and when.
    pub cable_travel_mm: Option<CableExtreme>,
    /// The least measured body clearance after the stop (mm), and when.
    pub min_clearance_mm: Option<TimedValue>,
}

/// One injected drive fault (simulation truth).
///
/// A cable state says which kinds of fault and which cables, not which kind is on which cable:
/// at the first cable state where a kind or a cable is new, each new kind is paired with each
/// new cable, a new kind alone with every cable marked so far, a new cable alone with every
/// kind marked so far. With one fault injected at a time, that is exact.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InjectedFault {
    /// Its kind (`bus::injected` names): `stuck`, `slipped` or `slow`.
    pub kind: String,
    /// The cable it acts on, `DeltaL1` … `DeltaL30`; `null` when no cable is marked.
    pub cable: Option<String>,
    /// The first mission time it appears (s).
    pub t_s: f64,
}

/// The least body clearance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Clearance {
    /// The clearance: least distance from the body to any obstacle minus the body radius (mm).
    pub value: f64,
    /// When (s of mission time).
    pub t_s: f64,
    /// Where the estimated tip was then, world frame (mm).
    pub tip_mm: [f64; 3],
}

/// One stream's messages, latency, gaps and faults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StreamReport {
    /// The topic of its (first) channel, e.g. `/arm/joint_target`.
    pub topic: String,
    /// Its schema name, e.g. `cablearm/msg/JointTarget`.
    pub schema: String,
    /// Messages read, all its channels.
    pub messages: u64,
    /// Messages whose payload is not one of its samples (wrong size or not little-endian CDR).
    pub decode_errors: u64,
    /// Samples skipped by the range, tracking and clearance figures for a non-finite value.
    pub non_finite: u64,
    /// Receive log time minus the sample's wall-clock publish time (µs).
    pub latency_us: Option<Latency>,
    /// Lost samples.
    pub gaps: Gaps,
    /// Faults carried, by kind.
    pub faults: Vec<FaultCount>,
}

/// Percentiles of a latency (µs), from a histogram (within 0.4 %; `max` exact).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Latency {
    /// Values counted.
    pub samples: u64,
    /// Median (µs).
    pub p50: f64,
    /// 99th percentile (µs).
    pub p99: f64,
    /// Largest (µs).
    pub max: f64,
    /// Values below zero (a clock step), counted as 0.
    pub negative: u64,
}

/// The decoupler hop's latency and how many commands found their target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HopLatency {
    /// Percentiles over the matched pairs (µs); `null` when none matched.
    pub latency_us: Option<Latency>,
    /// Commands whose target was found.
    pub matched: u64,
    /// Commands whose target was not in the file (or too far from them in it).
    pub unmatched: u64,
}

/// Lost samples of a stream.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Gaps {
    /// `seq` numbers skipped in the file, per publisher (per channel; per process on
    /// `/arm/status`), after each publisher's first sample.
    pub from_seq: u64,
    /// Samples whose `seq` is not above the one before (a restarted publisher or reordering).
    pub out_of_order: u64,
    /// Gaps the recorder counted on the bus (`<topic>.gaps` of the `recording` metadata).
    pub recorder: Option<u64>,
    /// Samples the recorder received (`<topic>.received`).
    pub recorder_received: Option<u64>,
}

/// How many samples carried one fault.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultCount {
    /// The process reporting it (`/arm/status`), `null` for a drive fault bit.
    pub process: Option<String>,
    /// The fault's name (`bus::fault` names, `bus::cable_fault` bit names).
    pub fault: String,
    /// Samples carrying it.
    pub count: u64,
    /// The first of them (s of mission time).
    pub first_t_s: f64,
}
