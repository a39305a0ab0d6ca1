//! The one error type of the crate: every variant renders as one line that says what is wrong
//! and, for damage, where (a byte offset from the start of the file).

/// Why a recording could not be read, or an output not written.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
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
    #[error("corrupt at byte {offset}: {reason}")]
    Corrupt {
        /// Byte offset of the damaged record from the start of the file.
        offset: u64,
        /// What is wrong, one line.
        reason: String,
    },
    /// Reading the input failed (an I/O error of the source itself).
    #[error("read failed at byte {offset}: {reason}")]
    Read {
        /// Bytes read before the failure.
        offset: u64,
        /// The I/O error, one line.
        reason: String,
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

impl AnalysisError {
    /// Whether the input is at fault (not an MCAP, truncated, corrupt, unreadable), as opposed
    /// to an output that could not be written. Command lines map the first to a usage/input
    /// exit code.
    pub fn is_input(&self) -> bool {
        !matches!(self, AnalysisError::Output(_))
    }
}

/// Renders an error and its sources on one line (some library errors span several lines).
pub(crate) fn one_line(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        let more = s.to_string();
        if !text.contains(&more) {
            text.push_str(": ");
            text.push_str(&more);
        }
        source = s.source();
    }
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_on_one_line() {
        let e = AnalysisError::Corrupt {
            offset: 12,
            reason: "bad chunk CRC".into(),
        };
        assert_eq!(e.to_string(), "corrupt at byte 12: bad chunk CRC");
        assert!(e.is_input());
        assert!(!AnalysisError::Output("x".into()).is_input());
        let io = std::io::Error::other("line one\n  line two");
        assert_eq!(one_line(&io), "line one line two");
    }
}
