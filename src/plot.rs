//! The mission figure: one SVG with the planned tip path and the arm projected on the world
//! x–y, x–z and y–z planes, the oil tank drawn in each, millimetres on every axis and the same
//! scale on both axes of a panel (circles look round).
//!
//! The views, the tank's outline and the font are shared with the plots of a recording
//! (`analyze --plots`, `crate::analyze_plots`), so both draw the tank alike.

use anyhow::{anyhow, bail, Context, Result};
use kinematics::fk::forward;
use kinematics::scene::Tank;
use planner::plan::Plan;
use planner::scenario::Scenario;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::f64::consts::FRAC_1_SQRT_2;
use std::path::Path;
use std::sync::OnceLock;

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
/// How many arm poses are drawn.
const ARM_POSES: usize = 8;
/// At most this many tip points per panel (every ~20th tick of a 1 kHz plan).
const MAX_PATH_POINTS: usize = 4000;
/// Free space around the drawing in a panel, as a fraction of its span, and at least this, mm.
const PAD: f64 = 0.04;
const PAD_MIN_MM: f64 = 40.0;

const TIP: RGBColor = RGBColor(214, 39, 40);
pub(crate) const TANK: RGBColor = RGBColor(31, 78, 140);
const ARM: RGBColor = RGBColor(70, 70, 70);
const START: RGBColor = RGBColor(0, 140, 60);
/// The font family every plot names; [`register_font`] gives it the embedded Noto Sans.
pub(crate) const FONT: &str = "sans-serif";

pub(crate) type Pt = (f64, f64);
type Svg<'a> = SVGBackend<'a>;
/// A chart in millimetres on both axes, on any backend.
pub(crate) type MmChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
type DrawResult<T> = std::result::Result<T, DrawingAreaErrorKind<std::io::Error>>;
/// A drawing on backend `DB` that can fail.
pub(crate) type Drawn<DB> =
    std::result::Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// Gives the font family [`FONT`] the Noto Sans embedded in the binary (plotters' `ab_glyph`
/// text: no system fonts are looked up), once per process. Text cannot be laid out before.
pub(crate) fn register_font() -> Result<()> {
    static LOADED: OnceLock<bool> = OnceLock::new();
    let loaded = *LOADED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, ttf_noto_sans::REGULAR).is_ok()
    });
    if loaded {
        Ok(())
    } else {
        bail!("the embedded font does not load")
    }
}

/// One panel: which world axes go right and up.
pub(crate) struct View {
    pub(crate) title: &'static str,
    /// World axis drawn to the right and up: 0 = x, 1 = y, 2 = z.
    pub(crate) h: usize,
    pub(crate) v: usize,
}

/// The three projections: top (x–y), side (x–z) and end (y–z) view.
pub(crate) const VIEWS: [View; 3] = [
    View {
        title: "top view (x–y)",
        h: 0,
        v: 1,
    },
    View {
        title: "side view (x–z)",
        h: 0,
        v: 2,
    },
    View {
        title: "end view (y–z)",
        h: 1,
        v: 2,
    },
];

pub(crate) const AXIS_NAMES: [&str; 3] = ["x", "y", "z"];

/// What is drawn, world frame, mm.
struct Scene {
    /// The tip, every few ticks.
    path: Vec<[f64; 3]>,
    /// The arm's body (base, joint centres, tip) at a few instants, with the instant, s.
    arms: Vec<(f64, Vec<[f64; 3]>)>,
    tank: TankOutline,
}

/// The tank as drawn, world frame, mm.
pub(crate) struct TankOutline {
    /// x of the near and the far wall (mm).
    pub(crate) near_x: f64,
    pub(crate) far_x: f64,
    /// A point on the axis (mm); the axis runs along x.
    pub(crate) axis: [f64; 3],
    /// Radius of the shell and of the two openings (mm).
    pub(crate) radius: f64,
    pub(crate) near_opening: f64,
    pub(crate) far_opening: f64,
}

