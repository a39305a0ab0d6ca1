//! `cablearm analyze --export csv|parquet DIR` on the recording of a real lockstep run: the
//! tables read back (csv crate, parquet's Arrow reader) hold one row per message of each
//! stream, every value equal, floats bit for bit, to a decoding of the same MCAP messages
//! written here from their own schema texts; the files are listed after the report (on stderr
//! beside `--json`'s one object); a directory that cannot be made, a format that does not
//! exist and a corrupt input are refused on one line.

mod common;

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};

use analysis::export::arrow_array::{
    Array, Float64Array, Int32Array, RecordBatchReader, UInt32Array, UInt64Array,
};
use analysis::export::csv;
use analysis::export::parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use common::{cablearm, refused};

const TABLES: [(&str, &str); 6] = [
    ("/arm/joint_target", "joint_target"),
    ("/arm/cable_command", "cable_command"),
    ("/arm/cable_state", "cable_state"),
    ("/arm/joint_estimate", "joint_estimate"),
    ("/arm/status", "status"),
    ("/arm/recorder", "recorder"),
];

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cablearm-export-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Records the short mission into `dir/run.mcap`; its path and bytes.
fn record(dir: &Path, tag: &str) -> (PathBuf, Vec<u8>) {
    let path = common::record_short(dir, &format!("export-{tag}"));
    let bytes = std::fs::read(&path).unwrap();
    (path, bytes)
}

/// One value; floats by their bits, so equality is exact.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Cell {
    U64(u64),
    U32(u32),
    I32(i32),
    F64(u64),
}

#[derive(Debug, Default)]
struct Table {
    names: Vec<String>,
    rows: Vec<Vec<Cell>>,
}

/// The top-level fields of a ros2msg schema text: (type, name), the nested
/// `builtin_interfaces/Time` spelled out as its two fields.
fn schema_fields(text: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for line in text.lines().take_while(|l| !l.starts_with("====")) {
        let mut it = line.split_whitespace();
        let (Some(ty), Some(name)) = (it.next(), it.next()) else {
            continue;
        };
        if ty == "builtin_interfaces/Time" {
            out.push(("int32".into(), format!("{name}_sec")));
            out.push(("uint32".into(), format!("{name}_nanosec")));
        } else {
            out.push((ty.to_string(), name.to_string()));
        }
    }
    out
}

/// Little-endian CDR: every primitive aligned to its size from the start of the body.
struct Cdr<'a> {
    body: &'a [u8],
    at: usize,
}

impl Cdr<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        self.at = self.at.div_ceil(N) * N;
        let b = self.body[self.at..self.at + N].try_into().unwrap();
        self.at += N;
        b
    }

    fn cell(&mut self, ty: &str) -> Cell {
        match ty {
            "uint64" => Cell::U64(u64::from_le_bytes(self.take())),
            "uint32" => Cell::U32(u32::from_le_bytes(self.take())),
            "int32" => Cell::I32(i32::from_le_bytes(self.take())),
            "float64" => Cell::F64(u64::from_le_bytes(self.take())),
            other => panic!("type {other}"),
        }
    }
}

/// The export's name for element `i` of array `name` of length `n`: the paper's names for the
/// 20 joint angles and the 30 cables, x/y/z for a 3-vector.
fn element(name: &str, n: usize, i: usize) -> String {
    match n {
        20 => format!("{name}_Theta{}", i + 1),
        30 => format!("{name}_DeltaL{}", i + 1),
        3 => format!("{name}_{}", ["x", "y", "z"][i]),
        _ => panic!("an array of {n}"),
    }
}

