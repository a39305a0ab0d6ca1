//! `cablearm analyze` on a recording of 1 GB or more, against the standard Python readers
//! decoding the same file in the same run.
//!
//! `cargo bench --bench analyze` records the whole mission once (`launch --lockstep`), writes
//! it again and again, each copy shifted in time, into one zstd-chunked file like the
//! recorder's until it holds at least 1 GiB (`target/bench-data/analyze.mcap`, kept for the next
//! run), then times `cablearm analyze --json` on it three times and
//! `scripts/py_decode_all.py` (mcap + mcap-ros2-support, every message decoded) once, when
//! Python has those packages. Prints a Markdown table for BENCHMARKS.md.

mod common;
use common::machine;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

const CABLEARM: &str = env!("CARGO_BIN_EXE_cablearm");
const TARGET_BYTES: u64 = 1 << 30;

fn main() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench-data");
    std::fs::create_dir_all(&dir).expect("bench-data dir");
    let file = dir.join("analyze.mcap");
    if std::fs::metadata(&file).map_or(true, |m| m.len() < TARGET_BYTES) {
        generate(&dir, &file);
    }
    let bytes = std::fs::metadata(&file).expect("file").len();
    println!("# analyze benchmark, {}", machine());
    println!(
        "\nFile: {} ({:.2} GB)\n",
        file.display(),
        bytes as f64 / 1e9
    );
    println!("| reader | run | messages | s | messages/s |\n|---|---|---|---|---|");
    let mut rates = Vec::new();
    let mut messages = 0;
    for run in 1..=3 {
        let t = Instant::now();
        let out = Command::new(CABLEARM)
            .args(["analyze", "--json"])
            .arg(&file)
            .output()
            .expect("analyze");
        let s = t.elapsed().as_secs_f64();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
        messages = v["summary"]["messages"].as_u64().expect("messages");
        rates.push(messages as f64 / s);
        println!(
            "| cablearm analyze | {run} | {messages} | {s:.2} | {:.0} |",
            messages as f64 / s
        );
    }
    rates.sort_by(f64::total_cmp);
    let ours = rates[1];
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/py_decode_all.py");
    let py = Command::new("python3").arg(&script).arg(&file).output();
    match py {
        Ok(out) if out.status.success() => {
            let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("python json");
            let (n, s) = (
                v["messages"].as_u64().unwrap_or(0),
                v["seconds"].as_f64().unwrap_or(f64::NAN),
            );
            assert_eq!(n, messages, "Python read another number of messages");
            let theirs = n as f64 / s;
            println!("| Python mcap + mcap-ros2-support | 1 | {n} | {s:.1} | {theirs:.0} |");
            println!(
                "\nMedian {:.2} M messages/s; {:.1}× the Python readers.",
                ours / 1e6,
                ours / theirs
            );
        }
        _ => println!(
            "\nMedian {:.2} M messages/s; Python with mcap and mcap-ros2-support not available.",
            ours / 1e6
        ),
    }
}

/// Records the mission once, then writes copies of it shifted in time into `file` until it
/// holds [`TARGET_BYTES`].
fn generate(dir: &Path, file: &Path) {
    let one: PathBuf = dir.join("one-mission.mcap");
    let out = Command::new(CABLEARM)
        .args(["launch", "--lockstep", "--record"])
        .arg(&one)
        .output()
        .expect("launch");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bytes = std::fs::read(&one).expect("recording");
    let messages: Vec<_> = mcap::MessageStream::new(&bytes)
        .expect("mcap")
        .map(|m| m.expect("message"))
        .collect();
    let first = messages.first().map_or(0, |m| m.log_time);
    let span = messages.last().map_or(0, |m| m.log_time) - first + 1_000_000;
    let mission = messages.iter().map(|m| m.publish_time).max().unwrap_or(0) + 1_000_000;
    let tmp = file.with_extension("partial");
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_threads(0)
        .profile("")
        .create(std::io::BufWriter::new(
            std::fs::File::create(&tmp).expect("create"),
        ))
        .expect("writer");
    let mut ids = std::collections::BTreeMap::new();
    for m in &messages {
        let c = &m.channel;
        if let std::collections::btree_map::Entry::Vacant(slot) = ids.entry(c.id) {
            let schema = c.schema.as_ref().expect("schema");
            let s = w
                .add_schema(&schema.name, &schema.encoding, &schema.data)
                .expect("schema");
            let id = w
                .add_channel(s, &c.topic, &c.message_encoding, &c.metadata)
                .expect("channel");
            slot.insert(id);
        }
    }
    let mut copy = 0u64;
    loop {
        for m in &messages {
            let header = mcap::records::MessageHeader {
                channel_id: ids[&m.channel.id],
                sequence: m.sequence,
                log_time: m.log_time + copy * span,
                publish_time: m.publish_time + copy * mission,
            };
            w.write_to_known_channel(&header, &m.data).expect("write");
        }
        copy += 1;
        w.flush().expect("flush");
        let len = std::fs::metadata(&tmp).map_or(0, |m| m.len());
        if len >= TARGET_BYTES {
            break;
        }
    }
    w.finish().expect("finish");
    drop(w);
    std::fs::rename(&tmp, file).expect("rename");
    let _ = std::fs::remove_file(&one);
}
