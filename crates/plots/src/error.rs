//! The one error type of the crate: every variant renders as one line that names what could
//! not be drawn, encoded or written; why is its source (print the chain, `outer: cause`).

/// Why a figure could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The embedded font does not load, so no text can be laid out.
    #[error("the embedded font does not load")]
    Font,
    /// Drawing failed (plotters' own error: the figures are drawn into memory), or there is
    /// nothing to draw.
    #[error("cannot draw {what}")]
    Draw {
        /// The figure, e.g. `the latency plot`.
        what: String,
        /// Why: plotters' error (of the SVG or the bitmap backend), or a sentence.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A raster could not be encoded as PNG.
    #[error("cannot encode {what}")]
    Encode {
        /// The figure, e.g. `the latency plot`.
        what: String,
        /// The encoder's error.
        #[source]
        source: png::EncodingError,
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

#[cfg(test)]
mod tests {
    use super::*;
    use plotters::drawing::DrawingAreaErrorKind;

    use bus::one_line as chain;

    /// Joined with its cause, each error reads as its message did when the cause was spelt into
    /// it.
    #[test]
    fn the_chain_reads_as_the_message_with_its_cause_did() {
        let layout = || DrawingAreaErrorKind::<std::io::Error>::LayoutError;
        let draw = PlotError::Draw {
            what: "the latency plot".into(),
            source: layout().into(),
        };
        assert_eq!(
            chain(&draw),
            format!("cannot draw the latency plot: {}", layout())
        );
        let empty = PlotError::Draw {
            what: "the mission plot m.svg".into(),
            source: "the plan has no ticks".into(),
        };
        assert_eq!(
            chain(&empty),
            "cannot draw the mission plot m.svg: the plan has no ticks"
        );
        let io = || std::io::Error::from(std::io::ErrorKind::WriteZero);
        let encode = PlotError::Encode {
            what: "the latency plot".into(),
            source: png::EncodingError::IoError(io()),
        };
        assert_eq!(
            chain(&encode),
            format!("cannot encode the latency plot: {}", io())
        );
    }
}
