//! The streaming MCAP reader: any [`Read`] in, one [`Event`] at a time out, with memory bounded
//! by the largest record whatever the size of the file.
//!
//! The file is read with mcap's sans-io [`LinearReader`], which hands over whole top-level
//! records (chunks included, never more than [`ReadOptions::record_limit`] bytes). Chunks are
//! decompressed here, one at a time, and their CRC checked before any record in them is
//! yielded, so nothing from a damaged chunk is ever reported. Every record body is parsed with
//! bounds checks (`crate::bytes`): any input gives events or one error, never a panic.
//!
//! The end of the file is judged as follows:
//!
//! | what the file holds | result |
//! |---|---|
//! | nothing, or no MCAP magic at its start | [`AnalysisError::NotMcap`] |
//! | part of the magic or of the header record only | [`AnalysisError::Truncated`] |
//! | a bad CRC, a chunk that does not decompress, a record that does not parse | [`AnalysisError::Corrupt`] |
//! | records up to some point, then nothing (a killed writer: no data end, no summary, no end magic, maybe a partial last chunk) | every whole record is read, then [`Completeness::Incomplete`] |
//! | the same, ending in the chunk the writer had open (its length still the placeholder `!0`) | the same, and the records of that chunk that decompress ([`OpenChunk`]) |
//! | the whole data section, then a cut summary or no end magic | the same, [`Missing::Summary`] / [`Missing::EndMagic`] |
//! | everything up to the end magic | [`Completeness::Complete`] |
//!
//! One concern a file: the events handed out (`event`), record parsing (`records`), a chunk
//! opened in place (`chunk`), reading ahead (`ahead`) and the decompression pool beside it
//! (`pool`), and judging the end of the file (`end`).

mod ahead;
mod chunk;
mod end;
mod event;
mod pool;
mod records;

use std::collections::{BTreeMap, HashMap};
use std::io::{ErrorKind, Read};

use mcap::sans_io::{LinearReader, LinearReaderOptions};

use crate::error::Damage;
use crate::AnalysisError;
use ahead::Queue;
use pool::Workers;

pub use end::{Completeness, CutRecord, Incomplete, Missing, OpenChunk};
pub use event::{
    known_stream, AttachmentRef, ChannelInfo, ChunkStats, Event, MessageRef, SchemaInfo,
};
pub use records::record_name;

/// The largest record (a whole chunk, compressed or not, or any other record) read by default
/// (bytes). The recorder's chunks are 1 MiB.
pub const DEFAULT_RECORD_LIMIT: usize = 64 << 20;

/// Decompression threads by default ([`ReadOptions::decompress_threads`]).
pub const DEFAULT_DECOMPRESS_THREADS: usize = 2;

/// The most bytes asked of the source in one `read` call (bytes).
const READ_BLOCK: usize = 256 << 10;

/// An opcode and a length: what precedes every record body (bytes).
const RECORD_PREFIX: usize = 1 + 8;

/// Options of a [`McapReader`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReadOptions {
    /// The largest record accepted, compressed and decompressed (bytes). A record that claims
    /// more is reported as corrupt. Memory use is a small multiple of this.
    pub record_limit: usize,
    /// Threads that decompress zstd chunks ahead of the one being read, once a file has had
    /// 8 MiB of chunks; 0: every chunk in place, one record at a time. The events are the
    /// same either way.
    pub decompress_threads: usize,
}

impl Default for ReadOptions {
    fn default() -> Self {
        ReadOptions {
            record_limit: DEFAULT_RECORD_LIMIT,
            decompress_threads: DEFAULT_DECOMPRESS_THREADS,
        }
    }
}

/// Where the bytes of the current record body are.
#[derive(Debug, Clone, Copy)]
enum Src {
    /// A top-level record, copied out of the linear reader.
    Scratch,
    /// A record inside the current decompressed chunk.
    Chunk,
}

/// The event ready to be handed out.
#[derive(Debug)]
enum Current {
    None,
    Header,
    Schema(u16),
    Channel(u16),
    Message {
        channel: u16,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        src: Src,
        start: usize,
        end: usize,
    },
    Metadata,
    Attachment {
        log_time: u64,
        create_time: u64,
        name: String,
        media_type: String,
        start: usize,
        end: usize,
    },
}