/// Writes the mission figure to `path`: the planned tip path on the x–y, x–z and y–z planes with
/// the tank and the arm at a few instants of the mission.
pub fn mission_svg(path: &Path, sc: &Scenario, plan: &Plan) -> Result<()> {
    register_font()?;
    if plan.ticks.is_empty() {
        bail!(
            "cannot draw the mission plot {}: the plan has no ticks",
            path.display()
        );
    }
    let scene = Scene::new(sc, plan);
    let headline = headline(plan);
    let mut svg = String::new();
    // Drawn into memory, so the only errors here are plotters' own; writing the file comes after.
    draw(&mut svg, &scene, &headline)
        .map_err(|e| anyhow!("cannot draw the mission plot {}: {e}", path.display()))?;
    std::fs::write(path, svg)
        .with_context(|| format!("cannot write the mission plot {}", path.display()))
}

impl Scene {
    fn new(sc: &Scenario, plan: &Plan) -> Self {
        let mm = |v: &nalgebra::Vector3<f64>| [v.x * 1e3, v.y * 1e3, v.z * 1e3];
        let ticks = &plan.ticks;
        let step = ticks.len().div_ceil(MAX_PATH_POINTS).max(1);
        let mut path: Vec<_> = ticks.iter().step_by(step).map(|t| mm(&t.tip)).collect();
        if !(ticks.len() - 1).is_multiple_of(step) {
            path.push(mm(&ticks[ticks.len() - 1].tip));
        }
        // Evenly spread instants, first and last included, each at the nearest tick.
        let (t0, t1) = (ticks[0].t, ticks[ticks.len() - 1].t);
        let mut picked: Vec<usize> = (0..ARM_POSES)
            .map(|k| {
                let t = t0 + (t1 - t0) * k as f64 / (ARM_POSES - 1) as f64;
                ticks
                    .partition_point(|tick| tick.t < t)
                    .min(ticks.len() - 1)
            })
            .collect();
        picked.dedup();
        let arms = picked
            .into_iter()
            .map(|i| {
                let body = forward(&sc.robot, &ticks[i].q).body_polyline();
                (ticks[i].t, body.iter().map(mm).collect())
            })
            .collect();
        Self {
            path,
            arms,
            tank: TankOutline::new(&sc.tank),
        }
    }

    /// Least and greatest of everything drawn in a view: (h range, v range).
    fn bounds(&self, view: &View) -> ((f64, f64), (f64, f64)) {
        let mut b = (
            (f64::INFINITY, f64::NEG_INFINITY),
            (f64::INFINITY, f64::NEG_INFINITY),
        );
        let mut add = |(x, y): Pt| {
            b.0 = (b.0 .0.min(x), b.0 .1.max(x));
            b.1 = (b.1 .0.min(y), b.1 .1.max(y));
        };
        for p in self.path.iter().chain(self.arms.iter().flat_map(|a| &a.1)) {
            add(project(view, p));
        }
        for p in self.tank.lines(view).into_iter().flatten() {
            add(p);
        }
        b
    }
}

impl TankOutline {
    /// The outline of `tank` (SI units) in mm.
    pub(crate) fn new(tank: &Tank) -> Self {
        let p = tank.axis_point();
        Self {
            near_x: tank.near_x() * 1e3,
            far_x: tank.far_x() * 1e3,
            axis: [p.x * 1e3, p.y * 1e3, p.z * 1e3],
            radius: tank.radius() * 1e3,
            near_opening: tank.near_opening_radius() * 1e3,
            far_opening: tank.far_opening_radius() * 1e3,
        }
    }

