//! The streaming MCAP reader: any [`Read`] in, one [`Event`] at a time out, with memory bounded
//! by the largest record whatever the size of the file.
//!
//! The file is read with mcap's sans-io [`LinearReader`], which hands over whole top-level
//! records (chunks included, never more than [`ReadOptions::record_limit`] bytes). Chunks are
//! decompressed here, one at a time, and their CRC checked before any record in them is
//! yielded, so nothing from a damaged chunk is ever reported. Every record body is parsed with
//! bounds checks ([`crate::bytes`]): any input gives events or one error, never a panic.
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

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::io::{ErrorKind, Read};

use bus::{Stream, MESSAGE_ENCODING, SCHEMA_ENCODING};
use mcap::records::op;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::McapError;
use serde::{Deserialize, Serialize};

use crate::bytes::Fields;
use crate::error::one_line;
use crate::AnalysisError;

/// The largest record (a whole chunk, compressed or not, or any other record) read by default
/// (bytes). The recorder's chunks are 1 MiB.
pub const DEFAULT_RECORD_LIMIT: usize = 64 << 20;

/// Decompression threads by default ([`ReadOptions::decompress_threads`]).
pub const DEFAULT_DECOMPRESS_THREADS: usize = 2;
/// At most this many bytes of records are read ahead (beside the chunks on threads).
const AHEAD_BYTES: usize = 16 << 20;
/// At most this many records are read ahead.
const AHEAD_RECORDS: usize = 1024;
/// Chunk bytes read in place before the decompression threads start: a small file (most
/// damaged ones, every fuzzing input) is not worth them.
const PARALLEL_AFTER: u64 = 8 << 20;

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

/// A schema record, as first defined in the file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SchemaInfo {
    /// Its id (never 0).
    pub id: u16,
    /// Its name, e.g. `cablearm/msg/JointTarget`.
    pub name: String,
    /// Its encoding, e.g. `ros2msg`.
    pub encoding: String,
    /// Its text or bytes.
    pub data: Vec<u8>,
}

/// A channel record, with its schema's name and the stream it carries.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    /// Its id.
    pub id: u16,
    /// Its topic, e.g. `/arm/joint_target`.
    pub topic: String,
    /// Its schema's id, 0 for none.
    pub schema_id: u16,
    /// Its schema's name (empty for none).
    pub schema_name: String,
    /// Its schema's encoding (empty for none).
    pub schema_encoding: String,
    /// Its message encoding, e.g. `cdr`.
    pub message_encoding: String,
    /// Its metadata.
    pub metadata: BTreeMap<String, String>,
    /// The cablearm stream whose samples it carries, if its schema is one of the five
    /// ([`known_stream`]); `None` for a channel this crate does not know (listed, not decoded).
    pub stream: Option<Stream>,
}

/// The cablearm stream a channel carries: its schema's name is that of one of the five
/// streams ([`Stream::schema_name`]), the schema encoding `ros2msg` and the message encoding
/// `cdr`. The topic does not matter.
pub fn known_stream(
    schema_name: &str,
    schema_encoding: &str,
    message_encoding: &str,
) -> Option<Stream> {
    if schema_encoding != SCHEMA_ENCODING || message_encoding != MESSAGE_ENCODING {
        return None;
    }
    Stream::ALL
        .into_iter()
        .find(|s| s.schema_name() == schema_name)
}

/// A message, borrowed from the reader until the next event.
#[derive(Debug, Clone, Copy)]
pub struct MessageRef<'a> {
    /// The channel it was written on.
    pub channel: &'a ChannelInfo,
    /// The MCAP sequence number (the recorder writes the sample's `seq`, wrapping at 2³²).
    pub sequence: u32,
    /// Log time (ns; the recorder writes the receive wall time, since the Unix epoch).
    pub log_time: u64,
    /// Publish time (ns; the recorder writes the sample's `stamp_ns`, mission time).
    pub publish_time: u64,
    /// The payload (for the five streams: the CDR header, then the sample).
    pub data: &'a [u8],
}

/// An attachment, borrowed from the reader until the next event.
#[derive(Debug, Clone, Copy)]
pub struct AttachmentRef<'a> {
    /// Log time (ns).
    pub log_time: u64,
    /// Creation time (ns).
    pub create_time: u64,
    /// Its name.
    pub name: &'a str,
    /// Its media type.
    pub media_type: &'a str,
    /// Its content.
    pub data: &'a [u8],
}

