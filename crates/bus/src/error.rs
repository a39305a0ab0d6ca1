//! The error of the bus, and the causes it carries.

use std::error::Error;

use crate::samples::Stream;

/// The cause under a [`BusError`]: iceoryx2's error, an I/O error, or a sentence, as it came.
pub(crate) type Cause = Box<dyn Error + Send + Sync>;

/// Errors of the bus; each message is one line. Where a cause is known it is the error's
/// [`source`](Error::source), not part of its message: print the whole chain (`outer: cause`)
/// to see it.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The run id or node name cannot be used.
    #[error("invalid {what} {value:?}")]
    InvalidName {
        /// What was named (`run id`, `node name`).
        what: &'static str,
        /// The name given.
        value: String,
        /// Why it was refused.
        #[source]
        source: Box<dyn Error + Send + Sync>,
    },
    /// The iceoryx2 node could not be created.
    #[error("cannot open the bus for run {run_id:?}")]
    Node {
        /// The run id.
        run_id: String,
        /// iceoryx2's error, or what is wrong with the run's files or lock.
        #[source]
        source: Box<dyn Error + Send + Sync>,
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
    #[error("cannot open stream {stream}")]
    Service {
        /// The stream.
        stream: Stream,
        /// iceoryx2's error.
        #[source]
        source: Box<dyn Error + Send + Sync>,
    },
    /// A publisher, subscriber, notifier or listener could not be created (e.g. no slot left).
    #[error("cannot create a {port} on {stream}")]
    Port {
        /// Which port (`publisher`, `subscriber`, `notifier`, `listener`).
        port: &'static str,
        /// The stream.
        stream: Stream,
        /// iceoryx2's error.
        #[source]
        source: Box<dyn Error + Send + Sync>,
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
    #[error("{op} on {stream} failed")]
    Io {
        /// What failed (`loan`, `send`, `notify`, `receive`, `update connections`).
        op: &'static str,
        /// The stream.
        stream: Stream,
        /// iceoryx2's error.
        #[source]
        source: Box<dyn Error + Send + Sync>,
    },
    /// Waiting failed (WaitSet creation, attachment or wait; or nothing to wait on).
    #[error("wait failed")]
    Wait(#[source] Box<dyn Error + Send + Sync>),
    /// A CDR payload could not be decoded.
    #[error("cannot decode CDR payload: {0}")]
    Decode(String),
}

/// A cause with what was being done when it came: `what: cause` in a chain.
#[derive(Debug, thiserror::Error)]
#[error("{what}")]
pub(crate) struct Context {
    what: String,
    #[source]
    source: Cause,
}

/// `source` as the cause of a step described by `what` (e.g. `cannot lock …`).
pub(crate) fn context(what: impl Into<String>, source: impl Into<Cause>) -> Cause {
    Box::new(Context {
        what: what.into(),
        source: source.into(),
    })
}

/// An error and its chain of causes on one line, `outer: inner: …` (a line break in any of
/// them becomes a space): how every cablearm binary prints an error, and the text of a cause
/// that has to become an `io::Error`.
pub fn one_line(e: &dyn Error) -> String {
    let mut line = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        line.push_str(": ");
        line.push_str(&c.to_string());
        cause = c.source();
    }
    line.replace('\n', " ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::access::{Refusal, Unusable};
    use crate::run_files::refused;
    use iceoryx2::node::{NodeCreationFailure, NodeListFailure};
    use iceoryx2::port::publisher::PublisherCreateError;
    use iceoryx2::port::SendError;
    use iceoryx2::prelude::NodeName;
    use iceoryx2::service::builder::event::EventOpenOrCreateError;
    use std::path::Path;

    /// Each error with a cause reads, joined with its chain, exactly as its message did when the
    /// cause was spelt into it: `outer: cause`.
    #[test]
    fn the_chain_reads_as_the_message_with_its_cause_did() {
        let io = || std::io::Error::from_raw_os_error(libc::EACCES);
        let stream = Stream::JointTarget;
        let cases: [(BusError, String); 8] = [
            (
                refused(
                    "r1",
                    Path::new("/x/y"),
                    Refusal::Other(Unusable::Create(io())),
                ),
                format!(
                    "cannot open the bus for run \"r1\": /x/y: cannot create it: {}",
                    io()
                ),
            ),
            (
                refused("r1", Path::new("/x/y"), Refusal::Other(Unusable::NotAFile)),
                "cannot open the bus for run \"r1\": /x/y: it is not a regular file".into(),
            ),
            (
                BusError::Node {
                    run_id: "r1".into(),
                    source: context("cannot lock /x/y.lock", io()),
                },
                format!(
                    "cannot open the bus for run \"r1\": cannot lock /x/y.lock: {}",
                    io()
                ),
            ),
            (
                BusError::Node {
                    run_id: "r1".into(),
                    source: NodeCreationFailure::InsufficientPermissions.into(),
                },
                "cannot open the bus for run \"r1\": NodeCreationFailure::InsufficientPermissions"
                    .into(),
            ),
            (
                BusError::Service {
                    stream,
                    source: context("event service", EventOpenOrCreateError::SystemInFlux),
                },
                "cannot open stream /arm/joint_target: event service: \
                 EventOpenOrCreateError::SystemInFlux"
                    .into(),
            ),
            (
                BusError::Service {
                    stream,
                    source: context("cannot list the nodes", NodeListFailure::Interrupt),
                },
                "cannot open stream /arm/joint_target: cannot list the nodes: \
                 NodeListFailure::Interrupt"
                    .into(),
            ),
            (
                BusError::Port {
                    port: "publisher",
                    stream,
                    source: PublisherCreateError::ExceedsMaxSupportedPublishers.into(),
                },
                "cannot create a publisher on /arm/joint_target: \
                 PublisherCreateError::ExceedsMaxSupportedPublishers"
                    .into(),
            ),
            (
                BusError::Io {
                    op: "send",
                    stream,
                    source: SendError::ConnectionCorrupted.into(),
                },
                "send on /arm/joint_target failed: SendError::ConnectionCorrupted".into(),
            ),
        ];
        for (e, line) in cases {
            assert_eq!(one_line(&e), line);
            assert!(
                line.starts_with(&e.to_string()),
                "{e}: the cause is not in the message"
            );
            assert_ne!(e.to_string(), line, "{e}: the cause is not in the message");
        }
    }

    /// Names refused by [`crate::Bus::open`] before anything is opened, and a waiter with nothing
    /// to wait on.
    #[test]
    fn refused_names_and_an_empty_wait_read_as_before() {
        let long = "n".repeat(1000);
        let e = crate::Bus::open("r1", &long).unwrap_err();
        let why = NodeName::new(&long).unwrap_err();
        assert_eq!(one_line(&e), format!("invalid node name {long:?}: {why}"));
        let e = crate::Bus::open("a b", "n").unwrap_err();
        assert_eq!(
            one_line(&e),
            "invalid run id \"a b\": ' ' is not allowed (only letters, digits, '-' and '_')"
        );
        let e = crate::Waiter::new()
            .unwrap()
            .wait(core::time::Duration::ZERO)
            .unwrap_err();
        assert_eq!(one_line(&e), "wait failed: nothing to wait on");
    }
}
