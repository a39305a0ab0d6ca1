//! `cablearm analyze FILE.mcap --plots DIR`: the run drawn as figures a person reads at a
//! glance, each written as PNG and SVG, from the same single pass over the file as the analysis.
//!
//! [`PlotSink`] is an `analysis::Sink`. It keeps, in memory bounded whatever the size of the
//! file, decimated time series of mission time (the message's publish time, the sample's
//! `stamp_ns`):
//!
//! - [`TimeSeries`]: at most [`SERIES_BUCKETS`] buckets of equal width starting at t = 0, each
//!   holding the least and the greatest value of every channel with their instants; when a
//!   sample falls beyond the last bucket, neighbours merge in pairs and the width doubles. A
//!   line through each bucket's extremes in time order has at most 2 × [`SERIES_BUCKETS`]
//!   points and keeps every peak exactly.
//! - [`PathTrace`]: the earliest point of each of at most [`PATH_BUCKETS`] buckets, and the last
//!   point, for a path in space.
//! - per stream a latency histogram: receive log time minus the sample's wall-clock publish
//!   time (µs) in log-spaced bins ([`LatencyBins`]), with `analysis`' percentile histogram for
//!   p50, p99 and max.
//!
//! [`PlotSink::write`] then draws into a folder, each as `.png` and `.svg`:
//!
//! - `joint_angles`: the 20 joint angles of `/arm/joint_target` (°) over mission time, one panel
//!   per universal joint (its α and ψ: Theta(2k−1), Theta(2k)), the joint limit dashed (the
//!   paper's Figs. 6–8);
//! - `cable_changes`: the 30 cable changes of `/arm/cable_command` (mm), one panel per joint (its
//!   three cables), the stroke dashed (Figs. 9–11);
//! - `tip_path`: the planned tip (`/arm/joint_target` `tip_target`) against the tip reconstructed
//!   from the measured cables (`/arm/joint_estimate` `tip`), in the x–y, x–z and y–z planes with
//!   the tank, and the part inside the tank seen along its axis (the circle of P), mm, one mm as
//!   many pixels on both axes (Fig. 5 against Fig. 12);
//! - `tracking_error`: the reconstructed tip's distance to its target (mm), and the body's
//!   clearance (mm) against the scenario's least clearance, in full and near that limit, over
//!   mission time;
//! - `latency`: per stream, how many samples took how long to arrive (µs, log scales), with p50,
//!   p99 and max.
//!
//! On the PNG a line wider than a pixel is drawn with a square pen of one-pixel lines
//! (`draw_polyline`), as plotters' raster fill of a whole wide polyline leaves holes where a
//! min–max line doubles back.
//!
//! The tank and the limits come from the scenario in the recording's `run` metadata record
//! (key `scenario`), else from the default scenario, which the figure then says. Non-finite
//! values and messages that do not decode are skipped and counted, and a figure says so; a
//! stream with no samples gives an empty panel that says so. PNG text uses the Noto Sans
//! embedded in the binary (`crate::plot::register_font`), so no system font is needed.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use analysis::histogram::Histogram;
use analysis::{cable_name, joint_name, AnalysisError, Decoded, Event, MessageRef, Sink};
use anyhow::{anyhow, Context, Result};
use bus::{Stream, ANGLES, CABLES};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use scenario::Scenario;

use crate::plot::{
    draw_tank_inside, draw_tank_outline, mm_chart, padded, project, share_widths, thin, Drawn, Pt,
    TankOutline, View, FONT, VIEWS,
};

/// Buckets of a [`TimeSeries`]: a line has at most twice as many points.
pub const SERIES_BUCKETS: usize = 1024;
/// Buckets of a [`PathTrace`]: a path has at most one more point.
pub const PATH_BUCKETS: usize = 4096;
/// Width of a bucket before the first merge (ns); it doubles at each merge.
const FIRST_WIDTH_NS: u64 = 1_000;
/// Values beyond ± this (in the plot's unit) are skipped like NaN: no axis can hold them.
pub const MAX_MAGNITUDE: f64 = 1e12;

/// Whether `v` can be drawn: finite and within ±[`MAX_MAGNITUDE`].
fn drawable(v: f64) -> bool {
    v.is_finite() && v.abs() <= MAX_MAGNITUDE
}

// ---------------------------------------------------------------------------------------------
// Decimation

/// Cells of equal-width buckets of mission time from t = 0, `stride` cells a bucket, at most
/// `count` buckets: a sample beyond the last bucket merges neighbours in pairs (doubling the
/// width) until it fits, so the memory is `count × stride` cells whatever the duration.
#[derive(Debug, Clone)]
struct Buckets<T> {
    width_ns: u64,
    count: usize,
    stride: usize,
    cells: Vec<T>,
    /// Merges an earlier cell with the next later one.
    merge: fn(T, T) -> T,
}

impl<T: Copy + Default> Buckets<T> {
    /// `count` is rounded up to an even number of at least 2.
    fn new(count: usize, stride: usize, merge: fn(T, T) -> T) -> Self {
        let count = count.max(2).next_multiple_of(2);
        Buckets {
            width_ns: FIRST_WIDTH_NS,
            count,
            stride,
            cells: vec![T::default(); count * stride],
            merge,
        }
    }

    /// The cells of the bucket holding `t_ns`, merging buckets first if it lies beyond them.
    fn at(&mut self, t_ns: u64) -> &mut [T] {
        while t_ns / self.width_ns >= self.count as u64 {
            self.coarsen();
        }
        let i = (t_ns / self.width_ns) as usize * self.stride;
        &mut self.cells[i..i + self.stride]
    }

    /// Merges buckets 2k and 2k+1 into k; the width doubles.
    fn coarsen(&mut self) {
        let (n, s) = (self.count, self.stride);
        for k in 0..n / 2 {
            for c in 0..s {
                let a = self.cells[2 * k * s + c];
                let b = self.cells[(2 * k + 1) * s + c];
                self.cells[k * s + c] = (self.merge)(a, b);
            }
        }
        for cell in &mut self.cells[n / 2 * s..] {
            *cell = T::default();
        }
        // Saturated, every instant falls in bucket 0: the loop in `at` ends.
        self.width_ns = self.width_ns.saturating_mul(2);
    }

    /// The buckets in time order, each its `stride` cells.
    fn buckets(&self) -> std::slice::Chunks<'_, T> {
        self.cells.chunks(self.stride)
    }
}

/// The least and the greatest value seen in a bucket, with their instants (ns).
#[derive(Debug, Clone, Copy, Default)]
struct MinMax {
    n: u64,
    min: f64,
    t_min: u64,
    max: f64,
    t_max: u64,
}

impl MinMax {
    fn add(&mut self, t: u64, v: f64) {
        if self.n == 0 {
            *self = MinMax {
                n: 1,
                min: v,
                t_min: t,
                max: v,
                t_max: t,
            };
            return;
        }
        self.n += 1;
        // The earlier one stays on a tie (samples come in file order).
        if v < self.min || (v == self.min && t < self.t_min) {
            (self.min, self.t_min) = (v, t);
        }
        if v > self.max || (v == self.max && t < self.t_max) {
            (self.max, self.t_max) = (v, t);
        }
    }

    fn merge(a: MinMax, b: MinMax) -> MinMax {
        if a.n == 0 {
            return b;
        }
        if b.n == 0 {
            return a;
        }
        let (min, t_min) = if b.min < a.min {
            (b.min, b.t_min)
        } else {
            (a.min, a.t_min)
        };
        let (max, t_max) = if b.max > a.max {
            (b.max, b.t_max)
        } else {
            (a.max, a.t_max)
        };
        MinMax {
            n: a.n.saturating_add(b.n),
            min,
            t_min,
            max,
            t_max,
        }
    }
}

/// An extreme of a [`TimeSeries`]: the value, its channel (0-based) and when (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extreme {
    /// The value (the series' unit).
    pub value: f64,
    /// Its channel, 0-based.
    pub channel: usize,
    /// When (s of mission time).
    pub t_s: f64,
}

/// Several channels sampled together over mission time, decimated to at most
/// [`SERIES_BUCKETS`] buckets that keep each channel's least and greatest value (module docs).
#[derive(Debug, Clone)]
pub struct TimeSeries {
    buckets: Buckets<MinMax>,
    samples: u64,
    skipped: u64,
}

impl TimeSeries {
    /// An empty series of `channels` channels in at most `buckets` buckets.
    pub fn new(channels: usize, buckets: usize) -> Self {
        TimeSeries {
            buckets: Buckets::new(buckets, channels.max(1), MinMax::merge),
            samples: 0,
            skipped: 0,
        }
    }