/// How far the reading got.
#[derive(Debug)]
enum State {
    Reading,
    Done(Completeness),
    Failed,
}

/// Reads an MCAP file from any [`Read`] one [`Event`] at a time (see the module docs).
///
/// ```no_run
/// # fn main() -> Result<(), analysis::AnalysisError> {
/// let file = std::io::BufReader::new(std::fs::File::open("run.mcap").unwrap());
/// let mut reader = analysis::McapReader::new(file);
/// while let Some(event) = reader.next_event()? {
///     if let analysis::Event::Message(m) = event {
///         println!("{} {}", m.channel.topic, m.publish_time);
///     }
/// }
/// println!("{:?}", reader.completeness());
/// # Ok(()) }
/// ```
pub struct McapReader<R> {
    src: R,
    lin: LinearReader,
    limit: usize,
    state: State,
    /// Bytes handed to the linear reader.
    consumed: u64,
    /// End of the last whole top-level record.
    boundary: u64,
    /// Start of the top-level record being processed.
    record_start: u64,
    /// Top-level records read.
    records: u64,
    /// The first bytes after `boundary` (the prefix of a record the file may end inside).
    head: Vec<u8>,
    /// The body of the current top-level record.
    scratch: Vec<u8>,
    /// The records of the current chunk, decompressed, and the read position in them.
    chunk: Vec<u8>,
    chunk_pos: usize,
    zstd: Option<zstd::bulk::Decompressor<'static>>,
    /// Top-level records read ahead of the one being handled, their chunks decompressing on
    /// threads of their own meanwhile, and how the file ended once that is known.
    ahead: Queue,
    /// A chunk decompressed ahead for the record being handled: its bytes and their CRC.
    ready: Option<pool::Decompressed>,
    /// Decompressed chunk buffers done with, for the next chunks.
    spare: Vec<Vec<u8>>,
    /// Bytes of chunk records read so far.
    chunks_read: u64,
    /// [`ReadOptions::decompress_threads`].
    threads: usize,
    /// The decompression threads, started once a file proves large
    /// ([`ahead::PARALLEL_AFTER`] bytes).
    workers: Option<Workers>,
    header: Option<(String, String)>,
    schemas: HashMap<u16, SchemaInfo>,
    channels: HashMap<u16, ChannelInfo>,
    metadata: (String, BTreeMap<String, String>),
    current: Current,
    data_end: bool,
    footer: bool,
    chunk_stats: Vec<ChunkStats>,
    statistics: Option<u64>,
}

/// The record at `offset` contradicts the format or the records before it, as `what` says.
fn corrupt(offset: u64, what: impl Into<String>) -> AnalysisError {
    damaged(offset, Damage::Format(what.into()))
}

/// The record at `offset` is damaged, as `cause` says.
fn damaged(offset: u64, cause: Damage) -> AnalysisError {
    AnalysisError::Corrupt { offset, cause }
}

impl<R> McapReader<R> {
    /// Bytes read from the source so far.
    pub fn bytes_read(&self) -> u64 {
        self.consumed
    }

    /// After the last event: whether the file was complete. `None` while reading or after an
    /// error.
    pub fn completeness(&self) -> Option<&Completeness> {
        match &self.state {
            State::Done(c) => Some(c),
            _ => None,
        }
    }

    /// The header's profile and library, once read.
    pub fn header(&self) -> Option<(&str, &str)> {
        self.header.as_ref().map(|(p, l)| (p.as_str(), l.as_str()))
    }

    /// Every channel defined so far, in id order.
    pub fn channels(&self) -> Vec<&ChannelInfo> {
        let mut out: Vec<_> = self.channels.values().collect();
        out.sort_by_key(|c| c.id);
        out
    }

    /// The chunks read so far, by compression.
    pub fn chunk_stats(&self) -> &[ChunkStats] {
        &self.chunk_stats
    }

    /// The message count of the summary's statistics record, if one was read.
    pub fn statistics_message_count(&self) -> Option<u64> {
        self.statistics
    }
}

impl<R: Read> McapReader<R> {
    /// A reader with the default options. Wrap a file in a `BufReader` (the reader asks for
    /// what each record needs, often a few bytes).
    pub fn new(src: R) -> Self {
        Self::with_options(src, &ReadOptions::default())
    }

