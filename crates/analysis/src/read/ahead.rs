//! Reading ahead: top-level records queued before the one being handled, so their chunks
//! decompress on the pool's threads meanwhile; how the file ended is queued last and judged
//! only once every record before it has been handled.

use std::collections::VecDeque;
use std::io::Read;

use mcap::records::op;
use mcap::sans_io::LinearReadEvent;
use mcap::McapError;

use super::pool::{zstd_chunk, Workers};
use super::{corrupt, Completeness, McapReader, State};
use crate::AnalysisError;

/// At most this many bytes of records are read ahead (beside the chunks on threads).
const AHEAD_BYTES: usize = 16 << 20;
/// At most this many records are read ahead.
const AHEAD_RECORDS: usize = 1024;
/// Chunk bytes read in place before the decompression threads start: a small file (most
/// damaged ones, every fuzzing input) is not worth them.
const PARALLEL_AFTER: u64 = 8 << 20;

/// A top-level record read ahead: where it starts in the file, and what it is.
pub(super) struct Ahead {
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

pub(super) enum AheadItem {
    /// A record to handle as it is.
    Record { opcode: u8, body: Vec<u8> },
    /// A zstd chunk decompressing on a worker, which gives back its record's body and the
    /// result, in the order it was handed its chunks.
    Chunk { worker: usize },
    /// The end of the records: a clean end, or what stopped the reading there.
    End(Result<(), End>),
}

/// What stopped the reading of records.
pub(super) enum End {
    /// The linear reader's error (often the end of an incomplete file).
    Linear(McapError),
    /// The source failed.
    Read(AnalysisError),
}

/// The records read ahead, in file order.
pub(super) type Queue = VecDeque<Ahead>;

impl<R: Read> McapReader<R> {
    /// The next top-level record's opcode, its body in `scratch` (and, for a chunk, its
    /// decompressed bytes in `ready`); `None` at the end. With decompression threads, records
    /// are read up to one chunk per thread ahead, so those decompress on other cores while this
    /// one is handled; how the file ended is judged only once every record before that point
    /// has been handled.
    pub(super) fn top_record(&mut self) -> Result<Option<u8>, AnalysisError> {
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
    /// [`PARALLEL_AFTER`] bytes of chunks. Earlier chunks, a chunk whose header does not parse,
    /// and one that is not zstd are left to [`McapReader::open_chunk`], in place.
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
}
