//! A process's reports on `/arm/status`: its state, its faults and a heartbeat.
//!
//! Heartbeats follow mission time ([`Reporter::beat_due`], every [`HEARTBEAT_NS`] of stamps),
//! so a lockstep run beats at the same samples every time. Publishing regularly also hands the
//! stream's history sample to a monitor that attached since, which a publisher only does when
//! it sends.

use crate::bus::{Bus, BusError, Publisher};
use crate::codes::{Process, ProcessState};
use crate::samples::{Status, Stream};

/// Mission time between two heartbeats (ns): 10 Hz.
pub const HEARTBEAT_NS: u64 = 100_000_000;

/// Publishes one process's status samples, counting heartbeats.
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
