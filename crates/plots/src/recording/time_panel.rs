//! A time plot: lines over mission time, each named at its right end, dashed limits, marked
//! extremes, a note when empty.

use analysis::decimate::Extreme;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::palette::{GREY, RED_};
use super::polyline::draw_polyline;
use crate::font::FONT;
use crate::{DrawError, Drawn, F64Chart};

/// One line of a time panel.
pub(super) struct Line {
    pub(super) label: String,
    pub(super) color: RGBColor,
    /// px
    pub(super) width: u32,
    /// Runs of points, each drawn as one polyline (gaps between them); the name goes after the
    /// last point of the last run.
    pub(super) pieces: Vec<Vec<(f64, f64)>>,
}

impl Line {
    /// A line of one run of `points`, 2 px wide.
    pub(super) fn new(label: String, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Line {
            label,
            color,
            width: 2,
            pieces: vec![points],
        }
    }

    /// Its last point, `None` when it has none.
    pub(super) fn last(&self) -> Option<(f64, f64)> {
        self.pieces.iter().rev().find_map(|p| p.last().copied())
    }
}

/// A time plot: lines over mission time, each named at its right end, dashed limits, marked
/// extremes, a note when empty.
pub(super) struct TimePanel<'a> {
    pub(super) caption: String,
    pub(super) x_desc: Option<&'a str>,
    pub(super) y_desc: &'a str,
    pub(super) t: (f64, f64),
    pub(super) y: (f64, f64),
    pub(super) lines: Vec<Line>,
    /// (value, label written above its left end; empty for none)
    pub(super) limits: Vec<(f64, String)>,
    /// (point, text)
    pub(super) marks: Vec<((f64, f64), String)>,
    /// Said in the middle of the panel (no samples).
    pub(super) note: Option<String>,
}

/// Room right of a time panel's plot for the lines' names, px.
const LINE_NAMES: u32 = 96;
/// Least vertical distance between two lines' names, px.
const NAME_GAP: i32 = 15;

/// Draws the time plot `p` on `area`.
pub(super) fn time_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    p: &TimePanel<'_>,
    raster: bool,
) -> Drawn<DB> {
    let mut chart = time_chart(area, p)?;
    draw_limits(&mut chart, p)?;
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
    draw_line_names(&mut chart, p)?;
    draw_marks(&mut chart, p)?;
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

/// The chart of `p` with its caption, grid, tick labels and axis names drawn.
fn time_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    p: &TimePanel<'_>,
) -> Result<F64Chart<'a, DB>, DrawError<DB>> {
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
    Ok(chart)
}

/// The limits, dashed across the panel, each labelled above its left end.
fn draw_limits<DB: DrawingBackend>(chart: &mut F64Chart<'_, DB>, p: &TimePanel<'_>) -> Drawn<DB> {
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
    Ok(())
}

/// Each line's name right of its last point, names kept apart.
fn draw_line_names<DB: DrawingBackend>(
    chart: &mut F64Chart<'_, DB>,
    p: &TimePanel<'_>,
) -> Drawn<DB> {
    let small = (FONT, 13).into_font();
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
    Ok(())
}

/// The marked points, each with its text beside it, toward the middle of the panel.
fn draw_marks<DB: DrawingBackend>(chart: &mut F64Chart<'_, DB>, p: &TimePanel<'_>) -> Drawn<DB> {
    let small = (FONT, 13).into_font();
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

/// A value range `[lo, hi]` around `extremes` (with zero), padded; widened to `±limit` when the
/// data come within 60 % of it, so the limit shows; `(−1, 1)` without data.
pub(super) fn value_range(extremes: Option<(Extreme, Extreme)>, limit: Option<f64>) -> (f64, f64) {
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