    /// A reader with `options`.
    pub fn with_options(src: R, options: &ReadOptions) -> Self {
        let lin = LinearReader::new_with_options(
            LinearReaderOptions::default()
                .with_emit_chunks(true)
                .with_validate_data_section_crc(true)
                .with_validate_summary_section_crc(true)
                .with_record_length_limit(options.record_limit),
        );
        McapReader {
            src,
            lin,
            limit: options.record_limit,
            state: State::Reading,
            consumed: 0,
            boundary: 0,
            record_start: 0,
            records: 0,
            head: Vec::with_capacity(RECORD_PREFIX),
            scratch: Vec::new(),
            chunk: Vec::new(),
            chunk_pos: 0,
            zstd: None,
            ahead: Queue::new(),
            ready: None,
            spare: Vec::new(),
            chunks_read: 0,
            threads: options.decompress_threads,
            workers: None,
            header: None,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            metadata: (String::new(), BTreeMap::new()),
            current: Current::None,
            data_end: false,
            footer: false,
            chunk_stats: Vec::new(),
            statistics: None,
        }
    }

    /// The next event, `Ok(None)` at the end (then see [`McapReader::completeness`]), or the
    /// error that stops the reading (after which every call gives `Ok(None)`).
    pub fn next_event(&mut self) -> Result<Option<Event<'_>>, AnalysisError> {
        // Done, unless the records of a chunk left open at the end are still to come.
        let draining = matches!(self.state, State::Done(_)) && self.chunk_pos < self.chunk.len();
        if !matches!(self.state, State::Reading) && !draining {
            return Ok(None);
        }
        match self.advance() {
            Ok(true) => Ok(self.view()),
            Ok(false) => Ok(None),
            Err(e) => {
                self.state = State::Failed;
                Err(e)
            }
        }
    }

    /// Moves to the next event; `true` when one is ready in `self.current`.
    fn advance(&mut self) -> Result<bool, AnalysisError> {
        loop {
            if self.chunk_pos < self.chunk.len() {
                if self.step_chunk()? {
                    return Ok(true);
                }
                continue;
            }
            match self.top_record()? {
                // The end, or the records of a chunk left open at the end (`open_chunk_at_end`).
                None if self.chunk_pos < self.chunk.len() => continue,
                None => return Ok(false),
                Some(opcode) => {
                    if self.process_top(opcode)? {
                        return Ok(true);
                    }
                }
            }
        }
    }

    fn view(&self) -> Option<Event<'_>> {
        Some(match &self.current {
            Current::None => return None,
            Current::Header => {
                let (profile, library) = self.header.as_ref()?;
                Event::Header { profile, library }
            }
            Current::Schema(id) => Event::Schema(self.schemas.get(id)?),
            Current::Channel(id) => Event::Channel(self.channels.get(id)?),
            Current::Message {
                channel,
                sequence,
                log_time,
                publish_time,
                src,
                start,
                end,
            } => {
                let buf = match src {
                    Src::Scratch => &self.scratch,
                    Src::Chunk => &self.chunk,
                };
                Event::Message(MessageRef {
                    channel: self.channels.get(channel)?,
                    sequence: *sequence,
                    log_time: *log_time,
                    publish_time: *publish_time,
                    data: buf.get(*start..*end)?,
                })
            }
            Current::Metadata => Event::Metadata {
                name: &self.metadata.0,
                entries: &self.metadata.1,
            },
            Current::Attachment {
                log_time,
                create_time,
                name,
                media_type,
                start,
                end,
            } => Event::Attachment(AttachmentRef {
                log_time: *log_time,
                create_time: *create_time,
                name,
                media_type,
                data: self.scratch.get(*start..*end)?,
            }),
        })
    }

    /// Feeds the linear reader up to `need` more bytes from the source.
    fn fill(&mut self, need: usize) -> Result<(), AnalysisError> {
        let n = need.clamp(1, READ_BLOCK);
        let buf = self.lin.insert(n);
        let got = loop {
            match self.src.read(buf) {
                Ok(got) => break got.min(n),
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(e) => {
                    return Err(AnalysisError::Read {
                        offset: self.consumed,
                        cause: e,
                    })
                }
            }
        };
        let keep = RECORD_PREFIX.saturating_sub(self.head.len()).min(got);
        self.head.extend_from_slice(&buf[..keep]);
        self.lin.notify_read(got);
        self.consumed += got as u64;
        Ok(())
    }
}