/// One thing read from the file, in file order.
#[derive(Debug, Clone, Copy)]
pub enum Event<'a> {
    /// The header record (always the first event).
    Header {
        /// The profile, e.g. empty or `ros2`.
        profile: &'a str,
        /// The writing library, e.g. `mcap-rust/0.26.0`.
        library: &'a str,
    },
    /// A schema, the first time its id appears (repeats with the same content are not events).
    Schema(&'a SchemaInfo),
    /// A channel, the first time its id appears (repeats with the same content are not events).
    Channel(&'a ChannelInfo),
    /// A message on a channel defined before it.
    Message(MessageRef<'a>),
    /// A metadata record.
    Metadata {
        /// Its name, e.g. `run` or `recording`.
        name: &'a str,
        /// Its entries.
        entries: &'a BTreeMap<String, String>,
    },
    /// An attachment whose CRC matched.
    Attachment(AttachmentRef<'a>),
}

/// The chunks of one compression read so far.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ChunkStats {
    /// The compression, e.g. `zstd`, or empty for none.
    pub compression: String,
    /// Chunks read.
    pub chunks: u64,
    /// Their compressed size (bytes).
    pub compressed_bytes: u64,
    /// Their uncompressed size (bytes).
    pub uncompressed_bytes: u64,
}

/// What an incomplete file lacks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Missing {
    /// The data section stops early: no data end record, no summary, no end magic (what a
    /// killed writer leaves). Messages after the last whole record are lost.
    DataSection,
    /// The data section is whole (every message read); the summary section is cut off.
    Summary,
    /// Every record is there; the end magic after the footer is missing or cut.
    EndMagic,
}

/// A record the file ends inside.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct CutRecord {
    /// The kind of record, e.g. `chunk` (`unknown` when not even its opcode is there).
    pub record: String,
    /// Its length as its prefix declares it, prefix included (bytes), if the prefix is there.
    pub declared_bytes: Option<u64>,
    /// How much of it is in the file (bytes).
    pub present_bytes: u64,
}

/// How and where a file that was read up to its damage ends.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Incomplete {
    /// What is missing.
    pub missing: Missing,
    /// End of the last whole record: everything before it was read (bytes from the start).
    pub readable_bytes: u64,
    /// Size of the file as read (bytes).
    pub file_bytes: u64,
    /// The partial record at the end, if the file does not end on a record boundary.
    pub cut: Option<CutRecord>,
    /// The chunk its writer still had open, if the file ends in one: what of it was read.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub open_chunk: Option<OpenChunk>,
}

/// The last chunk of a file whose writer was stopped while the chunk was open: its length and
/// sizes are still the writer's placeholders, its compressed stream stops wherever the writer
/// stopped. What decompresses is read up to its last whole record (no CRC covers it: the
/// writer never wrote one).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct OpenChunk {
    /// Its bytes in the file, record prefix and header included.
    pub file_bytes: u64,
    /// Its bytes that decompressed.
    pub decoded_bytes: u64,
    /// Whole records in them, each read as those of any chunk.
    pub records: u64,
    /// Messages among those records.
    pub messages: u64,
}

impl std::fmt::Display for Incomplete {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.missing {
            Missing::DataSection => write!(
                f,
                "no data end, summary or end magic (was its writer killed?); read up to byte \
                 {} of {}",
                self.readable_bytes, self.file_bytes
            )?,
            Missing::Summary => write!(
                f,
                "the summary section is cut off at byte {}; every message was read",
                self.file_bytes
            )?,
            Missing::EndMagic => {
                return f.write_str("the end magic is missing; every record was read");
            }
        }
        if let Some(open) = &self.open_chunk {
            return write!(
                f,
                "; the last chunk was still open: {} messages were read from it ({} bytes in \
                 the file, {} once decompressed), the rest of it is lost",
                open.messages, open.file_bytes, open.decoded_bytes
            );
        }
        if let Some(cut) = &self.cut {
            write!(f, "; the last {} record is cut off after", cut.record)?;
            match cut.declared_bytes {
                Some(d) => write!(f, " {} of its {d} bytes", cut.present_bytes)?,
                None => write!(f, " {} bytes", cut.present_bytes)?,
            }
            if cut.record == "chunk" {
                f.write_str(", so the messages in it are lost")?;
            }
        }
        Ok(())
    }
}

/// Whether the reader got to the end magic.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Completeness {
    /// Every record and the end magic were read.
    Complete,
    /// The file was read up to its damage (a warning, not an error).
    Incomplete(Incomplete),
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

/// A top-level record read ahead: where it starts in the file, and what it is.
struct Ahead {
    start: u64,
    item: AheadItem,
}

impl Ahead {
    /// A chunk record, decompressing or to be decompressed in place.
    fn is_chunk(&self) -> bool {
        match &self.item {
            AheadItem::Chunk { .. } => true,
            AheadItem::Record { opcode, .. } => *opcode == op::CHUNK,
            AheadItem::End(_) => false,
        }
    }

    /// The bytes it holds here (a chunk on a thread: none).
    fn bytes(&self) -> usize {
        match &self.item {
            AheadItem::Record { body, .. } => body.len(),
            _ => 0,
        }
    }
}

/// Decompressed bytes and their CRC, or why they could not be had.
type Decompressed = Result<(Vec<u8>, u32), String>;

enum AheadItem {
    /// A record to handle as it is.
    Record { opcode: u8, body: Vec<u8> },
    /// A zstd chunk decompressing on a worker, which gives back its record's body and the
    /// result, in the order it was handed its chunks.
    Chunk { worker: usize },
    /// The end of the records: a clean end, or what stopped the reading there.
    End(Result<(), End>),
}