    /// The tank's outline in a view: walls (with their openings left open) and shell seen from
    /// the side, or the shell and the two openings as circles seen along the axis.
    pub(crate) fn lines(&self, view: &View) -> Vec<Vec<Pt>> {
        if view.h == 0 {
            let c = self.axis[view.v];
            let (r, n, f) = (self.radius, self.near_x, self.far_x);
            let wall = |x: f64, opening: f64| {
                [
                    vec![(x, c - r), (x, c - opening)],
                    vec![(x, c + opening), (x, c + r)],
                ]
            };
            let mut lines = Vec::new();
            lines.extend(wall(n, self.near_opening));
            lines.extend(wall(self.far_x, self.far_opening));
            lines.push(vec![(n, c - r), (f, c - r)]);
            lines.push(vec![(n, c + r), (f, c + r)]);
            lines
        } else {
            let c = (self.axis[view.h], self.axis[view.v]);
            [self.radius, self.near_opening, self.far_opening]
                .iter()
                .map(|&r| circle(c, r))
                .collect()
        }
    }

    /// The tank's inside, lightly filled.
    pub(crate) fn area(&self, view: &View) -> Vec<Pt> {
        if view.h == 0 {
            let (c, r) = (self.axis[view.v], self.radius);
            vec![
                (self.near_x, c - r),
                (self.far_x, c - r),
                (self.far_x, c + r),
                (self.near_x, c + r),
            ]
        } else {
            circle((self.axis[view.h], self.axis[view.v]), self.radius)
        }
    }
}

/// A world point (mm) in a view's plane.
pub(crate) fn project(view: &View, p: &[f64; 3]) -> Pt {
    (p[view.h], p[view.v])
}

/// Drops points closer than `min` to the last one kept (the last point is always kept).
pub(crate) fn thin(points: &[Pt], min: f64) -> Vec<Pt> {
    let mut out: Vec<Pt> = Vec::with_capacity(points.len());
    for (i, &p) in points.iter().enumerate() {
        let far = out
            .last()
            .is_none_or(|q| (p.0 - q.0).hypot(p.1 - q.1) >= min);
        if far || i + 1 == points.len() {
            out.push(p);
        }
    }
    out
}

/// A circle as a closed polyline.
pub(crate) fn circle((cx, cy): Pt, r: f64) -> Vec<Pt> {
    (0..=120)
        .map(|k| {
            let a = k as f64 / 120.0 * std::f64::consts::TAU;
            (cx + r * a.cos(), cy + r * a.sin())
        })
        .collect()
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

/// Splits `avail` px of plotting width among panels that would like `ideal` px each: none gets
/// more than it would like, the rest share what is left evenly.
pub(crate) fn share_widths(ideal: &[f64], avail: f64) -> Vec<f64> {
    let total: f64 = ideal.iter().sum();
    if total <= avail {
        // Everyone fits: spread the spare width so the figure is filled.
        let spare = (avail - total) / ideal.len() as f64;
        return ideal.iter().map(|w| w + spare).collect();
    }
    // The level that the wide ones are cut to: what is left after the narrow ones, shared.
    let mut sorted = ideal.to_vec();
    sorted.sort_by(f64::total_cmp);
    let (mut left, mut open) = (avail, ideal.len());
    let mut level = avail / open as f64;
    for w in sorted {
        if w <= left / open as f64 {
            left -= w;
            open -= 1;
        } else {
            level = left / open as f64;
            break;
        }
    }
    ideal.iter().map(|&w| w.min(level)).collect()
}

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
    let mut breaks = Vec::new();
    let mut x = 0.0;
    for w in &widths[..widths.len() - 1] {
        x += w + overhead_w;
        breaks.push(x.round() as i32);
    }
    let panels = body.split_by_breakpoints(breaks, Vec::<i32>::new());
    for (k, ((view, area), b)) in VIEWS.iter().zip(&panels).zip(&bounds).enumerate() {
        panel(area, scene, view, *b, k == 0)?;
    }
    root.present()?;
    Ok(())
}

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

    let pts = |ps: &[[f64; 3]]| ps.iter().map(|p| project(view, p)).collect::<Vec<_>>();

    // The tank: a light fill, the centre line; its outline over the arm, below.
    draw_tank_inside(&mut chart, &scene.tank, view)?;

    // The arm at a few instants, lighter early, darker late.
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

    draw_tank_outline(&mut chart, &scene.tank, view, legend)?;

    // The tip's path, its start and its end.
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

