//! Writes the fuzzers' seed corpus: a few small recordings of the streams in every layout
//! the reader handles (zstd, lz4 and uncompressed chunks, no chunks, attachments, metadata,
//! unknown and schemaless channels, payloads of the wrong size, no CRCs), each also cut short at
//! several points and with a few bytes flipped.
//!
//! `cargo run --example make_seeds -- DIR [RECORDING.mcap …]` (from `fuzz/`; `make_seeds.sh`
//! runs it): writes them into DIR, with any recordings named after it and their variants.

use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::Path;

use bus::{
    cable_fault, cdr_payload, fault, CableCommand, CableState, JointEstimate, JointTarget, Process,
    Sample, Status, Stream, Time, MESSAGE_ENCODING, SCHEMA_ENCODING,
};
use bytemuck::Zeroable;
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};

/// Wall time of the first tick (ns since the epoch).
const WALL0: u64 = 1_790_000_000_000_000_000;
/// Mission time between ticks (ns).
const TICK_NS: u64 = 1_000_000;

/// One synthetic recording.
#[derive(Clone, Copy)]
struct Layout {
    name: &'static str,
    compression: Option<Compression>,
    chunks: bool,
    ticks: u64,
    /// Unknown channels, a schemaless one and a known schema with payloads of the wrong size.
    odd_channels: bool,
    attachment: bool,
    /// Drop every fifth target and repeat a cable state (gaps, out of order).
    gaps: bool,
    /// Write CRCs (without them a changed byte in a chunk is read, not refused).
    crcs: bool,
}

type W = Writer<Cursor<Vec<u8>>>;

/// Writes the samples of one stream, their log time a little after their publish time.
struct Out {
    w: W,
    log: u64,
    channels: BTreeMap<Stream, u16>,
}

impl Out {
    fn put(&mut self, channel: u16, seq: u64, stamp: u64, log: u64, data: &[u8]) {
        self.log = log.max(self.log + 1);
        let header = MessageHeader {
            channel_id: channel,
            sequence: seq as u32,
            log_time: self.log,
            publish_time: stamp,
        };
        self.w
            .write_to_known_channel(&header, data)
            .expect("an in-memory write");
    }

    fn sample<T: Sample>(&mut self, s: &T, latency_ns: u64) {
        let ch = self.channels[&T::STREAM];
        let log = s.publish_time().as_nanos() as u64 + latency_ns;
        self.put(ch, s.seq(), s.stamp_ns(), log, &cdr_payload(s));
    }
}

fn wall(tick: u64, offset_ns: u64) -> Time {
    Time::from_nanos((WALL0 + tick * TICK_NS + offset_ns) as i64)
}

fn recording(l: &Layout) -> Vec<u8> {
    let mut w = writer(l);
    let channels = stream_channels(&mut w);
    let run = BTreeMap::from([
        ("run_id".to_string(), "r-seed".to_string()),
        ("rate_hz".to_string(), "1000".to_string()),
        ("lockstep".to_string(), "true".to_string()),
    ]);
    w.write_metadata(&Metadata {
        name: "run".into(),
        metadata: run,
    })
    .expect("metadata");
    let odd = l.odd_channels.then(|| odd_channels(&mut w));
    let mut out = Out {
        w,
        log: 0,
        channels,
    };
    for k in 0..l.ticks {
        tick(&mut out, l, k);
        if let Some(odd) = odd {
            odd_samples(&mut out, k, odd);
        }
    }
    finish(out, l)
}

/// An in-memory writer in the layout's chunking, compression and CRCs.
fn writer(l: &Layout) -> W {
    WriteOptions::new()
        .compression(l.compression)
        .use_chunks(l.chunks)
        .chunk_size(Some(2048))
        .compression_threads(0)
        .calculate_chunk_crcs(l.crcs)
        .calculate_data_section_crc(l.crcs)
        .calculate_summary_section_crc(l.crcs)
        .calculate_attachment_crcs(l.crcs)
        .profile("")
        .create(Cursor::new(Vec::new()))
        .expect("an in-memory writer")
}

/// A schema and a channel for each stream, as the recorder writes them.
fn stream_channels(w: &mut W) -> BTreeMap<Stream, u16> {
    let mut channels = BTreeMap::new();
    for s in Stream::ALL {
        let schema = w
            .add_schema(s.schema_name(), SCHEMA_ENCODING, s.schema_text().as_bytes())
            .expect("a schema");
        let ch = w
            .add_channel(schema, s.topic(), MESSAGE_ENCODING, &BTreeMap::new())
            .expect("a channel");
        channels.insert(s, ch);
    }
    channels
}