    /// Takes one sample at `t_ns` (ns of mission time): one value per channel, extra values
    /// ignored; a value that is not [`drawable`] is skipped and counted.
    pub fn push(&mut self, t_ns: u64, values: &[f64]) {
        self.samples += 1;
        let cells = self.buckets.at(t_ns);
        for (cell, &v) in cells.iter_mut().zip(values) {
            if drawable(v) {
                cell.add(t_ns, v);
            } else {
                self.skipped += 1;
            }
        }
    }

    /// Samples taken.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Values skipped for being NaN, infinite or beyond ±[`MAX_MAGNITUDE`].
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// Width of a bucket now (s).
    pub fn bucket_s(&self) -> f64 {
        self.buckets.width_ns as f64 / 1e9
    }

    /// The line of `channel`: per bucket its least and greatest value at their instants, in
    /// time order, as (s of mission time, value); at most 2 × the bucket count points.
    pub fn points(&self, channel: usize) -> Vec<(f64, f64)> {
        let mut out = Vec::new();
        if channel >= self.buckets.stride {
            return out;
        }
        for cells in self.buckets.buckets() {
            let c = cells[channel];
            if c.n == 0 {
                continue;
            }
            let lo = (c.t_min as f64 / 1e9, c.min);
            let hi = (c.t_max as f64 / 1e9, c.max);
            if c.t_min == c.t_max {
                out.push(lo);
                if c.max != c.min {
                    out.push(hi);
                }
            } else if c.t_min < c.t_max {
                out.extend([lo, hi]);
            } else {
                out.extend([hi, lo]);
            }
        }
        out
    }

    /// The least and the greatest value over every channel (the first in time, the lowest
    /// channel on a tie); `None` without a finite value.
    pub fn extremes(&self) -> Option<(Extreme, Extreme)> {
        let mut lo: Option<(f64, u64, usize)> = None;
        let mut hi: Option<(f64, u64, usize)> = None;
        for cells in self.buckets.buckets() {
            for (ch, c) in cells.iter().enumerate() {
                if c.n == 0 {
                    continue;
                }
                if lo.is_none_or(|(v, t, _)| c.min < v || (c.min == v && c.t_min < t)) {
                    lo = Some((c.min, c.t_min, ch));
                }
                if hi.is_none_or(|(v, t, _)| c.max > v || (c.max == v && c.t_max < t)) {
                    hi = Some((c.max, c.t_max, ch));
                }
            }
        }
        let ex = |(value, t, channel): (f64, u64, usize)| Extreme {
            value,
            channel,
            t_s: t as f64 / 1e9,
        };
        Some((ex(lo?), ex(hi?)))
    }
}

/// A point in space over mission time, decimated to the earliest point of each of at most
/// [`PATH_BUCKETS`] buckets, and the last point (module docs).
#[derive(Debug, Clone)]
pub struct PathTrace {
    buckets: Buckets<Option<(u64, [f64; 3])>>,
    last: Option<(u64, [f64; 3])>,
    skipped: u64,
}

impl PathTrace {
    /// An empty path in at most `buckets` buckets.
    pub fn new(buckets: usize) -> Self {
        PathTrace {
            buckets: Buckets::new(buckets, 1, |a, b| a.or(b)),
            last: None,
            skipped: 0,
        }
    }

    /// Takes the point `p` at `t_ns` (ns of mission time); one with a coordinate that is not
    /// [`drawable`] is skipped and counted.
    pub fn push(&mut self, t_ns: u64, p: [f64; 3]) {
        if !p.iter().all(|&v| drawable(v)) {
            self.skipped += 1;
            return;
        }
        let cell = &mut self.buckets.at(t_ns)[0];
        if cell.is_none_or(|(t, _)| t_ns < t) {
            *cell = Some((t_ns, p));
        }
        if self.last.is_none_or(|(t, _)| t_ns >= t) {
            self.last = Some((t_ns, p));
        }
    }

    /// Points skipped for a coordinate that is NaN, infinite or beyond ±[`MAX_MAGNITUDE`].
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// The path in time order: each bucket's earliest point, then the last point.
    pub fn points(&self) -> Vec<[f64; 3]> {
        let mut out: Vec<(u64, [f64; 3])> = self.buckets.buckets().filter_map(|c| c[0]).collect();
        if let Some(last) = self.last {
            if out.last().is_none_or(|&(t, _)| t < last.0) {
                out.push(last);
            }
        }
        out.into_iter().map(|(_, p)| p).collect()
    }
}

/// Bins per decade of a [`LatencyBins`].
const BINS_PER_DECADE: usize = 10;
/// The bins span 10^LOG_LOW … 10^LOG_HIGH µs (0.1 µs … 100 s).
const LOG_LOW: i32 = -1;
const LOG_HIGH: i32 = 8;
const LATENCY_BINS: usize = (LOG_HIGH - LOG_LOW) as usize * BINS_PER_DECADE;

/// Latencies (µs) counted in log-spaced bins, [`BINS_PER_DECADE`] a decade, with what falls
/// outside, and a percentile histogram for p50, p99 and max.
#[derive(Debug, Clone)]
pub struct LatencyBins {
    counts: [u64; LATENCY_BINS],
    /// Below the first bin (under 0.1 µs, zero included).
    below: u64,
    /// At or above the last bin's end.
    above: u64,
    /// Negative latencies (a clock step): not binned, counted as 0 in the percentiles (as the
    /// analysis counts them).
    negative: u64,
    percentiles: Histogram,
}

impl Default for LatencyBins {
    fn default() -> Self {
        LatencyBins {
            counts: [0; LATENCY_BINS],
            below: 0,
            above: 0,
            negative: 0,
            percentiles: Histogram::new(),
        }
    }
}

impl LatencyBins {
    /// The lower edge of bin `i` (µs).
    pub fn edge_us(i: usize) -> f64 {
        10f64.powf(LOG_LOW as f64 + i as f64 / BINS_PER_DECADE as f64)
    }

    /// Counts one latency of `ns` nanoseconds (negative: counted apart).
    pub fn record(&mut self, ns: i128) {
        if ns < 0 {
            self.negative += 1;
            self.percentiles.record(0);
            return;
        }
        let ns = u64::try_from(ns).unwrap_or(u64::MAX);
        self.percentiles.record(ns);
        let us = ns as f64 / 1e3;
        let pos = (us.log10() - LOG_LOW as f64) * BINS_PER_DECADE as f64;
        if pos.is_nan() || pos < 0.0 {
            // log10(0) is −∞: zero and anything below the first edge.
            self.below += 1;
        } else if pos >= LATENCY_BINS as f64 {
            self.above += 1;
        } else {
            let mut i = pos as usize;
            // Rounding at an edge: keep `edge(i) <= us < edge(i + 1)`.
            if i + 1 < LATENCY_BINS && us >= Self::edge_us(i + 1) {
                i += 1;
            } else if i > 0 && us < Self::edge_us(i) {
                i -= 1;
            }
            self.counts[i] += 1;
        }
    }

    /// The non-empty bins: (lower edge µs, upper edge µs, count).
    pub fn bins(&self) -> Vec<(f64, f64, u64)> {
        (0..LATENCY_BINS)
            .filter(|&i| self.counts[i] > 0)
            .map(|i| (Self::edge_us(i), Self::edge_us(i + 1), self.counts[i]))
            .collect()
    }

    /// Latencies counted (negative ones included).
    pub fn len(&self) -> u64 {
        self.percentiles.len()
    }

    /// The `p` quantile (µs), a negative latency counted as 0; `None` without any.
    pub fn quantile_us(&self, p: f64) -> Option<f64> {
        self.percentiles.quantile(p).map(|ns| ns as f64 / 1e3)
    }

    /// The largest latency (µs), `None` without any.
    pub fn max_us(&self) -> Option<f64> {
        self.percentiles.max().map(|ns| ns as f64 / 1e3)
    }
}

// ---------------------------------------------------------------------------------------------
// The sink

/// Per stream: its topic and what could not be used.
#[derive(Debug, Clone, Default)]
struct StreamInfo {
    topic: Option<String>,
    messages: u64,
    decode_errors: u64,
    latency: LatencyBins,
}

