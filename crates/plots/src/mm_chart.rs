//! A chart in millimetres on both axes, equally scaled (circles look round), around what it
//! shows with some free space.

use plotters::prelude::*;

use crate::font::FONT;
use crate::view::{View, AXIS_NAMES};
use crate::F64Chart;

/// Free space around the drawing in a panel, as a fraction of its span, and at least this, mm.
const PAD: f64 = 0.04;
const PAD_MIN_MM: f64 = 40.0;

/// A chart in millimetres on both axes, on any backend.
pub(crate) type MmChart<'a, DB> = F64Chart<'a, DB>;

/// A view's bounds with some free space around.
pub(crate) fn padded(((h0, h1), (v0, v1)): ((f64, f64), (f64, f64))) -> ((f64, f64), (f64, f64)) {
    let pad = |a: f64, b: f64| {
        let p = ((b - a) * PAD).max(PAD_MIN_MM);
        (a - p, b + p)
    };
    (pad(h0, h1), pad(v0, v1))
}

/// Grows the smaller span of `(h, v)` about its centre so one mm is as many px on both axes of
/// a plotting area of `w × h` px.
pub(crate) fn equal_aspect(
    ((h0, h1), (v0, v1)): ((f64, f64), (f64, f64)),
    w: f64,
    h: f64,
) -> ((f64, f64), (f64, f64)) {
    let scale = ((h1 - h0) / w).max((v1 - v0) / h);
    let grow = |a: f64, b: f64, px: f64| {
        let (c, half) = ((a + b) / 2.0, scale * px / 2.0);
        (c - half, c + half)
    };
    (grow(h0, h1, w), grow(v0, v1, h))
}

/// The chart of `view` in millimetres, equally scaled on both axes and covering `bounds`
/// (mm), with its grid and axis names drawn (tick labels `label_px` high); and its mm per pixel.
pub(crate) fn mm_chart<'a, DB: DrawingBackend>(
    builder: &mut ChartBuilder<'a, '_, DB>,
    bounds: ((f64, f64), (f64, f64)),
    view: &View,
    label_px: u32,
) -> std::result::Result<(MmChart<'a, DB>, f64), DrawingAreaErrorKind<DB::ErrorType>> {
    // The plotting area's size in px, from a chart that draws nothing.
    let probe = builder.build_cartesian_2d(0.0..1.0, 0.0..1.0)?;
    let (px, py) = probe.plotting_area().get_pixel_range();
    let (w, h) = (
        (px.end - px.start).max(1) as f64,
        (py.end - py.start).max(1) as f64,
    );
    let ((h0, h1), (v0, v1)) = equal_aspect(bounds, w, h);
    let mut chart = builder.build_cartesian_2d(h0..h1, v0..v1)?;
    chart
        .configure_mesh()
        .x_desc(format!("{} [mm]", AXIS_NAMES[view.h]))
        .y_desc(format!("{} [mm]", AXIS_NAMES[view.v]))
        .x_labels(((w / 70.0) as usize).max(3))
        .y_labels(((h / 50.0) as usize).max(3))
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style((FONT, label_px).into_font())
        .axis_desc_style((FONT, 14).into_font())
        .bold_line_style(BLACK.mix(0.10))
        .light_line_style(BLACK.mix(0.04))
        .draw()?;
    Ok((chart, (h1 - h0) / w))
}
