//! Judging the end of the file: complete, or read up to its damage (a killed writer's file,
//! maybe ending in the chunk it had open), or one of the errors of the module's table.

use std::io::Read;

use mcap::records::op;
use mcap::McapError;
use serde::{Deserialize, Serialize};

use super::records::{a_record, record_name};
use super::{corrupt, damaged, McapReader, State, RECORD_PREFIX};
use crate::bytes::Fields;
use crate::error::Damage;
use crate::AnalysisError;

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

impl<R: Read> McapReader<R> {
    /// Judges an error of the linear reader: the end of an incomplete file (`Ok(None)`), or the
    /// error to report.
    pub(super) fn ended_by(&mut self, e: McapError) -> Result<Option<u8>, AnalysisError> {
        let magic = mcap::MAGIC;
        match e {
            McapError::UnexpectedEof if self.consumed == 0 => {
                Err(AnalysisError::NotMcap("the file is empty".into()))
            }
            McapError::UnexpectedEof if self.records == 0 => Err(self.cut_in_header()),
            McapError::UnexpectedEof => {
                self.state = State::Done(Completeness::Incomplete(self.cut_short()));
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
            other => Err(damaged(
                self.boundary.max(magic.len() as u64),
                Damage::Mcap(other),
            )),
        }
    }

    /// A file that stops before its first record is whole: inside the magic, inside the
    /// header, or not an MCAP at all.
    fn cut_in_header(&self) -> AnalysisError {
        let magic = mcap::MAGIC;
        if self.consumed < magic.len() as u64 {
            if magic.starts_with(&self.head) {
                AnalysisError::Truncated(format!(
                    "the file ends after {} bytes, inside the MCAP magic",
                    self.consumed
                ))
            } else {
                AnalysisError::NotMcap("it does not start with the MCAP magic".into())
            }
        } else {
            AnalysisError::Truncated(format!(
                "the file ends after {} bytes, inside its header record",
                self.consumed
            ))
        }
    }

    /// A file that simply stops after its header: what it lacks, and the record it ends
    /// inside, if any (from the prefix kept in `head`).
    fn cut_short(&self) -> Incomplete {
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
        Incomplete {
            missing,
            readable_bytes: self.boundary,
            file_bytes: self.consumed,
            cut,
            open_chunk: None,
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
            .map_err(|cause| AnalysisError::Read { offset: at, cause })?;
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
}