/// The channels no stream has: an unknown schema's, a schemaless one, and a stream's schema
/// under another text (whose payloads are of the wrong size).
fn odd_channels(w: &mut W) -> (u16, u16, u16) {
    let image = w
        .add_schema("sensor_msgs/msg/Image", "ros2msg", b"uint32 height\n")
        .expect("a schema");
    let image = w
        .add_channel(image, "/camera/image", "cdr", &BTreeMap::new())
        .expect("a channel");
    let meta = BTreeMap::from([("origin".to_string(), "seed".to_string())]);
    let raw = w
        .add_channel(0, "/debug/raw", "application/octet-stream", &meta)
        .expect("a channel");
    let old = w
        .add_schema(
            Stream::JointTarget.schema_name(),
            SCHEMA_ENCODING,
            b"another text, so another id",
        )
        .expect("a schema");
    let short = w
        .add_channel(
            old,
            "/arm/joint_target_old",
            MESSAGE_ENCODING,
            &BTreeMap::new(),
        )
        .expect("a channel");
    (image, raw, short)
}

/// Tick `k` of every stream: target (unless the layout drops it), command, state (and the one
/// before again, out of order), estimate, and the planner's and the decoupler's status.
fn tick(out: &mut Out, l: &Layout, k: u64) {
    if !(l.gaps && k % 5 == 3) {
        out.sample(&target(k), 25_000 + k * 1_000);
    }
    let c = command(k);
    out.sample(&c, 40_000);
    let s = state(k, &c);
    out.sample(&s, 15_000);
    if l.gaps && k == 4 {
        // The previous state again: out of order.
        let mut again = s;
        again.set_header(k - 1, wall(k, 210_000));
        out.sample(&again, 15_000);
    }
    out.sample(&estimate(k), 50_000);
    for (n, process) in [Process::Planner, Process::Decoupler]
        .into_iter()
        .enumerate()
    {
        out.sample(&status(k, n as u64, process), 20_000);
    }
}

fn target(k: u64) -> JointTarget {
    let x = k as f64;
    let mut t = JointTarget::zeroed();
    t.set_header(k, wall(k, 10_000));
    t.stamp_ns = k * TICK_NS;
    for (j, q) in t.q.iter_mut().enumerate() {
        *q = 0.5 * (0.02 * x * (j as f64 + 1.0)).sin();
    }
    t.tip_target = [2.0, 0.0, 0.001 * x];
    t
}

fn command(k: u64) -> CableCommand {
    let x = k as f64;
    let mut c = CableCommand::zeroed();
    c.set_header(k, wall(k, 60_000));
    c.stamp_ns = k * TICK_NS;
    c.target_seq = k;
    for (i, d) in c.dl.iter_mut().enumerate() {
        *d = 0.002 * (0.01 * x * (i as f64 + 1.0)).cos();
    }
    c
}

/// The state that answers command `c`, with fault bits at tick 2.
fn state(k: u64, c: &CableCommand) -> CableState {
    let mut s = CableState::zeroed();
    s.set_header(k, wall(k, 200_000));
    s.stamp_ns = k * TICK_NS;
    s.command_seq = k;
    s.dl = c.dl;
    if k == 2 {
        s.faults = cable_fault::SLACK | cable_fault::SPEED_LIMIT;
    }
    s
}

fn estimate(k: u64) -> JointEstimate {
    let x = k as f64;
    let mut e = JointEstimate::zeroed();
    e.set_header(k, wall(k, 300_000));
    e.stamp_ns = k * TICK_NS;
    e.state_seq = k;
    e.tip = [2.0 - 0.0001 * x, 0.0, 0.001 * x];
    e.tip_error = 1e-5 * (1.0 + x);
    e.clearance = 0.5 - 0.01 * x;
    e
}

/// The `n`th status of tick `k`, from `process`; the decoupler's at tick 3 carries a fault.
fn status(k: u64, n: u64, process: Process) -> Status {
    let mut st = Status::zeroed();
    st.set_header(k, wall(k, 400_000 + n * 1_000));
    st.stamp_ns = k * TICK_NS;
    st.process = process.code();
    st.state = 2;
    if process == Process::Decoupler && k == 3 {
        st.fault = fault::TARGET_BEYOND_LIMIT;
        st.detail = 5;
    }
    st
}

/// Tick `k` on the odd channels (image, raw, short).
fn odd_samples(out: &mut Out, k: u64, (image, raw, short): (u16, u16, u16)) {
    let stamp = k * TICK_NS;
    let log = out.log + 1;
    out.put(image, k, stamp, log, &[0, 1, 0, 0, 7, 0, 0, 0]);
    out.put(raw, k, stamp, log, b"raw bytes");
    out.put(short, k, stamp, log, &[0, 1, 0, 0, 1, 2, 3]);
}

