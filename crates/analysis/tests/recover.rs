//! Recovery: a killed writer's file rewritten into one that strict readers accept (summary, end
//! magic), with every readable message, metadata record and attachment, and the loss stated.

mod common;

use std::io::Cursor;

use analysis::{recover, AnalysisError, Completeness, Missing};
use bus::Stream;
use common::{chunks, strict_messages, write, Spec};

fn spec() -> Spec {
    Spec {
        ticks: 200,
        chunk_size: 8192,
        unknown_channels: true,
        attachment: true,
        ..Spec::default()
    }
}

/// Recovers `bytes`; the counts and the output, which a strict reader must accept.
fn recovered(bytes: &[u8]) -> (analysis::Recovered, Vec<u8>) {
    let (r, out) = recover(bytes, Cursor::new(Vec::new())).expect("recovers");
    let out = out.into_inner();
    let summary = mcap::Summary::read(&out)
        .expect("the summary reads")
        .expect("there is a summary");
    assert_eq!(
        summary.stats.as_ref().unwrap().message_count,
        r.messages,
        "the summary counts what was written"
    );
    assert_eq!(summary.chunk_indexes.is_empty(), r.messages == 0);
    (r, out)
}

#[test]
fn a_file_cut_inside_a_chunk_is_recovered_up_to_that_chunk() {
    let w = write(&spec());
    let list = chunks(&w.bytes);
    assert!(list.len() >= 4, "{} chunks", list.len());
    let (start, len, _) = list[list.len() - 2];
    let cut = (start + len / 2) as usize;
    let kept: usize = list[..list.len() - 2].iter().map(|c| c.2).sum();

    let (r, out) = recovered(&w.bytes[..cut]);
    assert_eq!(r.messages, kept as u64);
    assert!(r.lost_records());
    let loss = r.loss();
    assert!(
        loss.starts_with("lost: the input ends inside a chunk record")
            && loss.contains(&len.to_string()),
        "{loss}"
    );
    match &r.input {
        Completeness::Incomplete(i) => assert_eq!(i.missing, Missing::DataSection),
        other => panic!("{other:?}"),
    }
    // The messages are the original's first ones, byte for byte, with their times.
    let original = strict_messages(&w.bytes);
    let got = strict_messages(&out);
    assert_eq!(got.len(), kept);
    assert_eq!(got[..], original[..kept]);
    // The "run" metadata (before the cut) is kept; the "recording" one (after it) is not.
    let summary = mcap::Summary::read(&out).unwrap().unwrap();
    let names: Vec<_> = summary
        .metadata_indexes
        .iter()
        .map(|m| m.name.as_str())
        .collect();
    assert_eq!(names, ["run"]);
    // The recovered file analyses as complete.
    let report = analysis::analyze_bytes(&out).unwrap();
    assert!(
        report.complete && report.warnings.is_empty(),
        "{:?}",
        report.warnings
    );
    assert_eq!(report.summary.messages, kept as u64);
}

#[test]
fn a_complete_file_is_rewritten_whole() {
    let w = write(&spec());
    let (r, out) = recovered(&w.bytes);
    assert_eq!(r.input, Completeness::Complete);
    assert!(!r.lost_records());
    assert_eq!(r.loss(), "nothing lost: the input was complete");
    assert_eq!(r.messages, w.messages);
    assert_eq!(
        (r.schemas, r.channels, r.metadata, r.attachments),
        // Every stream's, and an unknown one (on two channels).
        (Stream::COUNT as u64 + 1, Stream::COUNT as u64 + 2, 2, 1)
    );
    assert_eq!(strict_messages(&out), strict_messages(&w.bytes));
    let summary = mcap::Summary::read(&out).unwrap().unwrap();
    assert_eq!(summary.attachment_indexes.len(), 1);
    // Channel ids and topics are kept.
    let before = mcap::Summary::read(&w.bytes).unwrap().unwrap();
    let ids = |s: &mcap::Summary| {
        let mut v: Vec<_> = s
            .channels
            .iter()
            .map(|(id, c)| (*id, c.topic.clone()))
            .collect();
        v.sort();
        v
    };
    assert_eq!(ids(&summary), ids(&before));
}

#[test]
fn a_file_without_its_summary_loses_nothing() {
    let w = write(&spec());
    let list = chunks(&w.bytes);
    // Cut right after the last chunk: the writer was killed between two records.
    let cut = list.last().map(|&(s, l, _)| (s + l) as usize).unwrap();
    let (r, _) = recovered(&w.bytes[..cut]);
    let all: usize = list.iter().map(|c| c.2).sum();
    assert_eq!(r.messages, all as u64);
    assert!(!r.lost_records());
    assert!(
        r.loss().starts_with("nothing in the file was lost"),
        "{}",
        r.loss()
    );
}

#[test]
fn corrupt_or_foreign_input_is_refused() {
    let w = write(&spec());
    let list = chunks(&w.bytes);
    let mut bad = w.bytes.clone();
    let at = (list[1].0 + list[1].1 - 40) as usize;
    bad[at] ^= 0x10;
    let e = recover(&bad[..], Cursor::new(Vec::new())).unwrap_err();
    assert!(matches!(e, AnalysisError::Corrupt { .. }), "{e:?}");
    assert!(e.is_input());
    let e = recover(&b"not an mcap"[..], Cursor::new(Vec::new())).unwrap_err();
    assert!(matches!(e, AnalysisError::NotMcap(_)), "{e:?}");
    let e = recover(&w.bytes[..20], Cursor::new(Vec::new())).unwrap_err();
    assert!(matches!(e, AnalysisError::Truncated(_)), "{e:?}");
}

