//! Arbitrary bytes through what `cablearm analyze` does with a file: the streaming read and
//! the analysis, then the report as text and as JSON. Any input must give a report or an
//! error, never a panic (debug assertions on, so an overflow is a crash too).

#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    match analysis::analyze_bytes(data) {
        Ok(report) => {
            let text = analysis::text::render(&report, "input.mcap");
            assert!(
                text.starts_with("file:"),
                "the text report lost its first line"
            );
            let json = serde_json::to_string(&report).expect("a report serialises to JSON");
            assert!(json.starts_with('{'));
        }
        Err(e) => {
            // Every error renders as one line (the crate's promise; the CLI prints it so).
            let line = e.to_string();
            assert!(
                !line.contains('\n'),
                "an error of more than one line: {line:?}"
            );
        }
    }
});
