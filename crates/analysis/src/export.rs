//! Export: every sample of every stream as a table, one file per stream, CSV or Parquet, for
//! DuckDB, Polars or pandas.
//!
//! [`Exporter`] is a [`Sink`], so an export shares the one pass over the file with the
//! analyzer. Its memory is bounded whatever the size of the recording: CSV rows are streamed
//! out through a buffered writer; Parquet rows are gathered in Arrow record batches of
//! [`BATCH_ROWS`] rows and written through parquet's `ArrowWriter`, which closes a row group
//! every [`ROW_GROUP_ROWS`] rows or [`ROW_GROUP_BYTES`] bytes, whichever comes first
//! ([`ParquetLimits`]).
//!
//! # Files
//!
//! In the export directory, one file per stream whose channel is in the recording, named after
//! the topic: `joint_target`, `cable_command`, `cable_state`, `joint_estimate`, `status`, with
//! the extension `.csv` or `.parquet`. One row per message, in file order; a stream recorded on
//! several channels (the same schema under other topics) has the rows of all of them. Messages
//! whose payload does not decode (a wrong size) are skipped and counted
//! ([`ExportedFile::skipped`]); channels of other schemas are skipped (the analyzer lists them).
//! Each file is written under a temporary name (`.joint_target.csv.partial`) and renamed when
//! the pass is complete ([`Exporter::finish`]); a file of the same name is then replaced.
//!
//! # Columns
//!
//! Values are those of the bus, in SI units, untouched: radians, metres, seconds, newtons.
//! Every table starts with
//!
//! | column | type | meaning |
//! | --- | --- | --- |
//! | `log_time_ns` | u64 | when the recorder received the message, wall clock (ns since the Unix epoch) |
//! | `t_s` | f64 | mission time: the message's publish time (the sample's `stamp_ns`, as the recorder writes it) / 1e9 (s) |
//! | `seq` | u64 | the sample's sequence number on its publisher, from 0 |
//! | `stamp_ns` | u64 | the sample's mission time since start (ns) |
//! | `publish_time_sec` | i32 | when it was sent, wall clock: whole seconds since the Unix epoch (s) |
//! | `publish_time_nanosec` | u32 | … and nanoseconds within that second (ns) |
//!
//! then the fields of the sample in the order its stream declares them (`bus::samples`, where
//! each field has its unit and meaning), arrays flattened with the paper's names (`q_Theta1` …
//! `q_Theta20` for α1, ψ1, …, α10, ψ10; `dl_DeltaL1` … `dl_DeltaL30`) and vectors with `_x`,
//! `_y`, `_z` (world frame). [`columns`] lists a table's columns with their types and units;
//! codes and bits are `u32` (`status.process`, `bus::fault` codes, `bus::cable_fault` bits, …),
//! sequence numbers `u64`, everything else `f64`.
//!
//! In Parquet the types are the Arrow types of the
//! table (unsigned integers with Parquet's unsigned logical types), no column is nullable,
//! each field carries its unit in the field metadata key `unit`, and the pages are
//! zstd-compressed (level 1), so every value is kept bit for bit. In CSV the first line is the
//! header, integers are decimal and floats are written in the shortest form that parses back
//! to the same `f64` (e.g. `0.0123`, `1e-7`, `-0.0`, `NaN`, `inf`, `-inf`; a NaN's sign and
//! payload are not kept).

use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::{ArrayRef, Float64Array, Int32Array, RecordBatch, UInt32Array, UInt64Array};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use bus::{PerStream, Stream, CABLES};
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::properties::WriterProperties;

use crate::analyze::Sink;
use crate::error::one_line;
use crate::read::{Event, MessageRef};
use crate::sample::Decoded;
use crate::AnalysisError;

/// The crates the files are written with, for reading them back with the same versions.
pub use {arrow_array, arrow_schema, csv, parquet};

