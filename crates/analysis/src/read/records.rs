//! Record parsing: each top-level record and each record of a chunk, bounds-checked
//! ([`crate::bytes`]), made into the current event.

use std::io::Read;

use mcap::records::op;

use super::event::{known_stream, ChannelInfo, SchemaInfo};
use super::{corrupt, damaged, Current, McapReader, Src, RECORD_PREFIX};
use crate::bytes::{FieldError, Fields};
use crate::error::Damage;
use crate::AnalysisError;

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
pub(super) fn a_record(opcode: u8) -> String {
    let name = record_name(opcode);
    let article = if name.starts_with(['a', 'e', 'i', 'o', 'u']) {
        "an"
    } else {
        "a"
    };
    format!("{article} {name}")
}

/// What makes a field error of the record at `at` with `opcode` an error of the file.
pub(super) fn field_error(at: u64, opcode: u8) -> impl Fn(FieldError) -> AnalysisError + Copy {
    move |cause| {
        damaged(
            at,
            Damage::Field {
                record: record_name(opcode),
                cause,
            },
        )
    }
}

impl<R: Read> McapReader<R> {
    /// Handles a top-level record; `true` when it makes an event.
    pub(super) fn process_top(&mut self, opcode: u8) -> Result<bool, AnalysisError> {
        let at = self.record_start;
        let err = field_error(at, opcode);
        if opcode == op::HEADER {
            return self.header_record(at);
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
            op::ATTACHMENT => self.attachment(at),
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

    /// The header record: the first, and only once.
    fn header_record(&mut self, at: u64) -> Result<bool, AnalysisError> {
        let err = field_error(at, op::HEADER);
        if self.header.is_some() {
            return Err(corrupt(at, "a second header record"));
        }
        let mut f = Fields::new(&self.scratch);
        let profile = f.str("profile").map_err(err)?.to_string();
        let library = f.str("library").map_err(err)?.to_string();
        self.header = Some((profile, library));
        self.current = Current::Header;
        Ok(true)
    }

    /// An attachment record, its CRC checked (when it has one).
    fn attachment(&mut self, at: u64) -> Result<bool, AnalysisError> {
        let err = field_error(at, op::ATTACHMENT);
        let body = &self.scratch;
        let mut f = Fields::new(body);
        let log_time = f.u64("log time").map_err(err)?;
        let create_time = f.u64("create time").map_err(err)?;
        let name = f.str("name").map_err(err)?.to_string();
        let media_type = f.str("media type").map_err(err)?.to_string();
        let data_len = f.u64("data length").map_err(err)?;
        let data_len = usize::try_from(data_len).map_err(|_| err(crate::bytes::Short("data")))?;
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

    /// Handles the next record of the current chunk; `true` when it makes an event.
    pub(super) fn step_chunk(&mut self) -> Result<bool, AnalysisError> {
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
        let err = field_error(at, op::SCHEMA);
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
        let err = field_error(at, op::CHANNEL);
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
        let err = field_error(at, op::MESSAGE);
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
