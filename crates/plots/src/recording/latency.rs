//! Latency per stream: how many samples took how long to arrive, on logarithmic axes, with the
//! analysis' p50, p99 and max.

use analysis::latency_bins::BINS_PER_DECADE;
use analysis::plot_sink::StreamInfo;
use analysis::report::Latency;
use analysis::{PlotSink, Report};
use bus::Stream;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::headline;
use super::palette::{BLUE_, GREEN_, GREY, ORANGE, RED_};
use super::setting::Setting;
use super::words::topic;
use crate::font::FONT;
use crate::{DrawError, Drawn};

/// A chart with logarithmic axes of `f64`.
type LogChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<LogCoord<f64>, LogCoord<f64>>>;

/// The least count axis value: a bin of one sample still shows.
const FLOOR: f64 = 0.5;

/// The figure `latency`: a panel per stream on one latency axis, the percentiles those of
/// `report` (the analysis' histograms of the same latencies).
pub(super) fn latency<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    sink: &PlotSink,
    report: &Report,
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
    let x = latency_axis(sink);
    let panels = body.split_evenly((Stream::ALL.len(), 1));
    for (k, (stream, area)) in Stream::ALL.iter().zip(&panels).enumerate() {
        let info = sink.stream(*stream);
        let percentiles = report
            .streams
            .iter()
            .find(|s| s.schema == stream.schema_name())
            .and_then(|s| s.latency_us.as_ref());
        let last = k + 1 == Stream::ALL.len();
        let panel = Panel {
            topic: &topic(sink, *stream),
            info,
            percentiles,
            x,
            last,
        };
        latency_panel(area, &panel)?;
    }
    Ok(())
}

/// One x axis for all (µs): the decades that hold any sample.
fn latency_axis(sink: &PlotSink) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in Stream::ALL {
        for (a, b, _) in sink.stream(s).latency.bins() {
            lo = lo.min(a);
            hi = hi.max(b);
        }
    }
    if lo.is_finite() && hi.is_finite() {
        (
            10f64.powf(lo.log10().floor()),
            10f64
                .powf((hi.log10() - 1e-9).ceil())
                .max(10f64.powf(lo.log10().floor() + 1.0)),
        )
    } else {
        (1.0, 1e4)
    }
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

/// What one stream's panel shows.
struct Panel<'a> {
    topic: &'a str,
    info: &'a StreamInfo,
    /// The analysis' percentiles of the stream's latency (µs), `None` without samples.
    percentiles: Option<&'a Latency>,
    /// The latency axis (µs).
    x: (f64, f64),
    /// The bottom panel, which names the latency axis.
    last: bool,
}

/// One stream: its bins as bars, its p50, p99 and max dashed, or a note without samples.
fn latency_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, p: &Panel<'_>) -> Drawn<DB> {
    let bins = p.info.latency.bins();
    let top = bins.iter().map(|b| b.2).max().unwrap_or(1) as f64 * 2.5;
    let (x0, x1) = p.x;
    let mut chart = latency_chart(area, p, top)?;
    if bins.is_empty() {
        chart.draw_series(std::iter::once(Text::new(
            format!("no samples on {}", p.topic),
            ((x0 * x1).sqrt(), (top * FLOOR).sqrt()),
            (FONT, 17)
                .into_font()
                .color(&GREY)
                .pos(Pos::new(HPos::Center, VPos::Center)),
        )))?;
        return Ok(());
    }
    chart.draw_series(
        bins.iter().map(|&(a, b, n)| {
            Rectangle::new([(a, FLOOR), (b, n as f64)], BLUE_.mix(0.75).filled())
        }),
    )?;
    let l = p.percentiles;
    let marks = [
        (l.map(|l| l.p50), "p50", GREEN_),
        (l.map(|l| l.p99), "p99", ORANGE),
        (l.map(|l| l.max), "max", RED_),
    ];
    for (v, name, color) in marks {
        let Some(v) = v.filter(|v| *v >= x0 && *v <= x1) else {
            continue;
        };
        chart.draw_series(std::iter::once(DashedPathElement::new(
            vec![(v, FLOOR), (v, top)],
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

/// The panel's caption: its samples and percentiles, and what is not drawn.
fn caption(p: &Panel<'_>) -> String {
    let l = &p.info.latency;
    let samples = p.percentiles.map_or(0, |l| l.samples);
    let mut caption = format!("{}: {samples} samples", p.topic);
    if let Some(l) = p.percentiles {
        caption.push_str(&format!(
            " · p50 {:.1} µs · p99 {:.1} µs · max {:.1} µs",
            l.p50, l.p99, l.max
        ));
    }
    let outside = [
        (l.below(), "under 0.1 µs (not drawn)"),
        (l.above(), "over 100 s (not drawn)"),
        (l.negative(), "negative, a clock step (not drawn)"),
        (p.info.decode_errors, "do not decode (skipped)"),
    ];
    for (n, what) in outside {
        if n > 0 {
            caption.push_str(&format!(" · {n} {what}"));
        }
    }
    caption
}

/// The chart of a panel, counts up to `top`, with its caption, grid and labels drawn.
fn latency_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    p: &Panel<'_>,
    top: f64,
) -> Result<LogChart<'a, DB>, DrawError<DB>> {
    let (x0, x1) = p.x;
    let mut chart = ChartBuilder::on(area)
        .caption(caption(p), (FONT, 16).into_font().color(&BLACK))
        .margin(8)
        .margin_right(30)
        .x_label_area_size(if p.last { 44 } else { 24 })
        .y_label_area_size(64)
        .build_cartesian_2d((x0..x1).log_scale(), (FLOOR..top).log_scale())?;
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
    if p.last {
        mesh.x_desc("latency (logarithmic; ticks in µs, ms, s)");
    }
    mesh.draw()?;
    Ok(chart)
}