/// Takes the events of one pass and draws the run ([`PlotSink::write`]); see the module docs.
#[derive(Debug, Clone)]
pub struct PlotSink {
    /// `/arm/joint_target` angles (°), Theta1 … Theta20.
    joints: TimeSeries,
    /// `/arm/cable_command` changes (mm), DeltaL1 … DeltaL30.
    cables: TimeSeries,
    /// `/arm/joint_target` `tip_target` (mm).
    planned: PathTrace,
    /// `/arm/joint_estimate` `tip` (mm).
    reconstructed: PathTrace,
    /// `/arm/joint_estimate` `tip_error` (mm).
    tip_error: TimeSeries,
    /// `/arm/joint_estimate` `clearance` (mm).
    clearance: TimeSeries,
    streams: [StreamInfo; 5],
    /// Latest mission time of any decoded sample (ns).
    t_end_ns: Option<u64>,
    run: Option<BTreeMap<String, String>>,
}

impl Default for PlotSink {
    fn default() -> Self {
        Self::new()
    }
}

impl Sink for PlotSink {
    fn event(&mut self, event: &Event<'_>) -> Result<(), AnalysisError> {
        match event {
            Event::Channel(c) => {
                if let Some(stream) = c.stream {
                    self.streams[stream.index()]
                        .topic
                        .get_or_insert_with(|| c.topic.clone());
                }
            }
            Event::Metadata { name, entries } if *name == "run" && self.run.is_none() => {
                self.run = Some((*entries).clone());
            }
            Event::Message(m) => self.message(m),
            _ => {}
        }
        Ok(())
    }
}

impl PlotSink {
    /// A sink that has seen nothing yet.
    pub fn new() -> Self {
        PlotSink {
            joints: TimeSeries::new(ANGLES, SERIES_BUCKETS),
            cables: TimeSeries::new(CABLES, SERIES_BUCKETS),
            planned: PathTrace::new(PATH_BUCKETS),
            reconstructed: PathTrace::new(PATH_BUCKETS),
            tip_error: TimeSeries::new(1, SERIES_BUCKETS),
            clearance: TimeSeries::new(1, SERIES_BUCKETS),
            streams: std::array::from_fn(|_| StreamInfo::default()),
            t_end_ns: None,
            run: None,
        }
    }

    fn message(&mut self, m: &MessageRef<'_>) {
        let Some(stream) = m.channel.stream else {
            return;
        };
        let info = &mut self.streams[stream.index()];
        info.messages += 1;
        let Ok(sample) = Decoded::decode(stream, m.data) else {
            info.decode_errors += 1;
            return;
        };
        let t = m.publish_time;
        self.t_end_ns = Some(self.t_end_ns.map_or(t, |e| e.max(t)));
        info.latency
            .record(i128::from(m.log_time) - i128::from(sample.publish_time().as_nanos()));
        let mm = |p: [f64; 3]| p.map(|v| v * 1e3);
        match sample {
            Decoded::JointTarget(s) => {
                self.joints.push(t, &s.q.map(f64::to_degrees));
                self.planned.push(t, mm(s.tip_target));
            }
            Decoded::CableCommand(s) => self.cables.push(t, &s.dl.map(|v| v * 1e3)),
            Decoded::JointEstimate(s) => {
                self.reconstructed.push(t, mm(s.tip));
                self.tip_error.push(t, &[s.tip_error * 1e3]);
                self.clearance.push(t, &[s.clearance * 1e3]);
            }
            Decoded::CableState(_) | Decoded::Status(_) => {}
        }
    }

    /// Draws every figure into `dir` (created if missing), each as `.png` and `.svg`; the
    /// files written, in order.
    pub fn write(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        crate::plot::register_font()?;
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create --plots {}", dir.display()))?;
        let (vector, raster) = (Setting::new(self, false), Setting::new(self, true));
        let mut written = Vec::new();
        for fig in Figure::ALL {
            let (w, h) = fig.size();
            let mut svg = String::new();
            {
                let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
                draw(fig, &root, self, &vector)
                    .and_then(|()| root.present())
                    .map_err(|e| anyhow!("cannot draw the {} plot: {e}", fig.name()))?;
            }
            let mut rgb = vec![255u8; w as usize * h as usize * 3];
            {
                let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
                draw(fig, &root, self, &raster)
                    .and_then(|()| root.present())
                    .map_err(|e| anyhow!("cannot draw the {} plot: {e}", fig.name()))?;
            }
            let png = encode_png(&rgb, (w, h))
                .map_err(|e| anyhow!("cannot encode the {} plot: {e}", fig.name()))?;
            for (ext, bytes) in [("png", png), ("svg", svg.into_bytes())] {
                let path = dir.join(format!("{}.{ext}", fig.name()));
                std::fs::write(&path, bytes)
                    .with_context(|| format!("cannot write {}", path.display()))?;
                written.push(path);
            }
        }
        Ok(written)
    }
}

/// The files written, one line each, for the command's output.
pub fn listing(files: &[PathBuf]) -> String {
    files
        .iter()
        .map(|f| format!("plot: {}\n", f.display()))
        .collect()
}

/// An RGB image (8 bits a channel, rows top to bottom) as a PNG file's bytes.
fn encode_png(rgb: &[u8], (w, h): (u32, u32)) -> std::result::Result<Vec<u8>, png::EncodingError> {
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::High);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(rgb)?;
    writer.finish()?;
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// The figures

/// The five figures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Figure {
    JointAngles,
    CableChanges,
    TipPath,
    TrackingError,
    Latency,
}

impl Figure {
    const ALL: [Figure; 5] = [
        Figure::JointAngles,
        Figure::CableChanges,
        Figure::TipPath,
        Figure::TrackingError,
        Figure::Latency,
    ];

    /// The file name without extension.
    fn name(self) -> &'static str {
        match self {
            Figure::JointAngles => "joint_angles",
            Figure::CableChanges => "cable_changes",
            Figure::TipPath => "tip_path",
            Figure::TrackingError => "tracking_error",
            Figure::Latency => "latency",
        }
    }

    /// Size, px.
    fn size(self) -> (u32, u32) {
        match self {
            Figure::JointAngles | Figure::CableChanges => (1600, 1250),
            Figure::TipPath => (1800, 620),
            Figure::TrackingError => (1400, 1000),
            Figure::Latency => (1400, 1100),
        }
    }
}

/// What every figure shares: the run's name, the tank, the limits, the time axis.
struct Setting {
    /// "run r… (file's scenario)" or a note that the default scenario stands in.
    run: String,
    tank: TankOutline,
    /// Joint limit (°), cable stroke (mm), least clearance (mm).
    joint_limit_deg: f64,
    stroke_mm: f64,
    min_clearance_mm: f64,
    /// The mission time axis shared by the time plots (s).
    t_range: (f64, f64),
    /// Drawn on a raster (PNG) rather than as vectors (SVG).
    raster: bool,
}

impl Setting {
    fn new(sink: &PlotSink, raster: bool) -> Self {
        let run_id = sink.run.as_ref().and_then(|r| r.get("run_id")).map_or_else(
            || "run (no id recorded)".to_string(),
            |id| format!("run {id}"),
        );
        let text = sink.run.as_ref().and_then(|r| r.get("scenario"));
        let (sc, note) = match text.map(|t| Scenario::from_toml_str(t)) {
            Some(Ok(sc)) => (sc, String::new()),
            Some(Err(e)) => (
                Scenario::default(),
                format!(
                    " · its scenario does not load ({e}): tank and limits of the default scenario"
                ),
            ),
            None => (
                Scenario::default(),
                " · no scenario recorded: tank and limits of the default scenario".to_string(),
            ),
        };
        let end = sink.t_end_ns.map_or(0.0, |t| t as f64 / 1e9);
        Setting {
            run: format!("{run_id}{note}"),
            tank: TankOutline::new(&sc.tank),
            joint_limit_deg: sc.config.robot.joint_limit_deg,
            stroke_mm: sc.config.limits.cable_stroke_mm,
            min_clearance_mm: sc.config.limits.min_clearance_mm,
            t_range: (0.0, if end > 0.0 { end } else { 1.0 }),
            raster,
        }
    }
}

const BLUE_: RGBColor = RGBColor(31, 119, 180);
const ORANGE: RGBColor = RGBColor(230, 115, 0);
const GREEN_: RGBColor = RGBColor(44, 160, 44);
const RED_: RGBColor = RGBColor(214, 39, 40);
const PURPLE: RGBColor = RGBColor(148, 103, 189);
const GREY: RGBColor = RGBColor(90, 90, 90);
/// One colour per line of a panel.
const PALETTE: [RGBColor; 3] = [BLUE_, ORANGE, GREEN_];
/// Widths of the lines of a panel, px: each narrower than the one before, so a line drawn over
/// another one (α and ψ of a joint often move together) leaves it in sight.
const WIDTHS: [u32; 3] = [3, 2, 1];

