//! A recording opened for playing: [`analysis::replay`]'s reader, with the file named in its
//! errors, opened again from any point for a loop or a seek.

use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use analysis::replay::{Recorded, Replay, ReplayOptions};
use analysis::Completeness;
use bus::Stream;

use crate::PlayError;

/// A recording being played: its samples of the chosen streams in log-time order, read from
/// a start offset to the end of a window, and read again from any point for a loop or a seek.
pub struct Recording {
    path: PathBuf,
    streams: Vec<Stream>,
    /// The start offset and the end of the window (ns from the first message).
    from_ns: u64,
    until_ns: Option<u64>,
    replay: Replay<BufReader<File>>,
}

impl Recording {
    /// Opens `path` for `streams`, from `from_ns` after its first message to `until_ns` (ns
    /// after it; the end when `None`). Nothing is read yet.
    pub fn open(
        path: &Path,
        streams: &[Stream],
        from_ns: u64,
        until_ns: Option<u64>,
    ) -> Result<Recording, PlayError> {
        let replay = Self::reader(path, streams, from_ns, until_ns)?;
        Ok(Recording {
            path: path.to_path_buf(),
            streams: streams.to_vec(),
            from_ns,
            until_ns,
            replay,
        })
    }

    fn reader(
        path: &Path,
        streams: &[Stream],
        from_ns: u64,
        until_ns: Option<u64>,
    ) -> Result<Replay<BufReader<File>>, PlayError> {
        let file = File::open(path).map_err(|source| PlayError::Open {
            path: path.to_path_buf(),
            source,
        })?;
        let options = ReplayOptions {
            streams: streams.to_vec(),
            start_offset_ns: from_ns,
            duration_ns: until_ns.map(|u| u.saturating_sub(from_ns)),
        };
        Ok(Replay::new(BufReader::new(file), options))
    }

    /// The next sample, or `None` at the end of the window.
    pub fn next_sample(&mut self) -> Result<Option<Recorded>, PlayError> {
        self.replay.next_sample().map_err(|source| PlayError::Read {
            path: self.path.clone(),
            source,
        })
    }

    /// From `at_ns` after the first message (within the window), again.
    pub fn restart(&mut self, at_ns: u64) -> Result<(), PlayError> {
        let at = at_ns.max(self.from_ns);
        self.replay = Self::reader(&self.path, &self.streams, at, self.until_ns)?;
        Ok(())
    }

    /// The metadata records read so far, by name (the recorder writes `run` first).
    pub fn metadata(
        &self,
    ) -> &std::collections::BTreeMap<String, std::collections::BTreeMap<String, String>> {
        self.replay.metadata()
    }

    /// What `analyze` would warn about, of what was read so far.
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        if let Some(Completeness::Incomplete(i)) = self.replay.completeness() {
            w.push(format!("incomplete: {i}"));
        }
        let skipped = self.replay.skipped();
        for (topic, n) in &skipped.unknown {
            w.push(format!(
                "{n} messages on {topic} are not of a cablearm stream (skipped)"
            ));
        }
        for (topic, n) in &skipped.undecodable {
            w.push(format!(
                "{n} messages on {topic} are not its stream's samples (skipped)"
            ));
        }
        w
    }
}
