//! The monitor: attaches to a running process set, reports rates, latency, tracking and faults,
//! and records every stream to MCAP.
//!
//! [`run`] chooses the run (the one given, or the only one registered in [`bus::runs`]) and
//! hands the monitor to the node harness (`node::run`), which opens that run's bus (reading the
//! streams in real time where `--realtime` asks) and runs its loop. The monitor observes every
//! stream alike ([`bus::Bus::observe_all`], the largest buffer) and is woken on every publish
//! and every 100 ms.
//! Each wake-up drains every subscriber; once a second it reports, and with the terminal view it
//! reads the keys and redraws about ten times a second (never more often, whatever the sample
//! rate). SIGINT or SIGTERM ends it (and so do `q`, `Esc` and Ctrl-C in the terminal view): it
//! drains once more, finishes the recording and prints a [`MonitorSummary`]. Attached without a
//! run id, it also ends when the run's registration goes away. A monitor reports no state of its
//! own on `/arm/status`.
//!
//! The parts: the options and the run chosen (`options`), the loop (`handler`), where the
//! reports go (`output`), the MCAP writer (`record`), the statistics (`stats`) and the terminal
//! view (`view`, `screen`).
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
//! Both are written by `bus::report::RecorderReports`, which holds the whole protocol.
//!
//! Once subscribed to every stream, an announcing monitor publishes on `/arm/recorder` one
//! [`bus::RecorderReport`] with `kind` = announce and `pid` = its process id: a launcher starts
//! the planner only after its recorder's announcement.
//!
//! For each `/arm/joint_estimate` received (and recorded) the monitor publishes on
//! `/arm/recorder` a [`bus::RecorderReport`] with `kind` = ack, `estimate_seq` = that estimate's
//! `seq`, `estimates` = estimates received so far, `stamp_ns` = its `stamp_ns`. A lockstep
//! planner waits for it, so such a run never outruns the recorder. The acks of one wake-up go out
//! once all its samples are drained: those of the stream that woke it, or on a tick those of
//! every stream, at most 64 of a stream per pass so that none starves the others. These reports
//! are on the bus, so they are recorded too.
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
mod handler;
mod options;
mod output;
mod record;
mod screen;
mod stats;
mod view;

pub use args::MonitorArgs;
pub use options::{Cause, MonitorError, MonitorOptions, RemoteLink};
pub use output::{Behind, EndReason, LinkLine, MonitorSummary, StatsLine, StreamSummary};
pub use stats::{Faults, Latency, ProtectiveStop, StreamLine, Tracking};
pub use view::Limits;

use handler::{Attach, Monitor};

/// Runs the monitor until SIGINT/SIGTERM (or, attached through the registry, until the run is
/// no longer active); see the crate docs.
pub fn run(opts: &MonitorOptions) -> Result<MonitorSummary, MonitorError> {
    let (run_id, from_registry) = options::attach_to(opts)?;
    // A monitor reports nothing of its own on /arm/status (a recorder announces itself and
    // acknowledges estimates: `bus::report::RecorderReports`).
    let who = match opts.record {
        Some(_) => "recorder",
        None => "monitor",
    };
    let setup = node::Setup {
        run_id: run_id.clone(),
        node_name: opts.node_name.clone(),
        reports: None,
        realtime: None,
        cpus_awake: false,
    }
    // Raised only when late: probed below, raised by the handler.
    .realtime_as(who, opts.realtime.filter(|_| !opts.when_late));
    // Where the node harness would enter real time: before the bus is opened, so that locking
    // the memory does not hold up samples already queued for it.
    let raise = match (opts.realtime, opts.when_late) {
        (Some(priority), true) => Some(realtime::RaiseWhenLate::new(who, priority).0),
        _ => None,
    };
    let attach = Attach {
        opts: opts.clone(),
        run_id,
        from_registry,
        raise,
    };
    node::run::<Monitor>(&setup, attach)
}
