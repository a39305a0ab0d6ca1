//! What the reader hands out: the records of the file as events, and what it counts of its
//! chunks.

use std::collections::BTreeMap;

use bus::{Stream, MESSAGE_ENCODING, SCHEMA_ENCODING};
use serde::{Deserialize, Serialize};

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
    /// The cablearm stream whose samples it carries, if its schema is one of cablearm's
    /// ([`known_stream`]); `None` for a channel this crate does not know (listed, not decoded).
    pub stream: Option<Stream>,
}

/// The cablearm stream a channel carries: its schema's name is that of one of cablearm's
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
    /// The payload (for cablearm's streams: the CDR header, then the sample).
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
