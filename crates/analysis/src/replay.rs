//! A recording read back for replay: its cablearm samples in log-time order (ties in file
//! order), from an offset, for a duration, of the streams chosen, streamed from the file with a
//! bounded look-ahead ([`REORDER_NS`]), so a recording of any length plays in fixed memory.
//!
//! The reading is [`McapReader`]'s: a file that is not MCAP, is cut inside its header or is
//! corrupt gives the same errors as `analyze`; a file whose writer was killed plays up to its
//! damage, and [`Replay::completeness`] then says what `analyze` says of it. Channels whose
//! schema is not one of cablearm's streams, and messages that do not decode as their stream's
//! samples, are counted and skipped.

use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap};
use std::io::Read;

use bus::{Decoded, Stream};

use crate::read::{Completeness, Event, McapReader};
use crate::AnalysisError;

/// How far ahead of the message handed out the file is read, in log time (ns): the recorder
/// writes in the order it receives, so its log times are in order but for the interleaving of
/// its streams, far less than this.
pub const REORDER_NS: u64 = 1_000_000_000;

/// What of a recording to play.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReplayOptions {
    /// The streams to play, in any order; the others are read and skipped.
    pub streams: Vec<Stream>,
    /// Skip what was logged before this long after the first message (ns of log time).
    pub start_offset_ns: u64,
    /// Play what was logged within this long after the start offset (ns), all when `None`.
    pub duration_ns: Option<u64>,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        ReplayOptions {
            streams: Stream::ALL.to_vec(),
            start_offset_ns: 0,
            duration_ns: None,
        }
    }
}

/// One recorded sample, as it was logged.
#[derive(Debug, Clone, Copy)]
pub struct Recorded {
    /// When the recorder received it (ns since the Unix epoch).
    pub log_time: u64,
    /// The sample, its header as recorded (`seq`, `stamp_ns`, `publish_time`).
    pub sample: Decoded,
}

/// A sample waiting in the look-ahead: ordered by log time, then file order.
struct Waiting {
    key: (u64, u64),
    sample: Decoded,
}

impl PartialEq for Waiting {
    fn eq(&self, other: &Self) -> bool {
        self.key == other.key
    }
}
impl Eq for Waiting {}
impl PartialOrd for Waiting {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Waiting {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.key.cmp(&other.key)
    }
}

/// What was skipped while reading.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Skipped {
    /// Messages on channels that are not cablearm streams, by topic.
    pub unknown: BTreeMap<String, u64>,
    /// Messages that do not decode as their stream's samples, by topic.
    pub undecodable: BTreeMap<String, u64>,
}

/// A recording's samples in log-time order (see the module docs).
pub struct Replay<R> {
    reader: McapReader<R>,
    options: ReplayOptions,
    ahead: BinaryHeap<Reverse<Waiting>>,
    read: u64,
    latest: u64,
    first: Option<u64>,
    ended: bool,
    metadata: BTreeMap<String, BTreeMap<String, String>>,
    skipped: Skipped,
}

impl<R: Read> Replay<R> {
    /// Reads `src` for `options`.
    pub fn new(src: R, options: ReplayOptions) -> Replay<R> {
        Replay {
            reader: McapReader::new(src),
            options,
            ahead: BinaryHeap::new(),
            read: 0,
            latest: 0,
            first: None,
            ended: false,
            metadata: BTreeMap::new(),
            skipped: Skipped::default(),
        }
    }

    /// The next sample to play, or `None` at the end of what was chosen.
    pub fn next_sample(&mut self) -> Result<Option<Recorded>, AnalysisError> {
        loop {
            while !self.ended
                && self
                    .ahead
                    .peek()
                    .is_none_or(|w| self.latest < w.0.key.0.saturating_add(REORDER_NS))
            {
                self.read_one()?;
            }
            let Some(Reverse(w)) = self.ahead.pop() else {
                return Ok(None);
            };
            let first = *self.first.get_or_insert(w.key.0);
            let from = first.saturating_add(self.options.start_offset_ns);
            if w.key.0 < from || !self.options.streams.contains(&w.sample.stream()) {
                continue;
            }
            if let Some(d) = self.options.duration_ns {
                if w.key.0 >= from.saturating_add(d) {
                    // Everything after is later still: the rest of the file is not read.
                    self.ahead.clear();
                    self.ended = true;
                    return Ok(None);
                }
            }
            return Ok(Some(Recorded {
                log_time: w.key.0,
                sample: w.sample,
            }));
        }
    }

    /// Reads one event of the file into the look-ahead.
    fn read_one(&mut self) -> Result<(), AnalysisError> {
        let Some(event) = self.reader.next_event()? else {
            self.ended = true;
            return Ok(());
        };
        match event {
            Event::Message(m) => {
                let Some(stream) = m.channel.stream else {
                    *self
                        .skipped
                        .unknown
                        .entry(m.channel.topic.clone())
                        .or_default() += 1;
                    return Ok(());
                };
                let Ok(sample) = Decoded::decode(stream, m.data) else {
                    *self
                        .skipped
                        .undecodable
                        .entry(m.channel.topic.clone())
                        .or_default() += 1;
                    return Ok(());
                };
                self.latest = self.latest.max(m.log_time);
                self.ahead.push(Reverse(Waiting {
                    key: (m.log_time, self.read),
                    sample,
                }));
                self.read += 1;
            }
            Event::Metadata { name, entries } => {
                self.metadata.insert(name.to_string(), entries.clone());
            }
            _ => {}
        }
        Ok(())
    }