/// A `Write + Seek` whose bytes can be read while an mcap writer owns it: what a file holds at
/// any moment of its writing, as a `kill -9` at that moment would leave it.
#[derive(Clone, Default)]
struct Shared(std::rc::Rc<std::cell::RefCell<Cursor<Vec<u8>>>>);

impl std::io::Write for Shared {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.borrow_mut().write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl std::io::Seek for Shared {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        self.0.borrow_mut().seek(pos)
    }
}

/// Writes `closed` messages and closes their chunk, then `open` more into a chunk left open, as
/// the recorder does (zstd, one thread); the file's bytes at that moment, where the open chunk
/// starts, and every message payload in order.
fn killed_with_an_open_chunk(closed: u64, open: u64) -> (Vec<u8>, usize, Vec<Vec<u8>>) {
    let file = Shared::default();
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_threads(0)
        .chunk_size(Some(64 << 20))
        .profile("")
        .create(file.clone())
        .unwrap();
    let s = bus::Stream::JointTarget;
    let schema = w
        .add_schema(
            s.schema_name(),
            bus::SCHEMA_ENCODING,
            s.schema_text().as_bytes(),
        )
        .unwrap();
    let ch = w
        .add_channel(
            schema,
            s.topic(),
            bus::MESSAGE_ENCODING,
            &Default::default(),
        )
        .unwrap();
    let mut payloads = Vec::new();
    let mut open_at = 0;
    for seq in 0..closed + open {
        if seq == closed {
            w.flush().unwrap();
            open_at = file.0.borrow().get_ref().len();
        }
        let t = bus::JointTarget {
            seq,
            stamp_ns: seq * 1_000_000,
            // Numbers that do not compress to nothing, as angles do not.
            q: std::array::from_fn(|i| ((seq * 31 + i as u64) as f64 * 0.618).sin()),
            ..bytemuck::Zeroable::zeroed()
        };
        let data = bus::cdr_payload(&t);
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: seq as u32,
            log_time: seq * 1_000_000 + 7,
            publish_time: seq * 1_000_000,
        };
        w.write_to_known_channel(&header, &data).unwrap();
        payloads.push(data);
    }
    let bytes = file.0.borrow().get_ref().clone();
    // Dropping the writer would close the chunk; the killed process never does.
    std::mem::forget(w);
    (bytes, open_at, payloads)
}

#[test]
fn a_file_whose_writer_died_with_its_chunk_open_is_recovered_up_to_what_decompresses() {
    let (closed, open) = (300u64, 2000u64);
    let (bytes, open_at, payloads) = killed_with_an_open_chunk(closed, open);
    // The open chunk's length is still the writer's placeholder.
    assert_eq!(bytes[open_at], mcap::records::op::CHUNK);
    assert_eq!(bytes[open_at + 1..open_at + 9], [0xff; 8]);
    let mut last = 0;
    // Killed at every moment from the open chunk's start to now: cut at many places.
    let steps = 61;
    for k in 0..=steps {
        let cut = open_at + (bytes.len() - open_at) * k / steps;
        let (r, out) = recovered(&bytes[..cut]);
        let got = strict_messages(&out);
        assert_eq!(got.len() as u64, r.messages);
        assert!(
            r.messages >= closed && r.messages <= closed + open,
            "cut at {cut}: {} messages",
            r.messages
        );
        // The first ones written, byte for byte; more the later the kill.
        for (i, (_, log_time, data)) in got.iter().enumerate() {
            assert_eq!(*log_time, i as u64 * 1_000_000 + 7, "cut at {cut}");
            assert_eq!(data, &payloads[i], "cut at {cut}");
        }
        assert!(
            r.messages >= last,
            "cut at {cut}: fewer than a shorter file gave"
        );
        last = r.messages;
        match &r.input {
            Completeness::Incomplete(i) if cut >= open_at + 9 => {
                let o = i.open_chunk.as_ref().expect("the open chunk is reported");
                assert_eq!(o.messages, r.messages - closed);
                assert_eq!(o.file_bytes, (cut - open_at) as u64);
                assert!(r.lost_records());
                assert!(r.loss().contains("still had open"), "{}", r.loss());
            }
            Completeness::Incomplete(i) => assert!(i.open_chunk.is_none()),
            Completeness::Complete => panic!("cut at {cut}: complete"),
        }
    }
    // All of the open chunk the writer had compressed and written out is read: all but the
    // block zstd was still filling (at most 128 KiB).
    let lost = (closed + open - last) as usize * payloads[0].len();
    assert!(
        last > closed && lost <= 128 << 10,
        "{last} read, {lost} bytes lost"
    );
    // And `analyze` reads the same, with the warning naming the open chunk.
    let report = analysis::analyze_bytes(&bytes).unwrap();
    assert_eq!(report.summary.messages, last);
    assert!(
        report.warnings.iter().any(|w| w.contains("still open")),
        "{:?}",
        report.warnings
    );
}
