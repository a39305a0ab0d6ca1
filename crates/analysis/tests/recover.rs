//! Recovery: a killed writer's file rewritten into one that strict readers accept (summary, end
//! magic), with every readable message, metadata record and attachment, and the loss stated.

mod common;

use std::io::Cursor;

use analysis::{recover, AnalysisError, Completeness, Missing};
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
        (6, 7, 2, 1)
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
