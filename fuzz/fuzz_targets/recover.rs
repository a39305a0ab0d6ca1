//! Arbitrary bytes through `analysis::recover`: whenever recovery succeeds, what it wrote
//! must be a complete MCAP file that the same reader reads to its end magic, holding every
//! record recovery says it wrote.

#![no_main]

use std::io::Cursor;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok((recovered, out)) = analysis::recover(data, Cursor::new(Vec::new())) else {
        return;
    };
    let out = out.into_inner();
    let report = match analysis::analyze_bytes(&out) {
        Ok(report) => report,
        Err(e) => panic!("the recovered file does not read back: {e}"),
    };
    assert!(
        report.complete,
        "the recovered file is not complete: {:?}",
        report.incomplete
    );
    let s = &report.summary;
    assert_eq!(s.messages, recovered.messages, "messages");
    assert_eq!(s.channels.len() as u64, recovered.channels, "channels");
    assert_eq!(s.metadata_records, recovered.metadata, "metadata records");
    assert_eq!(s.attachments, recovered.attachments, "attachments");
});
