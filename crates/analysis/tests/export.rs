//! The exporter on synthetic recordings: every message of every stream comes back from the CSV
//! and the Parquet files as the row of its own decoding (floats bit for bit), in the same pass
//! as the analyzer; unknown channels and undecodable payloads are left out; special values
//! survive; Parquet row groups are bounded; a failed pass or write leaves no file behind and
//! says why on one line.

mod common;

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};

use analysis::export::arrow_array::{
    Array, Float64Array, Int32Array, RecordBatch, RecordBatchReader, UInt32Array, UInt64Array,
};
use analysis::export::arrow_schema::DataType;
use analysis::export::csv;
use analysis::export::parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use analysis::export::parquet::file::reader::{FileReader, SerializedFileReader};
use analysis::{
    run, AnalysisError, Analyzer, ExportFormat, Exported, Exporter, McapReader, ParquetLimits,
};
use bus::{
    cdr_payload, CableCommand, CableState, JointEstimate, JointTarget, RecorderReport, Status,
    Stream, Time, MESSAGE_ENCODING, SCHEMA_ENCODING,
};
use common::Spec;

/// One value of a table, typed as documented; floats by their bits so that equality is exact.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Cell {
    U64(u64),
    U32(u32),
    I32(i32),
    F64(u64),
}

fn f(x: f64) -> Cell {
    Cell::F64(x.to_bits())
}

/// A table: its column names and rows.
#[derive(Debug, Default, PartialEq, Eq)]
struct Table {
    names: Vec<String>,
    rows: Vec<Vec<Cell>>,
}

fn file_name(stream: Stream) -> &'static str {
    match stream {
        Stream::JointTarget => "joint_target",
        Stream::CableCommand => "cable_command",
        Stream::CableState => "cable_state",
        Stream::JointEstimate => "joint_estimate",
        Stream::Status => "status",
        Stream::RecorderReport => "recorder",
    }
}

/// The documented columns of a stream's table, spelled out here on their own.
fn names(stream: Stream) -> Vec<String> {
    let mut n: Vec<String> = [
        "log_time_ns",
        "t_s",
        "seq",
        "stamp_ns",
        "publish_time_sec",
        "publish_time_nanosec",
    ]
    .map(String::from)
    .to_vec();
    let joints = |p: &'static str| (1..=20).map(move |i| format!("{p}_Theta{i}"));
    let cables = |p: &'static str| (1..=30).map(move |i| format!("{p}_DeltaL{i}"));
    let xyz = |p: &str| ["x", "y", "z"].map(|a| format!("{p}_{a}"));
    match stream {
        Stream::JointTarget => {
            n.extend(joints("q"));
            n.extend(joints("qd"));
            n.extend(xyz("tip_target"));
            n.push("segment".into());
            n.push("flags".into());
        }
        Stream::CableCommand => {
            n.push("target_seq".into());
            n.extend(cables("dl"));
            n.extend(cables("rate"));
            n.extend(cables("offset"));
            n.push("mode".into());
            n.push("fault".into());
        }
        Stream::CableState => {
            n.push("command_seq".into());
            n.extend(cables("dl"));
            n.extend(cables("rate"));
            n.extend(cables("tension"));
            for s in [
                "faults",
                "fault_cables",
                "mode",
                "silent_steps",
                "injected",
                "injected_cables",
            ] {
                n.push(s.into());
            }
        }
        Stream::JointEstimate => {
            n.push("state_seq".into());
            n.extend(joints("q"));
            n.extend(xyz("tip"));
            n.push("tip_error".into());
            n.push("clearance".into());
            n.push("cable_error".into());
        }
        Stream::Status => {
            for s in ["process", "state", "fault", "detail", "value", "heartbeat"] {
                n.push(s.into());
            }
        }
        Stream::RecorderReport => {
            for s in ["kind", "pid", "estimate_seq", "estimates"] {
                n.push(s.into());
            }
        }
    }
    n
}

/// The documented unit of a column, by its name alone.
fn unit(name: &str) -> Option<&'static str> {
    let prefix = name.rsplit_once('_').map_or(name, |(p, _)| p);
    Some(match (name, prefix) {
        ("log_time_ns" | "stamp_ns" | "publish_time_nanosec", _) => "ns",
        ("t_s" | "publish_time_sec", _) => "s",
        ("tip_error" | "clearance" | "cable_error", _) => "m",
        (_, "q") => "rad",
        (_, "qd") => "rad/s",
        (_, "tip" | "tip_target" | "dl" | "offset") => "m",
        (_, "rate") => "m/s",
        (_, "tension") => "N",
        _ => return None,
    })
}

