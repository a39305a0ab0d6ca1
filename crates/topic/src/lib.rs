//! `cablearm topic`: a running bus seen from a shell, as `ros2 topic` shows a ROS graph.
//!
//! - [`list`]: the active runs, each stream with its sample type, its publishers, its
//!   control-path readers and its observers, by node name, in the order a publish reaches them.
//! - [`echo`]: one stream's samples as they come, decoded from their bytes by the stream's own
//!   field table ([`bus::Field`]): YAML documents with each field's unit as a comment, or JSON
//!   lines with a `units` object; all of a sample or one field (`--field q`, `--field tip_z`).
//! - [`hz`]: once a second, a stream's rate and the jitter of its period (from the publishers'
//!   own publish times, so it is the publisher's timing, not this reader's), the samples lost
//!   (gaps in `seq`) and how late they reached this reader (receipt less publish time).
//!
//! Each attaches as an observer ([`bus::Bus::observe`]): a publish wakes it after every reader
//! of the control path, and a reader that falls behind loses its own oldest samples, never
//! holding up a publisher. They end on SIGINT or SIGTERM, after `--duration`, `--count` or
//! `--once`, or when a launched run ends (its launcher's registration goes; a run of processes
//! started by hand has none, and is left by signal). Values are in SI units, as on the bus.

#![warn(missing_docs)]

mod attach;
pub mod echo;
pub mod hz;
pub mod list;

pub use attach::Attach;
pub use echo::EchoArgs;
pub use hz::HzArgs;
pub use list::ListArgs;

use bus::Stream;

/// The `topic` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum TopicCommand {
    /// The active runs, their streams, and who publishes and reads each.
    List(ListArgs),
    /// Print a stream's samples as they come, decoded, with field names and units.
    Echo(EchoArgs),
    /// A stream's rate, period jitter, gaps and latency, once a second.
    Hz(HzArgs),
}

/// Why a topic tool could not run; each message is one line.
#[derive(Debug, thiserror::Error)]
pub enum TopicError {
    /// The stream named is not one of the bus's.
    #[error("no stream {name:?} (streams: {})", stream_names())]
    UnknownStream {
        /// What was named.
        name: String,
    },
    /// The field named is not one of the stream's.
    #[error("{stream} has no field {name:?} (fields: {fields})")]
    UnknownField {
        /// The stream.
        stream: Stream,
        /// What was named.
        name: String,
        /// The stream's fields.
        fields: String,
    },
    /// A value given is out of its range.
    #[error("{0}")]
    BadValue(String),
    /// No run could be attached to.
    #[error(transparent)]
    Attach(#[from] bus::runs::AttachError),
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] bus::BusError),
    /// Standard output could not be written (other than a closed pipe, which ends the tool).
    #[error("cannot write the output")]
    Output(#[source] std::io::Error),
}

impl TopicError {
    /// Whether the user's input was at fault (exit code 2): a stream, field or value that
    /// does not exist, or a run that is not active or is another user's.
    pub fn is_input(&self) -> bool {
        matches!(
            self,
            TopicError::UnknownStream { .. }
                | TopicError::UnknownField { .. }
                | TopicError::BadValue(_)
                | TopicError::Attach(_)
        )
    }
}

/// Runs one `topic` subcommand.
pub fn run(cmd: &TopicCommand) -> Result<(), TopicError> {
    match cmd {
        TopicCommand::List(a) => list::run(a),
        TopicCommand::Echo(a) => echo::run(a),
        TopicCommand::Hz(a) => hz::run(a),
    }
}

/// The stream named by its topic (`/arm/joint_estimate`) or its short name (`joint_estimate`).
pub fn parse_stream(name: &str) -> Result<Stream, TopicError> {
    Stream::named(name).ok_or_else(|| TopicError::UnknownStream { name: name.into() })
}

fn stream_names() -> String {
    Stream::ALL.map(|s| s.topic()).join(", ")
}

/// Writes a line to standard output; `Ok(false)` once the reader of a pipe has gone (the tool
/// then ends quietly, as `head` expects).
pub(crate) fn out_line(out: &mut impl std::io::Write, line: &str) -> Result<bool, TopicError> {
    match writeln!(out, "{line}").and_then(|()| out.flush()) {
        Ok(()) => Ok(true),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(false),
        Err(e) => Err(TopicError::Output(e)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stream_is_named_by_topic_or_short_name() {
        for s in Stream::ALL {
            assert_eq!(parse_stream(s.topic()).unwrap(), s);
            assert_eq!(parse_stream(s.name()).unwrap(), s);
        }
        let e = parse_stream("/arm/nothing").unwrap_err();
        assert!(e.is_input());
        let text = e.to_string();
        assert!(text.starts_with("no stream \"/arm/nothing\""), "{text}");
        assert!(text.contains("/arm/cable_state"), "{text}");
    }
}