/// Height of a figure's headline (title and one line below it), px.
const HEADLINE: u32 = 66;

fn draw<DB: DrawingBackend>(
    fig: Figure,
    root: &DrawingArea<DB, Shift>,
    sink: &PlotSink,
    ctx: &Setting,
) -> Drawn<DB> {
    root.fill(&WHITE)?;
    match fig {
        Figure::JointAngles => joint_angles(root, sink, ctx),
        Figure::CableChanges => cable_changes(root, sink, ctx),
        Figure::TipPath => tip_path(root, sink, ctx),
        Figure::TrackingError => tracking_error(root, sink, ctx),
        Figure::Latency => latency(root, sink, ctx),
    }
}

/// The title (large) and a line of detail below it; the area under them.
fn headline<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    detail: &str,
) -> std::result::Result<DrawingArea<DB, Shift>, DrawingAreaErrorKind<DB::ErrorType>> {
    let (top, body) = root.split_vertically(HEADLINE);
    let w = top.dim_in_pixel().0 as i32;
    top.draw_text(
        title,
        &(FONT, 24)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Top)),
        (w / 2, 10),
    )?;
    top.draw_text(
        detail,
        &(FONT, 15)
            .into_font()
            .color(&GREY)
            .pos(Pos::new(HPos::Center, VPos::Top)),
        (w / 2, 42),
    )?;
    Ok(body)
}

/// Digits after the point for tick labels over a span.
fn decimals(span: f64) -> usize {
    if !(span.is_finite() && span > 0.0) || span >= 20.0 {
        0
    } else if span >= 2.0 {
        1
    } else if span >= 0.2 {
        2
    } else {
        3
    }
}

/// One line of a time panel.
struct Line {
    label: String,
    color: RGBColor,
    /// px
    width: u32,
    /// Runs of points, each drawn as one polyline (gaps between them); the name goes after the
    /// last point of the last run.
    pieces: Vec<Vec<(f64, f64)>>,
}

impl Line {
    fn new(label: String, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Line {
            label,
            color,
            width: 2,
            pieces: vec![points],
        }
    }

    fn last(&self) -> Option<(f64, f64)> {
        self.pieces.iter().rev().find_map(|p| p.last().copied())
    }
}

/// A time plot: lines over mission time, each named at its right end, dashed limits, marked
/// extremes, a note when empty.
struct TimePanel<'a> {
    caption: String,
    x_desc: Option<&'a str>,
    y_desc: &'a str,
    t: (f64, f64),
    y: (f64, f64),
    lines: Vec<Line>,
    /// (value, label written above its left end; empty for none)
    limits: Vec<(f64, String)>,
    /// (point, text)
    marks: Vec<((f64, f64), String)>,
    /// Said in the middle of the panel (no samples).
    note: Option<String>,
}

/// Room right of a time panel's plot for the lines' names, px.
const LINE_NAMES: u32 = 96;
/// Least vertical distance between two lines' names, px.
const NAME_GAP: i32 = 15;

/// A chart with `f64` on both axes.
type F64Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draws a polyline of `style` on `chart`. On a raster a line wider than one pixel is drawn as
/// one-pixel lines side by side in both directions (a square pen): plotters fills a wide polyline
/// as one polygon, which leaves holes where the line doubles back, as a min–max line does in
/// every bucket. A lone point is a dot.
fn draw_polyline<DB: DrawingBackend>(
    chart: &mut F64Chart<'_, DB>,
    points: &[(f64, f64)],
    style: ShapeStyle,
    raster: bool,
) -> Drawn<DB> {
    match points {
        [] => {}
        [p] => {
            let r = style.stroke_width.max(2);
            chart.draw_series(std::iter::once(Circle::new(*p, r, style.filled())))?;
        }
        _ if raster && style.stroke_width > 1 => {
            let area = chart.plotting_area();
            let (bx, by) = area.get_base_pixel();
            let mut px: Vec<(i32, i32)> = Vec::with_capacity(points.len());
            for p in points {
                let (x, y) = chart.backend_coord(p);
                let q = (x - bx, y - by);
                if px.last() != Some(&q) {
                    px.push(q);
                }
            }
            let flat = area.strip_coord_spec();
            let one = ShapeStyle {
                stroke_width: 1,
                ..style
            };
            let pen = style.stroke_width as i32;
            for dx in 0..pen {
                for dy in 0..pen {
                    let (ox, oy) = (dx - pen / 2, dy - pen / 2);
                    let shifted: Vec<(i32, i32)> =
                        px.iter().map(|&(x, y)| (x + ox, y + oy)).collect();
                    flat.draw(&PathElement::new(shifted, one))?;
                }
            }
        }
        _ => {
            chart.draw_series(std::iter::once(PathElement::new(points.to_vec(), style)))?;
        }
    }
    Ok(())
}

/// Vertical pixel positions for names wanted at `want` (any order), at least [`NAME_GAP`]
/// apart, within `top..=bottom` where they fit, each moved as little as the others allow.
fn spread(want: &[i32], top: i32, bottom: i32) -> Vec<i32> {
    let mut order: Vec<usize> = (0..want.len()).collect();
    order.sort_by_key(|&i| want[i]);
    let mut got = vec![0; want.len()];
    let mut prev: Option<i32> = None;
    for &i in &order {
        let y = prev.map_or(want[i], |p| want[i].max(p + NAME_GAP));
        got[i] = y;
        prev = Some(y);
    }
    // Pushed past the bottom: shift back up as a block, not above the top.
    let mut next: Option<i32> = None;
    for &i in order.iter().rev() {
        let limit = next.map_or(bottom, |n| n - NAME_GAP);
        got[i] = got[i].min(limit).max(top);
        next = Some(got[i]);
    }
    got
}

fn time_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    p: &TimePanel<'_>,
    raster: bool,
) -> Drawn<DB> {
    let mut chart = ChartBuilder::on(area)
        .caption(&p.caption, (FONT, 17).into_font().color(&BLACK))
        .margin(8)
        .margin_right(LINE_NAMES)
        .x_label_area_size(if p.x_desc.is_some() { 44 } else { 24 })
        .y_label_area_size(64)
        .build_cartesian_2d(p.t.0..p.t.1, p.y.0..p.y.1)?;
    let (xd, yd) = (decimals(p.t.1 - p.t.0), decimals(p.y.1 - p.y.0));
    let x_fmt = |v: &f64| format!("{v:.xd$}");
    let y_fmt = |v: &f64| format!("{v:.yd$}");
    let mut mesh = chart.configure_mesh();
    mesh.y_desc(p.y_desc)
        .x_labels(12)
        .y_labels(6)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .label_style((FONT, 13).into_font())
        .axis_desc_style((FONT, 14).into_font())
        .bold_line_style(BLACK.mix(0.10))
        .light_line_style(BLACK.mix(0.03));
    if let Some(x) = p.x_desc {
        mesh.x_desc(x);
    }
    mesh.draw()?;
    let small = (FONT, 13).into_font();
    for (value, label) in &p.limits {
        chart.draw_series(std::iter::once(DashedPathElement::new(
            vec![(p.t.0, *value), (p.t.1, *value)],
            6,
            4,
            RED_.mix(0.7).stroke_width(1),
        )))?;
        if !label.is_empty() {
            chart.draw_series(std::iter::once(
                EmptyElement::at((p.t.0, *value))
                    + Text::new(
                        label.clone(),
                        (6, -3),
                        small.color(&RED_).pos(Pos::new(HPos::Left, VPos::Bottom)),
                    ),
            ))?;
        }
    }
    for line in &p.lines {
        for piece in &line.pieces {
            draw_polyline(
                &mut chart,
                piece,
                line.color.stroke_width(line.width),
                raster,
            )?;
        }
    }
    // Each line's name right of its last point, names kept apart.
    let ends: Vec<(f64, f64)> = p.lines.iter().filter_map(Line::last).collect();
    let at: Vec<(i32, i32)> = ends.iter().map(|e| chart.backend_coord(e)).collect();
    let (_, rows) = chart.plotting_area().get_pixel_range();
    let ys = spread(
        &at.iter().map(|a| a.1).collect::<Vec<_>>(),
        rows.start,
        rows.end,
    );
    let named = p.lines.iter().filter(|l| l.last().is_some());
    for (((line, end), a), y) in named.zip(&ends).zip(&at).zip(ys) {
        chart.draw_series(std::iter::once(
            EmptyElement::at(*end)
                + Text::new(
                    line.label.clone(),
                    (8, y - a.1),
                    small
                        .clone()
                        .color(&line.color)
                        .pos(Pos::new(HPos::Left, VPos::Center)),
                ),
        ))?;
    }
    for (at, text) in &p.marks {
        chart.draw_series(std::iter::once(Circle::new(*at, 4, BLACK.stroke_width(2))))?;
        // Left of the mark in the right half of the panel, right of it elsewhere; below it in
        // the upper half, above it in the lower half.
        let right_half = at.0 > (p.t.0 + p.t.1) / 2.0;
        let upper_half = at.1 > (p.y.0 + p.y.1) / 2.0;
        let (h, dx) = if right_half {
            (HPos::Right, -8)
        } else {
            (HPos::Left, 8)
        };
        let (v, dy) = if upper_half {
            (VPos::Top, 4)
        } else {
            (VPos::Bottom, -4)
        };
        chart.draw_series(std::iter::once(
            EmptyElement::at(*at)
                + Text::new(
                    text.clone(),
                    (dx, dy),
                    small.clone().color(&BLACK).pos(Pos::new(h, v)),
                ),
        ))?;
    }
    if let Some(note) = &p.note {
        chart.draw_series(std::iter::once(Text::new(
            note.clone(),
            ((p.t.0 + p.t.1) / 2.0, (p.y.0 + p.y.1) / 2.0),
            (FONT, 17)
                .into_font()
                .color(&GREY)
                .pos(Pos::new(HPos::Center, VPos::Center)),
        )))?;
    }
    Ok(())
}

