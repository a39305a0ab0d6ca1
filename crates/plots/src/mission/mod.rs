//! The mission figure: one SVG with the planned tip path and the arm projected on the world
//! x–y, x–z and y–z planes, the oil tank drawn in each, millimetres on every axis and the same
//! scale on both axes of a panel (circles look round).
//!
//! The views, the tank's outline and the font are shared with the figures of a recording
//! ([`crate::recording`]), so both draw the tank alike.

mod scene;

use std::path::Path;

use planner::plan::Plan;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use scenario::Scenario;

use crate::font::{register_font, FONT};
use crate::layout::{breakpoints, share_widths};
use crate::mm_chart::{mm_chart, padded, MmChart};
use crate::tank::{draw_tank_inside, draw_tank_outline};
use crate::view::{project, thin, View, VIEWS};
use crate::{Drawn, PlotError, Pt};
use scene::Scene;

/// Size of the figure, px.
const WIDTH: u32 = 1500;
const HEIGHT: u32 = 560;
/// Height of the figure's headline, px.
const HEADLINE: u32 = 30;
/// Around each panel's plotting area: margins and label areas, px.
const MARGIN: u32 = 10;
const MARGIN_TOP: u32 = 4;
const Y_LABELS: u32 = 62;
const X_LABELS: u32 = 44;
/// Height of a panel's title, px (about what `titled` takes for a 17 px font; only used to share
/// the width among the panels, each panel's plotting area is measured).
const TITLE: u32 = 26;

const TIP: RGBColor = RGBColor(214, 39, 40);
const ARM: RGBColor = RGBColor(70, 70, 70);
const START: RGBColor = RGBColor(0, 140, 60);

type Svg<'a> = SVGBackend<'a>;
type DrawResult<T> = std::result::Result<T, DrawingAreaErrorKind<std::io::Error>>;

/// Writes the mission figure to `path` (SVG): the planned tip path on the x–y, x–z and y–z
/// planes with the tank and the arm at a few instants of the mission.
pub fn mission_svg(path: &Path, sc: &Scenario, plan: &Plan) -> Result<(), PlotError> {
    register_font()?;
    let what = || format!("the mission plot {}", path.display());
    if plan.ticks.is_empty() {
        return Err(PlotError::Draw {
            what: what(),
            source: "the plan has no ticks".into(),
        });
    }
    let scene = Scene::new(sc, plan);
    let headline = headline(plan);
    let mut svg = String::new();
    // Drawn into memory, so the only errors here are plotters' own; writing the file comes after.
    draw(&mut svg, &scene, &headline).map_err(|e| PlotError::Draw {
        what: what(),
        source: e.into(),
    })?;
    std::fs::write(path, svg).map_err(|source| PlotError::Write {
        what: what(),
        source,
    })
}

/// The figure's headline: what was planned and its least clearance.
fn headline(plan: &Plan) -> String {
    let s = &plan.summary;
    let c = &s.min_clearance;
    format!(
        "Planned mission: {:.1} s, {} ticks at {} Hz · least body clearance {:.1} mm ({}, t = {:.1} s) · tip error ≤ {:.3} mm",
        s.duration_s, s.ticks, s.rate_hz, c.value_mm, c.surface, c.t_s, s.max_tip_error_mm
    )
}

/// Draws the whole figure into `svg`: the headline, then the three views side by side.
fn draw(svg: &mut String, scene: &Scene, headline: &str) -> DrawResult<()> {
    let root = SVGBackend::with_string(svg, (WIDTH, HEIGHT)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, body) = root.split_vertically(HEADLINE);
    top.draw_text(
        headline,
        &(FONT, 16)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Center)),
        ((WIDTH / 2) as i32, (HEADLINE / 2) as i32 + 2),
    )?;

    // Widths: each panel's plotting area as wide as its drawing wants at the common height.
    let overhead_w = (MARGIN * 2 + Y_LABELS) as f64;
    let plot_h = (HEIGHT - HEADLINE - TITLE - MARGIN_TOP - MARGIN - X_LABELS) as f64;
    let bounds: Vec<_> = VIEWS.iter().map(|v| padded(scene.bounds(v))).collect();
    let ideal: Vec<f64> = bounds
        .iter()
        .map(|(h, v)| (h.1 - h.0) / (v.1 - v.0) * plot_h)
        .collect();
    let widths = share_widths(&ideal, WIDTH as f64 - overhead_w * VIEWS.len() as f64);
    let breaks = breakpoints(&widths, overhead_w);
    let panels = body.split_by_breakpoints(breaks, Vec::<i32>::new());
    for (k, ((view, area), b)) in VIEWS.iter().zip(&panels).zip(&bounds).enumerate() {
        panel(area, scene, view, *b, k == 0)?;
    }
    root.present()?;
    Ok(())
}

