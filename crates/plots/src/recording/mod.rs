//! The figures of a recorded run, drawn from the same single pass over the file as the analysis
//! ([`analysis::PlotSink`]: decimated series, latency bins) and from the analysis' report (the
//! latency percentiles), each written as PNG and SVG:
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
//! (key `scenario`), else from the default scenario, which the figure then says. Values that
//! were skipped and messages that did not decode are counted, and a figure says so; a stream
//! with no samples gives an empty panel that says so.

mod joints;
mod latency;
mod palette;
mod polyline;
mod setting;
mod time_panel;
mod tip_path;
mod tracking;
mod words;

use std::path::{Path, PathBuf};

use analysis::{PlotSink, Report};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::font::{register_font, FONT};
use crate::{Drawn, PlotError};
use palette::GREY;
use setting::Setting;

/// Draws every figure of the run into `dir` (which must exist), each as `.png` and `.svg`, from
/// what `sink` gathered and the latency percentiles of `report` (the same pass); the files
/// written, in order.
pub fn write(dir: &Path, sink: &PlotSink, report: &Report) -> Result<Vec<PathBuf>, PlotError> {
    register_font()?;
    let (vector, raster) = (Setting::new(sink, false), Setting::new(sink, true));
    let mut written = Vec::new();
    for fig in Figure::ALL {
        let (w, h) = fig.size();
        let what = || format!("the {} plot", fig.name());
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
            draw(fig, &root, sink, report, &vector)
                .and_then(|()| root.present())
                .map_err(|e| PlotError::Draw {
                    what: what(),
                    source: e.into(),
                })?;
        }
        let mut rgb = vec![255u8; w as usize * h as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
            draw(fig, &root, sink, report, &raster)
                .and_then(|()| root.present())
                .map_err(|e| PlotError::Draw {
                    what: what(),
                    source: e.into(),
                })?;
        }
        let png = crate::encode_png(&rgb, (w, h), &what())?;
        for (ext, bytes) in [("png", png), ("svg", svg.into_bytes())] {
            let path = dir.join(format!("{}.{ext}", fig.name()));
            std::fs::write(&path, bytes).map_err(|source| PlotError::Write {
                what: path.display().to_string(),
                source,
            })?;
            written.push(path);
        }
    }
    Ok(written)
}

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

/// Height of a figure's headline (title and one line below it), px.
const HEADLINE: u32 = 66;

/// Draws `fig` on `root`.
fn draw<DB: DrawingBackend>(
    fig: Figure,
    root: &DrawingArea<DB, Shift>,
    sink: &PlotSink,
    report: &Report,
    ctx: &Setting,
) -> Drawn<DB> {
    root.fill(&WHITE)?;
    match fig {
        Figure::JointAngles => joints::joint_angles(root, sink, ctx),
        Figure::CableChanges => joints::cable_changes(root, sink, ctx),
        Figure::TipPath => tip_path::tip_path(root, sink, ctx),
        Figure::TrackingError => tracking::tracking_error(root, sink, ctx),
        Figure::Latency => latency::latency(root, sink, report, ctx),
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

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use analysis::{Analyzer, ChannelInfo, Event, McapReader, MessageRef, Sink};
    use bus::{JointEstimate, JointTarget, Stream};

    use super::*;

    fn channel(id: u16, stream: Stream) -> ChannelInfo {
        ChannelInfo {
            id,
            topic: stream.topic().to_string(),
            schema_id: id,
            schema_name: stream.schema_name().to_string(),
            schema_encoding: bus::SCHEMA_ENCODING.to_string(),
            message_encoding: bus::MESSAGE_ENCODING.to_string(),
            metadata: BTreeMap::new(),
            stream: Some(stream),
        }
    }

    /// `events` through a plot sink and an analyzer: what the figures are drawn from.
    fn pass(events: &[Event<'_>]) -> (PlotSink, Report) {
        let (mut sink, mut analyzer) = (PlotSink::new(), Analyzer::new());
        for e in events {
            sink.event(e).unwrap();
            analyzer.event(e).unwrap();
        }
        (sink, analyzer.finish(&McapReader::new(std::io::empty())))
    }

    #[test]
    fn an_empty_or_bad_recording_still_gives_every_figure() {
        let dir = std::env::temp_dir().join(format!("cablearm-plots-unit-{}", std::process::id()));
        let run = BTreeMap::from([("scenario".to_string(), "not toml [".to_string())]);
        let meta = Event::Metadata {
            name: "run",
            entries: &run,
        };
        let (sink, report) = pass(&[meta]);
        let empty = dir.join("empty");
        std::fs::create_dir_all(&empty).unwrap();
        let written = write(&empty, &sink, &report).unwrap();
        assert_eq!(written.len(), 10);
        // NaN everywhere.
        let (targets, estimates) = (
            channel(1, Stream::JointTarget),
            channel(2, Stream::JointEstimate),
        );
        let mut payloads = Vec::new();
        for i in 0..100u64 {
            let mut t: JointTarget = bytemuck::Zeroable::zeroed();
            t.q = [f64::NAN; bus::ANGLES];
            t.tip_target = [f64::NAN; 3];
            let mut e: JointEstimate = bytemuck::Zeroable::zeroed();
            (e.tip, e.tip_error, e.clearance) = ([f64::NAN; 3], f64::NAN, f64::NAN);
            payloads.push((&targets, i, bus::cdr_payload(&t)));
            payloads.push((&estimates, i, bus::cdr_payload(&e)));
        }
        let mut events = vec![meta, Event::Channel(&targets), Event::Channel(&estimates)];
        events.extend(payloads.iter().map(|(channel, i, data)| {
            Event::Message(MessageRef {
                channel,
                sequence: *i as u32,
                log_time: i * 1_000_000,
                publish_time: i * 1_000_000,
                data,
            })
        }));
        let (sink, report) = pass(&events);
        assert_eq!(sink.t_end_ns(), Some(99_000_000));
        let nan = dir.join("nan");
        std::fs::create_dir_all(&nan).unwrap();
        let written = write(&nan, &sink, &report).unwrap();
        for f in &written {
            assert!(
                std::fs::metadata(f).unwrap().len() > 1000,
                "{}",
                f.display()
            );
        }
        let svg = std::fs::read_to_string(nan.join("joint_angles.svg")).unwrap();
        assert!(
            svg.contains("2000 values skipped (NaN"),
            "the figure says so"
        );
        assert!(svg.contains("default scenario"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
