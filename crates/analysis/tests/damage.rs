//! Damaged inputs: what is not an MCAP file, what is cut inside its header, what is corrupt,
//! and what a killed writer leaves (read up to the damage, reported as incomplete). No input,
//! however mangled, makes the reader panic, and every error is one line.

mod common;

use analysis::read::{Completeness, McapReader, Missing, ReadOptions};
use analysis::{analyze_bytes, one_line, AnalysisError, Damage, Event};
use common::{chunks, write, Spec};

fn small() -> Vec<u8> {
    write(&Spec {
        ticks: 60,
        chunk_size: 4096,
        unknown_channels: true,
        attachment: true,
        ..Spec::default()
    })
    .bytes
}

/// Messages read and how the file ended, or the error.
fn read_all(bytes: &[u8], options: &ReadOptions) -> Result<(u64, Completeness), AnalysisError> {
    let mut reader = McapReader::with_options(bytes, options);
    let mut n = 0;
    while let Some(e) = reader.next_event()? {
        if let Event::Message(_) = e {
            n += 1;
        }
    }
    Ok((n, reader.completeness().cloned().expect("ended")))
}

fn incomplete(bytes: &[u8]) -> (u64, analysis::Incomplete) {
    match read_all(bytes, &ReadOptions::default()) {
        Ok((n, Completeness::Incomplete(i))) => (n, i),
        other => panic!("not read as incomplete: {other:?}"),
    }
}

#[test]
fn what_is_not_an_mcap_file_is_refused() {
    let cases: [(&[u8], &str); 4] = [
        (b"", "not an MCAP file: the file is empty"),
        (
            b"hello, this is text",
            "not an MCAP file: it does not start with the MCAP magic",
        ),
        (
            b"PK\x03\x04",
            "not an MCAP file: it does not start with the MCAP magic",
        ),
        (
            b"\x89MCAP1\r\n and more",
            "not an MCAP file: it does not start with the MCAP magic",
        ),
    ];
    for (bytes, want) in cases {
        let e = analyze_bytes(bytes).unwrap_err();
        assert!(matches!(e, AnalysisError::NotMcap(_)), "{e:?}");
        assert_eq!(e.to_string(), want);
    }
}

#[test]
fn a_file_cut_inside_its_magic_or_header_is_truncated() {
    let bytes = small();
    for cut in [1, 5, 7] {
        let e = analyze_bytes(&bytes[..cut]).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!("truncated: the file ends after {cut} bytes, inside the MCAP magic")
        );
    }
    // The header record is the first after the magic: opcode, length, profile, library.
    for cut in [8, 9, 16, 20, 30] {
        let e = analyze_bytes(&bytes[..cut]).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!("truncated: the file ends after {cut} bytes, inside its header record")
        );
    }
}

#[test]
fn a_file_cut_inside_a_chunk_is_read_up_to_that_chunk() {
    let bytes = small();
    let list = chunks(&bytes);
    assert!(list.len() >= 4, "{} chunks", list.len());
    let (start, len, _) = list[2];
    let cut = (start + len / 2) as usize;
    let (n, i) = incomplete(&bytes[..cut]);
    let before: usize = list[..2].iter().map(|c| c.2).sum();
    assert_eq!(n, before as u64);
    assert_eq!(i.missing, Missing::DataSection);
    assert_eq!(i.file_bytes, cut as u64);
    let c = i.cut.as_ref().expect("a cut record");
    assert_eq!(c.record, "chunk");
    assert_eq!(c.declared_bytes, Some(len));
    assert_eq!(i.readable_bytes + c.present_bytes, cut as u64);
    let text = i.to_string();
    assert!(
        text.contains("was its writer killed?") && text.contains("messages in it are lost"),
        "{text}"
    );

    // The analysis goes on, with a warning.
    let r = analyze_bytes(&bytes[..cut]).unwrap();
    assert!(!r.complete);
    assert_eq!(r.summary.messages, before as u64);
    assert_eq!(r.warnings.len(), 1, "{:?}", r.warnings);
    assert!(
        r.warnings[0].starts_with("incomplete: "),
        "{:?}",
        r.warnings
    );
    assert!(r.joint_range_deg.is_some());
}