/// The attachment (if the layout has one), the recorder's closing metadata and the summary.
fn finish(out: Out, l: &Layout) -> Vec<u8> {
    let Out { mut w, log, .. } = out;
    if l.attachment {
        w.attach(&mcap::Attachment {
            log_time: log + 1,
            create_time: WALL0,
            name: "notes.txt".into(),
            media_type: "text/plain".into(),
            data: std::borrow::Cow::Borrowed(b"a note"),
        })
        .expect("an attachment");
    }
    let mut recording = BTreeMap::from([("ended".to_string(), "run_ended".to_string())]);
    for s in Stream::ALL {
        recording.insert(format!("{}.received", s.topic()), l.ticks.to_string());
        recording.insert(format!("{}.gaps", s.topic()), "0".to_string());
    }
    w.write_metadata(&Metadata {
        name: "recording".into(),
        metadata: recording,
    })
    .expect("metadata");
    w.finish().expect("the summary");
    w.into_inner().into_inner()
}

/// The cut and flipped variants of a recording: cut inside the magic, inside the header, in
/// the data section and in the summary; a byte flipped in the header, the first records, the
/// middle and the summary.
fn variants(bytes: &[u8]) -> Vec<(String, Vec<u8>)> {
    let n = bytes.len();
    let mut out = Vec::new();
    for cut in [5, 20, n / 3, n / 2, n - 40, n - 3] {
        if cut > 0 && cut < n {
            out.push((format!("cut{cut}"), bytes[..cut].to_vec()));
        }
    }
    // As a killed writer leaves it: the last chunk's length still the placeholder (all ones)
    // and the file ending two thirds into it.
    if let Ok(Some(summary)) = mcap::Summary::read(bytes) {
        if let Some(last) = summary.chunk_indexes.last() {
            let at = last.chunk_start_offset as usize;
            let mut b = bytes[..at + (last.chunk_length as usize) * 2 / 3].to_vec();
            b[at + 1..at + 9].copy_from_slice(&[0xff; 8]);
            out.push(("open".to_string(), b));
        }
    }
    for (i, at) in [9, 40, n / 2, n - 60].into_iter().enumerate() {
        if at < n {
            let mut b = bytes.to_vec();
            b[at] ^= 0x5a >> i;
            out.push((format!("flip{at}"), b));
        }
    }
    out
}

fn write(dir: &Path, name: &str, bytes: &[u8]) {
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap_or_else(|e| panic!("cannot write {}: {e}", path.display()));
}

fn main() {
    let mut args = std::env::args_os().skip(1);
    let Some(dir) = args.next() else {
        eprintln!("usage: make_seeds DIR [RECORDING.mcap …]");
        std::process::exit(2);
    };
    let dir = Path::new(&dir);
    std::fs::create_dir_all(dir).expect("the seed directory");
    let base = Layout {
        name: "zstd",
        compression: Some(Compression::Zstd),
        chunks: true,
        ticks: 6,
        odd_channels: false,
        attachment: false,
        gaps: false,
        crcs: true,
    };
    let layouts = [
        Layout {
            attachment: true,
            ..base
        },
        Layout {
            name: "lz4",
            compression: Some(Compression::Lz4),
            gaps: true,
            ..base
        },
        Layout {
            name: "plain",
            compression: None,
            odd_channels: true,
            ..base
        },
        Layout {
            name: "nocrc",
            compression: None,
            gaps: true,
            crcs: false,
            ..base
        },
        Layout {
            name: "unchunked",
            compression: None,
            chunks: false,
            ticks: 3,
            attachment: true,
            odd_channels: true,
            ..base
        },
    ];
    let mut count = 0;
    for l in &layouts {
        let bytes = recording(l);
        write(dir, &format!("{}.mcap", l.name), &bytes);
        for (what, b) in variants(&bytes) {
            write(dir, &format!("{}-{what}.mcap", l.name), &b);
        }
        count += 1 + variants(&bytes).len();
    }
    for path in args {
        let path = Path::new(&path);
        let bytes =
            std::fs::read(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
        let stem = path
            .file_stem()
            .map_or_else(|| "recording".into(), |s| s.to_string_lossy().into_owned());
        write(dir, &format!("{stem}.mcap"), &bytes);
        for (what, b) in variants(&bytes) {
            write(dir, &format!("{stem}-{what}.mcap"), &b);
        }
        count += 1 + variants(&bytes).len();
    }
    println!("{count} seeds in {}", dir.display());
}