/// What stopped the reading of records.
enum End {
    /// The linear reader's error (often the end of an incomplete file).
    Linear(McapError),
    /// The source failed.
    Read(AnalysisError),
}

/// A chunk for a decompression thread: the record's body, a buffer to decompress into, the
/// compressed bytes' range in the body, the uncompressed size.
type Job = (Vec<u8>, Vec<u8>, std::ops::Range<usize>, usize);

/// Decompression threads, handed chunks in turn. They end when the reader is
/// dropped (their queues close).
struct Workers {
    jobs: Vec<std::sync::mpsc::Sender<Job>>,
    results: Vec<std::sync::mpsc::Receiver<(Vec<u8>, Decompressed)>>,
    next: usize,
}

impl Workers {
    fn start(threads: usize) -> Workers {
        let (mut jobs, mut results) = (Vec::new(), Vec::new());
        for _ in 0..threads {
            let (job_tx, job_rx) = std::sync::mpsc::channel::<Job>();
            let (res_tx, res_rx) = std::sync::mpsc::channel();
            let spawned = std::thread::Builder::new()
                .name("mcap-unzstd".into())
                .spawn(move || {
                    let mut z = None;
                    for (body, out, range, size) in job_rx {
                        let result = decompress(&mut z, &body[range], out, size);
                        if res_tx.send((body, result)).is_err() {
                            break;
                        }
                    }
                });
            if spawned.is_ok() {
                jobs.push(job_tx);
                results.push(res_rx);
            }
        }
        Workers {
            jobs,
            results,
            next: 0,
        }
    }

    /// Hands a chunk to the next thread; which one, or the body back if none runs.
    fn submit(
        &mut self,
        body: Vec<u8>,
        out: Vec<u8>,
        range: std::ops::Range<usize>,
        size: usize,
    ) -> Result<usize, Vec<u8>> {
        if self.jobs.is_empty() {
            return Err(body);
        }
        let w = self.next % self.jobs.len();
        self.next += 1;
        self.jobs[w]
            .send((body, out, range, size))
            .map(|()| w)
            .map_err(|e| e.0 .0)
    }

    /// The next result of thread `w`.
    fn take(&self, w: usize) -> Option<(Vec<u8>, Decompressed)> {
        self.results.get(w)?.recv().ok()
    }
}

/// Decompresses one zstd chunk of `size` bytes into `out` (reusing the context in `z`); the
/// bytes and their CRC.
fn decompress(
    z: &mut Option<zstd::bulk::Decompressor<'static>>,
    data: &[u8],
    mut out: Vec<u8>,
    size: usize,
) -> Decompressed {
    if z.is_none() {
        let mut d = zstd::bulk::Decompressor::new().map_err(|e| one_line(&e))?;
        // The chunk's own CRC is checked: zstd's content checksum would hash it twice.
        d.set_parameter(zstd::zstd_safe::DParameter::ForceIgnoreChecksum(true))
            .map_err(|e| one_line(&e))?;
        *z = Some(d);
    }
    let Some(d) = z.as_mut() else {
        return Err("no zstd context".into());
    };
    out.clear();
    // Into the spare capacity: zstd refuses to write past it.
    out.reserve_exact(size);
    d.decompress_to_buffer(data, &mut out)
        .map_err(|e| one_line(&e))?;
    let crc = crc32fast::hash(&out);
    Ok((out, crc))
}

/// For a zstd chunk record whose header parses and whose size is within `limit`: the range of
/// its compressed bytes in `body` and its uncompressed size.
fn zstd_chunk(body: &[u8], limit: usize) -> Option<(std::ops::Range<usize>, usize)> {
    let mut f = Fields::new(body);
    f.u64("message start time").ok()?;
    f.u64("message end time").ok()?;
    let uncompressed = f.u64("uncompressed size").ok()?;
    f.u32("uncompressed CRC").ok()?;
    if f.str("compression").ok()? != "zstd" {
        return None;
    }
    let compressed = usize::try_from(f.u64("compressed size").ok()?).ok()?;
    let rest = f.rest().len();
    let start = body.len() - rest;
    let size = usize::try_from(uncompressed).ok().filter(|&n| n <= limit)?;
    // Lazily: a `compressed` beyond `rest` may overflow the sum.
    (compressed <= rest).then(|| (start..start + compressed, size))
}

