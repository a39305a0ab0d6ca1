//! A run seen from another host: what a process reading a mirrored run (`monitor --connect`)
//! is told of the link to the run's host. The bridge keeps it; a reader asks for a
//! [`LinkStatus`] when it reports.

/// The link to a remote run, as its mirror saw it when asked.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LinkStatus {
    /// The endpoint connected to (e.g. `tcp/10.0.0.1:7447`).
    pub endpoint: String,
    /// Whether the run's host was heard from within the silence limit.
    pub up: bool,
    /// Outages so far: times nothing was heard for longer than the silence limit.
    pub outages: u64,
    /// How long the current outage has lasted (s); 0 while up.
    pub down_s: f64,
    /// The longest outage so far, the current one included (s).
    pub longest_outage_s: f64,
    /// The source host's clock minus this host's (ns), from the probe with the shortest
    /// round trip among the latest ones; `None` before the first answer.
    pub clock_offset_ns: Option<i64>,
    /// How far [`LinkStatus::clock_offset_ns`] can be off: half that probe's round trip (ns).
    pub clock_uncertainty_ns: Option<i64>,
    /// Samples received from the link.
    pub received: u64,
    /// Samples from the link refused (not a bridge sample, the wrong stream, not CDR).
    pub rejected: u64,
    /// The source's bridge said the run ended.
    pub source_ended: bool,
    /// From a sample's publish on the source's bus to its arrival here, p50 and p99 (ns; the
    /// clock offset taken out; 0 before any sample).
    pub latency_ns: [u64; 2],
    /// The largest such latency (ns).
    pub latency_max_ns: u64,
    /// From the source's bridge putting a sample to its arrival here, p50 and p99 (ns): the
    /// network's part of [`LinkStatus::latency_ns`].
    pub wire_latency_ns: [u64; 2],
}

/// Something that knows the link to a remote run: asked once per report.
pub trait LinkSource: Send + Sync {
    /// The link now.
    fn link_status(&self) -> LinkStatus;
}
