//! How the recorder writes its MCAP file (`[recording]`).

use serde::{Deserialize, Serialize};

/// The recorder's file (`[recording]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecordingConfig {
    /// How the recorder compresses its chunks.
    pub compression: Compression,
}

/// How an MCAP chunk is compressed. Every MCAP reader (Foxglove, PlotJuggler, the `mcap`
/// Python package) reads all three.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Compression {
    /// LZ4: a third of zstd's CPU time, in blocks short enough (under 1 ms) not to hold the
    /// observers of a live run off a core for long; the files come out larger.
    #[default]
    Lz4,
    /// zstd (its default level): the smallest files, at 2 to 4 ms of CPU per block.
    Zstd,
    /// None: the least CPU, the largest files.
    None,
}

impl Compression {
    /// Its name, as `[recording] compression` and `--compression` take it.
    pub fn name(self) -> &'static str {
        match self {
            Compression::Lz4 => "lz4",
            Compression::Zstd => "zstd",
            Compression::None => "none",
        }
    }
}