fn head(log_time: u64, publish_time: u64, seq: u64, stamp: u64, sent: Time) -> Vec<Cell> {
    vec![
        Cell::U64(log_time),
        f(publish_time as f64 / 1e9),
        Cell::U64(seq),
        Cell::U64(stamp),
        Cell::I32(sent.sec),
        Cell::U32(sent.nanosec),
    ]
}

/// The tables straight from the recording: every message read by the `mcap` crate, decoded by
/// the bus's own decoding, by its schema name; messages that do not decode are left out.
fn direct(bytes: &[u8]) -> BTreeMap<Stream, Table> {
    let mut tables = BTreeMap::new();
    for m in mcap::MessageStream::new(bytes).unwrap() {
        let m = m.unwrap();
        let Some(schema) = &m.channel.schema else {
            continue;
        };
        let Some(stream) = Stream::ALL
            .into_iter()
            .find(|s| s.schema_name() == schema.name)
        else {
            continue;
        };
        let (lt, pt, d) = (m.log_time, m.publish_time, &m.data[..]);
        let row = match stream {
            Stream::JointTarget => bus::decode::<JointTarget>(d).ok().map(|s| {
                let mut r = head(lt, pt, s.seq, s.stamp_ns, s.publish_time);
                r.extend(s.q.iter().chain(&s.qd).chain(&s.tip_target).map(|&x| f(x)));
                r.push(Cell::U32(s.segment));
                r.push(Cell::U32(s.flags));
                r
            }),
            Stream::CableCommand => bus::decode::<CableCommand>(d).ok().map(|s| {
                let mut r = head(lt, pt, s.seq, s.stamp_ns, s.publish_time);
                r.push(Cell::U64(s.target_seq));
                r.extend(s.dl.iter().chain(&s.rate).chain(&s.offset).map(|&x| f(x)));
                r.push(Cell::U32(s.mode));
                r.push(Cell::U32(s.fault));
                r
            }),
            Stream::CableState => bus::decode::<CableState>(d).ok().map(|s| {
                let mut r = head(lt, pt, s.seq, s.stamp_ns, s.publish_time);
                r.push(Cell::U64(s.command_seq));
                r.extend(s.dl.iter().chain(&s.rate).chain(&s.tension).map(|&x| f(x)));
                for c in [
                    s.faults,
                    s.fault_cables,
                    s.mode,
                    s.silent_steps,
                    s.injected,
                    s.injected_cables,
                ] {
                    r.push(Cell::U32(c));
                }
                r
            }),
            Stream::JointEstimate => bus::decode::<JointEstimate>(d).ok().map(|s| {
                let mut r = head(lt, pt, s.seq, s.stamp_ns, s.publish_time);
                r.push(Cell::U64(s.state_seq));
                r.extend(s.q.iter().chain(&s.tip).map(|&x| f(x)));
                r.push(f(s.tip_error));
                r.push(f(s.clearance));
                r.push(f(s.cable_error));
                r
            }),
            Stream::Status => bus::decode::<Status>(d).ok().map(|s| {
                let mut r = head(lt, pt, s.seq, s.stamp_ns, s.publish_time);
                for c in [s.process, s.state, s.fault, s.detail] {
                    r.push(Cell::U32(c));
                }
                r.push(f(s.value));
                r.push(Cell::U64(s.heartbeat));
                r
            }),
            Stream::RecorderReport => bus::decode::<RecorderReport>(d).ok().map(|s| {
                let mut r = head(lt, pt, s.seq, s.stamp_ns, s.publish_time);
                r.push(Cell::U32(s.kind));
                r.push(Cell::U32(s.pid));
                r.push(Cell::U64(s.estimate_seq));
                r.push(Cell::U64(s.estimates));
                r
            }),
        };
        let table = tables.entry(stream).or_insert_with(|| Table {
            names: names(stream),
            rows: Vec::new(),
        });
        if let Some(row) = row {
            assert_eq!(row.len(), table.names.len(), "{stream}");
            table.rows.push(row);
        }
    }
    tables
}