#[test]
fn a_file_cut_between_chunks_loses_nothing_it_holds() {
    let bytes = small();
    let list = chunks(&bytes);
    let (start, len, _) = list[3];
    let cut = (start + len) as usize;
    let (n, i) = incomplete(&bytes[..cut]);
    let before: usize = list[..4].iter().map(|c| c.2).sum();
    assert_eq!(n, before as u64);
    assert_eq!(i.missing, Missing::DataSection);
    // The chunk is followed by its message indexes; a cut right after the chunk is clean.
    assert_eq!(i.cut, None);
    assert_eq!(i.readable_bytes, cut as u64);
}

#[test]
fn a_cut_summary_or_a_missing_end_magic_still_reads_every_message() {
    let bytes = small();
    let all = read_all(&bytes, &ReadOptions::default()).unwrap();
    assert_eq!(all.1, Completeness::Complete);
    // The footer: opcode, length, three fields (20 bytes); then the 8-byte end magic.
    let footer_at = bytes.len() - 8 - 29;
    assert_eq!(bytes[footer_at], 0x02, "the footer's opcode");
    // Cut inside the summary (just before the footer) and just before the end magic.
    let (n, i) = incomplete(&bytes[..footer_at - 3]);
    assert_eq!((n, i.missing), (all.0, Missing::Summary));
    let (n, i) = incomplete(&bytes[..bytes.len() - 3]);
    assert_eq!((n, i.missing), (all.0, Missing::EndMagic));
    assert_eq!(
        i.to_string(),
        "the end magic is missing; every record was read"
    );
}

/// Flips bit `bit` of byte `at`.
fn flipped(bytes: &[u8], at: usize, bit: u8) -> Vec<u8> {
    let mut b = bytes.to_vec();
    b[at] ^= 1 << bit;
    b
}

#[test]
fn a_bit_flip_in_a_chunk_is_refused_as_corrupt() {
    let bytes = small();
    let list = chunks(&bytes);
    let (start, len, _) = list[1];
    // In the compressed records, in the uncompressed-CRC field, in the uncompressed size.
    let records = (start + len - len / 3) as usize;
    let crc = (start + 9 + 8 + 8 + 8) as usize;
    let size = (start + 9 + 8 + 8) as usize;
    for (at, what) in [(records, "records"), (crc, "CRC"), (size, "size")] {
        let e = analyze_bytes(&flipped(&bytes, at, 3)).unwrap_err();
        match &e {
            AnalysisError::Corrupt { offset, cause } => {
                assert_eq!(*offset, start, "{what}: {cause}");
            }
            other => panic!("{what}: {other:?}"),
        }
        let text = one_line(&e);
        assert!(
            text.starts_with(&format!("corrupt at byte {start}: ")),
            "{text}"
        );
        assert!(!text.contains('\n'));
    }
}

#[test]
fn a_record_claiming_more_than_the_limit_is_refused_without_allocating_it() {
    let bytes = small();
    let list = chunks(&bytes);
    let start = list[0].0 as usize;
    let mut b = bytes.clone();
    b[start + 1..start + 9].copy_from_slice(&(1u64 << 40).to_le_bytes());
    let e = one_line(&analyze_bytes(&b).unwrap_err());
    assert!(
        e.contains("claims 1099511627776 bytes, more than the"),
        "{e}"
    );
    // A smaller limit refuses the file's own chunks.
    let e = read_all(
        &bytes,
        &ReadOptions {
            record_limit: 1000,
            ..ReadOptions::default()
        },
    )
    .unwrap_err();
    let e = one_line(&e);
    assert!(e.contains("more than the 1000 this reader accepts"), "{e}");
}