/// One view of the scene: the tank, the arm at a few instants, the tip's path and where it
/// starts; the legend on the first (`legend`).
fn panel(
    area: &DrawingArea<Svg<'_>, Shift>,
    scene: &Scene,
    view: &View,
    bounds: ((f64, f64), (f64, f64)),
    legend: bool,
) -> DrawResult<()> {
    let area = area.titled(view.title, (FONT, 17).into_font().color(&BLACK))?;
    let mut builder = ChartBuilder::on(&area);
    builder
        .margin_top(MARGIN_TOP)
        .margin_bottom(MARGIN)
        .margin_left(MARGIN)
        .margin_right(MARGIN)
        .x_label_area_size(X_LABELS)
        .y_label_area_size(Y_LABELS);
    let (mut chart, mm_per_px) = mm_chart(&mut builder, bounds, view, 12)?;
    // The tank: a light fill, the centre line; its outline over the arm, below.
    draw_tank_inside(&mut chart, &scene.tank, view)?;
    draw_arms(&mut chart, scene, view, legend)?;
    draw_tank_outline(&mut chart, &scene.tank, view, legend)?;
    draw_tip(&mut chart, scene, view, mm_per_px, legend)?;
    draw_start_note(&mut chart, scene, view, mm_per_px)?;

    if legend {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .label_font((FONT, 12).into_font())
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.3))
            .draw()?;
    }
    Ok(())
}

/// The arm at a few instants, lighter early, darker late, its joint centres as small dots.
fn draw_arms<DB: DrawingBackend>(
    chart: &mut MmChart<'_, DB>,
    scene: &Scene,
    view: &View,
    legend: bool,
) -> Drawn<DB> {
    let pts = |ps: &[[f64; 3]]| ps.iter().map(|p| project(view, p)).collect::<Vec<_>>();
    let n = scene.arms.len().max(2) as f64;
    for (k, (_, body)) in scene.arms.iter().enumerate() {
        let alpha = 0.25 + 0.4 * k as f64 / (n - 1.0);
        let s = chart.draw_series(std::iter::once(PathElement::new(
            pts(body),
            ARM.mix(alpha).stroke_width(1),
        )))?;
        if legend && k + 1 == scene.arms.len() {
            let times: Vec<String> = scene.arms.iter().map(|a| format!("{:.0}", a.0)).collect();
            s.label(format!("arm at t = {} s (light → dark)", times.join(", ")))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], ARM.mix(0.6)));
        }
        // Joint centres as small dots.
        chart.draw_series(
            pts(body)
                .into_iter()
                .map(|p| Circle::new(p, 1, ARM.mix(alpha).filled())),
        )?;
    }
    Ok(())
}

/// The tip's path (points closer than 1.5 px to the one before left out), its start and its
/// end.
fn draw_tip<DB: DrawingBackend>(
    chart: &mut MmChart<'_, DB>,
    scene: &Scene,
    view: &View,
    mm_per_px: f64,
    legend: bool,
) -> Drawn<DB> {
    let pts = |ps: &[[f64; 3]]| ps.iter().map(|p| project(view, p)).collect::<Vec<_>>();
    let path = thin(&pts(&scene.path), 1.5 * mm_per_px);
    let s = chart.draw_series(LineSeries::new(path, TIP.stroke_width(2)))?;
    if legend {
        s.label("tip path")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], TIP.stroke_width(2)));
    }
    let start = project(view, &scene.path[0]);
    let end = project(view, &scene.path[scene.path.len() - 1]);
    let s = chart.draw_series(std::iter::once(Circle::new(start, 5, START.filled())))?;
    if legend {
        s.label("start (t = 0)")
            .legend(|(x, y)| Circle::new((x + 10, y), 5, START.filled()));
    }
    chart.draw_series(std::iter::once(Circle::new(end, 4, TIP.stroke_width(2))))?;
    if legend {
        // An empty series just for the legend's entry of the end mark.
        chart
            .draw_series(std::iter::empty::<Circle<Pt, i32>>())?
            .label("end")
            .legend(|(x, y)| Circle::new((x + 10, y), 4, TIP.stroke_width(2)));
    }
    Ok(())
}

/// "start" beside the tip's start and "base" at the base, or "base, start" where the two are
/// one point (seen along the straight arm).
fn draw_start_note<DB: DrawingBackend>(
    chart: &mut MmChart<'_, DB>,
    scene: &Scene,
    view: &View,
    mm_per_px: f64,
) -> Drawn<DB> {
    let start = project(view, &scene.path[0]);
    let note = (FONT, 12).into_font().color(&BLACK);
    let base = project(view, &scene.arms[0].1[0]);
    let offset = 6.0 * mm_per_px;
    if (start.0 - base.0).hypot(start.1 - base.1) < 10.0 * mm_per_px {
        // Seen along the straight arm the start and the base are one point.
        chart.draw_series(std::iter::once(Text::new(
            "base, start",
            (start.0 + offset, start.1),
            note.pos(Pos::new(HPos::Left, VPos::Top)),
        )))?;
    } else {
        chart.draw_series([
            Text::new(
                "start",
                (start.0 + offset, start.1),
                note.clone().pos(Pos::new(HPos::Left, VPos::Bottom)),
            ),
            Text::new("base", base, note.pos(Pos::new(HPos::Left, VPos::Top))),
        ])?;
    }
    Ok(())
}
