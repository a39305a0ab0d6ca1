//! Why a bridge or a mirror could not run; each message is one line.

use bus::{BusError, Stream};

/// Why a bridge or a mirror could not run.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BridgeError {
    /// Neither `--listen` nor `--connect` was given.
    #[error("no endpoint: give --listen tcp/HOST:PORT or --connect tcp/HOST:PORT")]
    NoEndpoint,
    /// An endpoint that cannot be used.
    #[error("endpoint {endpoint:?}: {why}")]
    Endpoint {
        /// As given.
        endpoint: String,
        /// What is wrong with it.
        why: String,
    },
    /// A list of streams with a name that is not one of the run's.
    #[error("{0}")]
    Streams(String),
    /// A stream asked for in both directions.
    #[error("{0} cannot go both out and in")]
    BothWays(Stream),
    /// A stream to take in that this host already publishes: two sources would interleave.
    #[error("{stream} is published here already (by {by}): it cannot also come in from the link")]
    PublishedHere {
        /// The stream.
        stream: Stream,
        /// The nodes that publish it.
        by: String,
    },
    /// The Zenoh configuration was refused.
    #[error("zenoh configuration: {0}")]
    Config(String),
    /// The Zenoh session could not be opened (e.g. the listen port is taken).
    #[error("cannot open the zenoh session: {0}")]
    Open(String),
    /// A Zenoh declaration failed.
    #[error("zenoh {what}: {why}")]
    Zenoh {
        /// What was declared.
        what: String,
        /// Why it failed.
        why: String,
    },
    /// No run was found behind the endpoints.
    #[error("no cablearm run answered at {0} (is its bridge running and reachable?)")]
    NoRemoteRun(String),
    /// Several runs answered and none was named.
    #[error("{} runs answered ({}): choose one with --run ID", .0.len(), .0.join(", "))]
    SeveralRemoteRuns(Vec<String>),
    /// The run to mirror is live on this host already.
    #[error("run {0:?} is active on this host too: a mirror of it would mix two runs")]
    MirrorHere(String),
    /// Asked to stop (SIGINT or SIGTERM) before it was running.
    #[error("stopped before it was running")]
    Stopped,
    /// The run's bus failed.
    #[error("{0}")]
    Bus(String),
    /// The run could not be chosen or registered.
    #[error("{0}")]
    Run(String),
}

impl From<BusError> for BridgeError {
    fn from(e: BusError) -> Self {
        BridgeError::Bus(bus::one_line(&e))
    }
}

impl BridgeError {
    /// Whether the user's input is at fault (exit code 2), not the system.
    pub fn is_input(&self) -> bool {
        matches!(
            self,
            BridgeError::NoEndpoint
                | BridgeError::Endpoint { .. }
                | BridgeError::Streams(_)
                | BridgeError::BothWays(_)
                | BridgeError::PublishedHere { .. }
                | BridgeError::Config(_)
                | BridgeError::NoRemoteRun(_)
                | BridgeError::SeveralRemoteRuns(_)
                | BridgeError::MirrorHere(_)
                | BridgeError::Run(_)
        )
    }
}

/// The streams named in `list` ([`Stream::parse_list`]).
pub fn parse_streams(list: &str) -> Result<Vec<Stream>, BridgeError> {
    Stream::parse_list(list).map_err(BridgeError::Streams)
}