/// Rows of one Arrow record batch handed to the Parquet writer.
pub const BATCH_ROWS: usize = 4096;
/// Most rows in one Parquet row group.
pub const ROW_GROUP_ROWS: usize = 65_536;
/// Most bytes in one Parquet row group, as parquet's writer estimates them while it encodes.
pub const ROW_GROUP_BYTES: usize = 4 << 20;

/// How a Parquet file is cut up, which bounds the memory an export holds per table: about
/// one batch of raw values plus one row group of encoded ones.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ParquetLimits {
    /// Rows gathered before they are handed to the writer as one record batch (at least 1).
    pub batch_rows: usize,
    /// Most rows in one row group (at least 1).
    pub row_group_rows: usize,
    /// Most bytes in one row group, as parquet's writer estimates them (at least 1).
    pub row_group_bytes: usize,
}

impl Default for ParquetLimits {
    /// [`BATCH_ROWS`], [`ROW_GROUP_ROWS`], [`ROW_GROUP_BYTES`].
    fn default() -> Self {
        ParquetLimits {
            batch_rows: BATCH_ROWS,
            row_group_rows: ROW_GROUP_ROWS,
            row_group_bytes: ROW_GROUP_BYTES,
        }
    }
}

/// The CSV writer's buffer (bytes).
const CSV_BUFFER: usize = 64 << 10;
/// The zstd level of the Parquet pages. The writer keeps a zstd context per column (230 over
/// the five tables): exporting the default mission (80001 ticks) peaked at 150 MB with level 3
/// and 8 MiB row groups, 58 MB with level 1 and 4 MiB, for files 3 % larger.
const ZSTD_LEVEL: i32 = 1;

/// The format of an export.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ExportFormat {
    /// Comma-separated values with a header line.
    Csv,
    /// Apache Parquet, zstd-compressed.
    Parquet,
}

impl ExportFormat {
    /// The file name extension, without the dot: `csv` or `parquet`.
    pub const fn extension(self) -> &'static str {
        match self {
            ExportFormat::Csv => "csv",
            ExportFormat::Parquet => "parquet",
        }
    }
}

/// The base name of a stream's file: its topic without `/arm/` (e.g. `joint_target`).
pub const fn table_name(stream: Stream) -> &'static str {
    stream.name()
}

/// A column's type: the Rust type on the bus, the Arrow type in Parquet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColumnType {
    /// `u64` (Arrow `UInt64`).
    U64,
    /// `i32` (Arrow `Int32`).
    I32,
    /// `u32` (Arrow `UInt32`).
    U32,
    /// `f64` (Arrow `Float64`).
    F64,
}

/// One column of a stream's table.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Column {
    /// Its name, e.g. `q_Theta1`.
    pub name: String,
    /// Its type.
    pub ty: ColumnType,
    /// Its unit (`ns`, `s`, `rad`, `rad/s`, `m`, `m/s`, `N`), empty for counts, codes and
    /// values whose unit depends on the row (`status.value`).
    pub unit: &'static str,
}

/// One value of a row.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Value {
    U64(u64),
    I32(i32),
    U32(u32),
    F64(f64),
}

impl Value {
    fn ty(self) -> ColumnType {
        match self {
            Value::U64(_) => ColumnType::U64,
            Value::I32(_) => ColumnType::I32,
            Value::U32(_) => ColumnType::U32,
            Value::F64(_) => ColumnType::F64,
        }
    }
}

