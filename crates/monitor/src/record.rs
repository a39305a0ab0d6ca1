//! The MCAP recorder: one schema and one channel per stream, zstd chunks closed at least twice
//! a second, a "run" metadata record first and a "recording" one last.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use bus::{cdr_payload, Sample, Stream, MESSAGE_ENCODING, SCHEMA_ENCODING};
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};

use crate::stats::index;
use crate::MonitorError;

/// How often the open chunk is closed and written out: what a `kill -9` can lose at most
/// (plus one wake-up interval).
pub(crate) const FLUSH_PERIOD: Duration = Duration::from_millis(500);

/// Writes every sample to an MCAP file.
pub(crate) struct Recorder {
    writer: Writer<BufWriter<File>>,
    path: PathBuf,
    channels: [u16; 5],
    last_log_time: u64,
    unflushed: bool,
    last_flush: Instant,
}

impl Recorder {
    /// Creates (or truncates) `path` and writes the header, the schemas, the channels and the
    /// "run" metadata record `run`, then flushes so even an empty recording is readable.
    pub(crate) fn create(
        path: &Path,
        run: BTreeMap<String, String>,
    ) -> Result<Recorder, MonitorError> {
        let err = |e: &dyn std::fmt::Display| MonitorError::Record {
            path: path.to_path_buf(),
            reason: e.to_string(),
        };
        let file = File::create(path).map_err(|e| err(&e))?;
        let mut writer = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            // zstd's default is a worker thread per core; on a small, loaded machine the
            // recorder should not compete with the control loop for every core.
            .compression_threads(0)
            .profile("")
            .create(BufWriter::new(file))
            .map_err(|e| err(&e))?;
        let mut channels = [0; 5];
        for stream in Stream::ALL {
            let schema = writer
                .add_schema(
                    stream.schema_name(),
                    SCHEMA_ENCODING,
                    stream.schema_text().as_bytes(),
                )
                .map_err(|e| err(&e))?;
            channels[index(stream)] = writer
                .add_channel(schema, stream.topic(), MESSAGE_ENCODING, &BTreeMap::new())
                .map_err(|e| err(&e))?;
        }
        writer
            .write_metadata(&Metadata {
                name: "run".into(),
                metadata: run,
            })
            .map_err(|e| err(&e))?;
        writer.flush().map_err(|e| err(&e))?;
        Ok(Recorder {
            writer,
            path: path.to_path_buf(),
            channels,
            last_log_time: 0,
            unflushed: false,
            last_flush: Instant::now(),
        })
    }

    fn error(&self, e: impl std::fmt::Display) -> MonitorError {
        MonitorError::Record {
            path: self.path.clone(),
            reason: e.to_string(),
        }
    }

    /// The file written.
    pub(crate) fn path(&self) -> &Path {
        &self.path
    }

    /// Writes `sample`, received at wall time `received_ns` (ns since the epoch), as one
    /// message: `log_time` the receive time (made strictly increasing within the file),
    /// `publish_time` the sample's `stamp_ns`, `sequence` its `seq` (wrapping at 2³²).
    pub(crate) fn write<T: Sample>(
        &mut self,
        sample: &T,
        received_ns: u64,
    ) -> Result<(), MonitorError> {
        let log_time = received_ns.max(self.last_log_time + 1);
        self.last_log_time = log_time;
        let header = MessageHeader {
            channel_id: self.channels[index(T::STREAM)],
            sequence: sample.seq() as u32,
            log_time,
            publish_time: sample.stamp_ns(),
        };
        self.writer
            .write_to_known_channel(&header, &cdr_payload(sample))
            .map_err(|e| self.error(e))?;
        self.unflushed = true;
        Ok(())
    }

    /// Closes the open chunk and writes it out if [`FLUSH_PERIOD`] has passed since the last
    /// time and something was written since.
    pub(crate) fn flush_if_due(&mut self, now: Instant) -> Result<(), MonitorError> {
        if self.unflushed && now.duration_since(self.last_flush) >= FLUSH_PERIOD {
            self.writer.flush().map_err(|e| self.error(e))?;
            self.unflushed = false;
            self.last_flush = now;
        }
        Ok(())
    }

    /// Writes the "recording" metadata record `recording`, the summary and the footer, and
    /// flushes the file.
    pub(crate) fn finish(
        mut self,
        recording: BTreeMap<String, String>,
    ) -> Result<PathBuf, MonitorError> {
        self.writer
            .write_metadata(&Metadata {
                name: "recording".into(),
                metadata: recording,
            })
            .map_err(|e| self.error(e))?;
        self.writer.finish().map_err(|e| self.error(e))?;
        let Recorder { writer, path, .. } = self;
        let mut file = writer.into_inner();
        file.flush().map_err(|e| MonitorError::Record {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        Ok(path)
    }
}