/// A CSV file read back with the csv crate, each field parsed as the type `like` has there.
fn read_csv(path: &Path, like: &Table) -> Table {
    let mut r = csv::Reader::from_path(path).unwrap();
    let names: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    let mut rows = Vec::new();
    for (i, rec) in r.records().enumerate() {
        let rec = rec.unwrap();
        let types = like.rows.get(i).unwrap_or_else(|| &like.rows[0]);
        assert_eq!(rec.len(), types.len(), "{} row {i}", path.display());
        let row = rec
            .iter()
            .zip(types)
            .map(|(text, ty)| match ty {
                Cell::U64(_) => Cell::U64(text.parse().unwrap()),
                Cell::U32(_) => Cell::U32(text.parse().unwrap()),
                Cell::I32(_) => Cell::I32(text.parse().unwrap()),
                Cell::F64(_) => f(text.parse().unwrap()),
            })
            .collect();
        rows.push(row);
    }
    Table { names, rows }
}

/// A Parquet file read back with parquet's Arrow reader; the Arrow type of each column.
fn read_parquet(path: &Path) -> (Table, Vec<DataType>) {
    let reader = ParquetRecordBatchReaderBuilder::try_new(File::open(path).unwrap())
        .unwrap()
        .build()
        .unwrap();
    let schema = reader.schema();
    let names = schema.fields().iter().map(|f| f.name().clone()).collect();
    let types = schema
        .fields()
        .iter()
        .map(|f| f.data_type().clone())
        .collect();
    let mut rows = Vec::new();
    for batch in reader {
        let batch: RecordBatch = batch.unwrap();
        let start = rows.len();
        rows.resize(start + batch.num_rows(), Vec::new());
        for col in batch.columns() {
            assert_eq!(col.null_count(), 0);
            let any = col.as_any();
            for (i, row) in rows[start..].iter_mut().enumerate() {
                let cell = if let Some(a) = any.downcast_ref::<UInt64Array>() {
                    Cell::U64(a.value(i))
                } else if let Some(a) = any.downcast_ref::<UInt32Array>() {
                    Cell::U32(a.value(i))
                } else if let Some(a) = any.downcast_ref::<Int32Array>() {
                    Cell::I32(a.value(i))
                } else if let Some(a) = any.downcast_ref::<Float64Array>() {
                    f(a.value(i))
                } else {
                    panic!("{}: a column of type {:?}", path.display(), col.data_type());
                };
                row.push(cell);
            }
        }
    }
    (Table { names, rows }, types)
}

fn arrow_type(c: &Cell) -> DataType {
    match c {
        Cell::U64(_) => DataType::UInt64,
        Cell::U32(_) => DataType::UInt32,
        Cell::I32(_) => DataType::Int32,
        Cell::F64(_) => DataType::Float64,
    }
}

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "cablearm-analysis-export-{}-{tag}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// The names of the entries of `dir`, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// Exports `bytes` into `dir` in one pass beside the analyzer; what was exported and the
/// analyzer's messages per stream.
fn export_with(
    bytes: &[u8],
    dir: &Path,
    format: ExportFormat,
    limits: ParquetLimits,
) -> (Exported, BTreeMap<Stream, u64>) {
    let mut reader = McapReader::new(bytes);
    let mut analyzer = Analyzer::new();
    let mut exporter = Exporter::create_with(dir, format, limits).unwrap();
    run(&mut reader, &mut [&mut analyzer, &mut exporter]).unwrap();
    let report = analyzer.finish(&reader);
    let per_stream = report
        .streams
        .iter()
        .map(|r| {
            let s = Stream::ALL
                .into_iter()
                .find(|s| s.schema_name() == r.schema);
            (s.unwrap(), r.messages)
        })
        .collect();
    (exporter.finish().unwrap(), per_stream)
}

fn export(bytes: &[u8], dir: &Path, format: ExportFormat) -> (Exported, BTreeMap<Stream, u64>) {
    export_with(bytes, dir, format, ParquetLimits::default())
}

