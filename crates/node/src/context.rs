//! What a handler is given at each wake-up: the bus and its status reports.

use bus::report::Reporter;
use bus::{Bus, BusError, ProcessState};

/// The node's bus and, for a process that reports, its [`Reporter`] on `/arm/status`. For one
/// that does not ([`crate::Setup::reports`] `None`), every report is a no-op.
#[derive(Debug)]
pub struct Context {
    pub(crate) reporter: Option<Reporter>,
    bus: Bus,
}

impl Context {
    pub(crate) fn new(bus: Bus) -> Context {
        Context {
            reporter: None,
            bus,
        }
    }

    /// The node's bus.
    pub fn bus(&self) -> &Bus {
        &self.bus
    }

    /// A sample stamped `stamp_ns` (ns of mission time) went out: a heartbeat, if one is due
    /// ([`Reporter::beat_due`]).
    pub fn beat_due(&mut self, stamp_ns: u64) -> Result<(), BusError> {
        self.report(|r| r.beat_due(stamp_ns).map(drop))
    }

    /// Moves to `state` and reports it, stamped `stamp_ns`.
    pub fn state(&mut self, state: ProcessState, stamp_ns: u64) -> Result<(), BusError> {
        self.report(|r| r.state(state, stamp_ns))
    }

    /// Reports a fault (a `bus::fault` code) with its detail and value (SI); the state stays.
    pub fn fault(
        &mut self,
        stamp_ns: u64,
        fault: u32,
        detail: u32,
        value: f64,
    ) -> Result<(), BusError> {
        self.report(|r| r.fault(stamp_ns, fault, detail, value))
    }

    /// A protective stop, with the fault that caused it ([`Reporter::stop`]).
    pub fn protective_stop(
        &mut self,
        stamp_ns: u64,
        fault: u32,
        detail: u32,
        value: f64,
    ) -> Result<(), BusError> {
        self.report(|r| r.stop(stamp_ns, fault, detail, value))
    }

    /// The process fails: state `fault`, with the fault ([`Reporter::failed`]).
    pub(crate) fn failed(
        &mut self,
        stamp_ns: u64,
        fault: u32,
        detail: u32,
        value: f64,
    ) -> Result<(), BusError> {
        self.report(|r| r.failed(stamp_ns, fault, detail, value))
    }

    /// Hands the reporter to `f`; a no-op for a process that does not report.
    fn report(
        &mut self,
        f: impl FnOnce(&mut Reporter) -> Result<(), BusError>,
    ) -> Result<(), BusError> {
        self.reporter.as_mut().map_or(Ok(()), f)
    }
}
