//! What one Zenoh sample of the bridge carries: a fixed header, then the stream's CDR payload,
//! byte for byte what a recording holds for the same sample ([`bus::cdr_payload`]).
//!
//! The header is little-endian whatever the host, like the CDR body after it, so hosts of
//! different CPU architectures read each other's samples alike.

use bus::{Decoded, Stream};
use bytemuck::{Pod, Zeroable};

/// The first two bytes of every bridge sample.
pub const MAGIC: [u8; 2] = *b"CA";
/// The header layout this build writes and reads.
pub const VERSION: u8 = 1;
/// Bytes of [`Header`] before the CDR payload.
pub const HEADER_LEN: usize = core::mem::size_of::<Header>();

/// The header of a bridge sample: which stream, who published it on the source host, its
/// `seq` there, when it was published there and when the bridge sent it on.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
pub struct Header {
    /// [`MAGIC`].
    pub magic: [u8; 2],
    /// [`VERSION`].
    pub version: u8,
    /// The stream's index in [`Stream::ALL`].
    pub stream: u8,
    /// Reserved, 0.
    pub flags: u32,
    /// The publisher on the source host's bus, folded to 64 bits: the far side keeps one
    /// publisher per origin, so each one's `seq` counts its own gaps.
    pub origin: u64,
    /// The sample's `seq` on its source publisher.
    pub seq: u64,
    /// Its publish time on the source host (ns since the Unix epoch, that host's clock).
    pub publish_ns: i64,
    /// When the bridge sent it to Zenoh (ns since the Unix epoch, the source host's clock).
    pub sent_ns: i64,
}

const _: () = assert!(HEADER_LEN == 40);

/// Why bytes from Zenoh are not a bridge sample; each message is one line.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// Fewer bytes than a header.
    #[error("{0} bytes, shorter than the {HEADER_LEN}-byte header")]
    Short(usize),
    /// Not a bridge sample, or one of another layout.
    #[error("not a cablearm bridge sample of version {VERSION} (magic {0:02x?}, version {1})")]
    Foreign([u8; 2], u8),
    /// A stream index this build does not have.
    #[error("stream index {0} is not one of the {n} streams", n = Stream::COUNT)]
    Stream(u8),
    /// The key the sample came on is another stream's.
    #[error("a {got} sample on the key of {expected}")]
    WrongKey {
        /// The stream the header names.
        got: Stream,
        /// The stream of the key.
        expected: Stream,
    },
    /// The payload is not the stream's CDR.
    #[error("{stream}: {why}")]
    Payload {
        /// The stream.
        stream: Stream,
        /// What is wrong.
        why: String,
    },
    /// The header's `seq` or publish time is not the sample's own.
    #[error("{0}: the header's seq or publish time differs from the sample's")]
    Mismatch(Stream),
}

/// Folds a bus publisher id into the header's 64 bits.
pub fn fold_origin(id: u128) -> u64 {
    (id as u64) ^ ((id >> 64) as u64)
}

/// The bytes of one bridge sample: the header for `sample` from publisher `origin`, sent at
/// `sent_ns`, then its CDR payload.
pub fn encode(sample: &Decoded, origin: u64, sent_ns: i64) -> Vec<u8> {
    let header = Header {
        magic: MAGIC,
        version: VERSION,
        stream: sample.stream().index() as u8,
        flags: 0,
        origin,
        seq: sample.seq(),
        publish_ns: sample.publish_time().as_nanos(),
        sent_ns,
    };
    let body = sample.bytes();
    let mut out = Vec::with_capacity(HEADER_LEN + bus::CDR_HEADER.len() + body.len());
    out.extend_from_slice(bytemuck::bytes_of(&header));
    out.extend_from_slice(&bus::CDR_HEADER);
    out.extend_from_slice(body);
    out
}

/// A bridge sample read back: its header and the sample. `expected`: the stream of the key it
/// came on, if known.
pub fn decode(bytes: &[u8], expected: Option<Stream>) -> Result<(Header, Decoded), WireError> {
    if bytes.len() < HEADER_LEN {
        return Err(WireError::Short(bytes.len()));
    }
    let header: Header = bytemuck::pod_read_unaligned(&bytes[..HEADER_LEN]);
    if header.magic != MAGIC || header.version != VERSION {
        return Err(WireError::Foreign(header.magic, header.version));
    }
    let stream = *Stream::ALL
        .get(usize::from(header.stream))
        .ok_or(WireError::Stream(header.stream))?;
    if let Some(expected) = expected.filter(|e| *e != stream) {
        return Err(WireError::WrongKey {
            got: stream,
            expected,
        });
    }
    let sample = Decoded::decode(stream, &bytes[HEADER_LEN..]).map_err(|e| WireError::Payload {
        stream,
        why: bus::one_line(&e),
    })?;
    if sample.seq() != header.seq || sample.publish_time().as_nanos() != header.publish_ns {
        return Err(WireError::Mismatch(stream));
    }
    Ok((header, sample))
}