/// A value range `[lo, hi]` around `extremes` (with zero), padded; widened to `±limit` when the
/// data come within 60 % of it, so the limit shows; `(−1, 1)` without data.
fn value_range(extremes: Option<(Extreme, Extreme)>, limit: Option<f64>) -> (f64, f64) {
    let Some((lo, hi)) = extremes else {
        return (-1.0, 1.0);
    };
    let (mut a, mut b) = (lo.value.min(0.0), hi.value.max(0.0));
    if let Some(l) = limit.filter(|l| l.is_finite() && *l > 0.0) {
        if b > 0.6 * l || a < -0.6 * l {
            a = a.min(-l);
            b = b.max(l);
        }
    }
    let pad = ((b - a) * 0.06).max(1e-9);
    if b - a < 1e-9 {
        return (a - 1.0, b + 1.0);
    }
    (a - pad, b + pad)
}

/// "N values that are not finite skipped" and "N messages that do not decode skipped", joined.
fn skipped_note(values: u64, undecoded: u64) -> String {
    let mut parts = Vec::new();
    if values > 0 {
        parts.push(format!(
            "{values} values skipped (NaN, infinite or beyond ±1e12)"
        ));
    }
    if undecoded > 0 {
        parts.push(format!("{undecoded} messages that do not decode skipped"));
    }
    if parts.is_empty() {
        String::new()
    } else {
        format!(" · {}", parts.join(", "))
    }
}

/// The stream's topic as recorded, or its default name.
fn topic(sink: &PlotSink, stream: Stream) -> String {
    sink.streams[stream.index()]
        .topic
        .clone()
        .unwrap_or_else(|| stream.topic().to_string())
}

/// Ten panels, one per universal joint (column-wise: joints 1–5 left, 6–10 right), each with the
/// `per_joint` channels of that joint. `unit` follows a number as it is (`"°"`, `" mm"`).
#[allow(clippy::too_many_arguments)]
fn joint_panels<DB: DrawingBackend>(
    body: &DrawingArea<DB, Shift>,
    series: &TimeSeries,
    per_joint: usize,
    name: fn(usize) -> String,
    channel_note: fn(usize) -> String,
    y_desc: &str,
    unit: &str,
    limit: (f64, &str),
    ctx: &Setting,
    empty: &str,
) -> Drawn<DB> {
    let extremes = series.extremes();
    let y = value_range(extremes, Some(limit.0));
    let panels = body.split_evenly((5, 2));
    for joint in 0..10 {
        let (row, col) = (joint % 5, joint / 5);
        let area = &panels[row * 2 + col];
        let channels: Vec<usize> = (joint * per_joint..(joint + 1) * per_joint).collect();
        let lines = channels
            .iter()
            .enumerate()
            .map(|(k, &ch)| Line {
                width: WIDTHS[k % WIDTHS.len()],
                ..Line::new(
                    format!("{}{}", name(ch), channel_note(ch)),
                    PALETTE[k % PALETTE.len()],
                    series.points(ch),
                )
            })
            .filter(|l| l.last().is_some())
            .collect::<Vec<_>>();
        let limits = if y.1 >= limit.0 {
            vec![
                (limit.0, format!("{} ±{}{unit}", limit.1, limit.0)),
                (-limit.0, String::new()),
            ]
        } else {
            Vec::new()
        };
        let mut marks = Vec::new();
        if let Some((lo, hi)) = extremes {
            for (e, what) in [(lo, "min"), (hi, "max")] {
                if channels.contains(&e.channel) {
                    marks.push((
                        (e.t_s, e.value),
                        format!(
                            "{what} {:.2}{unit} ({}, {:.2} s)",
                            e.value,
                            name(e.channel),
                            e.t_s
                        ),
                    ));
                }
            }
        }
        time_panel(
            area,
            &TimePanel {
                caption: format!("joint {}", joint + 1),
                x_desc: (row == 4).then_some("mission time [s]"),
                y_desc,
                t: ctx.t_range,
                y,
                note: lines.is_empty().then(|| empty.to_string()),
                lines,
                limits,
                marks,
            },
            ctx.raster,
        )?;
    }
    Ok(())
}

/// The extremes of a series in words: "min … at …, max … at …".
fn range_words(series: &TimeSeries, name: fn(usize) -> String, unit: &str) -> String {
    match series.extremes() {
        Some((lo, hi)) => format!(
            "{} samples, range {:.3}{unit} ({}, {:.3} s) to {:.3}{unit} ({}, {:.3} s)",
            series.samples(),
            lo.value,
            name(lo.channel),
            lo.t_s,
            hi.value,
            name(hi.channel),
            hi.t_s
        ),
        None => empty_note(series.samples(), None),
    }
}

/// How the lines were decimated, after a " · ": nothing without samples.
fn decimation_note(series: &TimeSeries) -> String {
    if series.samples() == 0 {
        String::new()
    } else {
        format!(" · lines: min and max of each {:.3} s", series.bucket_s())
    }
}

/// What an empty panel says: no samples (on `topic`), or none of them drawable.
fn empty_note(samples: u64, topic: Option<&str>) -> String {
    match (samples, topic) {
        (0, Some(t)) => format!("no samples on {t}"),
        (0, None) => "no samples".to_string(),
        (n, _) => format!("none of {n} samples drawable (NaN, infinite or beyond ±1e12)"),
    }
}

/// "α1" or "ψ1" after Theta(2k−1) and Theta(2k).
fn angle_note(i: usize) -> String {
    format!(
        " ({}{})",
        if i.is_multiple_of(2) { "α" } else { "ψ" },
        i / 2 + 1
    )
}

fn joint_angles<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    sink: &PlotSink,
    ctx: &Setting,
) -> Drawn<DB> {
    let s = &sink.joints;
    let info = &sink.streams[Stream::JointTarget.index()];
    let body = headline(
        root,
        "Joint angles Theta1 … Theta20 over mission time",
        &format!(
            "{} · {} · {}{}{}",
            topic(sink, Stream::JointTarget),
            ctx.run,
            range_words(s, joint_name, "°"),
            decimation_note(s),
            skipped_note(s.skipped(), info.decode_errors)
        ),
    )?;
    joint_panels(
        &body,
        s,
        2,
        joint_name,
        angle_note,
        "angle [°]",
        "°",
        (ctx.joint_limit_deg, "joint limit"),
        ctx,
        &empty_note(s.samples(), Some(&topic(sink, Stream::JointTarget))),
    )
}

fn cable_changes<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    sink: &PlotSink,
    ctx: &Setting,
) -> Drawn<DB> {
    let s = &sink.cables;
    let info = &sink.streams[Stream::CableCommand.index()];
    let body = headline(
        root,
        "Cable length changes DeltaL1 … DeltaL30 over mission time (positive = longer)",
        &format!(
            "{} · {} · {}{}{}",
            topic(sink, Stream::CableCommand),
            ctx.run,
            range_words(s, cable_name, " mm"),
            decimation_note(s),
            skipped_note(s.skipped(), info.decode_errors)
        ),
    )?;
    joint_panels(
        &body,
        s,
        3,
        cable_name,
        |_| String::new(),
        "cable change [mm]",
        " mm",
        (ctx.stroke_mm, "cable stroke"),
        ctx,
        &empty_note(s.samples(), Some(&topic(sink, Stream::CableCommand))),
    )
}

