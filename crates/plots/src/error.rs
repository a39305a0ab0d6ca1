//! The one error type of the crate: every variant renders as one line that names what could
//! not be drawn, encoded or written.

/// Why a figure could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The embedded font does not load, so no text can be laid out.
    #[error("the embedded font does not load")]
    Font,
    /// Drawing failed (plotters' own error: the figures are drawn into memory).
    #[error("cannot draw {what}: {reason}")]
    Draw {
        /// The figure, e.g. `the latency plot`.
        what: String,
        /// Why, one line.
        reason: String,
    },
    /// A raster could not be encoded as PNG.
    #[error("cannot encode {what}: {reason}")]
    Encode {
        /// The figure, e.g. `the latency plot`.
        what: String,
        /// Why, one line.
        reason: String,
    },
    /// A file could not be written.
    #[error("cannot write {what}")]
    Write {
        /// The file, e.g. its path.
        what: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
}
