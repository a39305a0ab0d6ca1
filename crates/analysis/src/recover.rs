//! Recovery: everything readable in a damaged file, written again as a valid MCAP file
//! (chunks, indexes, summary, end magic) that strict readers accept.
//!
//! Schemas and channels keep their ids, messages their channel, sequence, log and publish
//! times and bytes, in file order; metadata records and attachments are kept too. The output is
//! zstd-compressed in the writer's default chunk size. What the input lacked (a cut-off last
//! chunk, the summary) is reported in [`Recovered`].

use std::borrow::Cow;
use std::io::{Read, Seek, Write};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};

use crate::analyze::{run, Sink};
use crate::error::one_line;
use crate::read::{Completeness, Event, McapReader, Missing};
use crate::AnalysisError;

/// What a recovery wrote, and what the input lacked.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Recovered {
    /// Messages written.
    pub messages: u64,
    /// Schemas written.
    pub schemas: u64,
    /// Channels written.
    pub channels: u64,
    /// Metadata records written.
    pub metadata: u64,
    /// Attachments written.
    pub attachments: u64,
    /// How the input ended.
    pub input: Completeness,
}

impl Recovered {
    /// Whether records of the input were lost: it ends inside a record of its data section
    /// (e.g. a chunk its writer did not finish writing).
    pub fn lost_records(&self) -> bool {
        matches!(&self.input, Completeness::Incomplete(i)
            if i.missing == Missing::DataSection && i.cut.is_some())
    }

    /// One line on what was lost, or why nothing was.
    pub fn loss(&self) -> String {
        let Completeness::Incomplete(i) = &self.input else {
            return "nothing lost: the input was complete".into();
        };
        if let Some(open) = &i.open_chunk {
            return format!(
                "lost: the rest of the chunk its writer still had open ({} messages were read \
                 from its {} bytes in the file, {} once decompressed; what the writer had not \
                 written out is not in the file)",
                open.messages, open.file_bytes, open.decoded_bytes
            );
        }
        match (i.missing, &i.cut) {
            (Missing::DataSection, Some(cut)) => {
                let size = cut
                    .declared_bytes
                    .map_or_else(String::new, |d| format!(" of its {d}"));
                let what = if cut.record == "chunk" {
                    ": the messages in it are lost"
                } else {
                    ""
                };
                format!(
                    "lost: the input ends inside a {} record ({} bytes{size} were there){what}",
                    cut.record, cut.present_bytes
                )
            }
            (Missing::DataSection, None) => format!(
                "nothing in the file was lost: it ends on a record boundary at byte {} (what \
                 its writer never wrote is not in it)",
                i.readable_bytes
            ),
            (Missing::Summary | Missing::EndMagic, _) => {
                "nothing lost: every message was read; the summary is rebuilt".into()
            }
        }
    }
}

/// A [`Sink`] that writes every event to a new MCAP file.
pub struct RecoverSink<W: Write + Seek> {
    out: Option<W>,
    writer: Option<Writer<W>>,
    counts: Recovered,
}

fn output(e: &(dyn std::error::Error + 'static)) -> AnalysisError {
    AnalysisError::Output(format!("cannot write the recovered file: {}", one_line(e)))
}

impl<W: Write + Seek> RecoverSink<W> {
    /// A sink that will write to `out` (created when the input's header is read).
    pub fn new(out: W) -> Self {
        RecoverSink {
            out: Some(out),
            writer: None,
            counts: Recovered {
                messages: 0,
                schemas: 0,
                channels: 0,
                metadata: 0,
                attachments: 0,
                input: Completeness::Complete,
            },
        }
    }

    fn writer(&mut self) -> Result<&mut Writer<W>, AnalysisError> {
        self.writer
            .as_mut()
            .ok_or_else(|| AnalysisError::Output("no header record was read".into()))
    }

    /// Writes the summary and the end magic; the counts (with `input`, how the input ended)
    /// and the output.
    pub fn finish(self, input: Completeness) -> Result<(Recovered, W), AnalysisError> {
        let Some(mut writer) = self.writer else {
            return Err(AnalysisError::Output("no header record was read".into()));
        };
        writer.finish().map_err(|e| output(&e))?;
        let out = writer.into_inner();
        Ok((
            Recovered {
                input,
                ..self.counts
            },
            out,
        ))
    }
}

impl<W: Write + Seek> Sink for RecoverSink<W> {
    fn event(&mut self, event: &Event<'_>) -> Result<(), AnalysisError> {
        match event {
            Event::Header { profile, .. } => {
                let out = self
                    .out
                    .take()
                    .ok_or_else(|| AnalysisError::Output("a second header record".into()))?;
                let writer = WriteOptions::new()
                    .compression(Some(Compression::Zstd))
                    .compression_threads(0)
                    .profile(*profile)
                    .create(out)
                    .map_err(|e| output(&e))?;
                self.writer = Some(writer);
            }
            Event::Schema(s) => {
                self.writer()?
                    .add_schema_with_id(s.id, &s.name, &s.encoding, &s.data)
                    .map_err(|e| output(&e))?;
                self.counts.schemas += 1;
            }
            Event::Channel(c) => {
                self.writer()?
                    .add_channel_with_id(
                        c.id,
                        c.schema_id,
                        &c.topic,
                        &c.message_encoding,
                        &c.metadata,
                    )
                    .map_err(|e| output(&e))?;
                self.counts.channels += 1;
            }
            Event::Message(m) => {
                let header = MessageHeader {
                    channel_id: m.channel.id,
                    sequence: m.sequence,
                    log_time: m.log_time,
                    publish_time: m.publish_time,
                };
                self.writer()?
                    .write_to_known_channel(&header, m.data)
                    .map_err(|e| output(&e))?;
                self.counts.messages += 1;
            }
            Event::Metadata { name, entries } => {
                let record = Metadata {
                    name: name.to_string(),
                    metadata: (*entries).clone(),
                };
                self.writer()?
                    .write_metadata(&record)
                    .map_err(|e| output(&e))?;
                self.counts.metadata += 1;
            }
            Event::Attachment(a) => {
                let attachment = mcap::Attachment {
                    log_time: a.log_time,
                    create_time: a.create_time,
                    name: a.name.to_string(),
                    media_type: a.media_type.to_string(),
                    data: Cow::Borrowed(a.data),
                };
                self.writer()?.attach(&attachment).map_err(|e| output(&e))?;
                self.counts.attachments += 1;
            }
        }
        Ok(())
    }
}

/// Reads `src` up to its damage and writes everything readable to `out` as a valid MCAP
/// file; what was written and what the input lacked, and `out` back. A non-MCAP, truncated or
/// corrupt input is an error (whatever was written to `out` then is not a valid file).
pub fn recover<R: Read, W: Write + Seek>(src: R, out: W) -> Result<(Recovered, W), AnalysisError> {
    let mut reader = McapReader::new(src);
    let mut sink = RecoverSink::new(out);
    let input = run(&mut reader, &mut [&mut sink])?;
    sink.finish(input)
}