fn tracking_error<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    sink: &PlotSink,
    ctx: &Setting,
) -> Drawn<DB> {
    let info = &sink.streams[Stream::JointEstimate.index()];
    let estimate = topic(sink, Stream::JointEstimate);
    let (e, c) = (&sink.tip_error, &sink.clearance);
    let body = headline(
        root,
        "Tip tracking error and body clearance over mission time",
        &format!(
            "{estimate} (tip reconstructed from the measured cables) · {}{}{}",
            ctx.run,
            decimation_note(e),
            skipped_note(e.skipped() + c.skipped(), info.decode_errors)
        ),
    )?;
    let panels = body.split_evenly((3, 1));
    let empty = empty_note(e.samples(), Some(&estimate));
    let lines = |label: &str, color, points: Vec<(f64, f64)>| {
        if points.is_empty() {
            Vec::new()
        } else {
            vec![Line::new(label.into(), color, points)]
        }
    };

    let ex = e.extremes();
    let e_points = e.points(0);
    let (lo, hi) = value_range(ex, None);
    time_panel(
        &panels[0],
        &TimePanel {
            caption: "tracking error: distance from the reconstructed tip to its target".into(),
            x_desc: None,
            y_desc: "tip error [mm]",
            t: ctx.t_range,
            y: (lo.max(0.0).min(hi - 1e-9), hi),
            marks: ex
                .map(|(_, hi)| {
                    vec![(
                        (hi.t_s, hi.value),
                        format!("max {:.3} mm at {:.3} s", hi.value, hi.t_s),
                    )]
                })
                .unwrap_or_default(),
            note: e_points.is_empty().then(|| empty.clone()),
            lines: lines("tip error", PURPLE, e_points),
            limits: Vec::new(),
        },
        ctx.raster,
    )?;

    let cx = c.extremes();
    let c_points = c.points(0);
    let limit = ctx.min_clearance_mm;
    let limits = vec![(limit, format!("least clearance allowed {limit} mm"))];
    let least = cx.map(|(lo, _)| {
        vec![(
            (lo.t_s, lo.value),
            format!("least {:.3} mm at {:.3} s", lo.value, lo.t_s),
        )]
    });
    let (mut lo, hi) = value_range(cx, None);
    lo = lo.min(0.0);
    time_panel(
        &panels[1],
        &TimePanel {
            caption:
                "body clearance: least distance from the body to the tank, minus the body's radius"
                    .into(),
            x_desc: None,
            y_desc: "clearance [mm]",
            t: ctx.t_range,
            y: (lo, hi.max(limit * 1.5)),
            marks: least.clone().unwrap_or_default(),
            note: c_points.is_empty().then(|| empty.clone()),
            lines: lines("clearance", GREEN_, c_points.clone()),
            limits: limits.clone(),
        },
        ctx.raster,
    )?;
    // The same near the limit: up to a few times the limit or the least clearance; the line is
    // left out where it runs above.
    let least_mm = cx.map_or(limit, |(lo, _)| lo.value);
    let cap = (6.0 * limit).max(3.0 * least_mm).max(1.0);
    let mut pieces = vec![Vec::new()];
    for p in c_points {
        if p.1 <= cap {
            if let Some(run) = pieces.last_mut() {
                run.push(p);
            }
        } else if pieces.last().is_some_and(|r| !r.is_empty()) {
            pieces.push(Vec::new());
        }
    }
    pieces.retain(|r| !r.is_empty());
    time_panel(
        &panels[2],
        &TimePanel {
            caption: format!("body clearance near the limit: 0 to {cap:.0} mm (the line leaves out what is above)"),
            x_desc: Some("mission time [s]"),
            y_desc: "clearance [mm]",
            t: ctx.t_range,
            y: (least_mm.min(0.0) - 0.05 * cap, cap),
            marks: least.unwrap_or_default(),
            note: pieces.is_empty().then(|| {
                if cx.is_some() {
                    format!("the clearance is above {cap:.0} mm throughout")
                } else {
                    empty.clone()
                }
            }),
            lines: if pieces.is_empty() {
                Vec::new()
            } else {
                vec![Line {
                    label: "clearance".into(),
                    color: GREEN_,
                    width: 2,
                    pieces,
                }]
            },
            limits,
        },
        ctx.raster,
    )
}

fn tip_path<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    sink: &PlotSink,
    ctx: &Setting,
) -> Drawn<DB> {
    let planned = sink.planned.points();
    let recon = sink.reconstructed.points();
    let error = match sink.tip_error.extremes() {
        Some((_, hi)) => format!(" · largest tip error {:.3} mm at {:.3} s", hi.value, hi.t_s),
        None => String::new(),
    };
    let body = headline(
        root,
        "Tip path: planned against reconstructed from the measured cables",
        &format!(
            "planned: {} tip_target · reconstructed: {} tip · {}{error}{}",
            topic(sink, Stream::JointTarget),
            topic(sink, Stream::JointEstimate),
            ctx.run,
            skipped_note(
                sink.planned.skipped() + sink.reconstructed.skipped(),
                sink.streams[Stream::JointTarget.index()].decode_errors
                    + sink.streams[Stream::JointEstimate.index()].decode_errors
            )
        ),
    )?;
    // The part inside the tank, seen along its axis, as a fourth panel: the circle of P.
    let t = &ctx.tank;
    let inside = |ps: &[[f64; 3]]| -> Vec<[f64; 3]> {
        ps.iter()
            .filter(|p| {
                p[0] >= t.near_x
                    && p[0] <= t.far_x
                    && (p[1] - t.axis[1]).hypot(p[2] - t.axis[2]) <= t.radius
            })
            .copied()
            .collect()
    };
    let (planned_in, recon_in) = (inside(&planned), inside(&recon));
    let mut panels: Vec<PathPanel<'_>> = VIEWS
        .iter()
        .map(|view| PathPanel {
            title: view.title.to_string(),
            view: View {
                title: view.title,
                h: view.h,
                v: view.v,
            },
            bounds: padded(path_bounds(view, Some(&ctx.tank), &planned, &recon)),
            planned: &planned,
            recon: &recon,
            zoom: false,
        })
        .collect();
    if !(planned_in.is_empty() && recon_in.is_empty()) {
        let view = View {
            title: "",
            h: 1,
            v: 2,
        };
        let ((a0, a1), (b0, b1)) = path_bounds(&view, None, &planned_in, &recon_in);
        let pad = |lo: f64, hi: f64| {
            let p = ((hi - lo) * 0.15).max(5.0);
            (lo - p, hi + p)
        };
        panels.push(PathPanel {
            title: "inside the tank, end view (y–z)".to_string(),
            view,
            bounds: (pad(a0, a1), pad(b0, b1)),
            planned: &planned_in,
            recon: &recon_in,
            zoom: true,
        });
    }
    // As in the mission figure: each panel as wide as its drawing wants at the common height.
    const MARGIN: u32 = 10;
    const Y_LABELS: u32 = 62;
    const X_LABELS: u32 = 44;
    const TITLE: u32 = 26;
    let (w, h) = body.dim_in_pixel();
    let overhead_w = (MARGIN * 2 + Y_LABELS) as f64;
    let plot_h = h.saturating_sub(TITLE + 2 * MARGIN + X_LABELS).max(1) as f64;
    let ideal: Vec<f64> = panels
        .iter()
        .map(|p| (p.bounds.0 .1 - p.bounds.0 .0) / (p.bounds.1 .1 - p.bounds.1 .0) * plot_h)
        .collect();
    let widths = share_widths(&ideal, w as f64 - overhead_w * panels.len() as f64);
    let mut breaks = Vec::new();
    let mut x = 0.0;
    for wd in &widths[..widths.len() - 1] {
        x += wd + overhead_w;
        breaks.push(x.round() as i32);
    }
    let areas = body.split_by_breakpoints(breaks, Vec::<i32>::new());
    for (k, (panel, area)) in panels.iter().zip(&areas).enumerate() {
        path_panel(area, panel, ctx, k == 0)?;
    }
    Ok(())
}

/// One panel of the tip path: a view, its bounds (mm) and the paths in it.
struct PathPanel<'a> {
    title: String,
    view: View,
    bounds: ((f64, f64), (f64, f64)),
    planned: &'a [[f64; 3]],
    recon: &'a [[f64; 3]],
    /// A close-up: of the tank only the opening P, dashed (the rest lies outside).
    zoom: bool,
}

