//! What an export and a recovery say they wrote, as `cablearm analyze --export` and
//! `cablearm recover` print it.

use crate::{Exported, Recovered};
use std::path::Path;

impl Exported {
    /// One line per table written: its path and rows (and the messages that did not decode).
    pub fn listing(&self) -> String {
        self.files
            .iter()
            .map(|f| {
                let skipped = if f.skipped > 0 {
                    format!(", {} messages skipped (payload did not decode)", f.skipped)
                } else {
                    String::new()
                };
                format!("export: {} {} rows{skipped}\n", f.path.display(), f.rows)
            })
            .collect()
    }
}

impl Recovered {
    /// What was written from `input` into `output`, then what was lost ([`Recovered::loss`]):
    /// two lines.
    pub fn listing(&self, input: &Path, output: &Path) -> String {
        format!(
            "recovered {} messages ({} channels, {} schemas, {} metadata records, {} attachments) \
             from {} into {}\n{}\n",
            self.messages,
            self.channels,
            self.schemas,
            self.metadata,
            self.attachments,
            input.display(),
            output.display(),
            self.loss()
        )
    }
}