    /// The metadata records read so far, by name (the recorder writes `run` first).
    pub fn metadata(&self) -> &BTreeMap<String, BTreeMap<String, String>> {
        &self.metadata
    }

    /// What was skipped so far.
    pub fn skipped(&self) -> &Skipped {
        &self.skipped
    }

    /// How the file ended, once it has been read to its end (or its damage).
    pub fn completeness(&self) -> Option<&Completeness> {
        self.reader.completeness()
    }

    /// Bytes read from the file so far.
    pub fn bytes_read(&self) -> u64 {
        self.reader.bytes_read()
    }
}

/// The "run" metadata record of a recording (the recorder writes it before any message): its
/// entries, or `None` if the file has none before its first message.
pub fn run_metadata<R: Read>(src: R) -> Result<Option<BTreeMap<String, String>>, AnalysisError> {
    let mut reader = McapReader::new(src);
    while let Some(event) = reader.next_event()? {
        match event {
            Event::Metadata {
                name: "run",
                entries,
            } => return Ok(Some(entries.clone())),
            Event::Message(_) => return Ok(None),
            _ => {}
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::{JointTarget, Sample, Status, Time};
    use mcap::records::MessageHeader;

    /// An MCAP file of targets and statuses, logged at the times given (ns), in the order given.
    fn file(messages: &[(Stream, u64, u64)]) -> Vec<u8> {
        let mut out = std::io::Cursor::new(Vec::new());
        let mut w = mcap::Writer::new(&mut out).unwrap();
        let mut channels = BTreeMap::new();
        for s in [Stream::JointTarget, Stream::Status] {
            let schema = w
                .add_schema(
                    s.schema_name(),
                    bus::SCHEMA_ENCODING,
                    s.schema_text().as_bytes(),
                )
                .unwrap();
            let id = w
                .add_channel(schema, s.topic(), bus::MESSAGE_ENCODING, &BTreeMap::new())
                .unwrap();
            channels.insert(s, id);
        }
        let other = w
            .add_channel(0, "/other", "json", &BTreeMap::new())
            .unwrap();
        w.write_to_known_channel(
            &MessageHeader {
                channel_id: other,
                sequence: 0,
                log_time: 0,
                publish_time: 0,
            },
            b"{}",
        )
        .unwrap();
        for &(s, seq, log_time) in messages {
            let payload = match s {
                Stream::JointTarget => {
                    let mut t: JointTarget = bytemuck::Zeroable::zeroed();
                    t.set_header(seq, Time::from_nanos(log_time as i64));
                    bus::cdr_payload(&t)
                }
                _ => {
                    let mut t: Status = bytemuck::Zeroable::zeroed();
                    t.set_header(seq, Time::from_nanos(log_time as i64));
                    bus::cdr_payload(&t)
                }
            };
            let header = MessageHeader {
                channel_id: channels[&s],
                sequence: seq as u32,
                log_time,
                publish_time: 0,
            };
            w.write_to_known_channel(&header, &payload).unwrap();
        }
        w.finish().unwrap();
        drop(w);
        out.into_inner()
    }

    fn played(bytes: &[u8], options: ReplayOptions) -> Vec<(Stream, u64)> {
        let mut r = Replay::new(bytes, options);
        let mut out = Vec::new();
        while let Some(m) = r.next_sample().unwrap() {
            out.push((m.sample.stream(), m.sample.seq()));
        }
        assert_eq!(r.skipped().unknown.get("/other"), Some(&1));
        out
    }

    #[test]
    fn samples_come_in_log_time_order_ties_in_file_order() {
        let t = Stream::JointTarget;
        let s = Stream::Status;
        let bytes = file(&[
            (t, 0, 100),
            (t, 1, 300),
            (s, 0, 200),
            (s, 1, 300),
            (t, 2, 250),
        ]);
        assert_eq!(
            played(&bytes, ReplayOptions::default()),
            [(t, 0), (s, 0), (t, 2), (t, 1), (s, 1)]
        );
    }

    #[test]
    fn the_offset_duration_and_streams_choose_what_plays() {
        let t = Stream::JointTarget;
        let s = Stream::Status;
        let ms = 1_000_000;
        let bytes = file(&[
            (t, 0, 10 * ms),
            (s, 0, 11 * ms),
            (t, 1, 12 * ms),
            (t, 2, 13 * ms),
        ]);
        let options = ReplayOptions {
            streams: vec![t],
            start_offset_ns: ms,
            duration_ns: Some(2 * ms),
        };
        // From 11 ms up to (not including) 13 ms of log time: only target 1.
        assert_eq!(played(&bytes, options), [(t, 1)]);
    }
}
