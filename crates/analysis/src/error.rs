//! The one error type of the crate: every variant says in one line what is wrong and, for
//! damage, where (a byte offset from the start of the file). A variant caused by another error
//! (an I/O error, a decompressor's, the mcap crate's, a damaged field) carries it as its
//! [`source`](std::error::Error::source): [`one_line`] renders the whole chain.

use crate::bytes::FieldError;

/// Why a recording could not be read, or an output not written.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    /// The input is not an MCAP file at all (empty, or no MCAP magic at its start).
    #[error("not an MCAP file: {0}")]
    NotMcap(String),
    /// The input ends before its header record is complete: nothing in it can be read.
    #[error("truncated: {0}")]
    Truncated(String),
    /// The input is damaged: a bad CRC, a chunk that does not decompress, a record that does not
    /// parse, records that contradict each other. `offset` is the byte where the damaged record
    /// starts.
    #[error("corrupt at byte {offset}")]
    Corrupt {
        /// Byte offset of the damaged record from the start of the file.
        offset: u64,
        /// What is damaged.
        #[source]
        cause: Damage,
    },
    /// Reading the input failed (an I/O error of the source itself).
    #[error("read failed at byte {offset}")]
    Read {
        /// Bytes read before the failure.
        offset: u64,
        /// The source's error.
        #[source]
        cause: std::io::Error,
    },
    /// Writing an output failed (a recovered file, an export).
    #[error("{0}")]
    Output(String),
    /// An output path names something an output may not replace: a device, a pipe, a socket,
    /// a directory or a symbolic link (a usage error: nothing was written).
    #[error("{path} is {kind}, not a regular file: an output replaces only a regular file")]
    NotRegular {
        /// The path, as given.
        path: String,
        /// What is there, with its article (`a character device`).
        kind: &'static str,
    },
}

/// What is damaged in a file that is [`AnalysisError::Corrupt`].
#[derive(Debug, thiserror::Error)]
pub enum Damage {
    /// A field of a record cannot be read.
    #[error("{record} record")]
    Field {
        /// The kind of record (`chunk`, `schema`, …).
        record: &'static str,
        /// What is wrong with the field.
        #[source]
        cause: FieldError,
    },
    /// A chunk's records do not decompress.
    #[error("the chunk does not decompress ({compression})")]
    Decompress {
        /// The chunk's compression, `zstd` or `lz4`.
        compression: &'static str,
        /// The decompressor's error.
        #[source]
        cause: std::io::Error,
    },
    /// The zstd decompressor could not be made ready for a chunk.
    #[error("cannot {step} zstd")]
    ZstdSetup {
        /// What failed: `start` or `set up`.
        step: &'static str,
        /// zstd's error.
        #[source]
        cause: std::io::Error,
    },
    /// The mcap crate's reader refuses the file's records.
    #[error(transparent)]
    Mcap(mcap::McapError),
    /// Records that contradict the format or each other (sizes, CRCs, ids), in words.
    #[error("{0}")]
    Format(String),
}

impl AnalysisError {
    /// Whether the input is at fault (not an MCAP, truncated, corrupt, unreadable), as opposed
    /// to an output that could not be written. Command lines map the first to a usage/input
    /// exit code.
    pub fn is_input(&self) -> bool {
        !matches!(self, AnalysisError::Output(_))
    }
}

/// Renders an error and its sources on one line, `error: cause: …`. This crate's own messages
/// are kept as they are (each is one line; a name quoted in one keeps its spaces); other
/// libraries' are collapsed onto one line (some span several), and a source whose text is
/// already in the line is not repeated.
pub fn one_line(e: &(dyn std::error::Error + 'static)) -> String {
    let mut text = link(e);
    let mut source = e.source();
    while let Some(s) = source {
        let more = link(s);
        if !text.contains(&more) {
            text.push_str(": ");
            text.push_str(&more);
        }
        source = s.source();
    }
    text
}

/// One error's own text in a [`one_line`]: as it is if this crate wrote it, else collapsed.
fn link(e: &(dyn std::error::Error + 'static)) -> String {
    let ours = e.is::<AnalysisError>()
        || e.is::<FieldError>()
        || e.downcast_ref::<Damage>()
            .is_some_and(|d| !matches!(d, Damage::Mcap(_)));
    let text = e.to_string();
    if ours {
        text
    } else {
        text.split_whitespace().collect::<Vec<_>>().join(" ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_on_one_line() {
        let e = AnalysisError::Corrupt {
            offset: 12,
            cause: Damage::Format("bad chunk CRC".into()),
        };
        assert_eq!(e.to_string(), "corrupt at byte 12");
        assert_eq!(one_line(&e), "corrupt at byte 12: bad chunk CRC");
        assert!(e.is_input());
        assert!(!AnalysisError::Output("x".into()).is_input());
        let io = std::io::Error::other("line one\n  line two");
        assert_eq!(one_line(&io), "line one line two");
        let e = AnalysisError::Corrupt {
            offset: 3,
            cause: Damage::Decompress {
                compression: "lz4",
                cause: io,
            },
        };
        assert_eq!(
            one_line(&e),
            "corrupt at byte 3: the chunk does not decompress (lz4): line one line two"
        );
        // A name in the crate's own message keeps its spaces.
        let e = AnalysisError::Corrupt {
            offset: 5,
            cause: Damage::Format("schema \"a  b\" has the id 0".into()),
        };
        assert_eq!(
            one_line(&e),
            "corrupt at byte 5: schema \"a  b\" has the id 0"
        );
    }
}