/// The Zenoh key of `stream` in run `run`: `cablearm/<run>/arm/<name>` (the topic without its
/// leading slash).
pub fn stream_key(run: &str, stream: Stream) -> String {
    format!("cablearm/{run}/{}", stream.topic().trim_start_matches('/'))
}

/// The stream a key of run `run` names, if it is one.
pub fn key_stream(run: &str, key: &str) -> Option<Stream> {
    let topic = key.strip_prefix(&format!("cablearm/{run}"))?;
    Stream::from_topic(topic)
}

/// The key of run `run`'s information (its id and metadata, JSON), answered by its bridge.
pub fn info_key(run: &str) -> String {
    format!("cablearm/{run}/info")
}

/// The key a bridge puts one empty sample on when it stops: the run ends there (after every
/// sample it sent, which the link delivers in order).
pub fn end_key(run: &str) -> String {
    format!("cablearm/{run}/end")
}

/// The key a bridge answers with its wall clock (8 bytes, ns since the Unix epoch, LE).
pub fn clock_key(run: &str) -> String {
    format!("cablearm/{run}/clock")
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::{JointEstimate, Status, Time};

    fn estimate() -> Decoded {
        let mut e = JointEstimate::zeroed();
        e.seq = 41;
        e.stamp_ns = 7_000_000;
        e.publish_time = Time {
            sec: 1_800_000_000,
            nanosec: 123,
        };
        e.q[3] = 0.25;
        e.clearance = 0.01;
        Decoded::JointEstimate(e)
    }

    #[test]
    fn a_sample_comes_back_as_it_went_with_its_header() {
        let s = estimate();
        let bytes = encode(&s, 0xdead_beef, 99);
        assert_eq!(bytes.len(), HEADER_LEN + 4 + Stream::JointEstimate.size());
        // After the header: exactly the recorded CDR payload.
        assert_eq!(&bytes[HEADER_LEN..HEADER_LEN + 4], &bus::CDR_HEADER);
        assert_eq!(&bytes[HEADER_LEN + 4..], s.bytes());
        let (h, back) = decode(&bytes, Some(Stream::JointEstimate)).unwrap();
        assert_eq!(back.stream(), Stream::JointEstimate);
        assert_eq!(back.bytes(), s.bytes());
        assert_eq!(h.origin, 0xdead_beef);
        assert_eq!(h.seq, 41);
        assert_eq!(h.publish_ns, 1_800_000_000_000_000_123);
        assert_eq!(h.sent_ns, 99);
        // Little-endian on the wire: the seq's low byte first at offset 16.
        assert_eq!(bytes[16], 41);
        assert_eq!(bytes[3], Stream::JointEstimate.index() as u8);
    }

    #[test]
    fn bytes_that_are_not_a_bridge_sample_are_refused_naming_why() {
        let s = estimate();
        let good = encode(&s, 1, 2);
        let err = |b: &[u8], k| decode(b, k).err();
        assert_eq!(err(&good[..10], None), Some(WireError::Short(10)));
        let mut foreign = good.clone();
        foreign[0] = b'X';
        assert!(matches!(err(&foreign, None), Some(WireError::Foreign(..))));
        let mut version = good.clone();
        version[2] = 9;
        assert!(matches!(
            err(&version, None),
            Some(WireError::Foreign(_, 9))
        ));
        let mut index = good.clone();
        index[3] = 200;
        assert_eq!(err(&index, None), Some(WireError::Stream(200)));
        assert_eq!(
            err(&good, Some(Stream::Status)),
            Some(WireError::WrongKey {
                got: Stream::JointEstimate,
                expected: Stream::Status
            })
        );
        assert!(matches!(
            err(&good[..good.len() - 1], None),
            Some(WireError::Payload { .. })
        ));
        let mut seq = good.clone();
        seq[16] = 42;
        assert_eq!(
            err(&seq, None),
            Some(WireError::Mismatch(Stream::JointEstimate))
        );
        // A status fits too: every stream goes through the same code.
        let st = Decoded::Status(Status::zeroed());
        let (_, back) = decode(&encode(&st, 0, 0), None).unwrap();
        assert_eq!(back.bytes(), st.bytes());
    }

    #[test]
    fn keys_name_the_run_and_the_topic() {
        for s in Stream::ALL {
            let k = stream_key("r1", s);
            assert_eq!(k, format!("cablearm/r1{}", s.topic()));
            assert_eq!(key_stream("r1", &k), Some(s));
            assert_eq!(key_stream("r2", &k), None);
        }
        assert_eq!(key_stream("r1", &info_key("r1")), None);
        assert_eq!(key_stream("r1", &clock_key("r1")), None);
        assert_eq!(key_stream("r1", &end_key("r1")), None);
        assert_eq!(fold_origin(1 << 64 | 3), 2);
    }
}