/// Least and greatest of both paths and the tank, if given, in a view.
fn path_bounds(
    view: &View,
    tank: Option<&TankOutline>,
    a: &[[f64; 3]],
    b: &[[f64; 3]],
) -> ((f64, f64), (f64, f64)) {
    let mut r = (
        (f64::INFINITY, f64::NEG_INFINITY),
        (f64::INFINITY, f64::NEG_INFINITY),
    );
    let mut add = |(x, y): Pt| {
        r.0 = (r.0 .0.min(x), r.0 .1.max(x));
        r.1 = (r.1 .0.min(y), r.1 .1.max(y));
    };
    for p in a.iter().chain(b) {
        add(project(view, p));
    }
    for p in tank.iter().flat_map(|t| t.lines(view)).flatten() {
        add(p);
    }
    if !(r.0 .0 <= r.0 .1 && r.1 .0 <= r.1 .1) {
        // Nothing to bound: a unit square.
        return ((0.0, 1.0), (0.0, 1.0));
    }
    r
}

const PLANNED: RGBColor = RGBColor(240, 120, 110);
const RECONSTRUCTED: RGBColor = RGBColor(20, 40, 120);

fn path_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &PathPanel<'_>,
    ctx: &Setting,
    legend: bool,
) -> Drawn<DB> {
    let (view, planned, recon) = (&panel.view, panel.planned, panel.recon);
    let area = area.titled(&panel.title, (FONT, 18).into_font().color(&BLACK))?;
    let mut builder = ChartBuilder::on(&area);
    builder
        .margin(10)
        .margin_top(4)
        .x_label_area_size(44)
        .y_label_area_size(62);
    let (mut chart, mm_per_px) = mm_chart(&mut builder, panel.bounds, view, 13)?;
    let ((h0, h1), (v0, v1)) = {
        let (x, y) = (chart.x_range(), chart.y_range());
        ((x.start, x.end), (y.start, y.end))
    };
    if !panel.zoom {
        draw_tank_inside(&mut chart, &ctx.tank, view)?;
    }
    // Points closer than `px` pixels to the one before are left out.
    let pts = |ps: &[[f64; 3]], px: f64| {
        thin(
            &ps.iter().map(|p| project(view, p)).collect::<Vec<_>>(),
            px * mm_per_px,
        )
    };
    let raster = ctx.raster;
    let wide = PLANNED.stroke_width(4);
    let thin_line = RECONSTRUCTED.stroke_width(1);
    draw_polyline(&mut chart, &pts(planned, 1.0), wide, raster)?;
    draw_polyline(&mut chart, &pts(recon, 1.0), thin_line, raster)?;
    if legend {
        // Empty series, for the legend's entries only.
        let none = || std::iter::empty::<PathElement<(f64, f64)>>();
        chart
            .draw_series(none())?
            .label("planned (joint target)")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], wide));
        chart
            .draw_series(none())?
            .label("reconstructed (joint estimate)")
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], RECONSTRUCTED.stroke_width(2))
            });
    }
    if let Some(p) = planned.first().or(recon.first()).filter(|_| !panel.zoom) {
        let s = chart.draw_series(std::iter::once(Circle::new(
            project(view, p),
            5,
            GREEN_.filled(),
        )))?;
        if legend {
            s.label("start")
                .legend(|(x, y)| Circle::new((x + 10, y), 5, GREEN_.filled()));
        }
    }
    if !panel.zoom {
        draw_tank_outline(&mut chart, &ctx.tank, view, legend)?;
    } else {
        // The opening P, where it fits in the close-up (elements are not clipped).
        let t = &ctx.tank;
        let (c, r) = ((t.axis[view.h], t.axis[view.v]), t.far_opening);
        if c.0 - r >= h0 && c.0 + r <= h1 && c.1 - r >= v0 && c.1 + r <= v1 {
            chart.draw_series(std::iter::once(DashedPathElement::new(
                crate::plot::circle(c, r),
                6,
                4,
                crate::plot::TANK.stroke_width(1),
            )))?;
            chart.draw_series(std::iter::once(
                EmptyElement::at((c.0, c.1 + r))
                    + Text::new(
                        format!("opening P r {r:.0}"),
                        (0, -4),
                        (FONT, 13)
                            .into_font()
                            .color(&crate::plot::TANK)
                            .pos(Pos::new(HPos::Center, VPos::Bottom)),
                    ),
            ))?;
        }
    }
    if planned.is_empty() && recon.is_empty() {
        chart.draw_series(std::iter::once(Text::new(
            "no tip samples in this file",
            ((h0 + h1) / 2.0, (v0 + v1) / 2.0),
            (FONT, 17)
                .into_font()
                .color(&GREY)
                .pos(Pos::new(HPos::Center, VPos::Center)),
        )))?;
    }
    if legend {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .label_font((FONT, 13).into_font())
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.3))
            .draw()?;
    }
    Ok(())
}

fn latency<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    sink: &PlotSink,
    ctx: &Setting,
) -> Drawn<DB> {
    let body = headline(
        root,
        "Latency per stream: receive log time minus the sample's publish time",
        &format!(
            "{} · bins of 1/{BINS_PER_DECADE} decade · both axes logarithmic",
            ctx.run
        ),
    )?;
    // One x axis for all: the decades that hold any sample.
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in &sink.streams {
        for (a, b, _) in s.latency.bins() {
            lo = lo.min(a);
            hi = hi.max(b);
        }
    }
    let (x0, x1) = if lo.is_finite() && hi.is_finite() {
        (
            10f64.powf(lo.log10().floor()),
            10f64
                .powf((hi.log10() - 1e-9).ceil())
                .max(10f64.powf(lo.log10().floor() + 1.0)),
        )
    } else {
        (1.0, 1e4)
    };
    let panels = body.split_evenly((Stream::ALL.len(), 1));
    for (k, (stream, area)) in Stream::ALL.iter().zip(&panels).enumerate() {
        let info = &sink.streams[stream.index()];
        let last = k + 1 == Stream::ALL.len();
        latency_panel(area, &topic(sink, *stream), info, (x0, x1), last)?;
    }
    Ok(())
}

/// A latency on a log axis in words: "10 µs", "1 ms", "100 ms", "1 s".
fn duration_label(us: f64) -> String {
    let (v, unit) = if us >= 1e6 {
        (us / 1e6, "s")
    } else if us >= 1e3 {
        (us / 1e3, "ms")
    } else {
        (us, "µs")
    };
    let digits = if v >= 1.0 || v == 0.0 { 0 } else { 1 };
    format!("{v:.digits$} {unit}")
}