/// The tank's inside in a view: a light fill and its centre line (the axis seen from the side,
/// a cross seen along it).
pub(crate) fn draw_tank_inside<DB: DrawingBackend>(
    chart: &mut MmChart<'_, DB>,
    tank: &TankOutline,
    view: &View,
) -> Drawn<DB> {
    chart.draw_series(std::iter::once(Polygon::new(
        tank.area(view),
        TANK.mix(0.10).filled(),
    )))?;
    if view.h == 0 {
        let c = tank.axis[view.v];
        let ext = 0.25 * (tank.far_x - tank.near_x);
        chart.draw_series(std::iter::once(DashedPathElement::new(
            vec![(tank.near_x - ext, c), (tank.far_x + ext, c)],
            8,
            4,
            TANK.mix(0.5).stroke_width(1),
        )))?;
    } else {
        let (cx, cy) = (tank.axis[view.h], tank.axis[view.v]);
        let d = 0.25 * tank.radius;
        for seg in [[(cx - d, cy), (cx + d, cy)], [(cx, cy - d), (cx, cy + d)]] {
            chart.draw_series(std::iter::once(PathElement::new(
                seg.to_vec(),
                TANK.mix(0.5).stroke_width(1),
            )))?;
        }
    }
    Ok(())
}

/// The tank's outline in a view (a legend entry when `legend`) and the names of its parts.
pub(crate) fn draw_tank_outline<DB: DrawingBackend>(
    chart: &mut MmChart<'_, DB>,
    tank: &TankOutline,
    view: &View,
    legend: bool,
) -> Drawn<DB> {
    for (k, line) in tank.lines(view).into_iter().enumerate() {
        let s = chart.draw_series(std::iter::once(PathElement::new(
            line,
            TANK.stroke_width(2),
        )))?;
        if legend && k == 0 {
            s.label("tank (walls with their openings, shell)")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], TANK.stroke_width(2)));
        }
    }
    tank_notes(chart, tank, view)
}

/// Names on the tank: the walls seen from the side, the circles seen along the axis.
fn tank_notes<DB: DrawingBackend>(
    chart: &mut MmChart<'_, DB>,
    tank: &TankOutline,
    view: &View,
) -> Drawn<DB> {
    let font = (FONT, 12).into_font().color(&TANK);
    if view.h == 0 {
        // Above the tank: the arm comes in from below (toward the base line).
        let above = font.clone().pos(Pos::new(HPos::Center, VPos::Bottom));
        let y = tank.axis[view.v] + 1.06 * tank.radius;
        chart.draw_series([
            Text::new("near wall", (tank.near_x, y), above.clone()),
            Text::new("far wall (P)", (tank.far_x, y), above),
        ])?;
    } else {
        // Names to the upper left of the shell, each with a leader to its circle at 135°.
        let (cx, cy) = (tank.axis[view.h], tank.axis[view.v]);
        let r = tank.radius;
        let right = font.pos(Pos::new(HPos::Right, VPos::Center));
        let notes = [
            (format!("shell R {:.0}", r), r, 1.05),
            (
                format!("near opening r {:.0}", tank.near_opening),
                tank.near_opening,
                0.75,
            ),
            (
                format!("opening P r {:.0}", tank.far_opening),
                tank.far_opening,
                0.45,
            ),
        ];
        for (text, radius, height) in notes {
            let on = (cx - radius * FRAC_1_SQRT_2, cy + radius * FRAC_1_SQRT_2);
            let label = (cx - 1.2 * r, cy + height * r);
            chart.draw_series(std::iter::once(PathElement::new(
                vec![on, (label.0 + 0.03 * r, label.1), label],
                TANK.mix(0.6).stroke_width(1),
            )))?;
            chart.draw_series(std::iter::once(Text::new(
                text,
                (label.0 - 0.03 * r, label.1),
                right.clone(),
            )))?;
        }
    }
    Ok(())
}
