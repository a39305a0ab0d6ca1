//! The error of the bus.

use crate::samples::Stream;

/// Errors of the bus; each message is one line.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The run id or node name cannot be used.
    #[error("invalid {what} {value:?}: {reason}")]
    InvalidName {
        /// What was named (`run id`, `node name`).
        what: &'static str,
        /// The name given.
        value: String,
        /// Why it was refused.
        reason: String,
    },
    /// The iceoryx2 node could not be created.
    #[error("cannot open the bus for run {run_id:?}: {reason}")]
    Node {
        /// The run id.
        run_id: String,
        /// iceoryx2's error.
        reason: String,
    },
    /// The run named is another user's: only its owner may attach to it.
    #[error("run {run_id:?} belongs to {owner}; only its owner can attach")]
    NotOwner {
        /// The run id.
        run_id: String,
        /// Whose run it is.
        owner: crate::User,
    },
    /// A file or directory the run needs belongs to another user (who may have created it
    /// first, to take the run over): the bus is not opened.
    #[error(
        "cannot open the bus for run {run_id:?}: {} belongs to {owner}, not to this user",
        path.display()
    )]
    ForeignFile {
        /// The run id.
        run_id: String,
        /// The file or directory.
        path: std::path::PathBuf,
        /// Its owner.
        owner: crate::User,
    },
    /// A stream's service could not be opened or created (e.g. a type or settings mismatch).
    #[error("cannot open stream {stream}: {reason}")]
    Service {
        /// The stream.
        stream: Stream,
        /// iceoryx2's error.
        reason: String,
    },
    /// A publisher, subscriber, notifier or listener could not be created (e.g. no slot left).
    #[error("cannot create a {port} on {stream}: {reason}")]
    Port {
        /// Which port (`publisher`, `subscriber`, `notifier`, `listener`).
        port: &'static str,
        /// The stream.
        stream: Stream,
        /// iceoryx2's error.
        reason: String,
    },
    /// The sample type does not belong to the stream asked for.
    #[error("{type_name} travels on {expected}, not on {asked}")]
    WrongStream {
        /// The sample type.
        type_name: &'static str,
        /// Its stream.
        expected: Stream,
        /// The stream asked for.
        asked: Stream,
    },
    /// Sending, notifying or receiving failed.
    #[error("{op} on {stream} failed: {reason}")]
    Io {
        /// What failed (`loan`, `send`, `notify`, `receive`, `update connections`).
        op: &'static str,
        /// The stream.
        stream: Stream,
        /// iceoryx2's error.
        reason: String,
    },
    /// Waiting failed (WaitSet creation, attachment or wait).
    #[error("wait failed: {0}")]
    Wait(String),
    /// A CDR payload could not be decoded.
    #[error("cannot decode CDR payload: {0}")]
    Decode(String),
}
