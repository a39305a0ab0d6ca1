//! `cablearm analyze` and `cablearm recover`: a recording analysed offline (the human summary
//! and the run in the paper's terms, or one JSON object), and a damaged recording rewritten into
//! a valid MCAP file. Both read the file once, in bounded memory, through `analysis::Sink`s.

use std::ffi::OsString;
use std::fs::File;
use std::io::{BufReader, IsTerminal, Read, Write};
use std::path::{Path, PathBuf};

use analysis::{
    AnalysisError, Analyzer, ExportFormat, Exporter, McapReader, PlotSink, RecoverSink, Report,
    Sink,
};
use anyhow::{anyhow, Context, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::cli::input_error;

/// Files larger than this get a progress bar on stderr, when stderr is a terminal (bytes).
const PROGRESS_ABOVE: u64 = 100_000_000;
/// Bytes read from the file at a time.
const READ_BUFFER: usize = 256 << 10;

/// The `analyze` command line.
#[derive(Debug, clap::Args)]
pub struct AnalyzeArgs {
    /// The recording to analyse.
    #[arg(value_name = "FILE.mcap")]
    pub file: PathBuf,
    /// Print the analysis as one JSON object (documented in the analysis crate) instead of text.
    #[arg(long)]
    pub json: bool,
    /// Also draw the run into DIR (created if missing), each as PNG and SVG: joint_angles,
    /// cable_changes, tip_path, tracking_error, latency.
    #[arg(long, value_name = "DIR")]
    pub plots: Option<PathBuf>,
    // Further outputs of the same pass over the file go here (`--plots DIR`,
    // `--export csv|parquet DIR`): each is one more `analysis::Sink` handed to `analysis::run`
    // beside the analyzer in `run_analyze`.
    /// Also write every stream's samples as a table into DIR (created if missing), one file
    /// per stream: joint_target, cable_command, cable_state, joint_estimate, status, each
    /// `.csv` or `.parquet` (FORMAT: csv or parquet). Columns and units: the analysis crate's
    /// `export` module.
    #[arg(long, num_args = 2, value_names = ["FORMAT", "DIR"])]
    pub export: Option<Vec<OsString>>,
}

/// The `recover` command line.
#[derive(Debug, clap::Args)]
pub struct RecoverArgs {
    /// The damaged recording (e.g. one whose recorder was killed).
    #[arg(value_name = "IN.mcap")]
    pub input: PathBuf,
    /// Where to write the valid file (created, or replaced once it is complete).
    #[arg(value_name = "OUT.mcap")]
    pub output: PathBuf,
}

/// Counts the bytes read for the progress bar.
struct Progress<R> {
    inner: R,
    bar: Option<ProgressBar>,
}

impl<R: Read> Read for Progress<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        if let Some(bar) = &self.bar {
            bar.inc(n as u64);
        }
        Ok(n)
    }
}

type FileReader = McapReader<BufReader<Progress<File>>>;

/// Opens a recording for one pass, with a progress bar when it is large and stderr a terminal.
fn open(path: &Path) -> Result<(FileReader, Option<ProgressBar>)> {
    let file = File::open(path)
        .map_err(|e| input_error(format!("cannot read {}: {e}", path.display())))?;
    let len = file.metadata().map(|m| m.len()).unwrap_or(0);
    let bar = (len > PROGRESS_ABOVE && std::io::stderr().is_terminal()).then(|| {
        let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
        if let Ok(style) =
            ProgressStyle::with_template("{msg} [{wide_bar}] {bytes}/{total_bytes} {eta}")
        {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_message(
            path.file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
        );
        bar
    });
    let src = Progress {
        inner: file,
        bar: bar.clone(),
    };
    // The reader asks for a record prefix at a time: serve those from a large buffer.
    let src = BufReader::with_capacity(READ_BUFFER, src);
    Ok((McapReader::new(src), bar))
}

/// An error of the pass over `path`, with its causes: the input's fault exits with 2, naming
/// the file.
fn failed(path: &Path, e: AnalysisError) -> anyhow::Error {
    let line = analysis::one_line(&e);
    if e.is_input() {
        input_error(format!("{}: {line}", path.display()))
    } else {
        anyhow!("{line}")
    }
}

/// Writes `text` to stdout (a closed pipe is an error, not a panic).
fn print(text: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())?;
    out.flush()?;
    Ok(())
}