/// The tables decoded here from the recording, by topic: log time and mission time (publish
/// time / 1e9), then every field of the schema in its order.
fn direct(bytes: &[u8]) -> BTreeMap<String, Table> {
    let mut tables: BTreeMap<String, Table> = BTreeMap::new();
    for m in mcap::MessageStream::new(bytes).unwrap() {
        let m = m.unwrap();
        let schema = m
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        let fields = schema_fields(std::str::from_utf8(&schema.data).unwrap());
        let mut names = vec!["log_time_ns".to_string(), "t_s".to_string()];
        let mut row = vec![
            Cell::U64(m.log_time),
            Cell::F64((m.publish_time as f64 / 1e9).to_bits()),
        ];
        assert_eq!(&m.data[..4], &[0, 1, 0, 0], "little-endian CDR");
        let mut cdr = Cdr {
            body: &m.data[4..],
            at: 0,
        };
        for (ty, name) in &fields {
            if let Some((elem, n)) = ty.strip_suffix(']').and_then(|t| t.split_once('[')) {
                let n: usize = n.parse().unwrap();
                for i in 0..n {
                    names.push(element(name, n, i));
                    row.push(cdr.cell(elem));
                }
            } else {
                names.push(name.clone());
                row.push(cdr.cell(ty));
            }
        }
        assert_eq!(cdr.at, cdr.body.len(), "{}", m.channel.topic);
        let t = tables.entry(m.channel.topic.clone()).or_default();
        if t.names.is_empty() {
            t.names = names;
        }
        t.rows.push(row);
    }
    tables
}

fn read_csv(path: &Path, like: &Table) -> Table {
    let mut r = csv::Reader::from_path(path).unwrap();
    let names = r.headers().unwrap().iter().map(String::from).collect();
    let mut rows = Vec::new();
    for rec in r.records() {
        let rec = rec.unwrap();
        assert_eq!(rec.len(), like.names.len(), "{}", path.display());
        let row = rec
            .iter()
            .zip(&like.rows[0])
            .map(|(text, ty)| match ty {
                Cell::U64(_) => Cell::U64(text.parse().unwrap()),
                Cell::U32(_) => Cell::U32(text.parse().unwrap()),
                Cell::I32(_) => Cell::I32(text.parse().unwrap()),
                Cell::F64(_) => Cell::F64(text.parse::<f64>().unwrap().to_bits()),
            })
            .collect();
        rows.push(row);
    }
    Table { names, rows }
}

fn read_parquet(path: &Path) -> Table {
    let reader = ParquetRecordBatchReaderBuilder::try_new(File::open(path).unwrap())
        .unwrap()
        .build()
        .unwrap();
    let names = reader
        .schema()
        .fields()
        .iter()
        .map(|f| f.name().clone())
        .collect();
    let mut rows: Vec<Vec<Cell>> = Vec::new();
    for batch in reader {
        let batch = batch.unwrap();
        let start = rows.len();
        rows.resize(start + batch.num_rows(), Vec::new());
        for col in batch.columns() {
            let any = col.as_any();
            for (i, row) in rows[start..].iter_mut().enumerate() {
                row.push(if let Some(a) = any.downcast_ref::<UInt64Array>() {
                    Cell::U64(a.value(i))
                } else if let Some(a) = any.downcast_ref::<UInt32Array>() {
                    Cell::U32(a.value(i))
                } else if let Some(a) = any.downcast_ref::<Int32Array>() {
                    Cell::I32(a.value(i))
                } else if let Some(a) = any.downcast_ref::<Float64Array>() {
                    Cell::F64(a.value(i).to_bits())
                } else {
                    panic!("{}: a column of type {:?}", path.display(), col.data_type());
                });
            }
        }
    }
    Table { names, rows }
}

fn assert_same(got: &Table, want: &Table, path: &Path) {
    assert_eq!(got.names, want.names, "{}", path.display());
    assert_eq!(got.rows.len(), want.rows.len(), "{}", path.display());
    for (i, (a, b)) in got.rows.iter().zip(&want.rows).enumerate() {
        assert_eq!(a, b, "{} row {i}", path.display());
    }
}

/// The `export: PATH N rows` lines of some output.
fn listed(text: &str) -> Vec<String> {
    text.lines()
        .filter(|l| l.starts_with("export: "))
        .map(String::from)
        .collect()
}