fn latency_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    topic: &str,
    info: &StreamInfo,
    (x0, x1): (f64, f64),
    last: bool,
) -> Drawn<DB> {
    let l = &info.latency;
    let bins = l.bins();
    let top = bins.iter().map(|b| b.2).max().unwrap_or(1) as f64 * 2.5;
    // A bin of one sample still shows.
    let floor = 0.5;
    let mut caption = format!("{topic}: {} samples", l.len());
    if let (Some(p50), Some(p99), Some(max)) = (l.quantile_us(0.5), l.quantile_us(0.99), l.max_us())
    {
        caption.push_str(&format!(
            " · p50 {p50:.1} µs · p99 {p99:.1} µs · max {max:.1} µs"
        ));
    }
    let outside = [
        (l.below, "under 0.1 µs (not drawn)"),
        (l.above, "over 100 s (not drawn)"),
        (l.negative, "negative, a clock step (not drawn)"),
        (info.decode_errors, "do not decode (skipped)"),
    ];
    for (n, what) in outside {
        if n > 0 {
            caption.push_str(&format!(" · {n} {what}"));
        }
    }
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 16).into_font().color(&BLACK))
        .margin(8)
        .margin_right(30)
        .x_label_area_size(if last { 44 } else { 24 })
        .y_label_area_size(64)
        .build_cartesian_2d((x0..x1).log_scale(), (floor..top).log_scale())?;
    let x_fmt = |v: &f64| duration_label(*v);
    let y_fmt = |v: &f64| {
        if *v >= 1.0 {
            format!("{v:.0}")
        } else {
            String::new()
        }
    };
    let mut mesh = chart.configure_mesh();
    mesh.y_desc("samples per bin")
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .y_labels(5)
        .label_style((FONT, 13).into_font())
        .axis_desc_style((FONT, 14).into_font())
        .bold_line_style(BLACK.mix(0.10))
        .light_line_style(BLACK.mix(0.03));
    if last {
        mesh.x_desc("latency (logarithmic; ticks in µs, ms, s)");
    }
    mesh.draw()?;
    if bins.is_empty() {
        chart.draw_series(std::iter::once(Text::new(
            format!("no samples on {topic}"),
            ((x0 * x1).sqrt(), (top * floor).sqrt()),
            (FONT, 17)
                .into_font()
                .color(&GREY)
                .pos(Pos::new(HPos::Center, VPos::Center)),
        )))?;
        return Ok(());
    }
    chart.draw_series(
        bins.iter().map(|&(a, b, n)| {
            Rectangle::new([(a, floor), (b, n as f64)], BLUE_.mix(0.75).filled())
        }),
    )?;
    let marks = [
        (l.quantile_us(0.5), "p50", GREEN_),
        (l.quantile_us(0.99), "p99", ORANGE),
        (l.max_us(), "max", RED_),
    ];
    for (v, name, color) in marks {
        let Some(v) = v.filter(|v| *v >= x0 && *v <= x1) else {
            continue;
        };
        chart.draw_series(std::iter::once(DashedPathElement::new(
            vec![(v, floor), (v, top)],
            5,
            3,
            color.stroke_width(2),
        )))?;
        chart.draw_series(std::iter::once(
            EmptyElement::at((v, top))
                + Text::new(
                    name,
                    (5, 2),
                    (FONT, 14)
                        .into_font()
                        .color(&color)
                        .pos(Pos::new(HPos::Left, VPos::Top)),
                ),
        ))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic wiggle with one spike: the spike must survive decimation.
    fn wiggle(i: u64) -> f64 {
        ((i as f64) * 0.37).sin() * 10.0
    }

    #[test]
    fn a_series_has_bounded_points_whatever_its_length() {
        let mut s = TimeSeries::new(2, 64);
        // 1 kHz for 1000 s: a million samples.
        for i in 0..1_000_000u64 {
            s.push(i * 1_000_000, &[wiggle(i), -wiggle(i)]);
        }
        for ch in 0..2 {
            let p = s.points(ch);
            assert!(p.len() <= 128, "{} points", p.len());
            // Between half and all of the buckets hold data after the last merge.
            assert!(p.len() >= 64, "{} points", p.len());
            assert!(
                p.windows(2).all(|w| w[0].0 <= w[1].0),
                "points in time order"
            );
        }
        assert_eq!(s.samples(), 1_000_000);
        assert!(s.bucket_s() >= 1000.0 / 64.0 && s.bucket_s() <= 2.0 * 1000.0 / 64.0);
    }

    #[test]
    fn decimation_keeps_the_least_and_the_greatest_value_and_their_instants() {
        let mut s = TimeSeries::new(3, 16);
        let n = 100_000u64;
        for i in 0..n {
            let t = i * 1_000_000;
            let spike = match i {
                31_337 => 500.0,
                77_001 => -400.0,
                _ => 0.0,
            };
            s.push(t, &[wiggle(i) + spike, 1.0, f64::NAN]);
        }
        let p = s.points(0);
        assert!(p.len() <= 32);
        let max = p
            .iter()
            .copied()
            .fold((0.0, f64::MIN), |a, b| if b.1 > a.1 { b } else { a });
        let min = p
            .iter()
            .copied()
            .fold((0.0, f64::MAX), |a, b| if b.1 < a.1 { b } else { a });
        assert_eq!(max, (31.337, wiggle(31_337) + 500.0));
        assert_eq!(min, (77.001, wiggle(77_001) - 400.0));
        // Per bucket, exactly the bucket's extremes: compare with a direct pass.
        let width = (s.bucket_s() * 1e9) as u64;
        let mut direct: BTreeMap<u64, (f64, f64)> = BTreeMap::new();
        for i in 0..n {
            let t = i * 1_000_000;
            let v = s_value(i);
            let e = direct.entry(t / width).or_insert((v, v));
            e.0 = e.0.min(v);
            e.1 = e.1.max(v);
        }
        for (k, (lo, hi)) in direct {
            let in_bucket: Vec<f64> = p
                .iter()
                .filter(|(t, _)| ((t * 1e9).round() as u64) / width == k)
                .map(|x| x.1)
                .collect();
            assert!(
                in_bucket.contains(&lo) && in_bucket.contains(&hi),
                "bucket {k}"
            );
        }
        // A constant channel: one point per bucket; the NaN channel: nothing, all counted.
        assert!(s.points(1).len() <= 16);
        assert!(s.points(1).iter().all(|p| p.1 == 1.0));
        assert!(s.points(2).is_empty());
        assert_eq!(s.skipped(), n);
        let (lo, hi) = s.extremes().unwrap();
        assert_eq!((lo.channel, lo.t_s), (0, 77.001));
        assert_eq!((hi.channel, hi.t_s), (0, 31.337));

        fn s_value(i: u64) -> f64 {
            wiggle(i)
                + match i {
                    31_337 => 500.0,
                    77_001 => -400.0,
                    _ => 0.0,
                }
        }
    }

    #[test]
    fn empty_and_odd_input_gives_no_points_and_no_panic() {
        let s = TimeSeries::new(20, SERIES_BUCKETS);
        assert!(s.points(0).is_empty() && s.points(99).is_empty());
        assert!(s.extremes().is_none());
        let mut s = TimeSeries::new(1, 4);
        s.push(u64::MAX, &[1.0]);
        s.push(0, &[f64::INFINITY]);
        s.push(0, &[]);
        assert_eq!(s.points(0).len(), 1);
        assert_eq!(s.skipped(), 1);
        let mut p = PathTrace::new(4);
        p.push(5, [f64::NAN, 0.0, 0.0]);
        assert!(p.points().is_empty());
        assert_eq!(p.skipped(), 1);
    }

    #[test]
    fn a_path_keeps_each_buckets_first_point_and_the_last() {
        let mut p = PathTrace::new(8);
        for i in 0..10_000u64 {
            p.push(i * 1_000_000, [i as f64, 0.0, 0.0]);
        }
        let pts = p.points();
        assert!(pts.len() <= 9, "{}", pts.len());
        assert_eq!(pts[0], [0.0, 0.0, 0.0]);
        assert_eq!(*pts.last().unwrap(), [9999.0, 0.0, 0.0]);
        assert!(pts.windows(2).all(|w| w[0][0] < w[1][0]));
    }

    #[test]
    fn latency_bins_are_log_spaced_and_count_everything() {
        let mut l = LatencyBins::default();
        for us in [0.0, 0.05, 1.0, 9.99, 10.0, 100.0, 12_345.0, 1e9] {
            l.record((us * 1e3) as i128);
        }
        l.record(-5);
        assert_eq!(l.len(), 9);
        assert_eq!((l.below, l.above, l.negative), (2, 1, 1));
        let bins = l.bins();
        let total: u64 = bins.iter().map(|b| b.2).sum();
        assert_eq!(total, 5);
        for (a, b, _) in &bins {
            assert!((b / a - 10f64.powf(0.1)).abs() < 1e-9);
        }
        // 10 µs starts a bin; 9.99 µs is in the one before.
        assert!(bins.iter().any(|&(a, _, _)| (a - 10.0).abs() < 1e-9));
        assert!(bins
            .iter()
            .any(|&(a, b, _)| a <= 9.99 && 9.99 < b && b <= 10.0 + 1e-9));
        assert_eq!(l.max_us(), Some(1e9));
    }

    #[test]
    fn an_empty_or_bad_recording_still_gives_every_figure() {
        let dir = std::env::temp_dir().join(format!("cablearm-plots-unit-{}", std::process::id()));
        let mut sink = PlotSink::new();
        sink.run = Some(BTreeMap::from([(
            "scenario".to_string(),
            "not toml [".to_string(),
        )]));
        let written = sink.write(&dir.join("empty")).unwrap();
        assert_eq!(written.len(), 10);
        // NaN everywhere.
        for i in 0..100u64 {
            sink.joints.push(i * 1_000_000, &[f64::NAN; ANGLES]);
            sink.tip_error.push(i * 1_000_000, &[f64::NAN]);
            sink.planned.push(i * 1_000_000, [f64::NAN; 3]);
        }
        sink.t_end_ns = Some(99_000_000);
        let written = sink.write(&dir.join("nan")).unwrap();
        for f in &written {
            assert!(
                std::fs::metadata(f).unwrap().len() > 1000,
                "{}",
                f.display()
            );
        }
        let svg = std::fs::read_to_string(dir.join("nan/joint_angles.svg")).unwrap();
        assert!(
            svg.contains("2000 values skipped (NaN"),
            "the figure says so"
        );
        assert!(svg.contains("default scenario"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