/// What decompresses of the body of a chunk left open by its writer: its header parsed, then
/// its compressed stream decoded until it stops or fails, at most `limit` bytes. Nothing when
/// the header is cut or the compression unknown.
fn decode_open_chunk(body: &[u8], limit: usize) -> Vec<u8> {
    let mut f = Fields::new(body);
    let compression = (|| {
        f.u64("message start time")?;
        f.u64("message end time")?;
        f.u64("uncompressed size")?;
        f.u32("uncompressed CRC")?;
        let compression = f.str("compression")?;
        f.u64("compressed size")?;
        Ok::<_, crate::bytes::FieldError>(compression)
    })();
    let mut out = Vec::new();
    let Ok(compression) = compression else {
        return out;
    };
    let data = f.rest();
    let cap = limit as u64;
    // A stream cut anywhere: what came before the cut is in `out` whatever the error.
    match compression {
        "" => out.extend_from_slice(&data[..data.len().min(limit)]),
        "zstd" => {
            if let Ok(d) = zstd::stream::read::Decoder::with_buffer(data) {
                let _ = d.take(cap).read_to_end(&mut out);
            }
        }
        "lz4" => {
            if let Ok(d) = lz4::Decoder::new(data) {
                let _ = d.take(cap).read_to_end(&mut out);
            }
        }
        _ => {}
    }
    out
}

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
    ahead: VecDeque<Ahead>,
    /// A chunk decompressed ahead for the record being handled: its bytes and their CRC.
    ready: Option<Result<(Vec<u8>, u32), String>>,
    /// Decompressed chunk buffers done with, for the next chunks.
    spare: Vec<Vec<u8>>,
    /// Bytes of chunk records read so far.
    chunks_read: u64,
    /// [`ReadOptions::decompress_threads`].
    threads: usize,
    /// The decompression threads, started once a file proves large ([`PARALLEL_AFTER`] bytes).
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

fn corrupt(offset: u64, reason: impl Into<String>) -> AnalysisError {
    AnalysisError::Corrupt {
        offset,
        reason: reason.into(),
    }
}

/// The name of a record kind by opcode.
pub fn record_name(opcode: u8) -> &'static str {
    match opcode {
        op::HEADER => "header",
        op::FOOTER => "footer",
        op::SCHEMA => "schema",
        op::CHANNEL => "channel",
        op::MESSAGE => "message",
        op::CHUNK => "chunk",
        op::MESSAGE_INDEX => "message index",
        op::CHUNK_INDEX => "chunk index",
        op::ATTACHMENT => "attachment",
        op::ATTACHMENT_INDEX => "attachment index",
        op::STATISTICS => "statistics",
        op::METADATA => "metadata",
        op::METADATA_INDEX => "metadata index",
        op::SUMMARY_OFFSET => "summary offset",
        op::DATA_END => "data end",
        _ => "unknown",
    }
}

