//! Decompressing chunks on threads ahead of the reader changes nothing that is read: a file
//! large enough for the threads to start gives the same report with them as in place, whole
//! and cut inside a chunk.

mod common;

use analysis::read::{McapReader, ReadOptions};
use analysis::Analyzer;
use common::{write, Spec};

fn report(bytes: &[u8], threads: usize) -> String {
    let options = ReadOptions {
        decompress_threads: threads,
        ..ReadOptions::default()
    };
    let mut reader = McapReader::with_options(bytes, &options);
    let mut analyzer = Analyzer::new();
    analysis::run(&mut reader, &mut [&mut analyzer]).expect("read");
    serde_json::to_string(&analyzer.finish(&reader)).unwrap()
}

#[test]
fn threads_read_what_the_reader_reads_in_place() {
    let bytes = write(&Spec {
        ticks: 60_000,
        chunk_size: 1 << 20,
        ..Spec::default()
    })
    .bytes;
    // The threads start after 8 MiB of chunks: the file must hold well over that.
    assert!(bytes.len() > 24 << 20, "only {} bytes", bytes.len());
    let in_place = report(&bytes, 0);
    assert!(in_place.contains("\"complete\":true"), "{in_place:.200}");
    assert_eq!(report(&bytes, 2), in_place);
    assert_eq!(report(&bytes, 3), in_place);
    // Cut inside a late chunk: read up to it, the same way.
    let cut = &bytes[..bytes.len() * 3 / 4];
    let in_place = report(cut, 0);
    assert!(in_place.contains("\"complete\":false"), "{in_place:.200}");
    assert_eq!(report(cut, 2), in_place);
}
