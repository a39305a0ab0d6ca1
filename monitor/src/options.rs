//! What the monitor is asked to do, why it cannot, and the run it attaches to.

use std::collections::BTreeMap;
use std::path::PathBuf;

use bus::{BusError, Process};

/// The cause under a [`MonitorError`]: an I/O, MCAP or scenario error, or one said in words.
pub type Cause = Box<dyn std::error::Error + Send + Sync>;

use crate::Limits;

/// What the monitor does.
#[derive(Debug, Clone, PartialEq)]
pub struct MonitorOptions {
    /// The run to attach to; `None`: the only active run ([`bus::runs::active_runs`]).
    pub run: Option<String>,
    /// Wait for the run to become active (or, with `run` `None`, for one run to be) instead of
    /// refusing.
    pub wait: bool,
    /// Record every stream to this MCAP file (created or overwritten).
    pub record: Option<PathBuf>,
    /// Print JSON lines even on a terminal.
    pub headless: bool,
    /// Acknowledge each joint estimate on `/arm/status` (for a lockstep planner).
    pub ack: bool,
    /// Announce on `/arm/status` once every stream is subscribed (for a launcher); `ack`
    /// announces too.
    pub announce: bool,
    /// Entries of the recording's "run" metadata record (e.g. the run id, the parameters, the
    /// scenario TOML); a later duplicate key wins.
    pub metadata: Vec<(String, String)>,
    /// The iceoryx2 node name of the monitor.
    pub node_name: String,
    /// What the terminal view draws the joint and cable bars against.
    pub limits: Limits,
    /// Read the streams under `SCHED_FIFO` at this priority, memory locked (where permitted);
    /// the file writer then runs under `SCHED_FIFO` 1, below the reads, above normal work.
    pub realtime: Option<i32>,
    /// With `realtime`: read at the normal priority while samples arrive in time, and under
    /// `SCHED_FIFO` only while they do not ([`realtime::RaiseWhenLate`]).
    pub when_late: bool,
    /// How the recording's chunks are compressed.
    pub compression: scenario::Compression,
    /// The link to the run's host, when the run is a mirror of a remote one (`--connect`):
    /// reported with the statistics, and its clock offset taken out of the latencies.
    pub link: Option<RemoteLink>,
}

/// The link to a remote run's host, as a [`bus::link::LinkSource`] reports it.
#[derive(Clone)]
pub struct RemoteLink(pub std::sync::Arc<dyn bus::link::LinkSource>);

impl core::fmt::Debug for RemoteLink {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_tuple("RemoteLink")
            .field(&self.0.link_status())
            .finish()
    }
}

impl PartialEq for RemoteLink {
    /// The same link.
    fn eq(&self, other: &Self) -> bool {
        std::sync::Arc::ptr_eq(&self.0, &other.0)
    }
}

impl Default for MonitorOptions {
    /// Attach to the only active run, no recording, no acks, node name `monitor`, the limits
    /// of the default scenario.
    fn default() -> Self {
        MonitorOptions {
            run: None,
            wait: false,
            record: None,
            headless: false,
            ack: false,
            announce: false,
            metadata: Vec::new(),
            node_name: Process::Monitor.name().into(),
            limits: Limits::default(),
            realtime: None,
            when_late: false,
            compression: scenario::Compression::default(),
            link: None,
        }
    }
}

/// Why the monitor could not run; each message is one line.
#[derive(Debug, thiserror::Error)]
pub enum MonitorError {
    /// No run could be chosen to attach to.
    #[error(transparent)]
    Attach(#[from] bus::runs::AttachError),
    /// The bus failed (opening, subscribing, publishing an ack, waiting).
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The MCAP file could not be created or written.
    #[error("cannot record to {}", path.display())]
    Record {
        /// The file.
        path: PathBuf,
        /// What failed.
        #[source]
        source: Cause,
    },
    /// A `--meta-file` could not be read.
    #[error("cannot read --meta-file {key}={}", path.display())]
    MetaFile {
        /// The metadata key.
        key: String,
        /// The file.
        path: PathBuf,
        /// What failed.
        #[source]
        source: Cause,
    },
    /// The `--scenario` file could not be read or is not a valid scenario.
    #[error("--scenario {}", path.display())]
    Scenario {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        #[source]
        source: Cause,
    },
}

impl MonitorError {
    /// Whether the monitor was given bad input (a `--meta-file` or `--scenario` it cannot use, a
    /// run that is not active or is another user's), as opposed to failing while it ran.
    pub fn is_input(&self) -> bool {
        matches!(
            self,
            MonitorError::MetaFile { .. }
                | MonitorError::Scenario { .. }
                | MonitorError::Attach(_)
                | MonitorError::Bus(BusError::NotOwner { .. } | BusError::ForeignFile { .. })
        )
    }
}

/// The run to attach to, and whether it was chosen through the registry (no run named):
/// [`bus::runs::attach_to`].
pub(crate) fn attach_to(opts: &MonitorOptions) -> Result<(String, bool), MonitorError> {
    let waiting = |run: &str| tracing::info!("waiting for run {run:?}");
    Ok(bus::runs::attach_to(
        opts.run.as_deref(),
        opts.wait,
        waiting,
    )?)
}

/// The "run" metadata record: `run_id` first (replaced if the caller gives one), then the
/// caller's entries.
pub(crate) fn run_metadata(opts: &MonitorOptions, run_id: &str) -> BTreeMap<String, String> {
    let mut meta = BTreeMap::from([("run_id".to_string(), run_id.to_string())]);
    meta.extend(opts.metadata.iter().cloned());
    meta
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_metadata_has_the_run_id_unless_given() {
        let mut o = MonitorOptions {
            metadata: vec![("scenario".into(), "x = 1".into())],
            ..MonitorOptions::default()
        };
        let m = run_metadata(&o, "r7");
        assert_eq!(m["run_id"], "r7");
        assert_eq!(m["scenario"], "x = 1");
        o.metadata.push(("run_id".into(), "given".into()));
        assert_eq!(run_metadata(&o, "r7")["run_id"], "given");
        assert_eq!(MonitorOptions::default().node_name, "monitor");
    }
}