/// `cablearm analyze FILE.mcap [--json]`.
pub fn run_analyze(args: &AnalyzeArgs) -> Result<()> {
    let (mut reader, bar) = open(&args.file)?;
    let mut exporter = match exporter(args.export.as_deref()) {
        Ok(e) => e,
        Err(e) => {
            if let Some(bar) = bar {
                bar.finish_and_clear();
            }
            return Err(e);
        }
    };
    let mut analyzer = Analyzer::new();
    let mut plots = args.plots.as_ref().map(|_| PlotSink::new());
    let pass = {
        let mut sinks: Vec<&mut dyn Sink> = vec![&mut analyzer];
        if let Some(x) = exporter.as_mut() {
            sinks.push(x);
        }
        if let Some(p) = plots.as_mut() {
            sinks.push(p);
        }
        analysis::run(&mut reader, &mut sinks)
    };
    if let Some(bar) = bar {
        bar.finish_and_clear();
    }
    if pass.is_err() {
        if let Some(x) = exporter.take() {
            x.discard();
        }
    }
    pass.map_err(|e| failed(&args.file, e))?;
    let report = analyzer.finish(&reader);
    let exported = exporter
        .map(Exporter::finish)
        .transpose()
        .map_err(|e| anyhow!("{e}"))?;
    for w in &report.warnings {
        eprintln!("warning: {}: {w}", args.file.display());
    }
    // The files drawn: after the text report, or on stderr beside the one JSON object.
    let drawn = match (&args.plots, &plots) {
        (Some(dir), Some(sink)) => plot_listing(&write_plots(dir, sink, &report)?),
        _ => String::new(),
    };
    let printed = if args.json {
        eprint!("{drawn}");
        print(&(serde_json::to_string(&report)? + "\n"))
    } else {
        print(&(analysis::text::render(&report, &args.file.display().to_string()) + &drawn))
    };
    printed?;
    // The tables written: after the text report, or on stderr beside the one JSON object.
    if let Some(x) = &exported {
        let listing = x.listing();
        if args.json {
            eprint!("{listing}");
        } else {
            print(&listing)?;
        }
    }
    Ok(())
}

/// `cablearm recover IN.mcap OUT.mcap`: writes to a temporary file beside OUT and renames it
/// once complete (`analysis::output::write_replacing`), so OUT is never a half-written file.
pub fn run_recover(args: &RecoverArgs) -> Result<()> {
    let same = match (args.input.canonicalize(), args.output.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if same {
        return Err(input_error(format!(
            "{}: the output is the input file; name another one",
            args.output.display()
        )));
    }
    analysis::output::check_replaceable(&args.output)
        .map_err(|e| input_error(analysis::one_line(&e)))?;
    let (mut reader, mut bar) = open(&args.input)?;
    if args.output.file_name().is_none() {
        return Err(input_error(format!(
            "{}: not a file name",
            args.output.display()
        )));
    }
    let recovered = analysis::output::write_replacing(&args.output, "recovering", |out| {
        let mut sink = RecoverSink::new(out);
        let pass = analysis::run(&mut reader, &mut [&mut sink]);
        if let Some(bar) = bar.take() {
            bar.finish_and_clear();
        }
        sink.finish(pass?)
    })
    .map_err(|e| failed(&args.input, e))?;
    print(&recovered.listing(&args.input, &args.output))
}

/// The formats of `--export`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportArg {
    /// Comma-separated values, a header line first.
    Csv,
    /// Apache Parquet, zstd-compressed.
    Parquet,
}

impl From<ExportArg> for ExportFormat {
    fn from(a: ExportArg) -> Self {
        match a {
            ExportArg::Csv => ExportFormat::Csv,
            ExportArg::Parquet => ExportFormat::Parquet,
        }
    }
}

/// The exporter `--export FORMAT DIR` asks for (DIR created), if any. A FORMAT that is neither
/// `csv` nor `parquet` is a usage error.
fn exporter(export: Option<&[OsString]>) -> Result<Option<Exporter>> {
    let (format, dir) = match export {
        None => return Ok(None),
        Some([format, dir]) => (format, dir),
        Some(_) => return Err(input_error("--export takes a format and a directory")),
    };
    let format = format
        .to_str()
        .and_then(|f| <ExportArg as clap::ValueEnum>::from_str(f, true).ok())
        .ok_or_else(|| {
            input_error(format!(
                "--export: {} is not a format: csv or parquet",
                format.to_string_lossy()
            ))
        })?;
    let exporter = Exporter::create(dir, format.into()).map_err(|e| anyhow!("{e}"))?;
    Ok(Some(exporter))
}

/// Draws the run into `dir` (created if missing); the files written, in order.
fn write_plots(dir: &Path, sink: &PlotSink, report: &Report) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create --plots {}", dir.display()))?;
    Ok(plots::recording::write(dir, sink, report)?)
}

/// One line per figure written: its path.
fn plot_listing(files: &[PathBuf]) -> String {
    files
        .iter()
        .map(|f| format!("plot: {}\n", f.display()))
        .collect()
}
