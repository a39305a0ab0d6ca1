//! Offline analysis of cablearm recordings (MCAP files written by the monitor).
//!
//! - [`McapReader`]: a streaming reader over any [`std::io::Read`] (a `BufReader<File>`, a
//!   byte slice), one [`Event`] at a time, in memory bounded by the largest record whatever the
//!   size of the file. It refuses what is not an MCAP file, a file cut inside its header and a
//!   corrupt one (bad CRC, a chunk that does not decompress, a record that does not parse) with
//!   [`AnalysisError`]s, each one line with its causes ([`one_line`]), and reads a file whose
//!   writer was killed (no summary, no end magic, maybe a partial last chunk) up to the damage,
//!   reporting it as [`Completeness::Incomplete`]. Any input gives events or an error, never a
//!   panic.
//! - [`Analyzer`]: the run in the paper's terms, in one pass ([`analyze`], [`analyze_bytes`]):
//!   a summary like `mcap info`, the joint-angle range from `/arm/joint_target` and the
//!   cable-change range from `/arm/cable_command` with the joint or cable and the time of each
//!   extreme, the tip's tracking error against the plan at the same mission time (each
//!   `/arm/joint_estimate` paired with the `/arm/joint_target` of its `stamp_ns` in a bounded
//!   window), for the whole mission and per mission segment, the largest cable error and the
//!   least body clearance, per-stream latency percentiles (histograms: fixed memory) and the
//!   decoupler hop's, gaps (from `seq`, and the recorder's own counts) and faults per stream, a
//!   protective stop with its cause and what the arm did after it, and the drive faults a
//!   simulation injected. Channels whose schema is not one of cablearm's streams are listed and
//!   skipped.
//! - [`recover()`]: everything readable in a damaged file, written again as a valid MCAP file.
//! - [`PlotSink`]: what the figures of a run are drawn from (the `plots` crate draws them):
//!   decimated series over mission time ([`decimate`]) and latencies in log-spaced bins
//!   ([`latency_bins`]), in fixed memory.
//! - [`Sink`]: what takes the events of one pass; the analyzer, the recovery writer, the plot
//!   sink and any exporter are sinks, so they can share one pass ([`run`]).
//!
//! The crate does no bus I/O: it uses the `bus` crate only for the sample types, their schema
//! names and their CDR decoding.
//!
//! # The JSON form ([`Report`], serde)
//!
//! Degrees and millimetres as in the paper; `t_s` is mission time (the message's publish time,
//! the sample's `stamp_ns`) in seconds; latencies in µs; joints `Theta1` … `Theta20`, cables
//! `DeltaL1` … `DeltaL30` (the paper's order). Abridged:
//!
//! ```json
//! {"complete": true, "incomplete": null, "warnings": [],
//!  "summary": {"bytes": 1178403, "library": "mcap-rust/0.26.0", "profile": "", "messages": 8016,
//!              "start_ns": 1797140344123456789, "end_ns": 1797140344611456789, "duration_s": 0.488,
//!              "mission_start_s": 0.0, "mission_end_s": 2.0,
//!              "chunks": [{"compression": "zstd", "chunks": 4, "compressed_bytes": 1160000,
//!                          "uncompressed_bytes": 3301000}],
//!              "channels": [{"id": 1, "topic": "/arm/joint_target", "schema": "cablearm/msg/JointTarget",
//!                            "schema_encoding": "ros2msg", "message_encoding": "cdr",
//!                            "messages": 2001, "rate_hz": 4100.4, "known": true}, …],
//!              "attachments": 0, "metadata_records": 2, "metadata": ["run", "recording"]},
//!  "unknown_channels": [],
//!  "run": {"run_id": "r…", "rate_hz": "1000", "lockstep": "true", "scenario": "…"},
//!  "joint_range_deg": {"min": {"value": -1.2, "joint": "Theta6", "t_s": 2.0},
//!                      "max": {"value": 0.9, "joint": "Theta5", "t_s": 2.0}},
//!  "cable_range_mm": {"min": {"value": -0.7, "cable": "DeltaL14", "t_s": 2.0}, "max": {…}},
//!  "tracking_error_mm": {"max": {"value": 0.012, "t_s": 0.41}, "rms": 0.004, "p99": 0.011,
//!                        "samples": 2001, "unmatched": 0},
//!  "tracking_by_segment": [{"segment": 0, "name": "lift off", "max": {"value": 0.012, "t_s": 0.41},
//!                           "rms": 0.004, "p99": 0.011, "samples": 2001}, …],
//!  "max_cable_error_mm": {"value": 0.001, "t_s": 1.93},
//!  "min_clearance_mm": {"value": 512.3, "t_s": 0.0, "tip_mm": [2000.0, 0.0, 0.0]},
//!  "streams": [{"topic": "/arm/joint_target", "schema": "cablearm/msg/JointTarget",
//!               "messages": 2001, "decode_errors": 0, "non_finite": 0,
//!               "latency_us": {"samples": 2001, "p50": 35.1, "p99": 191.5, "max": 5269.0, "negative": 0},
//!               "gaps": {"from_seq": 0, "out_of_order": 0, "recorder": 0, "recorder_received": 2001},
//!               "faults": [{"process": "decoupler", "fault": "watchdog", "count": 1, "first_t_s": 0.05}]}, …],
//!  "decoupler_latency_us": {"latency_us": {…}, "matched": 2001, "unmatched": 0},
//!  "protective_stop": {"t_s": 1.034, "process": "decoupler", "fault": "cable stuck", "code": 13,
//!                      "detail": 14, "value": -5.0e-5,
//!                      "reason": "DeltaL14 stuck, -0.050 mm off its plan",
//!                      "rest_s": 0.017, "held_after_s": 0.017, "recorded_after_s": 0.037,
//!                      "tip_at_stop_mm": [1999.7, 15.7, 15.5],
//!                      "tip_max_move_mm": {"value": 0.28, "t_s": 1.05},
//!                      "tip_end_move_mm": {"value": 0.28, "t_s": 1.071},
//!                      "cable_travel_mm": {"value": 0.012, "cable": "DeltaL15", "t_s": 1.046},
//!                      "min_clearance_mm": {"value": 707.8, "t_s": 1.071}},
//!  "injected_faults": [{"kind": "stuck", "cable": "DeltaL14", "t_s": 1.0}],
//!  "recording_ended": "signal"}
//! ```
//!
//! Each field is documented on its type in [`report`]; a figure whose stream is absent is
//! `null`, and so is `protective_stop` for a run without one; `tracking_by_segment` and
//! `injected_faults` are lists, empty when there is nothing to list. Extremes are the first
//! such sample in file order (lowest index on a tie), compared in the report's units.

#![warn(missing_docs)]

mod analyze;
mod bytes;
pub mod decimate;
mod error;
pub mod export;
/// The latency histogram, shared with the live monitor.
pub use bus::histogram;
pub mod latency_bins;
mod listing;
pub mod output;
pub mod plot_sink;
pub mod read;
pub mod recover;
pub mod replay;
pub mod report;
pub mod sample;
mod stop;
pub mod text;
mod tracking;

pub use analyze::{analyze, analyze_bytes, run, Analyzer, Sink};
pub use bytes::FieldError;
pub use error::{one_line, AnalysisError, Damage};
pub use export::{ExportFormat, Exported, ExportedFile, Exporter, ParquetLimits};
pub use plot_sink::PlotSink;
pub use read::{
    known_stream, ChannelInfo, Completeness, Event, Incomplete, McapReader, MessageRef, Missing,
    OpenChunk, ReadOptions, SchemaInfo,
};
pub use recover::{recover, RecoverSink, Recovered};
pub use report::Report;
pub use sample::{cable_name, joint_name, Decoded};