#[test]
fn a_failing_source_is_a_read_error() {
    /// Gives the MCAP magic, then fails.
    struct Failing(bool);
    impl std::io::Read for Failing {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            if self.0 {
                return Err(std::io::Error::other("device gone"));
            }
            self.0 = true;
            let n = buf.len().min(mcap::MAGIC.len());
            buf[..n].copy_from_slice(&mcap::MAGIC[..n]);
            Ok(n)
        }
    }
    let e = analysis::analyze(Failing(false)).unwrap_err();
    assert_eq!(one_line(&e), "read failed at byte 8: device gone");
    // The source's own error is the cause, as it was.
    match &e {
        AnalysisError::Read { offset: 8, cause } => {
            assert_eq!(cause.kind(), std::io::ErrorKind::Other);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn every_prefix_of_a_file_is_read_or_refused_on_one_line() {
    let bytes = small();
    let total = read_all(&bytes, &ReadOptions::default()).unwrap().0;
    let mut last = 0;
    for cut in 0..bytes.len() {
        match read_all(&bytes[..cut], &ReadOptions::default()) {
            Ok((n, Completeness::Incomplete(_))) => {
                assert!(
                    n >= last,
                    "cut {cut}: {n} messages, {last} at a shorter cut"
                );
                last = n;
            }
            Ok((_, Completeness::Complete)) => panic!("cut {cut} read as complete"),
            Err(e) => {
                assert!(
                    matches!(e, AnalysisError::NotMcap(_) | AnalysisError::Truncated(_)),
                    "cut {cut}: {e:?}"
                );
                assert!(cut < 64, "cut {cut}: {e}");
            }
        }
    }
    assert_eq!(last, total);
}

/// A small deterministic generator (xorshift64*).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

#[test]
fn mangled_files_never_panic_and_errors_are_one_line() {
    let bytes = write(&Spec {
        ticks: 20,
        chunk_size: 2048,
        unknown_channels: true,
        attachment: true,
        ..Spec::default()
    })
    .bytes;
    // An uncompressed copy too, so mutations reach record fields inside chunks directly.
    let plain = {
        let mut w = mcap::WriteOptions::new()
            .compression(None)
            .chunk_size(Some(2048))
            .create(std::io::Cursor::new(Vec::new()))
            .unwrap();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            w.write(&m.unwrap()).unwrap();
        }
        w.finish().unwrap();
        w.into_inner().into_inner()
    };
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let options = [
        ReadOptions::default(),
        ReadOptions {
            record_limit: 4096,
            ..ReadOptions::default()
        },
    ];
    let mut outcomes = [0usize; 3];
    for round in 0..3000 {
        let base = if round % 2 == 0 { &bytes } else { &plain };
        let mut b = base.clone();
        for _ in 0..1 + rng.below(4) {
            if b.is_empty() {
                break;
            }
            let at = rng.below(b.len());
            match rng.below(4) {
                0 => b[at] ^= 1 << rng.below(8),
                1 => b[at] = rng.next() as u8,
                2 => {
                    // A length or count smashed to something large.
                    let end = (at + 8).min(b.len());
                    let v = rng.next().to_le_bytes();
                    b[at..end].copy_from_slice(&v[..end - at]);
                }
                _ => b.truncate(at),
            }
        }
        let result = read_all(&b, &options[rng.below(2)]);
        match result {
            Ok((_, Completeness::Complete)) => outcomes[0] += 1,
            Ok((_, Completeness::Incomplete(_))) => outcomes[1] += 1,
            Err(e) => {
                outcomes[2] += 1;
                let head = e.to_string();
                assert!(!head.contains('\n') && !head.is_empty(), "{head:?}");
                if let AnalysisError::Corrupt {
                    cause: Damage::Format(what),
                    ..
                } = &e
                {
                    assert!(!what.contains('\n') && !what.is_empty(), "{what:?}");
                }
                let text = one_line(&e);
                assert!(!text.contains('\n') && text.starts_with(&head), "{text:?}");
            }
        }
        // The analysis and the recovery go through the same reader: they must not panic either.
        let _ = analyze_bytes(&b);
        let _ = analysis::recover(&b[..], std::io::Cursor::new(Vec::new()));
    }
    // The mutations reached both kinds of damage (a complete read is rare: the CRCs see
    // nearly every change).
    assert!(outcomes[1] > 0 && outcomes[2] > 0, "{outcomes:?}");
}