/// Every table read back equals the direct decoding, in both formats.
fn assert_round_trip(
    bytes: &[u8],
    dir: &Path,
    format: ExportFormat,
    limits: ParquetLimits,
) -> Exported {
    let want = direct(bytes);
    let (exported, analysed) = export_with(bytes, dir, format, limits);
    let ext = format.extension();
    // A table per stream with a channel (the synthetic run has one for every stream, some
    // without samples); those with samples are the ones decoded directly.
    assert_eq!(
        exported
            .files
            .iter()
            .filter(|f| f.rows > 0)
            .map(|f| f.stream)
            .collect::<Vec<_>>(),
        want.keys().copied().collect::<Vec<_>>()
    );
    // One file per stream present, nothing else: no temporary names, nothing for the
    // channels of unknown schemas.
    let mut files: Vec<String> = exported
        .files
        .iter()
        .map(|f| format!("{}.{ext}", file_name(f.stream)))
        .collect();
    files.sort();
    assert_eq!(listing(dir), files);
    for file in exported.files.iter().filter(|f| f.rows > 0) {
        let table = &want[&file.stream];
        assert_eq!(
            file.path,
            dir.join(format!("{}.{ext}", file_name(file.stream)))
        );
        assert_eq!(
            file.rows,
            table.rows.len() as u64,
            "{}",
            file.path.display()
        );
        // The same pass: the analyzer saw the rows and the skipped messages.
        assert_eq!(
            file.rows + file.skipped,
            analysed[&file.stream],
            "{}",
            file.stream
        );
        let got = match format {
            ExportFormat::Csv => read_csv(&file.path, table),
            ExportFormat::Parquet => {
                let (got, types) = read_parquet(&file.path);
                let want_types: Vec<DataType> = table.rows[0].iter().map(arrow_type).collect();
                assert_eq!(types, want_types, "{}", file.path.display());
                got
            }
        };
        assert_eq!(got.names, table.names, "{}", file.path.display());
        assert_eq!(got.rows.len(), table.rows.len(), "{}", file.path.display());
        for (i, (a, b)) in got.rows.iter().zip(&table.rows).enumerate() {
            assert_eq!(a, b, "{} row {i}", file.path.display());
        }
    }
    exported
}

