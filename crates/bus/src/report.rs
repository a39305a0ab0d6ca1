//! A process's reports on `/arm/status` (its state, its faults and a heartbeat), and the
//! recorder's on `/arm/recorder`.
//!
//! Heartbeats follow mission time ([`Reporter::beat_due`], every [`HEARTBEAT_NS`] of stamps),
//! so a lockstep run beats at the same samples every time. Publishing regularly also hands the
//! stream's history sample to a monitor that attached since, which a publisher only does when
//! it sends.

use crate::codes::{recorder_report, Process, ProcessState};
use crate::samples::{RecorderReport, Status, Stream};
use crate::{Bus, BusError, Publisher};

/// Mission time between two heartbeats (ns): 10 Hz.
pub const HEARTBEAT_NS: u64 = 100_000_000;

/// Publishes one process's status samples, counting heartbeats.
#[derive(Debug)]
pub struct Reporter {
    publisher: Publisher<Status>,
    process: Process,
    state: ProcessState,
    heartbeat: u64,
    /// Stamp of the last report (ns of mission time).
    last_ns: Option<u64>,
}

impl Reporter {
    /// Opens the status stream for `process`; the first report says `Starting`.
    pub fn new(bus: &Bus, process: Process) -> Result<Self, BusError> {
        let mut r = Self {
            publisher: bus.publisher::<Status>(Stream::Status)?,
            process,
            state: ProcessState::Starting,
            heartbeat: 0,
            last_ns: None,
        };
        r.report(0, 0, 0, 0.0)?;
        Ok(r)
    }

    /// Moves to `state` and reports it.
    pub fn state(&mut self, state: ProcessState, stamp_ns: u64) -> Result<(), BusError> {
        self.state = state;
        self.report(stamp_ns, 0, 0, 0.0)
    }

    /// Reports a fault (a `crate::fault` code) with its detail and value; the state stays.
    pub fn fault(
        &mut self,
        stamp_ns: u64,
        fault: u32,
        detail: u32,
        value: f64,
    ) -> Result<(), BusError> {
        self.report(stamp_ns, fault, detail, value)
    }

    /// A protective stop: moves to [`ProcessState::ProtectiveStop`] and reports the fault that
    /// caused it (a `crate::fault` code) with its detail and value.
    pub fn stop(
        &mut self,
        stamp_ns: u64,
        fault: u32,
        detail: u32,
        value: f64,
    ) -> Result<(), BusError> {
        self.state = ProcessState::ProtectiveStop;
        self.report(stamp_ns, fault, detail, value)
    }

    /// A failure the process stops on: moves to [`ProcessState::Fault`] and reports `fault` (a
    /// `crate::fault` code) with its detail and value.
    pub fn failed(
        &mut self,
        stamp_ns: u64,
        fault: u32,
        detail: u32,
        value: f64,
    ) -> Result<(), BusError> {
        self.state = ProcessState::Fault;
        self.report(stamp_ns, fault, detail, value)
    }

    /// A heartbeat: the current state, no fault.
    pub fn beat(&mut self, stamp_ns: u64) -> Result<(), BusError> {
        self.report(stamp_ns, 0, 0, 0.0)
    }

    /// A heartbeat if mission time `stamp_ns` is at least [`HEARTBEAT_NS`] past the last report
    /// (or past the first time it is called); returns whether it beat.
    pub fn beat_due(&mut self, stamp_ns: u64) -> Result<bool, BusError> {
        match self.last_ns {
            Some(last) if stamp_ns < last.saturating_add(HEARTBEAT_NS) => Ok(false),
            _ => self.beat(stamp_ns).map(|()| true),
        }
    }

    fn report(
        &mut self,
        stamp_ns: u64,
        fault: u32,
        detail: u32,
        value: f64,
    ) -> Result<(), BusError> {
        let (process, state, heartbeat) = (self.process.code(), self.state.code(), self.heartbeat);
        self.publisher.publish(|s| {
            s.stamp_ns = stamp_ns;
            s.process = process;
            s.state = state;
            s.fault = fault;
            s.detail = detail;
            s.value = value;
            s.heartbeat = heartbeat;
        })?;
        self.heartbeat += 1;
        // A report stamped earlier (a final state at 0, say) does not move the beat back.
        self.last_ns = Some(self.last_ns.map_or(stamp_ns, |l| l.max(stamp_ns)));
        Ok(())
    }
}

/// The recorder's side of two handshakes on `/arm/recorder` ([`RecorderReport`]), and what a
/// reader makes of them: the whole of that protocol is here.
///
/// - The announcement ([`RecorderReports::announce`]), once the recorder reads every stream:
///   `kind` = [`recorder_report::ANNOUNCE`], `pid` = its process id. A launcher starts the
///   planner only after it ([`announced_by`]).
/// - An acknowledgement per joint estimate written ([`RecorderReports::written`], sent by
///   [`RecorderReports::flush`]): `kind` = [`recorder_report::ACK`], `estimate_seq` = the
///   estimate's `seq`, `estimates` = estimates received so far, `stamp_ns` = its stamp. A
///   lockstep planner reads them back with [`acknowledged`].
#[derive(Debug)]
pub struct RecorderReports {
    publisher: Publisher<RecorderReport>,
    ack: bool,
    /// Estimates written and not yet acknowledged: seq, stamp (ns), estimates so far.
    pending: Vec<(u64, u64, u64)>,
    sent: u64,
}

impl RecorderReports {
    /// Opens `/arm/recorder` for the recorder's reports; with `ack`, it acknowledges estimates.
    pub fn open(bus: &Bus, ack: bool) -> Result<Self, BusError> {
        Ok(Self {
            publisher: bus.publisher::<RecorderReport>(Stream::RecorderReport)?,
            ack,
            pending: Vec::new(),
            sent: 0,
        })
    }

    /// Says that every stream is subscribed.
    pub fn announce(&mut self) -> Result<(), BusError> {
        self.publisher.publish(|r| {
            r.kind = recorder_report::ANNOUNCE;
            r.pid = std::process::id();
        })?;
        Ok(())
    }

    /// The estimate `seq` stamped `stamp_ns` (ns), the `count`th received, has been written:
    /// acknowledged at the next [`RecorderReports::flush`] (with `ack`).
    pub fn written(&mut self, seq: u64, stamp_ns: u64, count: u64) {
        if self.ack {
            self.pending.push((seq, stamp_ns, count));
        }
    }

    /// Publishes the acknowledgements of the estimates written since the last call, in order.
    pub fn flush(&mut self) -> Result<(), BusError> {
        let pid = std::process::id();
        for (seq, stamp_ns, count) in self.pending.drain(..) {
            self.publisher.publish(|r| {
                r.stamp_ns = stamp_ns;
                r.kind = recorder_report::ACK;
                r.pid = pid;
                r.estimate_seq = seq;
                r.estimates = count;
            })?;
            self.sent += 1;
        }
        Ok(())
    }

    /// Acknowledgements published so far.
    pub fn acks(&self) -> u64 {
        self.sent
    }
}

/// The `seq` of the joint estimate the recorder has written, if `r` is an acknowledgement
/// ([`RecorderReports`]).
pub fn acknowledged(r: &RecorderReport) -> Option<u64> {
    (r.kind == recorder_report::ACK).then_some(r.estimate_seq)
}

/// The process id of the recorder, if `r` is its announcement ([`RecorderReports`]).
pub fn announced_by(r: &RecorderReport) -> Option<u32> {
    (r.kind == recorder_report::ANNOUNCE).then_some(r.pid)
}
