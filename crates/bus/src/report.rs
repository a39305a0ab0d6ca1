//! A process's reports on `/arm/status`: its state, its faults and a heartbeat.

use crate::bus::{Bus, BusError, Publisher};
use crate::codes::{Process, ProcessState};
use crate::samples::{Status, Stream};

/// Publishes one process's status samples, counting heartbeats.
pub struct Reporter {
    publisher: Publisher<Status>,
    process: Process,
    state: ProcessState,
    heartbeat: u64,
}

impl Reporter {
    /// Opens the status stream for `process`; the first report says `Starting`.
    pub fn new(bus: &Bus, process: Process) -> Result<Self, BusError> {
        let mut r = Self {
            publisher: bus.publisher::<Status>(Stream::Status)?,
            process,
            state: ProcessState::Starting,
            heartbeat: 0,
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

    /// A heartbeat: the current state, no fault.
    pub fn beat(&mut self, stamp_ns: u64) -> Result<(), BusError> {
        self.report(stamp_ns, 0, 0, 0.0)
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
        Ok(())
    }
}