#[test]
fn every_sample_of_every_stream_comes_back_in_both_formats() {
    let spec = Spec {
        ticks: 9000,
        unknown_channels: true,
        bad_payloads: true,
        // Hold commands, braking and held drives, and the stop's statuses in the tables too.
        stop_at: Some(8000),
        ..Spec::default()
    };
    let w = common::write(&spec);
    assert!(w.unknown_messages > 0);
    // Parquet as it comes (batches of 4096 rows: two whole ones and a part), then cut up
    // finer: batches that do not divide the rows, row groups closed by rows, then by bytes.
    let small_groups = ParquetLimits {
        batch_rows: 999,
        row_group_rows: 2500,
        ..ParquetLimits::default()
    };
    let small_bytes = ParquetLimits {
        batch_rows: 999,
        row_group_rows: usize::MAX,
        row_group_bytes: 64 << 10,
    };
    let cases = [
        (ExportFormat::Csv, ParquetLimits::default()),
        (ExportFormat::Parquet, ParquetLimits::default()),
        (ExportFormat::Parquet, small_groups),
        (ExportFormat::Parquet, small_bytes),
    ];
    for (i, (format, limits)) in cases.into_iter().enumerate() {
        let dir = temp_dir(&format!("all-{i}"));
        let exported = assert_round_trip(&w.bytes, &dir, format, limits);
        assert_eq!(exported.format, format);
        let rows: Vec<(Stream, u64, u64)> = exported
            .files
            .iter()
            .map(|f| (f.stream, f.rows, f.skipped))
            .collect();
        // The short payloads on the second joint-target channel are skipped and counted.
        assert_eq!(
            rows,
            [
                (Stream::JointTarget, w.targets.len() as u64, 90),
                (Stream::CableCommand, w.commands.len() as u64, 0),
                (Stream::CableState, w.states.len() as u64, 0),
                (Stream::JointEstimate, w.estimates.len() as u64, 0),
                (Stream::Status, w.statuses.len() as u64, 0),
                // Its channel is in the file, with no samples: an empty table.
                (Stream::RecorderReport, 0, 0),
            ]
        );
        if format == ExportFormat::Parquet {
            // Every field names its unit, as documented; counts and codes have none.
            for f in &exported.files {
                let builder =
                    ParquetRecordBatchReaderBuilder::try_new(File::open(&f.path).unwrap()).unwrap();
                for field in builder.schema().fields() {
                    assert_eq!(
                        field.metadata().get("unit").map(String::as_str),
                        unit(field.name()),
                        "{}: {}",
                        f.path.display(),
                        field.name()
                    );
                }
            }
            // Row groups are closed as the file is written, not at its end.
            for f in &exported.files {
                let reader = SerializedFileReader::new(File::open(&f.path).unwrap()).unwrap();
                let meta = reader.metadata();
                let groups: Vec<(usize, usize)> = meta
                    .row_groups()
                    .iter()
                    .map(|rg| (rg.num_rows() as usize, rg.compressed_size() as usize))
                    .collect();
                let what = format!("{} {limits:?}: row groups {groups:?}", f.path.display());
                assert_eq!(
                    groups.iter().map(|g| g.0 as u64).sum::<u64>(),
                    f.rows,
                    "{what}"
                );
                assert!(
                    groups.iter().all(|g| g.0 <= limits.row_group_rows),
                    "{what}"
                );
                if limits == small_groups {
                    assert_eq!(groups.len() as u64, f.rows.div_ceil(2500), "{what}");
                }
                if limits == small_bytes && f.stream == Stream::CableState {
                    assert!(groups.len() > 1, "{what}");
                }
            }
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// Writes one sample per stream given, each on its own channel, with the given log times.
fn recording(samples: &[(Stream, Vec<u8>, u64, u64)]) -> Vec<u8> {
    let mut w = mcap::WriteOptions::new()
        .create(std::io::Cursor::new(Vec::new()))
        .unwrap();
    let mut channels = BTreeMap::new();
    for (stream, payload, log_time, publish_time) in samples {
        let ch = *channels.entry(*stream).or_insert_with(|| {
            let schema = w
                .add_schema(
                    stream.schema_name(),
                    SCHEMA_ENCODING,
                    stream.schema_text().as_bytes(),
                )
                .unwrap();
            w.add_channel(schema, stream.topic(), MESSAGE_ENCODING, &BTreeMap::new())
                .unwrap()
        });
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: 0,
            log_time: *log_time,
            publish_time: *publish_time,
        };
        w.write_to_known_channel(&header, payload).unwrap();
    }
    w.finish().unwrap();
    w.into_inner().into_inner()
}

#[test]
fn special_values_come_back_bit_for_bit() {
    let specials = [
        0.0,
        -0.0,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::MIN_POSITIVE,
        5e-324,
        f64::MAX,
        -f64::MAX,
        0.1 + 0.2,
        1e21,
        1e-7,
        123_456_789.123_456_78,
        std::f64::consts::PI,
        -2.5e-300,
        1.0 / 3.0,
        f64::EPSILON,
        2f64.powi(53) + 2.0,
        -1.0,
        0.000_123,
    ];
    let mut samples = Vec::new();
    for (k, &shift) in [0usize, 7, 13].iter().enumerate() {
        let mut t: JointTarget = bytemuck::Zeroable::zeroed();
        t.seq = [u64::MAX, 0, 1 << 63][k];
        t.stamp_ns = [u64::MAX, 0, 12_345][k];
        t.publish_time = [
            Time {
                sec: i32::MIN,
                nanosec: 999_999_999,
            },
            Time {
                sec: i32::MAX,
                nanosec: 0,
            },
            Time {
                sec: -1,
                nanosec: 1,
            },
        ][k];
        for j in 0..20 {
            t.q[j] = specials[(j + shift) % specials.len()];
            // CSV keeps no sign or payload of a NaN: only the one NaN is bit-exact.
            let x: f64 = specials[(j * 3 + shift) % specials.len()];
            t.qd[j] = if x.is_nan() { x } else { -x };
        }
        t.tip_target = [specials[k], specials[k + 3], specials[k + 6]];
        let log = [u64::MAX, 0, 1_790_000_000_000_000_001][k];
        let publish = [u64::MAX, 0, 999_999_999][k];
        samples.push((Stream::JointTarget, cdr_payload(&t), log, publish));
        let mut s: Status = bytemuck::Zeroable::zeroed();
        s.process = u32::MAX;
        s.fault = [0, 1, u32::MAX][k];
        s.detail = 1 << 31;
        s.value = specials[k + 2];
        s.heartbeat = u64::MAX - k as u64;
        samples.push((Stream::Status, cdr_payload(&s), log, publish));
    }
    let bytes = recording(&samples);
    for format in [ExportFormat::Csv, ExportFormat::Parquet] {
        let dir = temp_dir(&format!("special-{}", format.extension()));
        let exported = assert_round_trip(&bytes, &dir, format, ParquetLimits::default());
        assert_eq!(exported.files.len(), 2);
        assert!(exported.files.iter().all(|f| f.rows == 3 && f.skipped == 0));
        std::fs::remove_dir_all(&dir).unwrap();
    }
    // CSV floats are the shortest text that parses back: no 17-digit noise.
    let dir = temp_dir("special-text");
    export(&bytes, &dir, ExportFormat::Csv);
    let text = std::fs::read_to_string(dir.join("joint_target.csv")).unwrap();
    for want in [
        "0.30000000000000004",
        "NaN",
        "-inf",
        "1e21",
        "1e-7",
        "-0.0",
        "5e-324",
    ] {
        assert!(
            text.split([',', '\n']).any(|x| x == want),
            "{want} not in {text}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_directory_that_cannot_be_made_is_refused_on_one_line() {
    let base = temp_dir("not-a-dir");
    std::fs::create_dir_all(&base).unwrap();
    let file = base.join("taken");
    std::fs::write(&file, "a file, not a directory").unwrap();
    for target in [file.clone(), file.join("below")] {
        let e = Exporter::create(&target, ExportFormat::Parquet)
            .err()
            .expect("refused");
        assert!(!e.is_input());
        let msg = e.to_string();
        assert!(
            msg.starts_with(&format!("cannot create {}: ", target.display())),
            "{msg}"
        );
        assert_eq!(msg.lines().count(), 1, "{msg}");
    }
    // A missing directory, several levels deep, is made.
    let deep = base.join("a").join("b");
    let w = common::write(&Spec {
        ticks: 20,
        ..Spec::default()
    });
    let (exported, _) = export(&w.bytes, &deep, ExportFormat::Csv);
    assert_eq!(exported.files.len(), Stream::COUNT);
    std::fs::remove_dir_all(&base).unwrap();
}

#[test]
fn a_failed_pass_leaves_no_file_and_keeps_what_was_there() {
    let w = common::write(&Spec {
        ticks: 2000,
        ..Spec::default()
    });
    let chunks = common::chunks(&w.bytes);
    assert!(chunks.len() >= 3);
    let (start, len, _) = chunks[1];
    let mut corrupt = w.bytes.clone();
    corrupt[(start + len / 2) as usize] ^= 0x10;
    for format in [ExportFormat::Csv, ExportFormat::Parquet] {
        let dir = temp_dir(&format!("failed-{}", format.extension()));
        std::fs::create_dir_all(&dir).unwrap();
        let old = dir.join(format!("joint_target.{}", format.extension()));
        std::fs::write(&old, "an earlier export").unwrap();
        let mut reader = McapReader::new(&corrupt[..]);
        let mut exporter = Exporter::create(&dir, format).unwrap();
        let err = run(&mut reader, &mut [&mut exporter]).unwrap_err();
        assert!(matches!(err, AnalysisError::Corrupt { .. }), "{err}");
        exporter.discard();
        assert_eq!(
            listing(&dir),
            [format!("joint_target.{}", format.extension())]
        );
        assert_eq!(std::fs::read_to_string(&old).unwrap(), "an earlier export");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn a_write_that_fails_is_an_error_on_one_line_and_leaves_no_file() {
    // A device that refuses every write (no space left), where the cable states would go.
    let full = Path::new("/dev/full");
    if !full.exists() {
        return;
    }
    let w = common::write(&Spec::default());
    for format in [ExportFormat::Csv, ExportFormat::Parquet] {
        let ext = format.extension();
        let dir = temp_dir(&format!("full-{ext}"));
        std::fs::create_dir_all(&dir).unwrap();
        std::os::unix::fs::symlink(full, dir.join(format!(".cable_state.{ext}.partial"))).unwrap();
        let mut reader = McapReader::new(&w.bytes[..]);
        let mut exporter = Exporter::create(&dir, format).unwrap();
        // CSV fails while the rows stream out; Parquet, holding less than a row group, when the
        // file is completed.
        let err = match run(&mut reader, &mut [&mut exporter]) {
            Err(e) => {
                exporter.discard();
                e
            }
            Ok(_) => exporter.finish().unwrap_err(),
        };
        let msg = err.to_string();
        assert!(!err.is_input());
        assert!(
            msg.starts_with(&format!(
                "cannot write {}: ",
                dir.join(format!("cable_state.{ext}")).display()
            )),
            "{msg}"
        );
        assert_eq!(msg.lines().count(), 1, "{msg}");
        // Nothing is left: neither the other tables nor the temporary names.
        assert!(listing(&dir).is_empty(), "{:?}", listing(&dir));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
