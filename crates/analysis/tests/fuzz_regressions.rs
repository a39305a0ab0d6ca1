//! Inputs that crashed the reading path under the fuzz targets (`fuzz/`), kept so that they
//! never do again: each must give a report (or one error), never a panic, with the overflow
//! checks of a debug build on.

use std::collections::BTreeMap;
use std::io::Cursor;

use analysis::AnalysisError;
use bus::{cdr_payload, JointTarget, Sample, Stream, Time, MESSAGE_ENCODING, SCHEMA_ENCODING};
use mcap::records::MessageHeader;

/// A file without chunks holding one `/arm/joint_target` sample for each of `seqs`, in order
/// (the smallest form of the crashing input: a schema, a channel, the messages).
fn targets(seqs: &[u64]) -> Vec<u8> {
    let mut w = mcap::WriteOptions::new()
        .use_chunks(false)
        .create(Cursor::new(Vec::new()))
        .unwrap();
    let s = Stream::JointTarget;
    let schema = w.add_schema(s.schema_name(), SCHEMA_ENCODING, b"").unwrap();
    let channel = w
        .add_channel(schema, s.topic(), MESSAGE_ENCODING, &BTreeMap::new())
        .unwrap();
    for (i, &seq) in seqs.iter().enumerate() {
        let mut t: JointTarget = bytemuck::Zeroable::zeroed();
        t.set_header(seq, Time::from_nanos(0));
        let header = MessageHeader {
            channel_id: channel,
            sequence: seq as u32,
            log_time: i as u64,
            publish_time: 0,
        };
        w.write_to_known_channel(&header, &cdr_payload(&t)).unwrap();
    }
    w.finish().unwrap();
    w.into_inner().into_inner()
}

/// seq 0, then 2⁶⁴−1 (2⁶⁴−2 skipped), back to 0 (out of order), then 3 (2 more skipped): the
/// gap count overflowed. It saturates.
#[test]
fn a_seq_that_jumps_by_almost_2_pow_64_saturates_the_gap_count() {
    let bytes = targets(&[0, u64::MAX, 0, 3]);
    let report = analysis::analyze_bytes(&bytes).expect("a complete file");
    let stream = report
        .streams
        .iter()
        .find(|s| s.topic == Stream::JointTarget.topic())
        .expect("the stream is reported");
    assert_eq!(stream.gaps.from_seq, u64::MAX);
    assert_eq!(stream.gaps.out_of_order, 1);
    let (recovered, out) = analysis::recover(&bytes[..], Cursor::new(Vec::new())).unwrap();
    assert_eq!(recovered.messages, 4);
    let again = analysis::analyze_bytes(&out.into_inner()).unwrap();
    assert_eq!(again.streams, report.streams);
}

/// A record as it is in a file: opcode, length, body.
fn record(opcode: u8, body: &[u8]) -> Vec<u8> {
    let mut out = vec![opcode];
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(body);
    out
}

/// A zstd chunk whose header claims 2⁶⁴−33 compressed bytes and holds none: the range of its
/// compressed bytes overflowed while the reader judged whether to decompress it on a thread.
/// It is corrupt.
#[test]
fn a_zstd_chunk_that_claims_almost_2_pow_64_compressed_bytes_is_corrupt() {
    let mut chunk = Vec::new();
    chunk.extend_from_slice(&0u64.to_le_bytes()); // message start time
    chunk.extend_from_slice(&0u64.to_le_bytes()); // message end time
    chunk.extend_from_slice(&0u64.to_le_bytes()); // uncompressed size
    chunk.extend_from_slice(&0u32.to_le_bytes()); // uncompressed CRC
    chunk.extend_from_slice(&4u32.to_le_bytes());
    chunk.extend_from_slice(b"zstd");
    chunk.extend_from_slice(&(u64::MAX - 32).to_le_bytes()); // compressed size
    let mut bytes = mcap::MAGIC.to_vec();
    bytes.extend(record(0x01, &[0; 8])); // a header: empty profile and library
    bytes.extend(record(0x06, &chunk));
    let e = analysis::analyze_bytes(&bytes).unwrap_err();
    assert!(
        matches!(&e, AnalysisError::Corrupt { offset: 25, .. }),
        "{e}"
    );
    let e = analysis::recover(&bytes[..], Cursor::new(Vec::new())).unwrap_err();
    assert!(matches!(e, AnalysisError::Corrupt { .. }), "{e}");
}
