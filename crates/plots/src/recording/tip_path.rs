//! The tip's path: planned against reconstructed from the measured cables, in the x–y, x–z and
//! y–z planes with the tank, and the part inside the tank seen along its axis.

use analysis::PlotSink;
use bus::Stream;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::headline;
use super::palette::{GREEN_, GREY};
use super::polyline::draw_polyline;
use super::setting::Setting;
use super::words::{skipped_note, topic};
use crate::font::FONT;
use crate::layout::{breakpoints, share_widths};
use crate::mm_chart::{mm_chart, padded, MmChart};
use crate::tank::{circle, draw_tank_inside, draw_tank_outline, TankOutline, TANK};
use crate::view::{project, thin, View, VIEWS};
use crate::{Drawn, Pt};

const PLANNED: RGBColor = RGBColor(240, 120, 110);
const RECONSTRUCTED: RGBColor = RGBColor(20, 40, 120);

/// Around each panel's plotting area: margins and label areas, px, to share the width among
/// the panels as the mission figure does.
const MARGIN: u32 = 10;
const Y_LABELS: u32 = 62;
const X_LABELS: u32 = 44;
/// Height of a panel's title, px.
const TITLE: u32 = 26;

/// The figure `tip_path`: the planned tip against the reconstructed one, in three views and
/// inside the tank.
pub(super) fn tip_path<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    sink: &PlotSink,
    ctx: &Setting,
) -> Drawn<DB> {
    let planned = sink.planned().points();
    let recon = sink.reconstructed().points();
    let error = match sink.tip_error().extremes() {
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
                sink.planned().skipped() + sink.reconstructed().skipped(),
                sink.stream(Stream::JointTarget).decode_errors
                    + sink.stream(Stream::JointEstimate).decode_errors
            )
        ),
    )?;
    let t = &ctx.tank;
    let (planned_in, recon_in) = (inside(t, &planned), inside(t, &recon));
    let panels = path_panels(ctx, (&planned, &recon), (&planned_in, &recon_in));
    draw_panels(&body, &panels, ctx)
}

/// Each panel as wide as its drawing wants at the common height, side by side in `body`.
fn draw_panels<DB: DrawingBackend>(
    body: &DrawingArea<DB, Shift>,
    panels: &[PathPanel<'_>],
    ctx: &Setting,
) -> Drawn<DB> {
    let (w, h) = body.dim_in_pixel();
    let overhead_w = (MARGIN * 2 + Y_LABELS) as f64;
    let plot_h = h.saturating_sub(TITLE + 2 * MARGIN + X_LABELS).max(1) as f64;
    let ideal: Vec<f64> = panels
        .iter()
        .map(|p| (p.bounds.0 .1 - p.bounds.0 .0) / (p.bounds.1 .1 - p.bounds.1 .0) * plot_h)
        .collect();
    let widths = share_widths(&ideal, w as f64 - overhead_w * panels.len() as f64);
    let breaks = breakpoints(&widths, overhead_w);
    let areas = body.split_by_breakpoints(breaks, Vec::<i32>::new());
    for (k, (panel, area)) in panels.iter().zip(&areas).enumerate() {
        path_panel(area, panel, ctx, k == 0)?;
    }
    Ok(())
}

/// The points of `ps` inside the tank (mm).
fn inside(t: &TankOutline, ps: &[[f64; 3]]) -> Vec<[f64; 3]> {
    ps.iter()
        .filter(|p| {
            p[0] >= t.near_x
                && p[0] <= t.far_x
                && (p[1] - t.axis[1]).hypot(p[2] - t.axis[2]) <= t.radius
        })
        .copied()
        .collect()
}

/// The three views of both paths, and the part inside the tank (`planned_in`, `recon_in`),
/// seen along its axis, as a fourth panel (the circle of P) when there is one.
fn path_panels<'a>(
    ctx: &Setting,
    (planned, recon): (&'a [[f64; 3]], &'a [[f64; 3]]),
    (planned_in, recon_in): (&'a [[f64; 3]], &'a [[f64; 3]]),
) -> Vec<PathPanel<'a>> {
    let mut panels: Vec<PathPanel<'_>> = VIEWS
        .iter()
        .map(|view| PathPanel {
            title: view.title.to_string(),
            view: View {
                title: view.title,
                h: view.h,
                v: view.v,
            },
            bounds: padded(path_bounds(view, Some(&ctx.tank), planned, recon)),
            planned,
            recon,
            zoom: false,
        })
        .collect();
    if !(planned_in.is_empty() && recon_in.is_empty()) {
        let view = View {
            title: "",
            h: 1,
            v: 2,
        };
        let ((a0, a1), (b0, b1)) = path_bounds(&view, None, planned_in, recon_in);
        let pad = |lo: f64, hi: f64| {
            let p = ((hi - lo) * 0.15).max(5.0);
            (lo - p, hi + p)
        };
        panels.push(PathPanel {
            title: "inside the tank, end view (y–z)".to_string(),
            view,
            bounds: (pad(a0, a1), pad(b0, b1)),
            planned: planned_in,
            recon: recon_in,
            zoom: true,
        });
    }
    panels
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

/// One panel of the tip path: both paths in its view, the start marked, the tank (or in the
/// close-up only the opening P), the legend on the first (`legend`).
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
    draw_paths(&mut chart, panel, mm_per_px, ctx.raster, legend)?;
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
        draw_opening(&mut chart, &ctx.tank, view, ((h0, h1), (v0, v1)))?;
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

/// Both paths (points closer than a pixel to the one before left out): the planned one wide,
/// the reconstructed one thin over it; their legend entries when `legend`.
fn draw_paths<DB: DrawingBackend>(
    chart: &mut MmChart<'_, DB>,
    panel: &PathPanel<'_>,
    mm_per_px: f64,
    raster: bool,
    legend: bool,
) -> Drawn<DB> {
    let (view, planned, recon) = (&panel.view, panel.planned, panel.recon);
    // Points closer than `px` pixels to the one before are left out.
    let pts = |ps: &[[f64; 3]], px: f64| {
        thin(
            &ps.iter().map(|p| project(view, p)).collect::<Vec<_>>(),
            px * mm_per_px,
        )
    };
    let wide = PLANNED.stroke_width(4);
    let thin_line = RECONSTRUCTED.stroke_width(1);
    draw_polyline(chart, &pts(planned, 1.0), wide, raster)?;
    draw_polyline(chart, &pts(recon, 1.0), thin_line, raster)?;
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
    Ok(())
}

/// The opening P in a close-up of the range `((h0, h1), (v0, v1))` (mm), dashed and named,
/// where it fits (elements are not clipped).
fn draw_opening<DB: DrawingBackend>(
    chart: &mut MmChart<'_, DB>,
    t: &TankOutline,
    view: &View,
    ((h0, h1), (v0, v1)): ((f64, f64), (f64, f64)),
) -> Drawn<DB> {
    let (c, r) = ((t.axis[view.h], t.axis[view.v]), t.far_opening);
    if c.0 - r >= h0 && c.0 + r <= h1 && c.1 - r >= v0 && c.1 + r <= v1 {
        chart.draw_series(std::iter::once(DashedPathElement::new(
            circle(c, r),
            6,
            4,
            TANK.stroke_width(1),
        )))?;
        chart.draw_series(std::iter::once(
            EmptyElement::at((c.0, c.1 + r))
                + Text::new(
                    format!("opening P r {r:.0}"),
                    (0, -4),
                    (FONT, 13)
                        .into_font()
                        .color(&TANK)
                        .pos(Pos::new(HPos::Center, VPos::Bottom)),
                ),
        ))?;
    }
    Ok(())
}