/// "a chunk", "an attachment": the kind of record with its article.
fn a_record(opcode: u8) -> String {
    let name = record_name(opcode);
    let article = if name.starts_with(['a', 'e', 'i', 'o', 'u']) {
        "an"
    } else {
        "a"
    };
    format!("{article} {name}")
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
            ahead: VecDeque::new(),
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
                        reason: one_line(&e),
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

    /// The next top-level record's opcode, its body in `scratch` (and, for a chunk, its
    /// decompressed bytes in `ready`); `None` at the end. With decompression threads, records
    /// are read up to one chunk per thread ahead, so those decompress on other cores while this
    /// one is handled; how the file ended is judged only once every record before that point
    /// has been handled.
    fn top_record(&mut self) -> Result<Option<u8>, AnalysisError> {
        while self.wants_more() {
            self.read_ahead();
        }
        let Some(next) = self.ahead.pop_front() else {
            return Ok(None);
        };
        self.record_start = next.start;
        match next.item {
            AheadItem::Record { opcode, body } => {
                self.recycle_scratch(body);
                Ok(Some(opcode))
            }
            AheadItem::Chunk { worker } => match self.workers.as_ref().and_then(|w| w.take(worker))
            {
                Some((body, result)) => {
                    self.recycle_scratch(body);
                    self.ready = Some(result);
                    Ok(Some(op::CHUNK))
                }
                None => Err(corrupt(
                    next.start,
                    "the chunk's decompression thread failed",
                )),
            },
            AheadItem::End(Ok(())) => {
                self.state = State::Done(Completeness::Complete);
                Ok(None)
            }
            AheadItem::End(Err(End::Linear(e))) => self.ended_by(e),
            AheadItem::End(Err(End::Read(e))) => Err(e),
        }
    }

    /// Whether to read another record ahead: always when none is queued; in place (no
    /// threads), never otherwise; else until `threads` chunks, [`AHEAD_BYTES`] or
    /// [`AHEAD_RECORDS`] are queued, or the end.
    fn wants_more(&self) -> bool {
        let Some(last) = self.ahead.back() else {
            return true;
        };
        if matches!(last.item, AheadItem::End(_)) || self.threads == 0 {
            return false;
        }
        let chunks = self.ahead.iter().filter(|a| a.is_chunk()).count();
        let bytes: usize = self.ahead.iter().map(Ahead::bytes).sum();
        chunks < self.threads && bytes < AHEAD_BYTES && self.ahead.len() < AHEAD_RECORDS
    }

    /// Makes `body` the current record's body.
    fn recycle_scratch(&mut self, body: Vec<u8>) {
        self.scratch = body;
    }

    /// Reads one more top-level record (or the end of the file) into `ahead`; a chunk starts
    /// decompressing at once.
    fn read_ahead(&mut self) {
        let item = loop {
            let need = match self.lin.next_event() {
                None => break AheadItem::End(Ok(())),
                Some(Ok(LinearReadEvent::ReadRequest(need))) => need,
                Some(Ok(LinearReadEvent::Record { opcode, data })) => {
                    let body = data.to_vec();
                    let start = if self.records == 0 {
                        mcap::MAGIC.len() as u64
                    } else {
                        self.boundary
                    };
                    self.boundary = self.consumed;
                    self.records += 1;
                    self.head.clear();
                    let item = if opcode == op::CHUNK {
                        self.start_chunk(body)
                    } else {
                        AheadItem::Record { opcode, body }
                    };
                    self.ahead.push_back(Ahead { start, item });
                    return;
                }
                Some(Err(e)) => break AheadItem::End(Err(End::Linear(e))),
            };
            if let Err(e) = self.fill(need) {
                break AheadItem::End(Err(End::Read(e)));
            }
        };
        let start = self.boundary;
        self.ahead.push_back(Ahead { start, item });
    }

    /// Hands the chunk record `body` to a decompression thread, once the file has had
    /// [`PARALLEL_AFTER`] bytes of chunks. Earlier chunks, a chunk whose header does not parse, and one
    /// that is not zstd are left to [`McapReader::open_chunk`], in place.
    fn start_chunk(&mut self, body: Vec<u8>) -> AheadItem {
        self.chunks_read += body.len() as u64;
        let zstd = zstd_chunk(&body, self.limit)
            .filter(|_| self.threads > 0 && self.chunks_read > PARALLEL_AFTER);
        let Some((range, size)) = zstd else {
            return AheadItem::Record {
                opcode: op::CHUNK,
                body,
            };
        };
        let threads = self.threads;
        let workers = self.workers.get_or_insert_with(|| Workers::start(threads));
        let out = self.spare.pop().unwrap_or_default();
        match workers.submit(body, out, range, size) {
            Ok(worker) => AheadItem::Chunk { worker },
            Err(body) => AheadItem::Record {
                opcode: op::CHUNK,
                body,
            },
        }
    }

    /// Judges an error of the linear reader: the end of an incomplete file (`Ok(None)`), or the
    /// error to report.
    fn ended_by(&mut self, e: McapError) -> Result<Option<u8>, AnalysisError> {
        let magic = mcap::MAGIC;
        match e {
            McapError::UnexpectedEof if self.consumed == 0 => {
                Err(AnalysisError::NotMcap("the file is empty".into()))
            }
            McapError::UnexpectedEof if self.records == 0 => {
                if self.consumed < magic.len() as u64 {
                    if magic.starts_with(&self.head) {
                        Err(AnalysisError::Truncated(format!(
                            "the file ends after {} bytes, inside the MCAP magic",
                            self.consumed
                        )))
                    } else {
                        Err(AnalysisError::NotMcap(
                            "it does not start with the MCAP magic".into(),
                        ))
                    }
                } else {
                    Err(AnalysisError::Truncated(format!(
                        "the file ends after {} bytes, inside its header record",
                        self.consumed
                    )))
                }
            }
            McapError::UnexpectedEof => {
                let missing = if !self.data_end {
                    Missing::DataSection
                } else if !self.footer {
                    Missing::Summary
                } else {
                    Missing::EndMagic
                };
                let present = self.consumed - self.boundary;
                let cut = (present > 0 && missing != Missing::EndMagic).then(|| CutRecord {
                    record: self
                        .head
                        .first()
                        .map_or("unknown", |&o| record_name(o))
                        .to_string(),
                    declared_bytes: self.head.get(1..RECORD_PREFIX).map(|len| {
                        let mut b = [0u8; 8];
                        b.copy_from_slice(len);
                        u64::from_le_bytes(b).saturating_add(RECORD_PREFIX as u64)
                    }),
                    present_bytes: present,
                });
                self.state = State::Done(Completeness::Incomplete(Incomplete {
                    missing,
                    readable_bytes: self.boundary,
                    file_bytes: self.consumed,
                    cut,
                    open_chunk: None,
                }));
                Ok(None)
            }
            // The writer's placeholder length: the file ends in the chunk it had open. (The
            // linear reader asks for exactly what it needs, so the source stands right after
            // the chunk's prefix.)
            McapError::RecordTooLarge { opcode, len }
                if opcode == op::CHUNK
                    && len == u64::MAX
                    && self.consumed - self.boundary == RECORD_PREFIX as u64 =>
            {
                self.open_chunk_at_end()?;
                Ok(None)
            }
            McapError::BadMagic if self.records == 0 => Err(AnalysisError::NotMcap(
                "it does not start with the MCAP magic".into(),
            )),
            McapError::BadMagic => Err(corrupt(
                self.boundary,
                "the bytes after the footer are not the MCAP end magic",
            )),
            McapError::RecordTooLarge { opcode, len } => Err(corrupt(
                self.boundary.max(magic.len() as u64),
                format!(
                    "{} record claims {len} bytes, more than the {} this reader accepts",
                    a_record(opcode),
                    self.limit
                ),
            )),
            other => Err(corrupt(
                self.boundary.max(magic.len() as u64),
                one_line(&other),
            )),
        }
    }

    /// The file ends in the chunk its writer had open (its length still the placeholder): the
    /// rest of the source is that chunk. What of it decompresses, up to its last whole record,
    /// becomes the current chunk, read as any other; the file is then incomplete.
    fn open_chunk_at_end(&mut self) -> Result<(), AnalysisError> {
        let start = self.boundary.max(mcap::MAGIC.len() as u64);
        let mut rest = Vec::new();
        let at = self.consumed;
        (&mut self.src)
            .take(self.limit as u64 + 1)
            .read_to_end(&mut rest)
            .map_err(|e| AnalysisError::Read {
                offset: at,
                reason: one_line(&e),
            })?;
        self.consumed += rest.len() as u64;
        if rest.len() > self.limit {
            return Err(corrupt(
                start,
                format!(
                    "the chunk left open at the end holds more than the {} bytes this reader \
                     accepts",
                    self.limit
                ),
            ));
        }
        let mut decoded = decode_open_chunk(&rest, self.limit);
        let (mut end, mut records, mut messages) = (0, 0, 0);
        while let Some((prefix, body)) = decoded[end..].split_first_chunk::<RECORD_PREFIX>() {
            let mut len = [0u8; 8];
            len.copy_from_slice(&prefix[1..]);
            let Some(len) = usize::try_from(u64::from_le_bytes(len))
                .ok()
                .filter(|&l| l <= body.len())
            else {
                break;
            };
            records += 1;
            messages += u64::from(prefix[0] == op::MESSAGE);
            end += RECORD_PREFIX + len;
        }
        decoded.truncate(end);
        let old = std::mem::replace(&mut self.chunk, decoded);
        self.spare.push(old);
        self.chunk_pos = 0;
        self.record_start = start;
        let present = self.consumed - start;
        self.state = State::Done(Completeness::Incomplete(Incomplete {
            missing: Missing::DataSection,
            readable_bytes: start,
            file_bytes: self.consumed,
            cut: Some(CutRecord {
                record: record_name(op::CHUNK).to_string(),
                declared_bytes: None,
                present_bytes: present,
            }),
            open_chunk: Some(OpenChunk {
                file_bytes: present,
                decoded_bytes: end as u64,
                records,
                messages,
            }),
        }));
        Ok(())
    }

    /// Handles a top-level record; `true` when it makes an event.
    fn process_top(&mut self, opcode: u8) -> Result<bool, AnalysisError> {
        let at = self.record_start;
        let err = |e: crate::bytes::FieldError| {
            corrupt(at, format!("{} record: {e}", record_name(opcode)))
        };
        if opcode == op::HEADER {
            if self.header.is_some() {
                return Err(corrupt(at, "a second header record"));
            }
            let mut f = Fields::new(&self.scratch);
            let profile = f.str("profile").map_err(err)?.to_string();
            let library = f.str("library").map_err(err)?.to_string();
            self.header = Some((profile, library));
            self.current = Current::Header;
            return Ok(true);
        }
        if self.header.is_none() {
            return Err(corrupt(
                at,
                format!(
                    "the first record is {} record, not a header",
                    a_record(opcode)
                ),
            ));
        }
        let len = self.scratch.len();
        match opcode {
            op::SCHEMA => self.schema(Src::Scratch, 0, len, at),
            op::CHANNEL => self.channel(Src::Scratch, 0, len, at),
            op::MESSAGE => self.message(Src::Scratch, 0, len, at),
            op::CHUNK => {
                self.open_chunk(at)?;
                Ok(false)
            }
            op::METADATA => {
                let mut f = Fields::new(&self.scratch);
                let name = f.str("name").map_err(err)?.to_string();
                let entries = f.map("metadata").map_err(err)?;
                self.metadata = (name, entries);
                self.current = Current::Metadata;
                Ok(true)
            }
            op::ATTACHMENT => {
                let body = &self.scratch;
                let mut f = Fields::new(body);
                let log_time = f.u64("log time").map_err(err)?;
                let create_time = f.u64("create time").map_err(err)?;
                let name = f.str("name").map_err(err)?.to_string();
                let media_type = f.str("media type").map_err(err)?.to_string();
                let data_len = f.u64("data length").map_err(err)?;
                let data_len =
                    usize::try_from(data_len).map_err(|_| err(crate::bytes::Short("data")))?;
                let start = f.pos();
                f.take(data_len, "data").map_err(err)?;
                let end = f.pos();
                let crc = f.u32("CRC").map_err(err)?;
                if crc != 0 {
                    let calculated = crc32fast::hash(&body[..end]);
                    if calculated != crc {
                        return Err(corrupt(
                            at,
                            format!(
                                "attachment {name:?}: CRC {calculated:08x}, its record says \
                                 {crc:08x}"
                            ),
                        ));
                    }
                }
                self.current = Current::Attachment {
                    log_time,
                    create_time,
                    name,
                    media_type,
                    start,
                    end,
                };
                Ok(true)
            }
            op::DATA_END => {
                self.data_end = true;
                Ok(false)
            }
            op::FOOTER => {
                self.footer = true;
                Ok(false)
            }
            op::STATISTICS => {
                let count = Fields::new(&self.scratch)
                    .u64("message count")
                    .map_err(err)?;
                self.statistics = Some(count);
                Ok(false)
            }
            // Indexes, summary offsets and unknown or private records carry nothing read here.
            _ => Ok(false),
        }
    }

    /// Decompresses the chunk in `scratch` into `chunk` and checks its size and CRC.
    fn open_chunk(&mut self, at: u64) -> Result<(), AnalysisError> {
        let err = |e: crate::bytes::FieldError| corrupt(at, format!("chunk record: {e}"));
        let mut f = Fields::new(&self.scratch);
        let _start_time = f.u64("message start time").map_err(err)?;
        let _end_time = f.u64("message end time").map_err(err)?;
        let uncompressed = f.u64("uncompressed size").map_err(err)?;
        let crc = f.u32("uncompressed CRC").map_err(err)?;
        let compression = f.str("compression").map_err(err)?;
        let compressed = f.u64("compressed size").map_err(err)?;
        let data = usize::try_from(compressed)
            .ok()
            .and_then(|n| f.take(n, "records").ok())
            .ok_or_else(|| {
                corrupt(
                    at,
                    format!(
                        "the chunk claims {compressed} compressed bytes, its record holds {}",
                        f.rest().len()
                    ),
                )
            })?;
        let size = usize::try_from(uncompressed)
            .ok()
            .filter(|&n| n <= self.limit)
            .ok_or_else(|| {
                corrupt(
                    at,
                    format!(
                        "the chunk claims {uncompressed} uncompressed bytes, more than the {} \
                         this reader accepts",
                        self.limit
                    ),
                )
            })?;
        self.chunk_pos = 0;
        let mut calculated = None;
        if let Some(ready) = self.ready.take() {
            let (buf, crc) = ready
                .map_err(|e| corrupt(at, format!("the chunk does not decompress (zstd): {e}")))?;
            let old = std::mem::replace(&mut self.chunk, buf);
            self.spare.push(old);
            calculated = Some(crc);
        } else {
            self.chunk.clear();
        }
        match compression {
            _ if calculated.is_some() => {}
            "" => self.chunk.extend_from_slice(data),
            "zstd" => {
                if self.zstd.is_none() {
                    let mut z = zstd::bulk::Decompressor::new()
                        .map_err(|e| corrupt(at, format!("cannot start zstd: {}", one_line(&e))))?;
                    // The chunk's own CRC is checked below: hashing each frame a second time
                    // (zstd's content checksum) only costs time.
                    z.set_parameter(zstd::zstd_safe::DParameter::ForceIgnoreChecksum(true))
                        .map_err(|e| {
                            corrupt(at, format!("cannot set up zstd: {}", one_line(&e)))
                        })?;
                    self.zstd = Some(z);
                }
                if let Some(z) = self.zstd.as_mut() {
                    // Into the spare capacity: zstd refuses to write past it.
                    self.chunk.reserve_exact(size);
                    z.decompress_to_buffer(data, &mut self.chunk).map_err(|e| {
                        corrupt(
                            at,
                            format!("the chunk does not decompress (zstd): {}", one_line(&e)),
                        )
                    })?;
                }
            }
            "lz4" => {
                let res = lz4::Decoder::new(data).and_then(|dec| {
                    dec.take(uncompressed.saturating_add(1))
                        .read_to_end(&mut self.chunk)
                });
                res.map_err(|e| {
                    corrupt(
                        at,
                        format!("the chunk does not decompress (lz4): {}", one_line(&e)),
                    )
                })?;
            }
            other => {
                return Err(corrupt(
                    at,
                    format!("the chunk's compression {other:?} is not supported"),
                ))
            }
        }
        if self.chunk.len() != size {
            let got = self.chunk.len();
            self.chunk.clear();
            return Err(corrupt(
                at,
                format!("the chunk holds {got} bytes uncompressed, its header says {size}"),
            ));
        }
        if crc != 0 {
            let calculated = calculated.unwrap_or_else(|| crc32fast::hash(&self.chunk));
            if calculated != crc {
                self.chunk.clear();
                return Err(corrupt(
                    at,
                    format!("chunk CRC {calculated:08x}, its header says {crc:08x}"),
                ));
            }
        }
        let compression = compression.to_string();
        let stats = match self
            .chunk_stats
            .iter_mut()
            .position(|s| s.compression == compression)
        {
            Some(i) => &mut self.chunk_stats[i],
            None => {
                self.chunk_stats.push(ChunkStats {
                    compression,
                    ..ChunkStats::default()
                });
                let last = self.chunk_stats.len() - 1;
                &mut self.chunk_stats[last]
            }
        };
        stats.chunks += 1;
        stats.compressed_bytes += compressed;
        stats.uncompressed_bytes += uncompressed;
        Ok(())
    }

    /// Handles the next record of the current chunk; `true` when it makes an event.
    fn step_chunk(&mut self) -> Result<bool, AnalysisError> {
        let at = self.record_start;
        let pos = self.chunk_pos;
        let rest = self.chunk.get(pos..).unwrap_or_default();
        let Some((prefix, body)) = rest.split_first_chunk::<RECORD_PREFIX>() else {
            self.chunk_pos = self.chunk.len();
            return Err(corrupt(
                at,
                "the chunk ends inside a record's opcode and length",
            ));
        };
        let opcode = prefix[0];
        let mut len = [0u8; 8];
        len.copy_from_slice(&prefix[1..]);
        let len = u64::from_le_bytes(len);
        let Some(len) = usize::try_from(len).ok().filter(|&l| l <= body.len()) else {
            self.chunk_pos = self.chunk.len();
            return Err(corrupt(
                at,
                format!(
                    "{} record in the chunk claims {len} bytes, {} are left",
                    a_record(opcode),
                    body.len()
                ),
            ));
        };
        let start = pos + RECORD_PREFIX;
        let end = start + len;
        self.chunk_pos = end;
        match opcode {
            op::SCHEMA => self.schema(Src::Chunk, start, end, at),
            op::CHANNEL => self.channel(Src::Chunk, start, end, at),
            op::MESSAGE => self.message(Src::Chunk, start, end, at),
            // Only those three belong in a chunk; anything else is passed over.
            _ => Ok(false),
        }
    }

    fn body(&self, src: Src, start: usize, end: usize) -> &[u8] {
        let buf = match src {
            Src::Scratch => &self.scratch,
            Src::Chunk => &self.chunk,
        };
        buf.get(start..end).unwrap_or_default()
    }

    fn schema(
        &mut self,
        src: Src,
        start: usize,
        end: usize,
        at: u64,
    ) -> Result<bool, AnalysisError> {
        let err = |e: crate::bytes::FieldError| corrupt(at, format!("schema record: {e}"));
        let mut f = Fields::new(self.body(src, start, end));
        let id = f.u16("id").map_err(err)?;
        let name = f.str("name").map_err(err)?;
        let encoding = f.str("encoding").map_err(err)?;
        let data = f.bytes32("data").map_err(err)?;
        if id == 0 {
            return Err(corrupt(at, format!("schema {name:?} has the id 0")));
        }
        if let Some(known) = self.schemas.get(&id) {
            if known.name != name || known.encoding != encoding || known.data != data {
                return Err(corrupt(
                    at,
                    format!("schema {id} is defined twice with different contents"),
                ));
            }
            return Ok(false);
        }
        let info = SchemaInfo {
            id,
            name: name.to_string(),
            encoding: encoding.to_string(),
            data: data.to_vec(),
        };
        self.schemas.insert(id, info);
        self.current = Current::Schema(id);
        Ok(true)
    }

    fn channel(
        &mut self,
        src: Src,
        start: usize,
        end: usize,
        at: u64,
    ) -> Result<bool, AnalysisError> {
        let err = |e: crate::bytes::FieldError| corrupt(at, format!("channel record: {e}"));
        let mut f = Fields::new(self.body(src, start, end));
        let id = f.u16("id").map_err(err)?;
        let schema_id = f.u16("schema id").map_err(err)?;
        let topic = f.str("topic").map_err(err)?.to_string();
        let message_encoding = f.str("message encoding").map_err(err)?.to_string();
        let metadata = f.map("metadata").map_err(err)?;
        let (schema_name, schema_encoding) = if schema_id == 0 {
            (String::new(), String::new())
        } else {
            let s = self.schemas.get(&schema_id).ok_or_else(|| {
                corrupt(
                    at,
                    format!(
                        "channel {topic:?} names schema {schema_id}, which no schema record \
                         before it defines"
                    ),
                )
            })?;
            (s.name.clone(), s.encoding.clone())
        };
        if let Some(known) = self.channels.get(&id) {
            if known.topic != topic
                || known.schema_id != schema_id
                || known.message_encoding != message_encoding
                || known.metadata != metadata
            {
                return Err(corrupt(
                    at,
                    format!("channel {id} is defined twice with different contents"),
                ));
            }
            return Ok(false);
        }
        let stream = known_stream(&schema_name, &schema_encoding, &message_encoding);
        self.channels.insert(
            id,
            ChannelInfo {
                id,
                topic,
                schema_id,
                schema_name,
                schema_encoding,
                message_encoding,
                metadata,
                stream,
            },
        );
        self.current = Current::Channel(id);
        Ok(true)
    }

    fn message(
        &mut self,
        src: Src,
        start: usize,
        end: usize,
        at: u64,
    ) -> Result<bool, AnalysisError> {
        let err = |e: crate::bytes::FieldError| corrupt(at, format!("message record: {e}"));
        let mut f = Fields::new(self.body(src, start, end));
        let channel = f.u16("channel id").map_err(err)?;
        let sequence = f.u32("sequence").map_err(err)?;
        let log_time = f.u64("log time").map_err(err)?;
        let publish_time = f.u64("publish time").map_err(err)?;
        let data_start = start + f.pos();
        if !self.channels.contains_key(&channel) {
            return Err(corrupt(
                at,
                format!(
                    "a message on channel {channel}, which no channel record before it defines"
                ),
            ));
        }
        self.current = Current::Message {
            channel,
            sequence,
            log_time,
            publish_time,
            src,
            start: data_start,
            end,
        };
        Ok(true)
    }
}