/// How a column is named, without building the name for every row.
#[derive(Debug, Clone, Copy)]
enum Name {
    /// As it stands.
    Plain(&'static str),
    /// Element `i` of a sample field: its own name, or `{field}_{element}` for arrays.
    Element(&'static bus::Field, usize),
    /// The seconds of a time field: `{field}_sec`.
    Sec(&'static str),
    /// The nanoseconds of a time field: `{field}_nanosec`.
    Nanosec(&'static str),
}

impl Name {
    fn render(self) -> String {
        match self {
            Name::Plain(n) => n.to_string(),
            Name::Element(f, i) => f.element_name(i),
            Name::Sec(n) => format!("{n}_sec"),
            Name::Nanosec(n) => format!("{n}_nanosec"),
        }
    }
}

/// What a row's fields are handed to, in column order.
trait Fields {
    fn put(&mut self, name: Name, unit: &'static str, value: Value);
}

/// Hands every column of one row to `f`: `m` is the message's (log time, publish time) in ns.
/// After the two columns of the message come the sample's fields as its stream declares them,
/// every element of an array its own column and a time two (whole seconds, nanoseconds).
fn fields(m: (u64, u64), d: &Decoded, f: &mut impl Fields) {
    let (log_time, publish_time) = m;
    f.put(Name::Plain("log_time_ns"), "ns", Value::U64(log_time));
    f.put(
        Name::Plain("t_s"),
        "s",
        Value::F64(publish_time as f64 / 1e9),
    );
    let bytes = d.bytes();
    for field in d.stream().fields() {
        for i in 0..field.len() {
            match field.get(bytes, i) {
                Some(bus::Value::U64(v)) => {
                    f.put(Name::Element(field, i), field.unit, Value::U64(v))
                }
                Some(bus::Value::U32(v)) => {
                    f.put(Name::Element(field, i), field.unit, Value::U32(v))
                }
                Some(bus::Value::I32(v)) => {
                    f.put(Name::Element(field, i), field.unit, Value::I32(v))
                }
                Some(bus::Value::F64(v)) => {
                    f.put(Name::Element(field, i), field.unit, Value::F64(v))
                }
                Some(bus::Value::Time(t)) => {
                    f.put(Name::Sec(field.name), "s", Value::I32(t.sec));
                    f.put(Name::Nanosec(field.name), "ns", Value::U32(t.nanosec));
                }
                // A decoded sample has every byte its fields name.
                None => {}
            }
        }
    }
}

/// The columns of a stream's table, in order (see the module docs).
pub fn columns(stream: Stream) -> Vec<Column> {
    struct Names(Vec<Column>);
    impl Fields for Names {
        fn put(&mut self, name: Name, unit: &'static str, value: Value) {
            self.0.push(Column {
                name: name.render(),
                ty: value.ty(),
                unit,
            });
        }
    }
    let mut names = Names(Vec::new());
    fields((0, 0), &Decoded::zeroed(stream), &mut names);
    names.0
}

/// The most columns of any table (`cable_state`: 6 + 1 + 3·30 + 6).
const MAX_COLUMNS: usize = 6 + 1 + 3 * CABLES + 6;

/// One row's values, on the stack.
struct Row {
    values: [Value; MAX_COLUMNS],
    len: usize,
}

impl Row {
    fn of(m: &MessageRef<'_>, d: &Decoded) -> Row {
        let mut row = Row {
            values: [Value::U64(0); MAX_COLUMNS],
            len: 0,
        };
        fields((m.log_time, m.publish_time), d, &mut row);
        row
    }

    fn values(&self) -> &[Value] {
        &self.values[..self.len]
    }
}

impl Fields for Row {
    fn put(&mut self, _: Name, _: &'static str, value: Value) {
        // Never full: MAX_COLUMNS is the widest table (a unit test checks it).
        if let Some(slot) = self.values.get_mut(self.len) {
            *slot = value;
            self.len += 1;
        }
    }
}

/// One file written, and what went into it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ExportedFile {
    /// The stream whose samples it holds.
    pub stream: Stream,
    /// Where it is (the export directory joined with e.g. `joint_target.parquet`).
    pub path: PathBuf,
    /// Rows written: one per message of the stream that decoded.
    pub rows: u64,
    /// Messages of the stream skipped because their payload did not decode.
    pub skipped: u64,
}

/// What an export wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Exported {
    /// The format of every file.
    pub format: ExportFormat,
    /// The files, in the streams' pipeline order ([`Stream::ALL`]).
    pub files: Vec<ExportedFile>,
}

/// Where a table's rows go.
enum Out {
    Csv(Box<csv::Writer<File>>),
    Parquet(Box<ParquetTable>),
}

/// A Parquet file being written: the columns of the batch being gathered.
struct ParquetTable {
    writer: ArrowWriter<File>,
    schema: SchemaRef,
    batch: Vec<Buffer>,
    batch_rows: usize,
    limit: usize,
}

/// One column of the batch being gathered.
enum Buffer {
    U64(Vec<u64>),
    I32(Vec<i32>),
    U32(Vec<u32>),
    F64(Vec<f64>),
}

impl Buffer {
    fn new(ty: ColumnType, rows: usize) -> Buffer {
        match ty {
            ColumnType::U64 => Buffer::U64(Vec::with_capacity(rows)),
            ColumnType::I32 => Buffer::I32(Vec::with_capacity(rows)),
            ColumnType::U32 => Buffer::U32(Vec::with_capacity(rows)),
            ColumnType::F64 => Buffer::F64(Vec::with_capacity(rows)),
        }
    }

    /// Takes a value of the column's type; `false` for another type.
    fn push(&mut self, value: Value) -> bool {
        match (self, value) {
            (Buffer::U64(c), Value::U64(v)) => c.push(v),
            (Buffer::I32(c), Value::I32(v)) => c.push(v),
            (Buffer::U32(c), Value::U32(v)) => c.push(v),
            (Buffer::F64(c), Value::F64(v)) => c.push(v),
            _ => return false,
        }
        true
    }

    /// The gathered values as an Arrow array; the buffer is left empty, its capacity kept
    /// for the next batch.
    fn take(&mut self) -> ArrayRef {
        match self {
            Buffer::U64(c) => Arc::new(UInt64Array::from_iter_values(c.drain(..))),
            Buffer::I32(c) => Arc::new(Int32Array::from_iter_values(c.drain(..))),
            Buffer::U32(c) => Arc::new(UInt32Array::from_iter_values(c.drain(..))),
            Buffer::F64(c) => Arc::new(Float64Array::from_iter_values(c.drain(..))),
        }
    }
}

impl ParquetTable {
    fn create(
        file: File,
        cols: &[Column],
        limits: ParquetLimits,
    ) -> Result<ParquetTable, parquet::errors::ParquetError> {
        let batch_rows = limits.batch_rows.max(1);
        let fields: Vec<Field> = cols
            .iter()
            .map(|c| {
                let ty = match c.ty {
                    ColumnType::U64 => DataType::UInt64,
                    ColumnType::I32 => DataType::Int32,
                    ColumnType::U32 => DataType::UInt32,
                    ColumnType::F64 => DataType::Float64,
                };
                let field = Field::new(c.name.clone(), ty, false);
                if c.unit.is_empty() {
                    field
                } else {
                    field.with_metadata([("unit", c.unit)])
                }
            })
            .collect();
        let schema = Arc::new(Schema::new(fields));
        let props = WriterProperties::builder()
            .set_compression(Compression::ZSTD(ZstdLevel::try_new(ZSTD_LEVEL)?))
            // Floats that rarely repeat gain nothing from dictionaries, which would cost up
            // to a page of memory per column before falling back to plain encoding.
            .set_dictionary_enabled(false)
            .set_max_row_group_row_count(Some(limits.row_group_rows.max(1)))
            .set_max_row_group_bytes(Some(limits.row_group_bytes.max(1)))
            .set_created_by(format!("cablearm analysis {}", env!("CARGO_PKG_VERSION")))
            .build();
        let writer = ArrowWriter::try_new(file, schema.clone(), Some(props))?;
        Ok(ParquetTable {
            writer,
            schema,
            batch: cols.iter().map(|c| Buffer::new(c.ty, batch_rows)).collect(),
            batch_rows: 0,
            limit: batch_rows,
        })
    }

    /// Writes the gathered rows as one record batch.
    fn write_batch(&mut self) -> Result<(), parquet::errors::ParquetError> {
        if self.batch_rows == 0 {
            return Ok(());
        }
        let arrays = self.batch.iter_mut().map(Buffer::take).collect();
        self.batch_rows = 0;
        let batch = RecordBatch::try_new(self.schema.clone(), arrays)?;
        self.writer.write(&batch)
    }
}

/// A write to the file at `path` failed.
fn write_failed(path: &Path, e: &(dyn std::error::Error + 'static)) -> AnalysisError {
    AnalysisError::Output(format!("cannot write {}: {}", path.display(), one_line(e)))
}

/// One stream's file being written.
struct Table {
    stream: Stream,
    path: PathBuf,
    partial: PathBuf,
    out: Out,
    columns: usize,
    rows: u64,
    skipped: u64,
}

impl Table {
    fn create(
        dir: &Path,
        stream: Stream,
        format: ExportFormat,
        limits: ParquetLimits,
    ) -> Result<Table, AnalysisError> {
        let name = format!("{}.{}", table_name(stream), format.extension());
        let path = dir.join(&name);
        let partial = dir.join(format!(".{name}.partial"));
        crate::output::check_replaceable(&path)?;
        let failed = |e: &(dyn std::error::Error + 'static)| write_failed(&path, e);
        let file = File::create(&partial).map_err(|e| failed(&e))?;
        let cols = columns(stream);
        let out = match format {
            ExportFormat::Csv => {
                let mut w = csv::WriterBuilder::new()
                    .buffer_capacity(CSV_BUFFER)
                    .from_writer(file);
                w.write_record(cols.iter().map(|c| c.name.as_bytes()))
                    .map_err(|e| failed(&e))?;
                Out::Csv(Box::new(w))
            }
            ExportFormat::Parquet => Out::Parquet(Box::new(
                ParquetTable::create(file, &cols, limits).map_err(|e| failed(&e))?,
            )),
        };
        Ok(Table {
            stream,
            path,
            partial,
            out,
            columns: cols.len(),
            rows: 0,
            skipped: 0,
        })
    }

    fn row(&mut self, row: &Row) -> Result<(), AnalysisError> {
        let values = row.values();
        if values.len() != self.columns {
            return Err(AnalysisError::Output(format!(
                "{}: a row of {} values for {} columns",
                self.path.display(),
                values.len(),
                self.columns
            )));
        }
        match &mut self.out {
            Out::Csv(w) => {
                let mut ints = itoa::Buffer::new();
                let mut floats = ryu::Buffer::new();
                for &v in values {
                    let text = match v {
                        Value::U64(x) => ints.format(x),
                        Value::I32(x) => ints.format(x),
                        Value::U32(x) => ints.format(x),
                        Value::F64(x) => floats.format(x),
                    };
                    if let Err(e) = w.write_field(text) {
                        return Err(write_failed(&self.path, &e));
                    }
                }
                if let Err(e) = w.write_record(None::<&[u8]>) {
                    return Err(write_failed(&self.path, &e));
                }
            }
            Out::Parquet(t) => {
                for (col, &v) in t.batch.iter_mut().zip(values) {
                    if !col.push(v) {
                        return Err(AnalysisError::Output(format!(
                            "{}: a value of another type than its column's",
                            self.path.display()
                        )));
                    }
                }
                t.batch_rows += 1;
                if t.batch_rows >= t.limit {
                    if let Err(e) = t.write_batch() {
                        return Err(write_failed(&self.path, &e));
                    }
                }
            }
        }
        self.rows += 1;
        Ok(())
    }

    /// Writes what is left (for Parquet the footer) and syncs the file, still under its
    /// temporary name; what went into it, its final path in [`ExportedFile::path`].
    fn complete(self) -> Result<ExportedFile, AnalysisError> {
        let failed = |e: &(dyn std::error::Error + 'static)| write_failed(&self.path, e);
        let file = match self.out {
            Out::Csv(w) => w.into_inner().map_err(|e| failed(e.error()))?,
            Out::Parquet(mut t) => {
                t.write_batch().map_err(|e| failed(&e))?;
                t.writer.into_inner().map_err(|e| failed(&e))?
            }
        };
        file.sync_all().map_err(|e| failed(&e))?;
        Ok(ExportedFile {
            stream: self.stream,
            path: self.path,
            rows: self.rows,
            skipped: self.skipped,
        })
    }

    fn discard(self) {
        let partial = self.partial;
        drop(self.out);
        let _ = std::fs::remove_file(partial);
    }
}

/// A [`Sink`] that writes the samples of every stream to a file of its own (see the module
/// docs): [`Exporter::create`], the pass, then [`Exporter::finish`] (or [`Exporter::discard`]
/// when the pass failed).
pub struct Exporter {
    dir: PathBuf,
    format: ExportFormat,
    limits: ParquetLimits,
    /// Slot per stream, in [`Stream::ALL`]'s order; a file is created when the stream's first
    /// channel is read.
    tables: PerStream<Option<Table>>,
}

impl Exporter {
    /// An exporter writing `format` files into `dir`, which is created if it is missing.
    pub fn create(dir: impl Into<PathBuf>, format: ExportFormat) -> Result<Self, AnalysisError> {
        Self::create_with(dir, format, ParquetLimits::default())
    }

    /// [`Exporter::create`] with Parquet files cut up as `limits` say (CSV ignores them).
    pub fn create_with(
        dir: impl Into<PathBuf>,
        format: ExportFormat,
        limits: ParquetLimits,
    ) -> Result<Self, AnalysisError> {
        let dir = dir.into();
        std::fs::create_dir_all(&dir).map_err(|e| {
            AnalysisError::Output(format!("cannot create {}: {}", dir.display(), one_line(&e)))
        })?;
        Ok(Exporter {
            dir,
            format,
            limits,
            tables: PerStream::from_fn(|_| None),
        })
    }

    /// The directory the files go to.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Completes every file, then renames each from its temporary name into place; what was
    /// written. If any file cannot be completed, none is renamed and every temporary file is
    /// removed.
    pub fn finish(self) -> Result<Exported, AnalysisError> {
        let mut done = Vec::new();
        let mut failure = None;
        for table in self.tables.into_iter().flatten() {
            let partial = table.partial.clone();
            if failure.is_some() {
                table.discard();
                continue;
            }
            match table.complete() {
                Ok(f) => done.push((partial, f)),
                Err(e) => {
                    let _ = std::fs::remove_file(&partial);
                    failure = Some(e);
                }
            }
        }
        if let Some(e) = failure {
            for (partial, _) in done {
                let _ = std::fs::remove_file(partial);
            }
            return Err(e);
        }
        let mut files = Vec::new();
        let mut done = done.into_iter();
        while let Some((partial, f)) = done.next() {
            if let Err(e) = std::fs::rename(&partial, &f.path) {
                for (rest, _) in std::iter::once((partial, f.clone())).chain(done) {
                    let _ = std::fs::remove_file(rest);
                }
                return Err(write_failed(&f.path, &e));
            }
            files.push(f);
        }
        Ok(Exported {
            format: self.format,
            files,
        })
    }

    /// Removes the files of a pass that failed (nothing of a previous export is touched).
    pub fn discard(self) {
        for t in self.tables.into_iter().flatten() {
            t.discard();
        }
    }
}

impl Sink for Exporter {
    fn event(&mut self, event: &Event<'_>) -> Result<(), AnalysisError> {
        match event {
            Event::Channel(c) => {
                if let Some(stream) = c.stream {
                    let table = &mut self.tables[stream];
                    if table.is_none() {
                        *table = Some(Table::create(&self.dir, stream, self.format, self.limits)?);
                    }
                }
            }
            Event::Message(m) => {
                let Some(stream) = m.channel.stream else {
                    return Ok(());
                };
                let Some(table) = self.tables[stream].as_mut() else {
                    return Ok(());
                };
                match Decoded::decode(stream, m.data) {
                    Ok(d) => table.row(&Row::of(m, &d))?,
                    Err(_) => table.skipped += 1,
                }
            }
            _ => {}
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::ANGLES;

    #[test]
    fn columns_follow_the_samples_and_fit_a_row() {
        let widest = Stream::ALL
            .into_iter()
            .map(|s| columns(s).len())
            .max()
            .unwrap();
        assert_eq!(widest, MAX_COLUMNS);
        let jt: Vec<String> = columns(Stream::JointTarget)
            .into_iter()
            .map(|c| c.name)
            .collect();
        assert_eq!(jt.len(), 6 + 2 * ANGLES + 3 + 2);
        assert_eq!(
            jt[..7],
            [
                "log_time_ns",
                "t_s",
                "seq",
                "stamp_ns",
                "publish_time_sec",
                "publish_time_nanosec",
                "q_Theta1"
            ]
        );
        assert_eq!(jt[6 + ANGLES], "qd_Theta1");
        assert_eq!(jt[jt.len() - 3..], ["tip_target_z", "segment", "flags"]);
        let cc = columns(Stream::CableCommand);
        assert_eq!(cc.len(), 6 + 1 + 3 * CABLES + 2);
        assert_eq!(
            (cc[7 + 2 * CABLES].name.as_str(), cc[7 + 2 * CABLES].unit),
            ("offset_DeltaL1", "m")
        );
        assert_eq!(
            (cc[7 + CABLES].name.as_str(), cc[7 + CABLES].unit),
            ("rate_DeltaL1", "m/s")
        );
        let tail: Vec<(&str, ColumnType)> = cc[cc.len() - 2..]
            .iter()
            .map(|c| (c.name.as_str(), c.ty))
            .collect();
        assert_eq!(
            tail,
            [("mode", ColumnType::U32), ("fault", ColumnType::U32)]
        );
        let cs = columns(Stream::CableState);
        assert_eq!(cs[6].name, "command_seq");
        assert_eq!(cs[7].name, "dl_DeltaL1");
        assert_eq!(cs[7 + CABLES].name, "rate_DeltaL1");
        assert_eq!(cs[7 + 3 * CABLES - 1].name, "tension_DeltaL30");
        assert_eq!(cs[7 + 3 * CABLES - 1].unit, "N");
        let tail: Vec<(&str, ColumnType, &str)> = cs[7 + 3 * CABLES..]
            .iter()
            .map(|c| (c.name.as_str(), c.ty, c.unit))
            .collect();
        assert_eq!(
            tail,
            [
                ("faults", ColumnType::U32, ""),
                ("fault_cables", ColumnType::U32, ""),
                ("mode", ColumnType::U32, ""),
                ("silent_steps", ColumnType::U32, ""),
                ("injected", ColumnType::U32, ""),
                ("injected_cables", ColumnType::U32, "")
            ]
        );
        let je = columns(Stream::JointEstimate);
        let last = je.last().unwrap();
        assert_eq!(
            (last.name.as_str(), last.ty, last.unit),
            ("cable_error", ColumnType::F64, "m")
        );
        let st: Vec<String> = columns(Stream::Status)
            .into_iter()
            .map(|c| c.name)
            .collect();
        assert_eq!(
            st[6..],
            ["process", "state", "fault", "detail", "value", "heartbeat"]
        );
        // Every name is unique within its table.
        for s in Stream::ALL {
            let mut names: Vec<String> = columns(s).into_iter().map(|c| c.name).collect();
            let n = names.len();
            names.sort();
            names.dedup();
            assert_eq!(names.len(), n, "{s}");
        }
    }
}