#[test]
fn a_real_run_exports_to_tables_equal_to_its_messages() {
    let dir = temp_dir("tables");
    let (path, bytes) = record(&dir, "tables");
    let want = direct(&bytes);
    assert_eq!(
        want.keys().collect::<Vec<_>>(),
        {
            let mut t: Vec<&str> = TABLES.iter().map(|t| t.0).collect();
            t.sort();
            t
        },
        "every stream is recorded"
    );
    assert_eq!(want["/arm/joint_target"].rows.len(), 2001);
    let file = path.to_str().unwrap();

    // Parquet beside --json: stdout stays one JSON object, the files are listed on stderr.
    let pq = dir.join("out").join("parquet");
    let out = cablearm(&[
        "analyze",
        "--json",
        file,
        "--export",
        "parquet",
        pq.to_str().unwrap(),
    ]);
    let report = common::json(&out);
    assert_eq!(report["complete"], true);
    let stderr = String::from_utf8_lossy(&out.stderr);
    // CSV after the text report, on stdout.
    let cs = dir.join("csv");
    let text_out = cablearm(&["analyze", file, "--export", "csv", cs.to_str().unwrap()]);
    assert!(text_out.status.success() && text_out.stderr.is_empty());
    let text = String::from_utf8_lossy(&text_out.stdout);
    let report_end = text.find("in the paper's terms").expect("the report");
    assert!(
        text.find("export: ").is_some_and(|at| at > report_end),
        "{text}"
    );

    for (format, out_dir, listing) in [("parquet", &pq, &*stderr), ("csv", &cs, &*text)] {
        let lines = listed(listing);
        let mut expected_lines = Vec::new();
        for (topic, name) in TABLES {
            let table = &want[topic];
            let path = out_dir.join(format!("{name}.{format}"));
            expected_lines.push(format!(
                "export: {} {} rows",
                path.display(),
                table.rows.len()
            ));
            let got = if format == "csv" {
                read_csv(&path, table)
            } else {
                read_parquet(&path)
            };
            assert_same(&got, table, &path);
        }
        assert_eq!(lines, expected_lines, "{listing}");
        // Nothing else in the directory (no temporary files left).
        assert_eq!(std::fs::read_dir(out_dir).unwrap().count(), TABLES.len());
    }
    assert_eq!(stderr.lines().count(), TABLES.len(), "{stderr}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_export_arguments_and_input_are_refused_on_one_line() {
    let dir = temp_dir("refused");
    let (path, bytes) = record(&dir, "refused");
    let file = path.to_str().unwrap();
    // A format that does not exist: a usage error, before anything is made.
    let never = dir.join("never");
    refused(
        &["analyze", file, "--export", "xml", never.to_str().unwrap()],
        &["--export", "xml", "csv or parquet"],
    );
    assert!(!never.exists());
    // A directory that cannot be made: a failure (exit 1), one line, no report.
    let taken = dir.join("taken");
    std::fs::write(&taken, "a file").unwrap();
    for target in [taken.clone(), taken.join("below")] {
        let out = cablearm(&["analyze", file, "--export", "csv", target.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{err}");
        assert!(out.stdout.is_empty());
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(
            err.starts_with(&format!("error: cannot create {}: ", target.display())),
            "{err}"
        );
    }
    // A corrupt recording: refused as without --export, and no table is left behind.
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let chunk = &summary.chunk_indexes[1];
    let mut b = bytes.clone();
    b[(chunk.chunk_start_offset + chunk.chunk_length / 2) as usize] ^= 0x04;
    let flipped = dir.join("flipped.mcap");
    std::fs::write(&flipped, &b).unwrap();
    let out_dir = dir.join("from-corrupt");
    for format in ["csv", "parquet"] {
        refused(
            &[
                "analyze",
                flipped.to_str().unwrap(),
                "--export",
                format,
                out_dir.to_str().unwrap(),
            ],
            &[flipped.to_str().unwrap(), "corrupt at byte"],
        );
        assert_eq!(std::fs::read_dir(&out_dir).unwrap().count(), 0);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
